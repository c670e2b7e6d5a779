"""The VM's compiled code, made on the host: ``python -m hil.vcan.warm``.

Python runs about 16 times slower inside the emulated VM, and numba compiles there too: a
cold guest spent most of a minute compiling the ECU's and the plant's per-frame tasks
before the first frame. numba keys its cache by CPU, and the emulated CPU is not the
host's, so the host's own cache does not serve the guest. Both sides therefore compile for
numba's portable target (``NUMBA_CPU_NAME=generic``: baseline x86-64, no host-specific
instructions) into the guest's cache folder, and the host fills it first, by running a short
in-process HIL pair: the very functions the nodes call, with the same argument types.

:func:`portable_env` is the environment both sides use; :func:`warm_vm_cache` runs this
module on the host (a second process: numba reads its target when it starts).
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

PORTABLE_CPU = "generic"
WARM_SCENARIO = "barcelona-straight"
WARM_HOLD_S = 0.02
WARM_DURATION_S = 0.02
WARM_TIME_SCALE = 0.05
"""The realtime warm-up's pace: 20 times slower than wall time, a loop any host holds."""


def portable_env(cache: Path) -> dict[str, str]:
    """numba's environment for the guest and for the host's warm-up of its cache."""
    return {"NUMBA_CACHE_DIR": str(cache), "NUMBA_CPU_NAME": PORTABLE_CPU}


def warm_vm_cache(cache: Path, *, timeout_s: float = 600.0) -> float:
    """Fill ``cache`` with the nodes' compiled code, on the host; the seconds it took.

    A failure here is not fatal: the guest then compiles what it misses, slowly.
    """
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "hil.vcan.warm"], check=False, timeout=timeout_s,
                   env={**os.environ, **portable_env(cache)}, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main() -> int:
    """A short lockstep pair on python-can's virtual bus and one on a socket pair's raw
    ports, unscheduled, on the shipped schedule and with the laser, and a realtime one on
    the socket pair: compiles both nodes' tasks, their wire loops (the plant's realtime one
    too), the speed path and the laser's; the bench's stall probe."""
    from dataclasses import replace

    from firmware_model.calibration import shipped_calibration
    from firmware_model.schedule_artefact import shipped_schedule
    from firmware_model.tuning import SensorSet
    from hil.frames.run_control import LoopMode
    from hil.loop.laser_firmware import laser_firmware
    from hil.loop.simulation import ControllerKind, SimConfig
    from hil.nodes.session import run_pair, run_socket_pair
    from plant_sim.scenarios import parse_scenario

    cfg = SimConfig(profile=parse_scenario(WARM_SCENARIO), hold_s=WARM_HOLD_S,
                    duration_s=WARM_DURATION_S, controller=ControllerKind.FIXED)
    for schedule in (None, shipped_schedule()):
        run_pair(cfg, calibration=shipped_calibration(), schedule=schedule)  # python-can's
        run_socket_pair(cfg, calibration=shipped_calibration(), schedule=schedule)  # wire
    # the plant's compiled realtime loop (`make hil MODE=realtime`): without it the first
    # realtime run after a source change compiled it in the guest, 46 s before its first cycle
    run_socket_pair(cfg, calibration=shipped_calibration(), mode=LoopMode.REALTIME,
                    time_scale=WARM_TIME_SCALE)
    laser = replace(cfg, sensor_set=SensorSet.ACC_POT_LASER)
    firmware = laser_firmware(laser)
    run_pair(laser, calibration=firmware.calibration, laser=firmware)
    run_socket_pair(laser, calibration=firmware.calibration, laser=firmware)
    from hil.bench.bus.stall_probe import stall_probe

    stall_probe(seconds=0.01)  # the bench's probe of the guest's stalls
    return 0


if __name__ == "__main__":
    sys.exit(main())

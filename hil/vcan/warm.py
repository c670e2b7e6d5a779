"""The VM's compiled code, made on the host: ``python -m hil.vcan.warm``.

Python runs about 16 times slower inside the emulated VM, and numba compiles there too: a
cold guest spent most of a minute compiling the ECU's and the plant's per-frame tasks
before the first frame. numba keys its cache by CPU, and the emulated CPU is not the
host's, so the host's own cache does not serve the guest. Both sides therefore compile for
numba's portable target (``NUMBA_CPU_NAME=generic``: baseline x86-64, no host-specific
instructions) into the guest's cache folder, and the host fills it first, by running a short
in-process HIL pair: the very functions the nodes call, with the same argument types.

Python's own byte code too: the guest sees the host's tree read-only and cannot write
``.pyc`` files, and where the host does not write them either (``PYTHONDONTWRITEBYTECODE``,
common in containers and set on this project's machines) the guest compiled every project
module from source at every start, in the emulated CPU. The warm-up therefore writes the
byte code of every module it imports, and of every project module, into a folder of its own
(Python's ``PYTHONPYCACHEPREFIX``, the user's cache, never the source tree), and the guest
reads it from there.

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


PYC_PREFIX_ENV = "PYTHONPYCACHEPREFIX"
"""Python's switch for a byte-code folder apart from the sources."""

PROJECT_PACKAGES = ("hil", "firmware_model", "plant_sim", "can_dbc", "firmware",
                    "firmware_harness")
"""The project's packages: all their byte code goes into the guest's folder."""

GUEST_ONLY_MODULES = ("hil.run.hil_run", "hil.run.c_ecu_process", "hil.logger.logger",
                      "hil.vcan.door", "firmware.build", "can.interfaces.socketcan")
"""Modules the guest's processes import that the warm-up's runs need not: the runner's,
the logger's, the C ECU's and python-can's SocketCAN interface."""


def portable_env(cache: Path, *, pyc: Path) -> dict[str, str]:
    """The environment of the guest and of the host's warm-up: numba's cache and portable
    target, and the byte-code folder ``pyc``."""
    return {"NUMBA_CACHE_DIR": str(cache), "NUMBA_CPU_NAME": PORTABLE_CPU,
            PYC_PREFIX_ENV: str(pyc)}


def warm_env(cache: Path, *, pyc: Path) -> dict[str, str]:
    """The warm-up's environment: the guest's, and byte code written (into ``pyc`` only)."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    return {**env, **portable_env(cache, pyc=pyc)}


def warm_vm_cache(cache: Path, *, pyc: Path, timeout_s: float = 600.0) -> float:
    """Fill ``cache`` with the nodes' compiled code and ``pyc`` with the guest's byte code,
    on the host; the seconds it took.

    A failure here is not fatal: the guest then compiles what it misses, slowly.
    """
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "hil.vcan.warm"], check=False, timeout=timeout_s,
                   env=warm_env(cache, pyc=pyc), stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def write_byte_code() -> None:
    """Byte code of every project module and of every module the guest's processes import
    first (the runner's preloads, :data:`GUEST_ONLY_MODULES`, with what they import), where
    this process writes it (its ``PYTHONPYCACHEPREFIX``)."""
    import compileall
    import importlib

    from hil.run.node_fork import PRELOADS

    root = Path(__file__).resolve().parents[2]
    for package in PROJECT_PACKAGES:
        compileall.compile_dir(root / package, quiet=1)
    for name in (*GUEST_ONLY_MODULES, *(m for ms in PRELOADS.values() for m in ms)):
        importlib.import_module(name)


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
    write_byte_code()
    return 0


if __name__ == "__main__":
    sys.exit(main())

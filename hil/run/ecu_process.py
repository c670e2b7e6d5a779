"""``porpoise ecu``: the ECU node as a process on a python-can bus.

Kept apart from :mod:`hil.run.plant_process` (the plant's process) so that the ECU imports only
what it runs: the node, its firmware and the DBC, not the simulator and its plots (under
the VM's emulation every import costs seconds).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from hil.config.laser_config import laser_firmware_from
from hil.config.run_config import firmware_from
from hil.frames.fd_bus import node_bus
from hil.frames.port import FramePath
from hil.logger.logger import buffer_bus
from hil.nodes.ecu import EcuNode, ecu_node
from hil.nodes.ecu_laser import EcuLaserNode, laser_ecu_node
from hil.run.start_trace import Stage, StartTrace
from plant_sim.jit import light_cache_loads

RX_BUFFER_S = 1.0
"""The ECU socket's receive buffer holds this long of the loop at its design rate: a play at
the logged timing keeps sending while the emulated machine keeps the ECU off the CPU (lags of
0.8 s seen), and the default buffer (about 0.2 MB, 230 frames) then overflowed."""


def run_ecu(args: argparse.Namespace, *, trace: StartTrace) -> dict[str, Any]:
    """Serve as the ECU until STOP or until no frame came for ``--timeout`` seconds; the
    start-up's stages go to ``trace`` (:mod:`hil.run.start_trace`)."""
    trace.mark(Stage.IMPORTS)
    light_cache_loads()  # the node's code from the cache, without numba's lowering registries
    laser = laser_firmware_from(args)
    cal, schedule = firmware_from(args)  # the shipped calibration beside a laser firmware
    trace.mark(Stage.FIRMWARE)
    bus = node_bus(args.interface, args.channel)  # --interface fd: a socket pair's end
    buffer_bus(bus, seconds=RX_BUFFER_S)  # for when the ECU is off the CPU (a play at its timing)
    trace.mark(Stage.SOCKET)
    try:
        ecu: EcuNode
        path, busy = FramePath(args.frame_path), bool(getattr(args, "busy_poll", False))
        if laser is not None:
            ecu = laser_ecu_node(bus, firmware=laser, frame_path=path, busy_poll=busy)
        else:
            ecu = ecu_node(bus, calibration=cal, schedule=schedule, frame_path=path,
                           busy_poll=busy)
        trace.mark(Stage.COMPILED)  # the node's DBC parse and its compiled code
        trace.write()
        if args.ready_file:  # the runner starts the plant once the ECU listens
            Path(args.ready_file).write_text(f"{time.time()}\n")
        sys.stderr.write(f"  .. ecu: ready on {args.interface}:{args.channel}, "
                         f"{time.process_time():.1f} s of CPU to start\n")
        sys.stderr.flush()
        ecu.serve(timeout_s=args.timeout)
    finally:
        bus.shutdown()
    return {"cycles": ecu.stats.cycles, "frame_path": ecu.port.path,
            "commands_sent": ecu.stats.commands_sent,
            "rejected_frames": {r.value: n for r, n in ecu.sensor_rx.rejected.items()},
            "sensor_task_us": (ecu.stats.task_time_s / ecu.stats.timed_cycles * 1e6
                               if ecu.stats.timed_cycles else None),  # python-can's path
            "calibration_hash": (laser or ecu.schedule or ecu.calibration).content_hash,
            "scheduled": ecu.scheduled is not None, "busy_poll": ecu.busy_poll,
            **({"laser": ecu.laser_report()} if isinstance(ecu, EcuLaserNode) else {}),
            **({"speed": ecu.scheduled.report()} if ecu.scheduled else {})}

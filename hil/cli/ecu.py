"""``porpoise ecu``: the ECU node (fixed-point firmware) as a process on a CAN bus.

Imports only the node, its firmware and the DBC (:mod:`hil.run.ecu_process`): under the
VM's emulation every import costs seconds.
"""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

from hil.cli.options import (
    add_bus,
    add_calibration,
    add_schedule,
    add_sensors,
    add_start_trace,
)
from hil.cli.output import add_json, emit, flat_text
from hil.config.half_options import add_quarter_model
from hil.config.rt_host import (
    add_host_options,
    apply_host_options,
    check_exec_child,
    host_options,
)

if TYPE_CHECKING:
    from hil.cli.options import Subparsers

ECU_IMPLS = ("model", "c")
"""``--impl``: which ECU runs (the first is the default)."""

IDLE_TIMEOUT_S = 60.0
"""Default ``--timeout``: stop after this long without a frame [s]."""


def add_subparser(subparsers: Subparsers) -> None:
    """Add ``ecu`` and its options."""
    p = subparsers.add_parser("ecu", help="run the ECU node (fixed-point firmware) on a CAN bus")
    add_bus(p)
    add_calibration(p)
    add_schedule(p)
    add_sensors(p)  # acc,pot,laser: the laser firmware (the model, or the C executable's
    # compiled-in one)
    p.add_argument("--timeout", type=float, default=IDLE_TIMEOUT_S,
                   help="stop after this long without a frame [s]")
    p.add_argument("--ready-file", help="write this file once listening (for the runner)")
    p.add_argument("--impl", choices=ECU_IMPLS, default=ECU_IMPLS[0],
                   help="model: the Python node with the compiled firmware model; c: the C "
                   "firmware's own executable on raw SocketCAN (the shipped calibration)")
    p.add_argument("--busy-poll", action="store_true",
                   help="the ECU polls its socket instead of blocking in a read: no wake-up "
                   "latency between a frame and its answer, one CPU kept busy (the model "
                   "ECU's wire loop: raw SocketCAN or --interface fd; the C executable too)")
    add_host_options(p)
    add_start_trace(p)
    add_quarter_model(p)
    add_json(p)
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from hil.config.laser_config import check_laser_options
    from hil.run.start_trace import trace_of

    check_laser_options(args)  # --calibration, --schedule: one line, exit 2
    opts = host_options(args)
    if args.impl == "c":  # the executable inherits the CPU and the scheduling, not a lock
        check_exec_child(opts, what="--impl c (the C ECU's own executable)")
    host = apply_host_options(opts)  # before the bus and the firmware's compiled code
    if args.impl == "c":
        from hil.run.c_ecu_process import run_c_ecu

        rep = run_c_ecu(args, trace=trace_of(args))
    else:
        from hil.run.ecu_process import run_ecu

        rep = run_ecu(args, trace=trace_of(args))
    emit({**rep, "host": host}, as_json=args.json, text=flat_text({**rep, "host": host}))
    return 0

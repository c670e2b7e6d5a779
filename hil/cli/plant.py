"""``porpoise plant``: the plant node as a process; it owns simulated time, drives run
control and, in lockstep, checks every command against the co-simulation (exit 1 if not
bit-identical)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from hil.cli.options import (
    add_bus,
    add_calibration,
    add_mode,
    add_run_options,
    add_schedule,
    add_start_trace,
    add_tuning,
)
from hil.cli.output import add_json, emit, flat_text, progress
from hil.config.half_options import add_quarter_model
from hil.config.rt_host import add_host_options, apply_host_options, host_options
from hil.errors import SimulationError

if TYPE_CHECKING:
    from hil.cli.options import Subparsers

HIL_DELAY_SAMPLES = 1
"""The HIL loop's actuation delay: the command answering cycle k acts from k + 1."""

HANDSHAKE_TIMEOUT_S = 30.0
REPLY_TIMEOUT_S = 2.0


def add_subparser(subparsers: Subparsers) -> None:
    """Add ``plant`` and its options."""
    p = subparsers.add_parser("plant", help="run the plant node (owns simulated time) on a "
                              "CAN bus")
    add_bus(p)
    add_run_options(p)
    add_mode(p)
    add_calibration(p, help_text="calibration the ECU must announce (default: shipped)")
    add_schedule(p)
    p.add_argument("--out", default="out/hil/plant", help="output folder")
    p.add_argument("--run-id", type=int, default=1)
    p.add_argument("--timeout", type=float, default=HANDSHAKE_TIMEOUT_S,
                   help="handshake timeout [s]")
    p.add_argument("--reply-timeout", type=float, default=REPLY_TIMEOUT_S,
                   help="lockstep reply [s]")
    p.add_argument("--loop-only", action="store_true",
                   help="write the loop's traces and summary only: the caller finishes the "
                   "run (co-simulation check, open loop, plot; `porpoise hil` does)")
    p.add_argument("--plant-inputs", help=argparse.SUPPRESS)  # porpoise hil's, from the host:
    # the run's traces and equilibrium (hil/config/plant_inputs.py)
    add_host_options(p)
    add_start_trace(p)
    add_quarter_model(p)
    add_json(p)
    add_tuning(p)
    p.set_defaults(func=_run)


def check_hil_delay(args: argparse.Namespace) -> None:
    """Refuse a ``--delay`` the HIL loop cannot have.

    Raises
    ------
    SimulationError
        ``--delay`` is not :data:`HIL_DELAY_SAMPLES`.
    """
    if args.delay != HIL_DELAY_SAMPLES:
        raise SimulationError(
            "expected --delay 1: the HIL loop has one sample of actuation delay by construction "
            f"(the command answering cycle k acts from k+1), got --delay {args.delay}")


def _run(args: argparse.Namespace) -> int:
    from hil.config.run_config import hil_config
    from hil.run.plant_process import run_plant
    from hil.run.start_trace import Stage, trace_of

    check_hil_delay(args)
    host = apply_host_options(host_options(args))  # before the bus, the loop, the compile
    trace = trace_of(args)
    trace.mark(Stage.IMPORTS)
    config = hil_config(args)
    start = None
    if args.plant_inputs:
        from hil.config.plant_inputs import read_plant_start

        start = read_plant_start(Path(args.plant_inputs), config)
    trace.mark(Stage.CONFIG)
    rep = run_plant(args, config, progress, trace=trace, start=start)
    rep["host"] = host
    emit(rep, as_json=args.json, text=flat_text(rep))
    if rep.get("realtime_valid") is False and not args.loop_only:  # else the caller's verdict
        sys.stderr.write(f"porpoise plant: {rep['realtime_invalid_reason']}\n")
        return 1
    return 1 if rep.get("bit_identical_to_cosim") is False else 0

"""``porpoise hil`` (``make hil``): vcan0, a logger, the ECU and plant processes, teardown;
``out/hil/<run>/`` (docs/hil.md). Exit 1 if the run is not bit-identical to the
co-simulation, or if its CAN log is not whole (``log_complete`` false: the reason on
stderr).

Takes the run options of ``porpoise plant`` and forwards them whole
(:func:`hil.cli.options.run_option_argv`), with the defaults of :mod:`hil.config.defaults`;
the real-time host options (:mod:`hil.config.rt_host`) go to both node processes, each with its
own CPU (``--plant-cpu``, ``--ecu-cpu``: ``--cpu`` of that process).
The design tuning is not taken: the firmware's tuning is its calibration (``--calibration``).
"""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING

from hil.cli.ecu import ECU_IMPLS
from hil.cli.options import (
    HIL_RUN,
    add_bus,
    add_calibration,
    add_mode,
    add_run_options,
    add_schedule,
)
from hil.cli.output import add_json, emit, flat_text, progress
from hil.cli.plant import check_hil_delay
from hil.config.defaults import FinishAt
from hil.config.half_options import add_quarter_model
from hil.config.rt_host import add_host_options
from hil.vcan.door import VmPolicy

if TYPE_CHECKING:
    from hil.cli.options import Subparsers

RUN_TIMEOUT_S = 1800.0
"""Default ``--timeout`` of the whole run, the VM's boot included [s]."""


def add_subparser(subparsers: Subparsers) -> None:
    """Add ``hil`` and its options."""
    p = subparsers.add_parser("hil", help="the main job: vcan0, logger, ECU and plant processes")
    add_bus(p)
    add_run_options(p, defaults=HIL_RUN)
    add_mode(p)
    add_calibration(p)
    add_schedule(p)
    p.add_argument("--ecu-impl", choices=ECU_IMPLS, default=ECU_IMPLS[0],
                   help="the ECU process: model (Python node, compiled firmware model) or c "
                   "(the C firmware's executable; `make hil ECU=c`)")
    p.add_argument("--ecu-busy-poll", action="store_true",
                   help="the ECU polls its socket instead of sleeping in its read (porpoise "
                   "ecu --busy-poll; with --pace spin neither process sleeps)")
    p.add_argument("--log", help="CAN log file name in the run folder (.log .asc .blf ...)")
    p.add_argument("--log-rcvbuf", type=int, metavar="BYTES",
                   help="the logger's socket receive buffer (default: 1 s of the loop at its "
                   "design rate, about 21 MB); a tiny one shows the incomplete-log check")
    p.add_argument("--out", default="out/hil")
    p.add_argument("--vm", choices=[v.value for v in VmPolicy], default=VmPolicy.AUTO.value,
                   help="use a virtual machine when the kernel has no CAN")
    p.add_argument("--timeout", type=float, default=RUN_TIMEOUT_S, help="whole run [s]")
    p.add_argument("--finish", choices=[f.value for f in FinishAt],
                   default=FinishAt.HERE.value,
                   help=argparse.SUPPRESS)  # `caller`: the VM's run, finished by the host
    p.add_argument("--plant-inputs", help=argparse.SUPPRESS)  # the host's, for the VM's plant
    # (hil/config/plant_inputs.py)
    add_host_options(p, cpu_flags=("--plant-cpu", "--ecu-cpu"))
    add_quarter_model(p)
    add_json(p)
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from hil.config.laser_config import check_laser_frame_path, check_laser_options
    from hil.config.run_config import schedule_from
    from hil.run.hil_run import run_hil

    check_hil_delay(args)
    schedule_from(args)  # a bad --schedule (or with --calibration) before anything starts
    check_laser_options(args)  # the laser with a calibration or a schedule
    check_laser_frame_path(args)  # the compiled realtime loop does not carry LaserHeight
    if args.ecu_impl == "c" and FinishAt(args.finish) is FinishAt.HERE:  # the VM's runner
        # (finished by its caller) skips them: the caller checked before the VM booted, and
        # building the laser firmware to check it takes a quarter of a minute there
        from hil.run.c_ecu_process import check_calibration, check_laser, check_schedule

        check_calibration(args.calibration)  # before a VM boots for nothing
        check_schedule(args.schedule)
        check_laser(args)
    rep = run_hil(args, progress, entry=args.entry)
    if isinstance(rep, int):  # the exit code of the run inside the VM
        return rep
    if FinishAt(args.finish) is FinishAt.CALLER:
        return 0  # the caller finishes the run and reports it
    emit(rep, as_json=args.json, text=flat_text(rep))
    if rep.get("log_complete") is False:
        sys.stderr.write(f"porpoise hil: {rep['log_incomplete_reason']}\n")
        return 1
    if rep.get("realtime_valid") is False:
        sys.stderr.write(f"porpoise hil: {rep['realtime_invalid_reason']}\n")
        return 1
    return 1 if rep.get("bit_identical_to_cosim") is False else 0

"""``porpoise replay LOG``: rerun the firmware on a CAN log and diff every actuator frame;
exit 0 all match over the whole run, 1 a mismatch or a log that does not cover its run (no
STOP, a cut or skipped line, a gap; ``--allow-partial`` accepts those), 2 unusable input
(docs/can-logs.md)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from hil.cli.options import add_calibration, add_schedule, add_sensors
from hil.cli.output import add_json, emit, metrics_text

if TYPE_CHECKING:
    from hil.cli.options import Subparsers

LOG_HELP = ("a log python-can reads (.log .asc .blf .trc .csv; .mf4 with the mf4 extra: "
            "pip install 'porpoise-workbench[mf4]')")


def add_subparser(subparsers: Subparsers) -> None:
    """Add ``replay`` and its options."""
    p = subparsers.add_parser("replay", help="rerun the firmware on a CAN log and diff every "
                              "command")
    p.add_argument("log", help=LOG_HELP)
    add_calibration(p)
    add_schedule(p)  # after LOG on the command line, or with its FILE
    add_sensors(p, from_log=True)  # acc,pot,laser: the laser firmware (a laser run's log)
    p.add_argument("--firmware", choices=("model", "c"), default="model",
                   help="the Python firmware model, or the C firmware (firmware/) frame by "
                   "frame")
    p.add_argument("--allow-partial", action="store_true",
                   help="check what is usable and report what is missing (gaps, cut or bad "
                   "lines, no STOP) instead of exit 2 or 1")
    add_json(p)
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from hil.config.laser_config import laser_firmware_from
    from hil.config.run_config import firmware_from
    from hil.logs.replay import replay

    laser = laser_firmware_from(args)
    cal, schedule = (laser.calibration, None) if laser else firmware_from(args)
    rep = replay(Path(args.log), calibration=cal, allow_partial=args.allow_partial,
                 firmware=args.firmware, schedule=schedule, laser=laser)
    out = rep.as_dict()
    emit(out, as_json=args.json, text=metrics_text(out))
    return 0 if rep.passed(allow_partial=args.allow_partial) else 1

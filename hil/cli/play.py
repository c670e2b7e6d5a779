"""``porpoise play LOG``: play a log's RunControl and SensorData frames onto a bus at their
timing against a live ECU and check every answer bit for bit; exit 0 every command
matches, 1 a mismatch or a missing answer, 2 unusable input."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from hil.cli.options import SHIPPED_SCHEDULE, add_calibration, add_schedule, add_sensors
from hil.cli.output import add_json, emit, metrics_text, progress
from hil.cli.replay import LOG_HELP
from hil.vcan.door import VmPolicy

if TYPE_CHECKING:
    from hil.cli.options import Subparsers

VM_TIMEOUT_S = 1800.0
"""Default ``--timeout`` of a play inside the VM, its boot included [s]."""
MAX_GAP_S = 1.0
"""Default ``--max-gap`` [s]: :data:`hil.logs.play.MAX_GAP_S` (not imported here: the
command line loads python-can only when a command runs; tests/test_play.py checks both)."""


def add_subparser(subparsers: Subparsers) -> None:
    """Add ``play`` and its options."""
    p = subparsers.add_parser("play", help="play a log's plant frames onto a bus at their "
                              "timing against a live ECU; check every command (exit 0 match, "
                              "1 not, 2 input)")
    p.add_argument("log", help=LOG_HELP)
    p.add_argument("--interface", choices=("virtual", "socketcan"), default="socketcan")
    p.add_argument("--channel", help="default: vcan0 (socketcan), a fresh one (virtual)")
    p.add_argument("--player", choices=("python-can", "canplayer"), default="python-can")
    p.add_argument("--speed", type=float, default=1.0,
                   help="timing scale: 0.1 plays ten times slower (default 1: as logged)")
    p.add_argument("--max-gap", type=float, default=MAX_GAP_S, metavar="S",
                   help="longest pause between two played frames, in seconds after --speed; "
                   "longer ones are shortened to it and reported (default 1)")
    p.add_argument("--vm", choices=[v.value for v in VmPolicy], default=VmPolicy.AUTO.value,
                   help="socketcan: play inside a virtual machine when this kernel has no CAN "
                   "(the log is read there from the host's file system)")
    p.add_argument("--timeout", type=float, default=VM_TIMEOUT_S, help="VM run [s]")
    add_calibration(p)
    add_schedule(p)  # after LOG on the command line, or with its FILE
    add_sensors(p, from_log=True)  # acc,pot,laser: a laser run's log, against the laser ECU
    add_json(p)
    p.set_defaults(func=_run)


def _vm_argv(args: argparse.Namespace) -> list[str]:
    """The ``porpoise play`` options to repeat inside the VM."""
    out = ["play", str(Path(args.log).resolve()), "--interface", "socketcan", "--channel",
           args.channel or "vcan0", "--player", args.player, "--speed", str(args.speed),
           "--max-gap", str(args.max_gap)]
    if args.calibration:
        out += ["--calibration", str(Path(args.calibration).resolve())]
    if args.schedule:
        out += ["--schedule"] + ([] if args.schedule == SHIPPED_SCHEDULE
                                 else [str(Path(args.schedule).resolve())])
    if args.sensors is not None:  # settled from the log: the VM plays the same firmware
        out += ["--sensors", args.sensors]
    return [*out, "--json"] if args.json else out


def _run(args: argparse.Namespace) -> int:
    from hil.logs.play import play
    from hil.vcan.door import open_door
    from hil.vcan.vm_run import rerun_in_vm

    if args.interface == "socketcan":
        door = open_door(args.channel or "vcan0", policy=VmPolicy(args.vm), progress=progress)
        if not door.on_host:
            return rerun_in_vm(_vm_argv(args), out=None, timeout_s=args.timeout,
                               progress=progress, what="the play")

    rep = play(Path(args.log), interface=args.interface, channel=args.channel,
               player=args.player, speed=args.speed, calibration_file=args.calibration,
               max_gap_s=args.max_gap, schedule_file=args.schedule, sensors=args.sensors)
    out = rep.as_dict()
    emit(out, as_json=args.json, text=metrics_text(out))
    return 0 if rep.all_match else 1

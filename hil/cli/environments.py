"""``porpoise environments``: the shipped firmware in wind, at altitude and on kerbs."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

from hil.cli.output import add_json, emit, progress

if TYPE_CHECKING:
    from hil.cli.options import Subparsers


def add_subparser(subparsers: Subparsers) -> None:
    """Add ``environments``."""
    p = subparsers.add_parser(
        "environments",
        help="the shipped firmware, unscheduled and on the shipped speed schedule, on every "
        "lap, straight and max-accel manoeuvre at sea level and 2285 m, calm and in a 10 m/s "
        "head- and tailwind, and a lap over kerbs (docs/environment.md); and the start-up at "
        "0 km/h")
    p.add_argument("--quick", action="store_true",
                   help="one straight and the x1 manoeuvre only")
    add_json(p)
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from hil.study.environments import (
        effect_markdown,
        markdown,
        scheduling_effect,
        startup_markdown,
        startup_rows,
        study,
    )

    rows = study(quick=args.quick, progress=progress)
    progress("start-up at 0 km/h")
    startup = startup_rows()
    effect = scheduling_effect(rows)
    emit({"rows": rows, "startup": startup, "scheduling_effect": effect}, as_json=args.json,
         text="\n\n".join([markdown(rows), effect_markdown(effect),
                            startup_markdown(startup)]))
    return 0

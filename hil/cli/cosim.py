"""``porpoise cosim`` (``make cosim``): closed loop beside open loop in-process, no CAN,
written to ``out/hil/<run>/``; by default the run of ``make hil``."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

from hil.cli.options import HIL_RUN, add_run_options, add_tuning
from hil.cli.output import add_json, emit, flat_text, progress
from hil.config.half_options import add_quarter_model

if TYPE_CHECKING:
    from hil.cli.options import Subparsers


def add_subparser(subparsers: Subparsers) -> None:
    """Add ``cosim`` and its options."""
    p = subparsers.add_parser("cosim", help="closed loop beside open loop, written to "
                              "out/hil/<run>/ (default: the run of `make hil`)")
    add_run_options(p, defaults=HIL_RUN)
    p.add_argument("--out", default="out/hil", help="output folder")
    add_quarter_model(p)
    add_json(p)
    add_tuning(p)
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from hil.run.cosim_run import run_cosim

    summary = run_cosim(args, progress=progress)
    emit(summary, as_json=args.json, text=flat_text(summary))
    return 0

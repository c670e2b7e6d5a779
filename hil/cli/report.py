"""``porpoise report`` (``make report``): the study's chapter 3 as ``index.html`` with PNG
figures and computed verdicts; exit 0 even when a figure is not reproduced (docs/report.md)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from hil.cli.output import add_json, emit
from hil.config.half_options import add_quarter_model

if TYPE_CHECKING:
    from hil.cli.options import Subparsers


def add_subparser(subparsers: Subparsers) -> None:
    """Add ``report`` and its options."""
    p = subparsers.add_parser("report", help="the study's chapter 3 reproduced: index.html "
                              "with PNG figures and computed verdicts (docs/report.md)")
    p.add_argument("--quick", action="store_true",
                   help="two straights instead of every lap and straight (under a minute)")
    p.add_argument("--out", default="out/report", help="report folder (default out/report)")
    add_quarter_model(p)
    add_json(p)
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from hil.study.report import build_report, report_summary_text

    summary = build_report(Path(args.out), quick=args.quick)
    emit(summary, as_json=args.json, text=report_summary_text(summary))
    return 0

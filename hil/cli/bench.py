"""``porpoise bench`` (``make bench``): the speed benchmarks, written to ``BENCHMARKS.md``."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from hil.cli.output import add_json, emit, progress
from hil.config.half_options import add_quarter_model

if TYPE_CHECKING:
    from hil.cli.options import Subparsers


def add_subparser(subparsers: Subparsers) -> None:
    """Add ``bench`` and its options."""
    p = subparsers.add_parser("bench", help="speed benchmarks, written to BENCHMARKS.md")
    p.add_argument("--quick", action="store_true",
                   help="shorter references, no VM (hil_vs_pingpong not measured): ~15 s")
    p.add_argument("--out", default="BENCHMARKS.md",
                   help="the Markdown file to write (default: BENCHMARKS.md here)")
    add_quarter_model(p)
    add_json(p)
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from hil.bench.report import run_benchmarks, write_markdown

    results = run_benchmarks(quick=args.quick, progress=progress)
    path = write_markdown(results, Path(args.out))
    results["written_to"] = str(path)
    emit(results, as_json=args.json, text=path.read_text())
    return 0

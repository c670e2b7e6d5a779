"""``porpoise price``: what the study's reference raise and the ride-height laser cost and buy
(issue 24's table, :mod:`hil.study.price`); resumable campaigns under ``--out``."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import TYPE_CHECKING

from hil.cli.output import add_json, emit, progress

if TYPE_CHECKING:
    from hil.cli.options import Subparsers

DEFAULT_OUT = "out/price"
RESULT_FILE = "price.json"
"""The table and every row's compact records, written in ``--out``."""


def add_subparser(subparsers: Subparsers) -> None:
    """Add ``price``."""
    from hil.study.price import DEFAULT_SAMPLES, QUICK_SAMPLES

    p = subparsers.add_parser(
        "price", help="the study's design, with its reference raised 2, 4 and 6 mm, the "
        "laser design and the laser design with its laser failed mid-run, each a campaign "
        "over the same perturbed cars: stall probability, worst margin, peak and rms "
        "acceleration, the floor C_L given up")
    p.add_argument("--samples", type=int,
                   help=f"samples per row (default {DEFAULT_SAMPLES})")
    p.add_argument("--quick", action="store_true",
                   help=f"{QUICK_SAMPLES} samples per row (one per scenario)")
    p.add_argument("--workers", type=int, help="processes (default: all cores; 1: in-process)")
    p.add_argument("--out", default=DEFAULT_OUT,
                   help=f"folder of the rows' campaigns and {RESULT_FILE} (default {DEFAULT_OUT})")
    add_json(p)
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from hil.study.price import DEFAULT_SAMPLES, QUICK_SAMPLES, markdown, price

    samples = (args.samples if args.samples is not None
               else QUICK_SAMPLES if args.quick else DEFAULT_SAMPLES)
    out = Path(args.out)
    result = price(samples=samples, out=out, workers=args.workers, progress=progress)
    out.mkdir(parents=True, exist_ok=True)
    (out / RESULT_FILE).write_text(json.dumps(result, indent=1, allow_nan=False) + "\n")
    report = {k: v for k, v in result.items() if k != "records"}
    report["file"] = str(out / RESULT_FILE)
    emit(report, as_json=args.json, text=markdown(result))
    return 0

"""``porpoise campaign`` (``make campaign``): Monte Carlo robustness, the shipped firmware on
plants perturbed within +/- percentages; resumable; exit 0 whatever the stall probability
(docs/campaign.md)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from firmware_model.tuning import IntegralSource
from hil.cli.options import add_executor, add_sensors
from hil.cli.output import add_json, emit, progress
from hil.config.defaults import DEFAULT_HOLD_S, DEFAULT_SCENARIO
from hil.config.half_options import ModelOptionError, add_model, is_half

if TYPE_CHECKING:
    from hil.cli.options import Subparsers

DEFAULT_SAMPLES = 200


def add_subparser(subparsers: Subparsers) -> None:
    """Add ``campaign`` and its options."""
    p = subparsers.add_parser("campaign", help="Monte Carlo robustness: the nominal firmware "
                              "on perturbed plants, resumable (docs/campaign.md)")
    p.add_argument("--samples", type=int, default=DEFAULT_SAMPLES,
                   help=f"samples 0..N-1 (default {DEFAULT_SAMPLES})")
    p.add_argument("--vary", action="append", metavar="NAME=PCT[,...]",
                   help="parameters and their +/- percent, e.g. k_s=10,k_t=10 (default: "
                   "masses, k_s, c_s, k_t, floor and wing coefficients)")
    p.add_argument("--scenario", action="append", help="repeatable, used in turn "
                   f"(default {DEFAULT_SCENARIO})")
    p.add_argument("--duration", type=float, help="trace length after the hold [s]")
    p.add_argument("--hold", type=float, default=DEFAULT_HOLD_S,
                   help=f"hold at start speed [s] (default {DEFAULT_HOLD_S})")
    p.add_argument("--noise-scale", type=float, default=1.0, help="sensor noise multiplier")
    add_sensors(p)  # the firmware's fixed-point model, of the laser design or the study's
    p.add_argument("--vary-laser", action="append", metavar="NAME=HALF_WIDTH[,...]",
                   help="with the laser: its errors, e.g. offset_m=0.001,scale_error=0.01,"
                   "noise_factor=0.5 (the default)")
    p.add_argument("--laser-integral", choices=[i.value for i in IntegralSource],
                   default=IntegralSource.LASER.value,
                   help="with the laser: the integral on the laser's measured height (the "
                   "default) or on the fused estimate")
    p.add_argument("--ref-raise", type=float, default=0.0, metavar="M",
                   help="raise of the ride-height reference [m] (default 0): the firmware "
                   "runs a calibration built for it; the laser design, above its own raise")
    p.add_argument("--laser-fail-at", type=float, metavar="S",
                   help="with the laser: it fails S seconds into the trace (every later "
                   "reading a dropout; default: never)")
    p.add_argument("--seed", type=int, default=0, help="campaign seed")
    p.add_argument("--workers", type=int, help="processes (default: all cores; 1: in-process)")
    p.add_argument("--out", default="out/campaign", help="output folder")
    p.add_argument("--force", action="store_true", help="discard results of another spec")
    p.add_argument("--retry-failed", action="store_true", help="rerun failed samples")
    p.add_argument("--no-plots", action="store_true")
    add_executor(p)
    add_model(p)  # half: its float design with its lasers on perturbed cars (hil/half/campaign.py)
    add_json(p)
    p.set_defaults(func=_run)


QUARTER_ONLY = (("vary", None), ("laser_integral", IntegralSource.LASER.value),
                ("ref_raise", 0.0), ("laser_fail_at", None), ("workers", None),
                ("force", False), ("retry_failed", False), ("executor", "local"))
"""The options of the quarter car's campaign (its firmware, resumable, distributed) and
their defaults: given to ``--model half`` otherwise, they are refused."""


def _half(args: argparse.Namespace) -> int:
    """``--model half``: :func:`hil.half.campaign.run_half_campaign` (docs/half-car.md)."""
    import json

    from firmware_model.tuning import SensorSet
    from hil.campaign.spec import DEFAULT_LASER_VARY, parse_laser_vary
    from hil.config.half_options import half_car
    from hil.half.campaign import HalfCampaignSpec, campaign_text, run_half_campaign
    from hil.progress import ProgressBar

    given = [f"--{name.replace('_', '-')}" for name, default in QUARTER_ONLY
             if getattr(args, name) != default]
    if given:
        raise ModelOptionError(f"{', '.join(given)}: the quarter car's campaign only (the "
                               f"half car's runs its float design, in this process, not "
                               f"resumable), got --model half")
    spec = HalfCampaignSpec(
        samples=args.samples, scenarios=tuple(args.scenario or [DEFAULT_SCENARIO]),
        seed=args.seed, hold_s=args.hold, duration_s=args.duration,
        noise_scale=args.noise_scale, sensor_set=SensorSet(args.sensors),
        laser_vary=parse_laser_vary(args.vary_laser) if args.vary_laser
        else dict(DEFAULT_LASER_VARY))
    bar = ProgressBar("campaign --model half", args.samples)
    rep = run_half_campaign(spec, nominal=half_car(args),
                            progress=lambda done, total: bar.update(done, total=total))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "half-campaign.json").write_text(json.dumps(rep, indent=1) + "\n")
    rep["report_file"] = str(out / "half-campaign.json")
    emit({k: v for k, v in rep.items() if k != "records"}, as_json=args.json,
         text=campaign_text(rep))
    return 0


def _run(args: argparse.Namespace) -> int:
    if is_half(args):
        return _half(args)
    from hil.campaign.executors import parse_executor
    from hil.campaign.runner import run_campaign, spec_from_options, write_outputs
    from hil.campaign.summary import campaign_summary_text
    from hil.progress import ProgressBar

    spec = spec_from_options(vary=args.vary, scenarios=args.scenario or [DEFAULT_SCENARIO],
                             seed=args.seed, duration_s=args.duration, hold_s=args.hold,
                             noise_scale=args.noise_scale, sensors=args.sensors,
                             laser_vary=args.vary_laser, laser_integral=args.laser_integral,
                             ref_raise_m=args.ref_raise, laser_fail_at_s=args.laser_fail_at)
    executor = parse_executor(args.executor)
    bar = ProgressBar("campaign", args.samples)
    try:
        run = run_campaign(spec, samples=args.samples, out=Path(args.out), workers=args.workers,
                           executor=executor, force=args.force, retry_failed=args.retry_failed,
                           progress=lambda done, total, failed: bar.update(
                               done, total=total, note=f"{failed} failed"))
    except KeyboardInterrupt:
        progress(f"finished samples are kept in {args.out}/results.jsonl; "
                 "the same command resumes")
        raise
    summary = write_outputs(run, plots=not args.no_plots)
    emit(summary, as_json=args.json, text=campaign_summary_text(summary))
    return 0

"""``porpoise onset``: the open-loop porpoising onset speed (constant-speed sweep, refined
by bisection), of the quarter car or (``--model half``) of the half-car; ``--table``
computes the README's half-car table (:mod:`hil.study.half_car`)."""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hil.cli.output import add_json, emit, progress
from hil.config.half_options import ModelOptionError, add_model, is_half

if TYPE_CHECKING:
    from hil.cli.options import Subparsers


def add_subparser(subparsers: Subparsers) -> None:
    """Add ``onset`` and its options."""
    p = subparsers.add_parser("onset", help="open-loop porpoising onset speed sweep")
    p.add_argument("--plot", help="write a PNG of amplitude against speed")
    p.add_argument("--table", action="store_true",
                   help="--model half: every set-up of the README's half-car table (about a "
                   "minute), printed as its markdown")
    p.add_argument("--records", metavar="FILE.json",
                   help="with --table: also store its rows (tests/files/half_car.json)")
    add_json(p)
    add_model(p)
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    if is_half(args):
        return _run_table(args) if args.table else _run_half(args)
    if args.table or args.records:
        raise ModelOptionError("--table and --records apply to --model half, got --model "
                               "quarter")
    from hil.study.reproduce import STUDY_ONSET_KMH, equilibrium_loss_kmh, onset_sweep
    from plant_sim.params import PlantParams

    onset, points = onset_sweep(progress=progress)
    report: dict[str, Any] = {
        "onset_kmh": onset,
        "study_onset_kmh": STUDY_ONSET_KMH,
        "equilibrium_loss_kmh": equilibrium_loss_kmh(PlantParams()),
        "points": [dataclasses.asdict(p) for p in points],
    }
    if args.plot:
        import numpy as np

        from hil.plots import plot_onset

        report["plot"] = str(plot_onset(np.array([p.speed_kmh for p in points]),
                                        np.array([p.accel_amplitude_g for p in points]),
                                        Path(args.plot)))
    text = f"porpoising onset: {onset} km/h (study: ~{STUDY_ONSET_KMH:g} km/h)\n" + "\n".join(
        f"  {p.speed_kmh:7.2f} km/h  porpoising={p.porpoising!s:5}  {p.accel_amplitude_g:.3f} g"
        for p in points)
    emit(report, as_json=args.json, text=text)
    return 0


def _run_half(args: argparse.Namespace) -> int:
    from hil.config.half_options import half_car, setup_report
    from hil.study.half_car import half_onset_sweep
    from plant_sim.half_equilibrium import equilibrium_loss_kmh

    if args.records:
        raise ModelOptionError("--records applies to --table, got it without")
    car = half_car(args)
    onset, points = half_onset_sweep(car, progress=progress)
    report: dict[str, Any] = {**setup_report(car), "onset_kmh": onset,
                              "equilibrium_loss_kmh": equilibrium_loss_kmh(car),
                              "points": [dataclasses.asdict(p) for p in points]}
    if args.plot:
        from hil.half.plots import plot_half_onset

        report["plot"] = str(plot_half_onset(points, Path(args.plot)))
    text = f"half-car porpoising onset: {onset} km/h\n" + "\n".join(
        f"  {p.speed_kmh:7.2f} km/h  porpoising={p.porpoising!s:5}  "
        f"{p.metrics['heave_accel_amplitude_g']:.3f} g  "
        f"pitch ±{p.metrics['pitch_amplitude_mrad']:.2f} mrad" for p in points)
    emit(report, as_json=args.json, text=text)
    return 0


def _run_table(args: argparse.Namespace) -> int:
    from hil.study.half_car import SETUPS, markdown, row_figures

    if args.ride_height_offset is not None or args.spring_rate is not None or args.plot:
        raise ModelOptionError("--table computes its own set-ups: expected no "
                               "--ride-height-offset, --spring-rate or --plot with it")
    rows = []
    for setup in SETUPS:
        progress(f"half-car table: {setup.name}")
        rows.append(row_figures(setup))
    report: dict[str, Any] = {"rows": rows, "markdown": markdown(rows)}
    if args.records:
        Path(args.records).write_text(json.dumps({"rows": rows}, indent=1) + "\n")
        report["records"] = args.records
    emit(report, as_json=args.json, text=report["markdown"])
    return 0

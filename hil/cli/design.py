"""``porpoise design``: equilibrium, linearisation, eigenvalues, ranks and the gains."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

from firmware_model.tuning import SensorSet
from hil.cli.options import add_schedule_grid, add_sensors, add_tuning
from hil.cli.output import add_json, emit
from hil.config.half_options import ModelOptionError, add_model, is_half

if TYPE_CHECKING:
    from hil.cli.options import Subparsers

_TEXT_KEYS = ("x_star", "u_star", "eig_A", "eig_closed_loop", "eig_observer", "K_S", "K_I",
              "K_O", "ranks", "jacobian_check")


def add_subparser(subparsers: Subparsers) -> None:
    """Add ``design`` and its options."""
    p = subparsers.add_parser("design", help="linearisation, LQI and observer design")
    add_tuning(p)
    add_sensors(p)
    add_schedule_grid(p, help_text=(
        "design at each of these speeds instead (each at its own equilibrium, the "
        "same reference height) and check the interpolated loop at frozen speeds "
        "between them"))
    add_model(p)
    p.add_argument("--cars", type=int, default=None, metavar="N",
                   help="--model half: perturbed cars the design is checked on (default 200; "
                   "0: none; docs/half-car.md)")
    p.add_argument("--seed", type=int, default=None,
                   help="--model half: the cars' draw (default 0)")
    add_json(p)
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from firmware_model.design import design
    from hil.config.run_config import design_inputs
    from hil.study.design_report import design_report

    if is_half(args):
        return _half(args)
    given = [f"--{n}" for n in ("cars", "seed") if getattr(args, n) is not None]
    if given:
        raise ModelOptionError(f"{', '.join(given)}: only with --model half, got --model "
                               f"{args.model}")
    if args.schedule:
        return _schedule(args)
    ctrl = design(design_inputs(args))
    rep = design_report(ctrl)
    keys = list(_TEXT_KEYS)
    if args.sensors == SensorSet.ACC_POT_LASER.value:
        from hil.study.design_report import laser_report

        rep["laser"] = laser_report(ctrl)
        keys.append("laser")
    emit(rep, as_json=args.json, text="\n".join(f"{k}: {rep[k]}" for k in keys))
    return 0


def _schedule(args: argparse.Namespace) -> int:
    from firmware_model.schedule import design_schedule, frozen_speed_sweep
    from firmware_model.schedule_dwell import dwell_check
    from hil.config.run_config import design_inputs
    from hil.study.schedule_report import schedule_report, schedule_text

    schedule = design_schedule(args.schedule, inputs=design_inputs(args),
                               eps1_scales=args.schedule_eps1_scale)
    rep = schedule_report(schedule, frozen_speed_sweep(schedule), dwell_check(schedule))
    emit(rep, as_json=args.json, text=schedule_text(rep))
    return 0


def _half(args: argparse.Namespace) -> int:
    """The half-car's MIMO design (docs/half-car.md), unscheduled, with its lasers'
    correction unless ``--sensors acc,pot``."""
    from firmware_model.half_design import HalfDesignInputs, design_half
    from hil.config.half_options import half_car
    from hil.config.run_config import design_inputs
    from hil.study.half_design_report import half_design_report, half_design_text

    if args.schedule:
        raise ModelOptionError("--schedule: the half-car's design is not scheduled yet, got "
                               "--model half with --schedule")
    quarter = design_inputs(args)
    d = design_half(HalfDesignInputs(params=half_car(args), v_star_mps=quarter.v_star_mps,
                                     lqi=quarter.lqi, observer=quarter.observer))
    if args.cars is not None and args.cars < 0:
        raise ModelOptionError(f"--cars: expected 0 or more cars, got {args.cars}")
    rep = half_design_report(d, **({} if args.cars is None else {"cars": args.cars}),
                             seed=args.seed or 0,
                             lasers=args.sensors == SensorSet.ACC_POT_LASER.value)
    emit(rep, as_json=args.json, text=half_design_text(rep))
    return 0

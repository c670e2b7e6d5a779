"""``--model quarter|half`` and the half-car's set-up options (``porpoise sim``, ``onset``,
``design``); the other commands take ``--model`` too and refuse ``half`` in one line.

``quarter`` (the study's car) stays the default. The set-up options are Gadola et al.'s
changes and apply to the half-car only; given with the quarter car they are refused:

* ``--ride-height-offset FRONT_MM,REAR_MM``: static ride-height offsets at the axles [mm];
* ``--spring-rate FRONT,REAR``: main spring wheel rates of the axles [N/m] (default both
  330 000: twice the study's corner, :mod:`plant_sim.half_suspension`).
"""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING, Any

from hil.errors import HilError

if TYPE_CHECKING:
    from hil.half.simulation import HalfResult
    from plant_sim.half_params import HalfCarParams

MODELS = ("quarter", "half")
HALF_ONLY = ("ride_height_offset", "spring_rate")


class ModelOptionError(HilError):
    """A model option that does not fit the model chosen."""


def _pair(text: str, *, what: str) -> tuple[float, float]:
    parts = text.split(",")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        values = ()
    if len(values) != 2 or not all(v == v and abs(v) != float("inf") for v in values):
        raise argparse.ArgumentTypeError(f"expected {what} as two numbers FRONT,REAR, got "
                                         f"{text!r}")
    return values[0], values[1]


def _offsets(text: str) -> tuple[float, float]:
    return _pair(text, what="ride-height offsets [mm]")


def _rates(text: str) -> tuple[float, float]:
    rates = _pair(text, what="spring rates [N/m]")
    if not min(rates) > 0:
        raise argparse.ArgumentTypeError(f"expected spring rates above 0 N/m, got {text!r}")
    return rates


def add_model(parser: argparse.ArgumentParser) -> None:
    """``--model`` and the half-car's set-up options."""
    g = parser.add_argument_group("model (docs/half-car.md)")
    g.add_argument("--model", choices=MODELS, default=MODELS[0],
                   help="quarter: the study's quarter car (default); half: the half-car in "
                   "heave and pitch, its float MIMO design and lasers (docs/half-car.md)")
    g.add_argument("--ride-height-offset", type=_offsets, default=None,
                   metavar="FRONT_MM,REAR_MM",
                   help="half only: static ride-height offsets at the axles [mm]; default 0,0")
    g.add_argument("--spring-rate", type=_rates, default=None, metavar="FRONT,REAR",
                   help="half only: main spring wheel rates of the axles [N/m]; default "
                   "330000,330000 (twice the study's corner)")


HALF_COMMANDS = ("sim", "design", "onset", "campaign")
"""The commands that run the half car so far."""


def add_quarter_model(parser: argparse.ArgumentParser) -> None:
    """``--model`` on a command that runs the quarter car only so far: ``half`` is refused
    before anything runs (:func:`refuse_unbuilt_half`), with what exists instead."""
    parser.add_argument("--model", choices=MODELS, default=MODELS[0],
                        help="quarter: the study's quarter car (default, and the only one "
                        "this command runs so far: docs/half-car.md)")
    parser.set_defaults(half_runs=False)


def refuse_unbuilt_half(args: argparse.Namespace) -> None:
    """Refuse ``--model half`` on a command that does not run the half car yet.

    Raises
    ------
    ModelOptionError
        ``--model half`` given to such a command.
    """
    if getattr(args, "model", None) == "half" and not getattr(args, "half_runs", True):
        half = ", ".join(f"`porpoise {c} --model half`" for c in HALF_COMMANDS)
        raise ModelOptionError(
            f"--model half: expected the quarter car here, got the half car, which has its "
            f"plant, float MIMO design and closed loop ({half}) but not yet the firmware, "
            f"frames and runs `porpoise {args.command}` needs (docs/half-car.md)")


def is_half(args: argparse.Namespace) -> bool:
    """The half-car chosen; with the quarter car, refuse the half-car's options.

    Raises
    ------
    ModelOptionError
        A half-car option with ``--model quarter``.
    """
    if args.model == "half":
        return True
    given = [f"--{n.replace('_', '-')}" for n in HALF_ONLY if getattr(args, n) is not None]
    if given:
        raise ModelOptionError(f"{', '.join(given)}: only with --model half, got --model "
                               f"{args.model}")
    return False


def half_car(args: argparse.Namespace) -> HalfCarParams:
    """The :class:`~plant_sim.half_params.HalfCarParams` of the options."""
    from plant_sim.half_params import HalfCarParams

    offsets = args.ride_height_offset
    return HalfCarParams().with_setup(
        ride_height_offset_m=None if offsets is None else (offsets[0] * 1e-3, offsets[1] * 1e-3),
        spring_rate_n_per_m=args.spring_rate)


def setup_report(car: HalfCarParams) -> dict[str, Any]:
    """What a report says of the car's set-up."""
    return {"model": "half",
            "ride_height_offset_mm": [car.front.ride_height_offset_m * 1e3,
                                      car.rear.ride_height_offset_m * 1e3],
            "spring_rate_n_per_m": [car.front.k_s, car.rear.k_s]}


def half_run_report(r: HalfResult, *, wall_s: float) -> dict[str, Any]:
    """JSON report of one half-car run."""
    c = r.config
    report = {"scenario": c.profile.name, "description": c.profile.description,
              "closed_loop": c.closed_loop,
              "controller": c.controller.value if c.closed_loop else None,
              **setup_report(r.car), "duration_s": c.trace_duration_s,
              "hold_s": c.hold_s, "run_up_s": c.run_up_s,
              "environment": c.environment.describe(),
              "start_equilibrium_speed_kmh": r.start_speed_used_mps * 3.6,
              "samples": int(r.t_s.size), "plank_impacts": r.plank_impacts,
              "wall_time_s": wall_s}
    report.update(r.metrics.as_dict())
    if r.ctl is not None:
        import numpy as np

        from firmware_model.tuning import SensorSet
        from hil.half.closed_loop import CtlLog

        forces = r.ctl[:, [CtlLog.FORCE_FRONT, CtlLog.FORCE_REAR]]
        report["max_force_n"] = [float(v) for v in np.abs(forces).max(axis=0)]
        report["saturated_samples"] = int((r.ctl[:, CtlLog.SATURATED] > 0.5).sum())
        report["sensors"] = c.sensor_set.value
        trusted = r.ctl[:, [CtlLog.TRUSTED_FRONT, CtlLog.TRUSTED_REAR]] > 0.5
        report["laser_trusted_share"] = (
            [float(v) for v in trusted.mean(axis=0)]
            if c.sensor_set is SensorSet.ACC_POT_LASER else None)
    return report


def half_run_text(report: dict[str, Any]) -> str:
    """The human summary of :func:`half_run_report`."""
    f = report["porpoising_frequency_hz"]
    fr, rr = report["front_ride_mm"], report["rear_ride_mm"]
    freq = "no" if f is None else f"{f:.2f} Hz"
    loop = ("closed loop (the float MIMO design)" if report["closed_loop"] else "open loop")
    lines = [
        f"half-car, {loop}: {report['description']}",
        f"  porpoising: {freq} ({report['stall_onsets']} stall onsets)",
        f"  peak heave accel. {report['heave_accel_amplitude_g']:.3f} g, heave "
        f"±{report['heave_amplitude_mm']:.2f} mm, pitch ±{report['pitch_amplitude_mrad']:.2f} mrad",
        f"  front ride {fr[0]:.1f}-{fr[1]:.1f} mm, rear ride {rr[0]:.1f}-{rr[1]:.1f} mm, "
        f"min floor {report['min_floor_height_mm']:.2f} mm, plank impacts "
        f"{report['plank_impacts']}",
    ]
    if report["closed_loop"]:
        fmax = report["max_force_n"]
        lines.append(f"  actuators: up to {fmax[0]:.0f}/{fmax[1]:.0f} N (front/rear), "
                     f"{report['saturated_samples']} samples saturated")
        share = report["laser_trusted_share"]
        lines.append("  sensors: accelerometer and potentiometer per axle" + (
            "" if share is None else f", a laser at each axle (trusted {share[0]:.1%} / "
            f"{share[1]:.1%} of the samples, front/rear)"))
    return "\n".join(lines)

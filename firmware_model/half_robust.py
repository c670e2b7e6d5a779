"""The half-car's design on the cars it may meet: the nominal loop on perturbed cars.

Before its firmware, the float MIMO design (:mod:`firmware_model.half_design`) is judged as
the quarter car's firmware is by its campaign: on cars drawn around the nominal one. Each
car of :func:`perturbed_cars` varies, uniformly within +/- :data:`HALF_VARY` percent, the
quarter car's campaign parameters (:data:`hil.campaign.spec.DEFAULT_VARY`: masses,
suspension, tyre, floor and wing; each axle's own draw) and the half-car's own: the weight
distribution, the pitch inertia (its radius of gyration) and the aero balance (each wing's
``C_L A`` on its own, the floor's centre-of-pressure travel with rake).

For each car and each speed of :data:`CHECK_SPEEDS_KMH` the nominal controller holds the
nominal set points (its firmware's table, the design's :func:`~firmware_model.
half_reference.reference_table`, interpolated), so the car sits where its own balance puts
it with those ride heights (:func:`~firmware_model.half_reference.balance`); it is linearised there
as it is, its stops included (a closed stop is the car's, not the design model's), and the
loop of that plant with the nominal observer and gains (:func:`~firmware_model.half_loop.
mismatched_closed_loop`) is stable or not: its largest real part.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, TypeVar, cast

import numpy as np

from firmware_model.half_design import HalfControllerDesign
from firmware_model.half_linearise import HalfOperatingPoint, half_linearise
from firmware_model.half_loop import mismatched_closed_loop
from firmware_model.half_reference import balance
from plant_sim.half_params import HalfCarParams

HALF_VARY = {"sprung_mass_kg": 5.0, "unsprung_mass_kg": 10.0, "k_s": 10.0, "c_s": 20.0,
             "k_t": 10.0, "cl_max": 5.0, "cl_stall": 10.0, "front_wing_cla_m2": 10.0,
             "rear_wing_cla_m2": 10.0, "front_weight_fraction": 2.0,
             "radius_of_gyration_m": 10.0, "floor_cp_per_rake": 50.0}
"""Percent of each parameter: the quarter car's campaign defaults (its one wing's 10 % on
each of the two wings), and the half-car's own (assumptions): the front weight fraction
+/- 2 % (0.45 +/- 0.009, about the 2022 regulations' margin above their 44.5 % minimum),
the radius of gyration +/- 10 % (the pitch inertia +/- 21 %: no published figure), the
floor's centre-of-pressure travel with rake +/- 50 % (an assumption's assumption)."""
PER_AXLE = ("unsprung_mass_kg", "k_s", "c_s", "k_t")
"""Drawn for each axle on its own."""
CHECK_SPEEDS_KMH = (100.0, 150.0, 200.0, 252.0, 290.0, 330.0)
"""The speeds each car's loop is checked at: the set points' whole range."""


@dataclass(frozen=True)
class CarCheck:
    """One car's result: the largest closed-loop real part at each speed [1/s]."""

    car: HalfCarParams
    draws: dict[str, float]  # parameter (and axle) to its relative change
    max_real: dict[float, float]  # speed [km/h] to the largest real part

    @property
    def stable(self) -> bool:
        """Stable at every speed checked."""
        return max(self.max_real.values()) < 0.0


T = TypeVar("T")


def _scaled(obj: T, name: str, factor: float) -> T:
    """The dataclass ``obj`` with its field ``name`` times ``factor``."""
    fields: Any = obj
    return cast("T", dataclasses.replace(fields, **{name: getattr(obj, name) * factor}))


def perturbed_car(nominal: HalfCarParams, draws: dict[str, float]) -> HalfCarParams:
    """``nominal`` with each parameter of ``draws`` (``name`` or ``name:front|rear``) times
    ``1 + draw``."""
    car = nominal
    for key, d in draws.items():
        name, _, axle = key.partition(":")
        if axle:
            car = dataclasses.replace(car, **{axle: _scaled(getattr(car, axle), name, 1 + d)})
        elif name in ("cl_max", "cl_stall"):
            car = dataclasses.replace(car, floor=_scaled(car.floor, name, 1 + d))
        elif name in ("front_wing_cla_m2", "rear_wing_cla_m2", "floor_cp_per_rake"):
            car = dataclasses.replace(car, aero=_scaled(car.aero, name, 1 + d))
        else:
            car = _scaled(car, name, 1 + d)
    return car


def perturbed_cars(nominal: HalfCarParams, *, n: int, seed: int = 0,
                   vary: dict[str, float] | None = None) -> list[tuple[HalfCarParams,
                                                                      dict[str, float]]]:
    """``n`` cars drawn around ``nominal`` (module docstring), with their draws."""
    rng = np.random.default_rng(seed)
    pct = HALF_VARY if vary is None else vary
    keys = [f"{k}:{axle}" if k in PER_AXLE else k for k in pct
            for axle in (("front", "rear") if k in PER_AXLE else ("",))]
    out = []
    for _ in range(n):
        draws = {k: float(rng.uniform(-1.0, 1.0)) * pct[k.partition(":")[0]] / 100.0
                 for k in keys}
        out.append((perturbed_car(nominal, draws), draws))
    return out


def check_car(design: HalfControllerDesign, car: HalfCarParams, draws: dict[str, float], *,
              speeds_kmh: tuple[float, ...] = CHECK_SPEEDS_KMH) -> CarCheck:
    """The nominal loop on ``car`` at each speed (module docstring)."""
    max_real = {}
    for kmh in speeds_kmh:
        v = kmh / 3.6
        b = balance(car, v, rides_m=design.set_points_at(v), springs_m=np.zeros(2))
        op = HalfOperatingPoint(v_star_mps=v, x_star=b.x, u_star_n=b.u_n, ride_star_m=b.rides_m,
                                y_star=np.zeros(4))
        plant = half_linearise(car, op, stops_open=False)
        max_real[kmh] = float(np.linalg.eigvals(mismatched_closed_loop(design, plant)).real.max())
    return CarCheck(car=car, draws=draws, max_real=max_real)


def robustness(design: HalfControllerDesign, *, n: int, seed: int = 0) -> list[CarCheck]:
    """:func:`check_car` on each of :func:`perturbed_cars`."""
    return [check_car(design, car, draws)
            for car, draws in perturbed_cars(design.inputs.params, n=n, seed=seed)]


ROBUST_CARS = 200
"""Cars :func:`robustness_summary` draws by default (3 s here)."""


def robustness_summary(design: HalfControllerDesign, *, n: int = ROBUST_CARS,
                       seed: int = 0) -> dict[str, object]:
    """:func:`robustness` as a report: the cars whose loop is unstable at a speed, the
    largest real part of all (the least damped car) and per speed, and the rule of three's
    95 % upper bound on the share of unstable cars when none was seen (``3 / n``)."""
    checks = robustness(design, n=n, seed=seed)
    worst = {kmh: max(c.max_real[kmh] for c in checks) for kmh in CHECK_SPEEDS_KMH}
    unstable = [c for c in checks if not c.stable]
    return {"cars": n, "seed": seed, "speeds_kmh": list(CHECK_SPEEDS_KMH),
            "vary_percent": dict(HALF_VARY), "unstable": len(unstable),
            "unstable_draws": [c.draws for c in unstable[:5]],
            "worst_max_real": max(worst.values()),
            "worst_max_real_per_speed": {f"{k:g}": v for k, v in worst.items()},
            "unstable_share_95_upper": 3.0 / n if not unstable else None}

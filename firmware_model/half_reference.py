"""The half-car's ride-height set points by speed: the floor at ``z_max``, clear of the stops.

The quarter car holds its floor at ``z_max`` (its peak downforce) at every speed. The half-car
carries bump stops (:mod:`plant_sim.half_suspension`), and the set point at ``z_max`` is on
them below about 250 km/h: with less downforce the actuators must pull the body down, the
springs compress past their gap, and the suspension stiffens up to five-fold (500 kN/m and
50 MN/m^2 over 330 kN/m). The design model leaves the stops out
(:func:`firmware_model.half_linearise.off_the_stops`), and a loop designed so is unstable
with a stop closed (measured, linearised at 150-240 km/h: docs/half-car.md). So each axle's
set point is ``z_max`` where that leaves its spring :data:`CLEARANCE_M` short of its stop,
and otherwise the floor height at which it does (:func:`reference_rides`): the floor runs
higher at low speed, where the car cannot porpoise (the onset is near 290 km/h) and
downforce matters least.

Both come from the static balance with every acceleration zero (:func:`balance`): six
unknowns (heave, pitch, both wheels, both forces), the four equations of motion and one
condition per axle (its ride height, or its spring's length).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from firmware_model.errors import DesignError
from plant_sim.half_dynamics import derivative, ride_heights, suspension_lengths
from plant_sim.half_params import HalfCarParams, HalfConstants
from plant_sim.plank import as_state8

CLEARANCE_M = 2e-3
"""A spring's least distance from its stop at a set point [m]: an assumption, checked in
closed loop (the stops stay open on the ramps of tests/test_half_design.py)."""
BALANCE_TOL_MPS2 = 1e-9
"""Largest acceleration a balance may leave [m/s^2]."""


@dataclass(frozen=True)
class Balance:
    """A static balance: the state, the actuators' forces, the ride heights, the springs."""

    x: np.ndarray  # (8,)
    u_n: np.ndarray  # (2,) front, rear
    rides_m: np.ndarray  # (2,) floor at the front and rear axles
    springs_m: np.ndarray  # (2,) the suspensions' lengths


def _lengths(x: np.ndarray, c: HalfConstants) -> np.ndarray:
    return np.array(suspension_lengths(as_state8(x), c))


def _rides(x: np.ndarray, c: HalfConstants) -> np.ndarray:
    z_f, z_r, _, _ = ride_heights(as_state8(x), c)
    return np.array([z_f, z_r])


def balance(params: HalfCarParams, v_mps: float, *, rides_m: np.ndarray,
            springs_m: np.ndarray) -> Balance:
    """The balance at ``v_mps`` with each axle's ride height ``rides_m[i]``, or, where that
    is NaN, its spring's length ``springs_m[i]``.

    Raises
    ------
    DesignError
        No balance found.
    """
    from scipy.optimize import root

    c = params.constants()
    zu = params.unsprung_static_m

    def state(y: np.ndarray) -> np.ndarray:
        return np.array([y[0], 0.0, y[1], 0.0, y[2], 0.0, y[3], 0.0])

    def residual(y: np.ndarray) -> np.ndarray:
        x = state(y)
        d = derivative(as_state8(x), float(y[4]), float(y[5]), v_mps, 0.0, 0.0,
                       False, c)
        held = np.where(np.isnan(rides_m), _lengths(x, c) - springs_m, _rides(x, c) - rides_m)
        return np.concatenate([[d[1], d[3], d[5], d[7]], held])

    guess = np.array([c.floor.z_max + c.h, 0.0, zu, zu, 0.0, 0.0])
    sol = root(residual, guess, method="hybr", options={"xtol": 1e-13})
    if not np.max(np.abs(residual(sol.x)[:4])) <= BALANCE_TOL_MPS2:
        raise DesignError(f"expected a static balance of the half-car at {v_mps * 3.6:.1f} "
                          f"km/h, got residual accelerations {residual(sol.x)[:4]} m/s^2")
    x = state(sol.x)
    return Balance(x=x, u_n=sol.x[4:].copy(), rides_m=_rides(x, c), springs_m=_lengths(x, c))


def stop_lengths(params: HalfCarParams, *, clearance_m: float = CLEARANCE_M) -> np.ndarray:
    """The shortest spring length of each axle at a set point [m]: ``clearance_m`` short
    of its stop."""
    c = params.constants()
    return np.array([a.l_static - a.gap + clearance_m for a in (c.front, c.rear)])


def reference_balance(params: HalfCarParams, v_mps: float, *,
                      clearance_m: float = CLEARANCE_M) -> Balance:
    """The set points' balance at ``v_mps`` (module docstring): each axle at ``z_max``, or
    raised until its spring clears its stop by ``clearance_m``."""
    z_max = params.constants().floor.z_max
    shortest = stop_lengths(params, clearance_m=clearance_m)
    rides = np.array([z_max, z_max])
    for _ in range(3):  # raising one axle changes the other's spring through the pitch
        b = balance(params, v_mps, rides_m=rides, springs_m=shortest)
        on_stop = b.springs_m < shortest - 1e-12
        if not on_stop.any():
            return b
        rides = np.where(on_stop, np.nan, rides)
    raise DesignError(f"expected set points clear of the stops at {v_mps * 3.6:.1f} km/h, "
                      f"got springs {b.springs_m} m against {shortest} m")


def reference_rides(params: HalfCarParams, v_mps: float, *,
                    clearance_m: float = CLEARANCE_M) -> np.ndarray:
    """The front and rear ride-height set points at ``v_mps`` [m]."""
    return reference_balance(params, v_mps, clearance_m=clearance_m).rides_m


REFERENCE_STEP_KMH = 10.0
"""The set-point table's speed step."""


def reference_table(params: HalfCarParams, *, top_kmh: float = 400.0,
                    clearance_m: float = CLEARANCE_M,
                    through_mps: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The set points every :data:`REFERENCE_STEP_KMH` from rest to ``top_kmh`` and at
    ``through_mps`` (the design point's speed: there the table is exact): the speeds [m/s]
    and the front and rear ride heights ``(n, 2)`` [m], to interpolate linearly."""
    mps = np.arange(0.0, top_kmh + 0.5 * REFERENCE_STEP_KMH, REFERENCE_STEP_KMH) / 3.6
    if through_mps is not None:
        mps = np.union1d(mps, [through_mps])
    rides = np.array([reference_rides(params, v, clearance_m=clearance_m) for v in mps])
    return mps, rides

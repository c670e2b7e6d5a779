"""The half-car's design point and its linear model (issue 26's MIMO design, first step).

As the quarter car's (:mod:`firmware_model.linearise`), the design model is the plant with
the floor attached (no stall, no hysteresis), taken at ``v*`` with the floor held at its set points
(:mod:`firmware_model.half_reference`: where its downforce peaks, both axles' ride heights
at ``z_max``, no rake, unless that closes a bump stop; at the study's 252 km/h the front is
raised 2.7 mm and the rear 1.2 mm to clear them). The actuators hold it: the operating
point's forces ``u*`` (front, rear) and wheel heights solve the static balance, every
acceleration zero.

The linear model is the Jacobian of :func:`plant_sim.half_dynamics.derivative` and of the
measurements there, **with the bump stops open** (:func:`off_the_stops`; the design model
leaves out the stops as the quarter car's leaves out the stall: at ``v*`` the front stop
is touched by 0.5 mm, and above it, where the car porpoises, the actuators push the axles
apart and both stops are open; linearised on the stop, the observer took its 500 kN/m for
the suspension's and, the stop open at 320 km/h, held the floor 11.6 mm high at the front
and 10.2 mm low at the rear), by central differences (the half-car's aero maps and centre
of pressure have no closed-form Jacobian here; the step's truncation error is below 1e-8 of
each entry, :data:`REL_STEP`). State ``x = [z_s, z_s', theta, theta', z_uf, z_uf', z_ur,
z_ur']`` (deviations from ``x*``), inputs ``u = [u_f, u_r]``, exogenous ``w = [v, r_f,
r_r]``; measured, per axle, the body's vertical acceleration over the axle (gravity
removed, as the firmware subtracts the accelerometer's 1 g) and the suspension's length (the
potentiometer): ``y = [acc_f, acc_r, pot_f, pot_r]``; integrated, the floor's ride heights at
both axles (``z_f``, ``z_r``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from firmware_model.errors import DesignError
from firmware_model.half_reference import reference_balance
from firmware_model.tuning import V_STAR_MPS
from plant_sim.half_dynamics import axle_readings, derivative, loads_at
from plant_sim.half_params import HalfCarParams, HalfConstants
from plant_sim.plank import as_state8

REL_STEP = 1e-6
"""Central differences' step, relative to each variable's scale (its value, or 1 mm, 1 mrad,
1 N, 1 m/s where that is larger)."""
N_STATES, N_INPUTS = 8, 2
MEASURED = ("acc_f", "acc_r", "pot_f", "pot_r")
"""The measurements, in the order of ``C``'s rows."""


@dataclass(frozen=True)
class HalfOperatingPoint:
    """The design point: state, actuator forces, airspeed, the ride heights held."""

    v_star_mps: float
    x_star: np.ndarray  # (8,)
    u_star_n: np.ndarray  # (2,) front, rear
    ride_star_m: np.ndarray  # (2,) floor at the front and rear axles
    y_star: np.ndarray  # (4,) the measurements there (accelerations 0)


@dataclass(frozen=True)
class HalfLinearModel:
    """``x' = A x + B1 u + B2 w``, ``y = C x + D1 u + D2 w``, ``e = Ce x`` (ride heights)."""

    A: np.ndarray  # (8, 8)
    B1: np.ndarray  # (8, 2)
    B2: np.ndarray  # (8, 3)
    C: np.ndarray  # (4, 8)
    D1: np.ndarray  # (4, 2)
    D2: np.ndarray  # (4, 3)
    Ce: np.ndarray  # (2, 8)


def _measure(x: np.ndarray, u: np.ndarray, w: np.ndarray, c: HalfConstants) -> np.ndarray:
    """``[acc_f, acc_r, pot_f, pot_r]`` of state ``x`` (absolute), forces ``u``, ``w``."""
    s = as_state8(x)
    return np.array(axle_readings(s, float(u[0]), float(u[1]), loads_at(s, float(w[0]), False, c),
                                  c))


def _derivative(x: np.ndarray, u: np.ndarray, w: np.ndarray, c: HalfConstants) -> np.ndarray:
    s = as_state8(x)
    return np.array(derivative(s, float(u[0]), float(u[1]), float(w[0]), float(w[1]),
                               float(w[2]), False, c))


def _jacobian(f: Callable[[np.ndarray], np.ndarray], at: np.ndarray,
              floor: np.ndarray) -> np.ndarray:
    """Central differences of ``f`` at ``at``, each step ``REL_STEP`` of the variable's scale
    (``|at|`` or ``floor``, the larger)."""
    cols = []
    for i in range(at.size):
        h = REL_STEP * max(abs(float(at[i])), float(floor[i]))
        up, down = at.copy(), at.copy()
        up[i] += h
        down[i] -= h
        cols.append((f(up) - f(down)) / (2.0 * h))
    return np.column_stack(cols)


def half_operating_point(params: HalfCarParams, *,
                         v_star_mps: float = V_STAR_MPS) -> HalfOperatingPoint:
    """The set points' balance at ``v*`` (:func:`firmware_model.half_reference.
    reference_balance`: both ride heights at ``z_max``, or raised to clear the stops).

    Raises
    ------
    DesignError
        ``v*`` not positive, the pitch locked (no pitch to design for), or no balance found.
    """
    if not v_star_mps > 0:
        raise DesignError(f"v_star must be > 0 m/s, got {v_star_mps!r}")
    if params.pitch_locked:
        raise DesignError("expected a half-car free to pitch, got one with its pitch locked "
                          "(the quarter car's reduction: design the quarter car)")
    b = reference_balance(params, v_star_mps)
    w = np.array([v_star_mps, 0.0, 0.0])
    return HalfOperatingPoint(v_star_mps=v_star_mps, x_star=b.x, u_star_n=b.u_n,
                              ride_star_m=b.rides_m,
                              y_star=_measure(b.x, b.u_n, w, params.constants()))


def off_the_stops(params: HalfCarParams) -> HalfCarParams:
    """``params`` without bump stops: the design model's suspensions (module docstring)."""
    return dataclasses.replace(
        params, front=dataclasses.replace(params.front, bump_rate_n_per_m=0.0,
                                          bump_rate2_n_per_m2=0.0),
        rear=dataclasses.replace(params.rear, bump_rate_n_per_m=0.0, bump_rate2_n_per_m2=0.0))


def half_linearise(params: HalfCarParams, op: HalfOperatingPoint, *,
                   stops_open: bool = True) -> HalfLinearModel:
    """The Jacobians at ``op`` of the design model (``params`` :func:`off_the_stops`, module
    docstring), or with ``stops_open=False`` of the car as it is, its stops included (the
    perturbed cars of :mod:`firmware_model.half_robust`)."""
    c = (off_the_stops(params) if stops_open else params).constants()
    x0, u0 = op.x_star, op.u_star_n
    w0 = np.array([op.v_star_mps, 0.0, 0.0])
    x_floor = np.array([1e-3, 1e-3, 1e-3, 1e-3, 1e-3, 1e-3, 1e-3, 1e-3])
    u_floor, w_floor = np.ones(2), np.array([1.0, 1e-3, 1e-3])
    A = _jacobian(lambda x: _derivative(x, u0, w0, c), x0, x_floor)
    B1 = _jacobian(lambda u: _derivative(x0, u, w0, c), u0, u_floor)
    B2 = _jacobian(lambda w: _derivative(x0, u0, w, c), w0, w_floor)
    C = _jacobian(lambda x: _measure(x, u0, w0, c), x0, x_floor)
    D1 = _jacobian(lambda u: _measure(x0, u, w0, c), u0, u_floor)
    D2 = _jacobian(lambda w: _measure(x0, u0, w, c), w0, w_floor)
    Ce = np.array([[1.0, 0.0, -c.a, 0.0, 0.0, 0.0, 0.0, 0.0],
                   [1.0, 0.0, c.b, 0.0, 0.0, 0.0, 0.0, 0.0]])
    return HalfLinearModel(A=A, B1=B1, B2=B2, C=C, D1=D1, D2=D2, Ce=Ce)

"""Longitudinal model of the study's "maximum acceleration manoeuvre".

A 2022 Formula 1 car launched from standstill with the throttle flat.  The net
longitudinal acceleration at speed ``v`` is

.. math::

    a_{max}(v) = \\min\\left(a_{trac}(v),\\ \\frac{P}{m\\,\\max(v, v_{guard})}\\right)
                 - \\frac{\\tfrac12 \\rho\\, C_dA\\, v^2}{m}

with the traction limit of the driven rear axle

.. math::

    a_{trac}(v) = \\mu \\, \\frac{m g f_r + \\tfrac12 \\rho\\, C_lA_{rear}\\, v^2}{m}.

``v_guard`` keeps the power limit finite at standstill (there the traction limit is the
smaller one anyway).  Longitudinal load transfer and rolling resistance are not modelled
separately: they are lumped into the *effective* friction coefficient and the *effective*
power, the only two parameters fitted by :func:`calibrate`.  The other parameters are fixed
to plausible 2022 values (see :class:`LongitudinalParams`).

The study's manoeuvre, reproduced by :func:`integrate_max_accel`:

* from 0 km/h the car follows ``accel_scale * a_max(v)``;
* the acceleration reached at 220 km/h is held constant from 220 km/h up to the 350 km/h
  top speed;
* at 350 km/h the speed stays constant; the trace ends 1 s after reaching it.

``accel_scale`` multiplies the acceleration at every speed (the study's "x2" and "x3" cars).
The speed trace is integrated with classic fixed-step RK4 (1 ms, divided by ``accel_scale``
when the scale exceeds 1 so that a faster car keeps the same number of steps).  The study
quotes 0-100 km/h in about 2.0 s and 0-200 km/h in about 3.85 s for the baseline car; the
defaults reproduce both (see ``tests/test_longitudinal.py``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, replace

import numpy as np

from plant_sim.errors import ParameterError

KMH_PER_MPS = 3.6
G_MPS2 = 9.81
V_GUARD_MPS = 0.5
BASE_STEP_S = 1e-3
MAX_TRACE_S = 600.0
STUDY_TARGETS_S: Mapping[float, float] = {100.0: 2.0, 200.0: 3.85}
"""Study figures used by :func:`calibrate`: km/h reached -> seconds from standstill."""


@dataclass(frozen=True)
class LongitudinalParams:
    """Parameters of the max-acceleration model.

    Parameters
    ----------
    mass_kg
        Car plus driver, 798 kg regulation minimum of 2022 rounded up.
    rear_weight_fraction
        Static share of the weight on the driven rear axle (2022 cars: about 0.55).
    mu
        Effective tyre friction coefficient; lumps the rear load transfer under acceleration.
        Fitted by :func:`calibrate`.
    cla_rear_m2
        Rear-axle share of the downforce area ``Cl*A`` (total about 4 m^2, 55 % on the rear);
        the rear downforce is ``0.5 * rho * cla_rear_m2 * v**2``.
    cda_m2
        Drag area ``Cd*A`` (low/medium downforce 2022 package).
    power_w
        Effective power at the rear wheels (engine plus ERS less drivetrain losses).
        Fitted by :func:`calibrate`.
    rho_kgpm3
        Air density.
    hold_from_kmh
        Speed above which the acceleration reached at that speed is held constant (study: 220).
    top_speed_kmh
        Speed at which acceleration stops (study: 350).
    """

    mass_kg: float = 800.0
    rear_weight_fraction: float = 0.55
    mu: float = 2.42974  # fitted by calibrate(STUDY_TARGETS_S)
    cla_rear_m2: float = 2.2
    cda_m2: float = 1.2
    power_w: float = 616068.0  # fitted by calibrate(STUDY_TARGETS_S)
    rho_kgpm3: float = 1.225
    hold_from_kmh: float = 220.0
    top_speed_kmh: float = 350.0

    def __post_init__(self) -> None:
        """Reject non-physical values."""
        positive = {
            "mass_kg": self.mass_kg,
            "mu": self.mu,
            "power_w": self.power_w,
            "rho_kgpm3": self.rho_kgpm3,
            "hold_from_kmh": self.hold_from_kmh,
            "top_speed_kmh": self.top_speed_kmh,
        }
        for name, value in positive.items():
            if not (math.isfinite(value) and value > 0.0):
                raise ParameterError(f"LongitudinalParams.{name} must be > 0, got {value!r}")
        for name, value in {"cla_rear_m2": self.cla_rear_m2, "cda_m2": self.cda_m2}.items():
            if not (math.isfinite(value) and value >= 0.0):
                raise ParameterError(f"LongitudinalParams.{name} must be >= 0, got {value!r}")
        if not 0.0 < self.rear_weight_fraction <= 1.0:
            raise ParameterError(
                "LongitudinalParams.rear_weight_fraction must be in (0, 1], "
                f"got {self.rear_weight_fraction!r}"
            )
        if self.hold_from_kmh > self.top_speed_kmh:
            raise ParameterError(
                f"LongitudinalParams.hold_from_kmh ({self.hold_from_kmh}) must not exceed "
                f"top_speed_kmh ({self.top_speed_kmh})"
            )


@dataclass(frozen=True)
class AccelTrace:
    """Integrated max-acceleration speed trace on a fixed time step.

    Parameters
    ----------
    time_s, speed_mps, accel_mps2
        Samples from standstill to 1 s after reaching the top speed (read-only arrays).
    t_top_s
        Time at which the top speed is reached (``inf`` if the run was stopped earlier).
    """

    time_s: np.ndarray
    speed_mps: np.ndarray
    accel_mps2: np.ndarray
    t_top_s: float


def _check_scale(accel_scale: float) -> None:
    if not (math.isfinite(accel_scale) and accel_scale > 0.0):
        raise ParameterError(f"accel_scale must be a finite number > 0, got {accel_scale!r}")


def max_acceleration(params: LongitudinalParams, speed_mps: np.ndarray) -> np.ndarray:
    """Net acceleration ``a_max(v)`` of the unscaled car, without the 220 km/h hold.

    Parameters
    ----------
    params
        Model parameters.
    speed_mps
        Speeds (m/s), any shape.

    Returns
    -------
    numpy.ndarray
        Acceleration in m/s^2, same shape as ``speed_mps``.
    """
    v = np.asarray(speed_mps, dtype=float)
    q = 0.5 * params.rho_kgpm3 * v * v
    traction = (
        params.mu
        * (params.mass_kg * G_MPS2 * params.rear_weight_fraction + q * params.cla_rear_m2)
        / params.mass_kg
    )
    power = params.power_w / (params.mass_kg * np.maximum(v, V_GUARD_MPS))
    result: np.ndarray = np.minimum(traction, power) - q * params.cda_m2 / params.mass_kg
    return result


def _scalar_accel(params: LongitudinalParams) -> Callable[[float], float]:
    """Fast pure-float version of :func:`max_acceleration` for the RK4 loop."""
    m, mu, p = params.mass_kg, params.mu, params.power_w
    static = m * G_MPS2 * params.rear_weight_fraction
    half_rho = 0.5 * params.rho_kgpm3
    cla, cda = params.cla_rear_m2, params.cda_m2

    def accel(v: float) -> float:
        q = half_rho * v * v
        return min(mu * (static + q * cla) / m, p / (m * max(v, V_GUARD_MPS))) - q * cda / m

    return accel


def manoeuvre_accel(params: LongitudinalParams, accel_scale: float) -> Callable[[float], float]:
    """Acceleration law of the manoeuvre: scaled ``a_max`` with the hold and the top speed.

    Parameters
    ----------
    params
        Model parameters.
    accel_scale
        Factor applied to the acceleration at every speed (> 0).

    Returns
    -------
    Callable[[float], float]
        ``v (m/s) -> dv/dt (m/s^2)``.
    """
    _check_scale(accel_scale)
    raw = _scalar_accel(params)
    v_hold = params.hold_from_kmh / KMH_PER_MPS
    v_top = params.top_speed_kmh / KMH_PER_MPS
    a_hold = raw(v_hold)
    if a_hold <= 0.0:
        raise ParameterError(
            f"the car cannot accelerate at {params.hold_from_kmh} km/h "
            f"(a_max = {a_hold:.3f} m/s^2); check power_w and cda_m2"
        )

    def accel(v: float) -> float:
        if v >= v_top:
            return 0.0
        return accel_scale * (raw(v) if v < v_hold else a_hold)

    return accel


def integrate_max_accel(
    params: LongitudinalParams,
    accel_scale: float = 1.0,
    *,
    until_kmh: float | None = None,
    tail_s: float = 1.0,
) -> AccelTrace:
    """Integrate the manoeuvre with fixed-step RK4 from standstill.

    Parameters
    ----------
    params
        Model parameters.
    accel_scale
        Factor applied to the acceleration at every speed (> 0).
    until_kmh
        Stop as soon as this speed is reached (no tail); default: the top speed plus ``tail_s``.
    tail_s
        Seconds kept at top speed after reaching it.

    Returns
    -------
    AccelTrace
        The speed trace; speed is clamped at the top speed.

    Raises
    ------
    ParameterError
        If the top speed (or ``until_kmh``) is not reached within 600 s.
    """
    accel = manoeuvre_accel(params, accel_scale)
    v_top = params.top_speed_kmh / KMH_PER_MPS
    v_stop = v_top if until_kmh is None else min(until_kmh / KMH_PER_MPS, v_top)
    dt = BASE_STEP_S / max(1.0, accel_scale)
    max_steps = int(MAX_TRACE_S / dt)
    speeds = [0.0]
    v, t_top, k = 0.0, math.inf, 0
    while k < max_steps:
        k1 = accel(v)
        k2 = accel(v + 0.5 * dt * k1)
        k3 = accel(v + 0.5 * dt * k2)
        k4 = accel(v + dt * k3)
        v_new = min(v + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4), v_top)
        k += 1
        speeds.append(v_new)
        if v_new >= v_top > v:  # exact when the held acceleration is constant here
            t_top = (k - 1) * dt + min((v_top - v) / k1, dt)
        if v_new >= v_stop and (until_kmh is not None or k * dt >= t_top + tail_s):
            break
        v = v_new
    else:
        raise ParameterError(
            f"max-accel trace does not reach {v_stop * KMH_PER_MPS:.1f} km/h within "
            f"{MAX_TRACE_S:.0f} s (accel_scale={accel_scale!r} too small?)"
        )
    speed = np.array(speeds)
    acc = np.array([accel(x) for x in speeds])
    time = np.arange(speed.size) * dt
    for arr in (speed, acc, time):
        arr.flags.writeable = False
    return AccelTrace(time_s=time, speed_mps=speed, accel_mps2=acc, t_top_s=t_top)


def _crossing_times(trace: AccelTrace, speeds_kmh: Iterable[float]) -> dict[float, float]:
    v, t = trace.speed_mps, trace.time_s
    out: dict[float, float] = {}
    for kmh in speeds_kmh:
        target = kmh / KMH_PER_MPS
        i = int(np.searchsorted(v, target, side="left"))
        if target <= 0.0:
            out[kmh] = 0.0
        elif i < v.size and target >= v[-1] and math.isfinite(trace.t_top_s):
            out[kmh] = trace.t_top_s
        elif i >= v.size:
            raise ParameterError(f"speed {kmh} km/h is never reached by this trace")
        else:
            out[kmh] = float(t[i - 1] + (t[i] - t[i - 1]) * (target - v[i - 1]) / (v[i] - v[i - 1]))
    return out


def times_to_speeds(
    params: LongitudinalParams, accel_scale: float, speeds_kmh: Iterable[float]
) -> dict[float, float]:
    """Time from standstill to each requested speed.

    Parameters
    ----------
    params
        Model parameters.
    accel_scale
        Factor applied to the acceleration at every speed (> 0).
    speeds_kmh
        Speeds in km/h, each in ``[0, params.top_speed_kmh]``.

    Returns
    -------
    dict[float, float]
        ``{speed_kmh: seconds}``; crossing times are interpolated linearly inside a step.

    Raises
    ------
    ParameterError
        If a speed is negative or above the top speed.
    """
    wanted = [float(s) for s in speeds_kmh]
    for s in wanted:
        if not 0.0 <= s <= params.top_speed_kmh:
            raise ParameterError(f"speed must be in [0, {params.top_speed_kmh}] km/h, got {s!r}")
    if not wanted:
        return {}
    trace = integrate_max_accel(params, accel_scale, until_kmh=max(wanted))
    return _crossing_times(trace, wanted)


def calibrate(
    targets: Mapping[float, float] = STUDY_TARGETS_S,
    base: LongitudinalParams | None = None,
) -> LongitudinalParams:
    """Fit ``mu`` and ``power_w`` so that the model meets the target times.

    Parameters
    ----------
    targets
        ``{speed_kmh: seconds from standstill}``, at least two entries (default: the study's
        0-100 km/h in 2.0 s and 0-200 km/h in 3.85 s).
    base
        Parameters whose other fields are kept (default: :class:`LongitudinalParams`).

    Returns
    -------
    LongitudinalParams
        ``base`` with the fitted ``mu`` and ``power_w``.

    Raises
    ------
    ParameterError
        If fewer than two targets are given or the fit does not converge.
    """
    if len(targets) < 2:
        raise ParameterError(f"calibrate needs at least 2 targets, got {dict(targets)!r}")
    start = base if base is not None else LongitudinalParams()
    speeds = sorted(targets)
    goal = np.array([targets[s] for s in speeds])

    def residuals(x: np.ndarray) -> np.ndarray:
        trial = replace(start, mu=float(x[0]), power_w=float(x[1]) * 1e5)
        got = times_to_speeds(trial, 1.0, speeds)
        return np.array([got[s] for s in speeds]) / goal - 1.0

    from scipy.optimize import least_squares  # here: the plant's modules import this one,
    # and a plant that fits nothing should not pay for scipy.optimize (seconds in the VM)

    fit = least_squares(residuals, x0=[2.0, 6.0], bounds=([0.3, 0.5], [5.0, 20.0]), xtol=1e-12)
    if not fit.success or np.max(np.abs(fit.fun)) > 1e-3:
        raise ParameterError(
            f"calibrate did not meet the targets {dict(targets)!r}: "
            f"relative residuals {fit.fun.tolist()!r}"
        )
    return replace(start, mu=float(fit.x[0]), power_w=float(fit.x[1]) * 1e5)

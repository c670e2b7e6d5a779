"""Robustness margins of the quantised loop: the actuator delay and gain it tolerates.

The loop is the ZOH-discretised linear plant with the quantised controller (the effective
values of its integer coefficients, :func:`firmware_model.loop_analysis.tilde_realisation`),
whose observer assumes the design's actuation delay (one sample). Two margins an engineer
signs off on are computed from the closed loop's eigenvalues
(:func:`firmware_model.loop_analysis.discrete_closed_loop` with a perturbed actuator):

* ``extra_delay_samples``: the largest number of samples the force may arrive *later* than
  the observer assumes with every smaller extra delay also stable (each one from 0 up is
  checked: stability need not be monotonic in the delay);
* ``gain_range``: the interval of actuator gains (the force applied over the force commanded)
  around 1 in which the loop stays stable, its ends found by bisection to 1e-9 relative.

Both are checked against an independent computation: python-control's crossover search
(:func:`control.stability_margins`) on the frequency response of the loop broken at the
actuator (:func:`loop_at_actuator`). The critical gains are ``1/|L|`` where ``L`` crosses
the negative real axis (python-control's gain margins, plus ``z = 1`` and ``z = -1`` where
``L`` is real), and the delay margin is ``min(PM_i / w_i) / Ts`` over the gain crossovers
(phase margins taken in [0, 360) degrees): the first unstable extra delay is its ceiling.

Sign-off limits (docs/firmware.md): at least 6 dB of gain margin each way (the textbook
figure for a loop whose actuator force constant is known to some 10-20 %; the lower end
matters here: the compensator is itself unstable, a real pole at +4.1 rad/s, so too
*little* force loses the loop), and at least one extra sample of delay (a realtime
answer that slips one period must not destabilise the loop; the realtime validity limits
of :mod:`hil.run.realtime` allow such slips).
"""

from __future__ import annotations

import math
from typing import Any

import control
import numpy as np
import scipy.signal

from firmware_model.design import ControllerDesign
from firmware_model.errors import MarginError
from firmware_model.loop_analysis import Realisation, discrete_closed_loop, spectral_radius

SIGN_OFF_GAIN_DB = 6.0
SIGN_OFF_EXTRA_DELAY = 1
DELAY_SCAN_LIMIT = 500
"""Extra delays scanned (50 ms at 10 kHz); a loop stable beyond is reported as such."""
GAIN_SCAN_DECADES = 4.0
GAIN_SCAN_STEP_DEC = 0.02
BISECTION_REL_TOL = 1e-9
FREQ_POINTS = 6000
FREQ_LOW_RAD_S = 1e-2
AGREEMENT_REL_TOL = 1e-3


def _stable(d: ControllerDesign, r: Realisation, *, ts: float, delay: int, gain: float = 1.0,
            extra_delay: int = 0) -> bool:
    M = discrete_closed_loop(d, r, ts=ts, delay=delay, gain=gain, extra_delay=extra_delay)
    return spectral_radius(M) < 1.0


def tolerated_extra_delay(d: ControllerDesign, r: Realisation, *, ts: float, delay: int,
                          limit: int = DELAY_SCAN_LIMIT) -> int | None:
    """Largest extra actuator delay [samples] with the loop stable at it and every smaller one.

    Returns ``None`` when every extra delay up to ``limit`` is stable.

    Raises
    ------
    MarginError
        If the nominal loop (no extra delay) is unstable: there is no margin to measure.
    """
    if not _stable(d, r, ts=ts, delay=delay):
        raise MarginError("the nominal quantised loop is unstable: no delay margin exists")
    for extra in range(1, limit + 1):
        if not _stable(d, r, ts=ts, delay=delay, extra_delay=extra):
            return extra - 1
    return None


def _bisect_gain(stable_at: float, unstable_at: float, is_stable: Any) -> float:
    """The stability boundary between two gains (geometric bisection)."""
    a, b = stable_at, unstable_at
    while abs(b - a) > BISECTION_REL_TOL * a:
        mid = math.sqrt(a * b)
        if is_stable(mid):
            a = mid
        else:
            b = mid
    return math.sqrt(a * b)


def stable_gain_range(d: ControllerDesign, r: Realisation, *, ts: float, delay: int
                      ) -> tuple[float | None, float | None]:
    """Lowest and highest actuator gain of the stable interval around 1.

    Each end is ``None`` when the loop is still stable ``GAIN_SCAN_DECADES`` decades away.

    Raises
    ------
    MarginError
        If the nominal loop is unstable.
    """
    def is_stable(g: float) -> bool:
        return _stable(d, r, ts=ts, delay=delay, gain=g)

    if not is_stable(1.0):
        raise MarginError("the nominal quantised loop is unstable: no gain margin exists")
    n = round(GAIN_SCAN_DECADES / GAIN_SCAN_STEP_DEC)
    ends: list[float | None] = []
    for direction in (-1, 1):
        end = None
        last = 1.0
        for i in range(1, n + 1):
            g = 10.0 ** (direction * i * GAIN_SCAN_STEP_DEC)
            if not is_stable(g):
                end = _bisect_gain(last, g, is_stable)
                break
            last = g
        ends.append(end)
    return ends[0], ends[1]


def loop_at_actuator(d: ControllerDesign, r: Realisation, *, ts: float, delay: int
                     ) -> control.StateSpace:
    """The loop broken at the actuator: ``L = -G`` with ``G`` from the applied force to the
    force the controller would apply (python-control's negative-feedback convention).

    State ``[x (4), v_{k-1}, x^ (4), eta, u_{k-1} .. u_{k-delay-1}]``: the plant takes the
    applied force ``v`` (its accelerometer sees the previous one), the controller runs as in
    the closed loop, observer assumptions included; the output is the command the controller
    has ready to act now. Closing it with ``v = output`` gives :func:`discrete_closed_loop`.
    """
    m = d.model
    ad, bd, *_ = scipy.signal.cont2discrete((m.A, m.B1, m.C, m.D1), ts, method="zoh")
    X, VP, XH, ETA = slice(0, 4), 4, slice(5, 9), 9
    n = 10 + delay + 1
    A, B, C = np.zeros((n, n)), np.zeros((n, 1)), np.zeros((1, n))
    u_row = np.zeros(n)
    u_row[XH], u_row[ETA] = r.k_s, r.k_i

    def command(age: int) -> np.ndarray:
        return u_row if age == 0 else np.eye(n)[ETA + age]

    A[X, X], B[X, 0], B[VP, 0] = ad, bd[:, 0], 1.0
    y1 = np.zeros(n)
    y1[X], y1[VP] = m.C[0], m.D1[0, 0]
    y2 = np.zeros(n)
    y2[X] = m.C[1]
    A[XH, XH] = r.phi
    A[XH, :] += np.outer(r.g_act, command(delay)) + np.outer(r.g_meas, command(delay + 1))
    A[XH, :] += np.outer(r.g_y[:, 0], y1) + np.outer(r.g_y[:, 1], y2)
    A[ETA, XH], A[ETA, ETA] = r.ts_ce, 1.0
    A[ETA + 1, :] = u_row
    for age in range(2, delay + 2):
        A[ETA + age, ETA + age - 1] = 1.0
    C[0, :] = command(delay)
    return -control.ss(A, B, C, np.zeros((1, 1)), ts)


def frequency_domain_margins(loop: control.StateSpace) -> dict[str, Any]:
    """Critical gains and the delay margin of ``loop`` by python-control (module docstring)."""
    ts = float(loop.dt)
    w = np.logspace(math.log10(FREQ_LOW_RAD_S), math.log10(math.pi / ts), FREQ_POINTS)[:-1]
    gm, pm, _, wpc, wgc, _ = control.stability_margins(control.frd(loop, w), returnall=True)
    critical = [float(g) for g in np.atleast_1d(gm)]
    for z in (1.0, -1.0):  # where L is real at the band's ends
        value = complex(loop(z))
        if value.real < 0.0:
            critical.append(-1.0 / value.real)
    pm_deg = np.mod(np.atleast_1d(pm), 360.0)
    wgc = np.atleast_1d(wgc)
    delay = pm_deg * math.pi / 180.0 / wgc / ts
    return {"critical_gains": sorted(critical),
            "phase_crossovers_rad_s": [float(x) for x in np.atleast_1d(wpc)],
            "phase_margins_deg": [float(x) for x in pm_deg],
            "gain_crossovers_rad_s": [float(x) for x in wgc],
            "delay_margin_samples": float(delay.min()) if delay.size else None}


def _db(gain: float | None) -> float | None:
    return None if gain is None else 20.0 * math.log10(gain)


def _agrees(boundary: float | None, critical: list[float]) -> bool:
    if boundary is None:
        return True
    return any(abs(boundary - c) <= AGREEMENT_REL_TOL * c for c in critical)


def margins_check(d: ControllerDesign, r: Realisation, *, ts: float, delay: int
                  ) -> dict[str, Any]:
    """The margins, their independent cross-check and the sign-off verdict (module docstring)."""
    extra = tolerated_extra_delay(d, r, ts=ts, delay=delay)
    low, high = stable_gain_range(d, r, ts=ts, delay=delay)
    freq = frequency_domain_margins(loop_at_actuator(d, r, ts=ts, delay=delay))
    dm = freq["delay_margin_samples"]
    delay_agrees = (extra is None and (dm is None or dm > DELAY_SCAN_LIMIT)) or (
        extra is not None and dm is not None and math.ceil(dm) - 1 == extra)
    low_db, high_db = _db(low), _db(high)
    checks = {
        "extra_delay": extra is None or extra >= SIGN_OFF_EXTRA_DELAY,
        "gain_low": low_db is None or -low_db >= SIGN_OFF_GAIN_DB,
        "gain_high": high_db is None or high_db >= SIGN_OFF_GAIN_DB,
        "cross_check": delay_agrees and _agrees(low, freq["critical_gains"])
        and _agrees(high, freq["critical_gains"]),
    }
    return {
        "assumed_delay_samples": delay,
        "extra_delay_samples": extra, "extra_delay_scan_limit": DELAY_SCAN_LIMIT,
        "extra_delay_s": None if extra is None else extra * ts,
        "gain_range": [low, high], "gain_range_db": [low_db, high_db],
        "sign_off": {"gain_db": SIGN_OFF_GAIN_DB, "extra_delay_samples": SIGN_OFF_EXTRA_DELAY},
        "frequency_domain": freq, "checks": checks, "passed": all(checks.values()),
    }

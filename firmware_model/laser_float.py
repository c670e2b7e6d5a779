"""The float reference of the laser design: the study's controller with a ride-height laser.

:func:`float_step_laser` is :func:`firmware_model.float_controller.float_step` with a third
measurement at its own rate (:mod:`firmware_model.laser_design`), per 100 us sample:

1. the floor-height estimate ``C_e x^[k]`` is remembered (a ring of
   :data:`RING` samples), for the reading that will describe this sample;
2. command and two-sensor observer update, exactly as :func:`float_step`;
3. a reading delivered now is *good* (:func:`laser_screen`) when it is flagged valid, not
   the ``stuck``-th or later of a run of equal counts, within ``disagree`` of the
   remembered estimate of the sample it describes, and within the rate bound of the
   previous good reading (``rate_base + rate_per x`` the samples since it); a good reading
   while the laser is trusted corrects the next estimate (``L``) and the remembered
   estimates of the samples the following readings describe (``c_phi``, every ``period``
   samples after this reading's: the laser's rate is regular, so those are the only
   remembered estimates ever read);
4. the integral action: with :attr:`~firmware_model.tuning.IntegralSource.LASER`, at each
   such reading, ``T_laser (z_laser - z_max - raise)`` (LQI on the measured height); with
   ``ESTIMATE``, or while the laser is not trusted, every sample on the estimate as the
   study does, the reference raised by ``degraded_raise`` while degraded.

Trust (the float reference's rule, the firmware's alike): the laser is *degraded* once no
good reading arrived for ``timeout`` samples, and trusted again after ``recover``
consecutive good readings; a refused reading is not good (a laser whose every reading is
refused degrades like a silent one).
"""

from __future__ import annotations

import dataclasses
from enum import IntEnum
from typing import Any, NamedTuple, Protocol

import numpy as np

from firmware_model.design import ControllerDesign
from firmware_model.discretise import DiscreteController
from firmware_model.fixed import count_up
from firmware_model.float_controller import (
    FloatState,
    advance_history,
    command_and_observe,
    integrate,
)
from firmware_model.laser_design import LaserGain, design_laser
from firmware_model.tuning import IntegralSource, LaserTuning
from plant_sim.jit import jit_inline
from plant_sim.laser import LaserSpec

RING = 64
"""Slots of the ring of remembered estimates (latencies up to 63 samples)."""
RING_MASK = RING - 1
"""``tick & RING_MASK`` is ``tick mod RING``, non-negative for any tick (two's complement)."""


class LaserController(NamedTuple):
    """Constants of the laser path (see the module docstring); ``on`` false: unused."""

    on: bool
    l_gain: np.ndarray  # (4,) L: next estimate per metre of innovation
    c_phi: np.ndarray  # (D,) correction of the remembered estimates, per metre
    ce: np.ndarray  # (4,) C_e: the floor height's deviation from z_max
    lsb_m: float  # metres per laser count
    z0_m: float  # the reading [m] of a floor at z_max: standoff + z_max
    latency: int  # samples from measurement to delivery
    period: int  # samples between readings
    ts_laser: float  # period x sample time [s]
    raise_m: float  # reference raise while the laser is trusted [m]
    eta_bias_degraded: float  # added to the estimate's increment while degraded
    from_laser: bool  # the integral on the laser (IntegralSource.LASER)
    timeout: int  # samples without a valid reading before degrading
    recover: int  # consecutive valid readings before trusting again
    disagree_m: float  # a larger innovation refuses the reading [m]
    stuck: int  # this many consecutive valid readings of one count: stuck
    rate_base_m: float  # the rate bound's noise margin [m]
    rate_per_m: float  # the rate bound's growth per sample since the last good reading [m]


class LaserState(NamedTuple):
    """Mutable state of the laser path: ``pred`` (RING,) remembered estimates [m]; the
    trust counters ``since_valid`` (samples since a good reading), ``good_run``,
    ``degraded``; the screen's ``diag`` (3,) refusals by :class:`Refusal`; ``last_count``
    and ``same_run`` (the run of equal valid counts); ``ref``, ``ref_age``, ``has_ref``
    (the previous good reading's count, samples since it, whether there is one); int64."""

    pred: np.ndarray
    since_valid: np.ndarray
    good_run: np.ndarray
    degraded: np.ndarray
    diag: np.ndarray
    last_count: np.ndarray
    same_run: np.ndarray
    ref: np.ndarray
    ref_age: np.ndarray
    has_ref: np.ndarray


class Refusal(IntEnum):
    """Indices of the laser state's ``diag``: why a valid reading was refused."""

    DISAGREED = 0  # further than ``disagree`` from the estimate
    TOO_FAST = 1  # beyond the rate bound from the previous good reading
    STUCK = 2  # entries into a stuck run (its ``stuck``-th equal count)


N_REFUSAL = len(Refusal)
"""Length of ``diag``."""


def screen_init(pred: np.ndarray) -> tuple[np.ndarray, ...]:
    """The trust and screen counters at reset beside ``pred``: all zero."""
    z = np.zeros(1, np.int64)
    return (pred, z.copy(), z.copy(), z.copy(), np.zeros(N_REFUSAL, np.int64), z.copy(),
            z.copy(), z.copy(), z.copy(), z.copy())


def laser_controller(gain: LaserGain, *, ce: np.ndarray, lsb_m: float, standoff_m: float,
                     z_max_m: float, ts: float, tuning: LaserTuning, sigma_m: float
                     ) -> LaserController:
    """The float laser path of a design (``gain``) for a laser of ``lsb_m`` and
    ``standoff_m`` (the reading of a floor at height 0 is ``standoff_m``) whose readings
    scatter by ``sigma_m`` (the rate bound's noise margin: ``rate_sigmas sqrt(2) sigma``)."""
    return LaserController(
        on=True, l_gain=np.ascontiguousarray(gain.L, dtype=float),
        c_phi=np.ascontiguousarray(gain.c_phi, dtype=float),
        ce=np.ascontiguousarray(ce, dtype=float), lsb_m=lsb_m, z0_m=standoff_m + z_max_m,
        latency=gain.latency_samples, period=gain.period_samples,
        ts_laser=gain.period_samples * ts,
        raise_m=tuning.ref_raise_m, eta_bias_degraded=-ts * tuning.degraded_raise_m,
        from_laser=tuning.integral is IntegralSource.LASER,
        **trust_settings(tuning, period=gain.period_samples, ts=ts, sigma_m=sigma_m),
    )


def trust_settings(tuning: LaserTuning, *, period: int, ts: float, sigma_m: float
                   ) -> dict[str, Any]:
    """The screen's and the trust rule's constants of a laser path (the quarter car's and
    each of the half car's): ``timeout`` and the rate bound in samples, the rest as tuned;
    the rate bound's noise margin ``rate_sigmas sqrt(2) sigma_m``."""
    return {"timeout": tuning.timeout_readings * period, "recover": tuning.recover_readings,
            "disagree_m": tuning.disagree_m, "stuck": tuning.stuck_readings,
            "rate_base_m": tuning.rate_sigmas * float(np.sqrt(2.0)) * sigma_m,
            "rate_per_m": tuning.rate_mps * ts}


def no_laser() -> LaserController:
    """Constants of a loop without the laser (the compiled loop takes them all the same)."""
    return LaserController(on=False, l_gain=np.zeros(4), c_phi=np.zeros(1), ce=np.zeros(4),
                           lsb_m=1.0, z0_m=0.0, latency=0, period=1, ts_laser=0.0, raise_m=0.0,
                           eta_bias_degraded=0.0, from_laser=False, timeout=1, recover=1,
                           disagree_m=0.0, stuck=2, rate_base_m=0.0, rate_per_m=0.0)


def laser_init() -> LaserState:
    """The laser path at reset: nothing remembered, not degraded (the first readings
    arrive within the warm-up)."""
    return LaserState(*screen_init(np.zeros(RING)))


class TrustCounters(Protocol):
    """The trust counters of a laser state (the float's and the firmware's)."""

    @property
    def since_valid(self) -> np.ndarray: ...

    @property
    def good_run(self) -> np.ndarray: ...

    @property
    def degraded(self) -> np.ndarray: ...

    @property
    def diag(self) -> np.ndarray: ...

    @property
    def last_count(self) -> np.ndarray: ...

    @property
    def same_run(self) -> np.ndarray: ...

    @property
    def ref(self) -> np.ndarray: ...

    @property
    def ref_age(self) -> np.ndarray: ...

    @property
    def has_ref(self) -> np.ndarray: ...


@jit_inline
def laser_screen(ls: TrustCounters, fresh: bool, valid: bool, count: int, agree: bool,
                 near: bool, stuck: int) -> bool:
    """Whether the reading delivered now (``fresh``) is good, updating the screen's state
    (the float reference's and the firmware's rule alike).

    Parameters
    ----------
    ls : TrustCounters
        The laser state (updated in place).
    fresh, valid : bool
        A reading was delivered now; the sensor flags it valid.
    count : int
        Its count (the stuck run compares counts).
    agree, near : bool
        It is within ``disagree`` of the estimate; within the rate bound of the previous
        good reading (or there is none), as the caller's arithmetic decides.
    stuck : int
        Consecutive valid readings of one count that are a stuck laser.

    Notes
    -----
    Order: a stuck reading is counted (once, at the run's ``stuck``-th) as stuck, else a
    disagreeing one as DISAGREED, else one beyond the rate bound as TOO_FAST; a good
    reading becomes the rate check's reference. ``ref_age`` counts every sample; every
    counter saturates at :data:`~firmware_model.fixed.COUNTER_MAX`.
    """
    ls.ref_age[0] = count_up(ls.ref_age[0])
    if not (fresh and valid):
        return False
    if count == ls.last_count[0]:  # at reset both 0: the run starts at 1 all the same
        ls.same_run[0] = count_up(ls.same_run[0])
    else:
        ls.same_run[0] = 1
    ls.last_count[0] = count
    if ls.same_run[0] >= stuck:
        if ls.same_run[0] == stuck:
            ls.diag[Refusal.STUCK] = count_up(ls.diag[Refusal.STUCK])
        return False
    if not agree:
        ls.diag[Refusal.DISAGREED] = count_up(ls.diag[Refusal.DISAGREED])
        return False
    if not near:
        ls.diag[Refusal.TOO_FAST] = count_up(ls.diag[Refusal.TOO_FAST])
        return False
    ls.ref[0] = count
    ls.ref_age[0] = 0
    ls.has_ref[0] = 1
    return True


@jit_inline
def laser_health(ls: TrustCounters, fresh: bool, good: bool, timeout: int, recover: int
                 ) -> bool:
    """Update the trust counters for this sample; whether the laser is trusted now
    (the float reference's and the firmware's rule alike; the counters saturate at
    :data:`~firmware_model.fixed.COUNTER_MAX`). ``good``: the reading delivered now passed
    :func:`laser_screen` (a refused reading counts as a missing one)."""
    if fresh and good:
        ls.since_valid[0] = 0
        ls.good_run[0] = count_up(ls.good_run[0])
    else:
        ls.since_valid[0] = count_up(ls.since_valid[0])
        if fresh:
            ls.good_run[0] = 0
    if ls.degraded[0] == 0 and ls.since_valid[0] > timeout:
        ls.degraded[0] = 1
        ls.good_run[0] = 0
    elif ls.degraded[0] != 0 and ls.good_run[0] >= recover:
        ls.degraded[0] = 0
    return ls.degraded[0] == 0


class ScreenConstants(Protocol):
    """What :func:`judge_reading` reads of a laser path's constants (the quarter car's
    :class:`LaserController`, each of the half car's)."""

    @property
    def lsb_m(self) -> float: ...

    @property
    def rate_base_m(self) -> float: ...

    @property
    def rate_per_m(self) -> float: ...

    @property
    def disagree_m(self) -> float: ...

    @property
    def stuck(self) -> int: ...

    @property
    def timeout(self) -> int: ...

    @property
    def recover(self) -> int: ...


@jit_inline
def judge_reading(ls: TrustCounters, fresh: bool, valid: bool, count: int, innov: float,
                  lc: ScreenConstants) -> tuple[bool, bool]:
    """The reading delivered now: ``(good, trusted)``, :func:`laser_screen` with its rate
    bound and disagreement from ``lc``, then :func:`laser_health` (both update ``ls``)."""
    near = (ls.has_ref[0] == 0 or abs(count - ls.ref[0]) * lc.lsb_m
            <= lc.rate_base_m + lc.rate_per_m * (ls.ref_age[0] + 1))
    good = laser_screen(ls, fresh, valid, count, abs(innov) <= lc.disagree_m, near, lc.stuck)
    return good, laser_health(ls, fresh, good, lc.timeout, lc.recover)


@jit_inline
def _correct(ls: LaserState, new: np.ndarray, tick: int, innov: float, lc: LaserController
             ) -> None:
    """Step 3: correct the next estimate and the remembered ones by an innovation [m]."""
    for i in range(4):
        new[i] += lc.l_gain[i] * innov
    for m in range(lc.period, lc.latency + 1, lc.period):
        ls.pred[(tick - lc.latency + m) & RING_MASK] += lc.c_phi[m - 1] * innov


@jit_inline
def float_step_laser(state: FloatState, ls: LaserState, acc_counts: int, pot_counts: int,
                     laser_counts: int, fresh: bool, valid: bool, k: DiscreteController,
                     lc: LaserController) -> float:
    """One sample of the laser design (module docstring): counts in, force [N] out.

    Parameters
    ----------
    state, ls : FloatState, LaserState
        Updated in place.
    acc_counts, pot_counts : int
        The two sensors' raw counts.
    laser_counts : int
        The laser reading delivered at this sample (any value when ``fresh`` is false).
    fresh, valid : bool
        A reading was delivered at this sample; it is flagged valid by the sensor.
    k, lc : DiscreteController, LaserController
        The study's realisation and the laser path.
    """
    xh, eta, ticks, new = state.xhat, state.eta, state.ticks, state.work
    tick = ticks[0]
    est = 0.0
    for i in range(4):
        est += lc.ce[i] * xh[i]
    ls.pred[tick & RING_MASK] = est
    running, u, sat_dir = command_and_observe(xh, eta, ticks, acc_counts, pot_counts, new,
                                              state.u_hist, k)
    e = k.eta_bias
    for i in range(4):
        e += k.ts_ce[i] * xh[i]
    z_m = laser_counts * lc.lsb_m
    innov = z_m - lc.z0_m - ls.pred[(tick - lc.latency) & RING_MASK]
    good, trusted = judge_reading(ls, fresh, valid, laser_counts, innov, lc)
    use = good and trusted
    if use:
        _correct(ls, new, tick, innov, lc)
    for i in range(4):
        xh[i] = new[i]
    if running:
        if lc.from_laser and trusted:
            if use:
                integrate(eta, lc.ts_laser * (z_m - lc.z0_m - lc.raise_m), sat_dir, k.k_i)
        else:
            integrate(eta, e if trusted else e + lc.eta_bias_degraded, sat_dir, k.k_i)
    advance_history(state.u_hist, ticks, u)
    return u


def realise_laser(design: ControllerDesign, *, phi: np.ndarray, laser: LaserSpec, ts: float,
                  tuning: LaserTuning, ref_raise_m: float = 0.0) -> LaserController:
    """The float laser path of ``design`` for ``laser`` (its rate, latency, resolution,
    standoff and the noise its data sheet states,
    :attr:`~plant_sim.laser.LaserSpec.design_sigma_m`: never a particular laser's errors or
    noise factors), the observer matrix ``phi`` the loop runs, and ``tuning``; the reference
    ``ref_raise_m`` above the tuning's own raise."""
    sigma_m = laser.design_sigma_m
    gain = design_laser(design, phi=phi, ts=ts, period_samples=laser.period_samples(ts),
                        latency_samples=int(laser.latency_samples), sigma_m=sigma_m,
                        tuning=tuning)

    raised = dataclasses.replace(tuning, ref_raise_m=tuning.ref_raise_m + ref_raise_m)
    return laser_controller(gain, ce=design.model.Ce[0], lsb_m=laser.lsb_m,
                            standoff_m=laser.standoff_m, z_max_m=design.params.aero.z_max_m,
                            ts=ts, tuning=raised, sigma_m=tuning.sigma_m or sigma_m)

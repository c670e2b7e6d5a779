"""The float reference of the half car's two lasers: the quarter car's laser path per axle.

:func:`half_laser_sample` is the per-sample part of :func:`firmware_model.laser_float.
float_step_laser` for a laser at each axle (:mod:`firmware_model.half_laser` designs its
gain), called by the half car's closed loop (:mod:`hil.half.closed_loop`) around its
command and observer update:

1. before the update, each axle's ride-height estimate ``C_e[i] x^[k]`` is remembered in
   that axle's ring (:data:`~firmware_model.laser_float.RING` samples), for the reading that
   will describe this sample;
2. after it, each axle's reading delivered now is screened as the quarter car's
   (:func:`~firmware_model.laser_float.laser_screen`: valid, not stuck, within
   ``disagree`` of the remembered estimate of the sample it describes, within the rate
   bound) and judged by the same trust rule (:func:`~firmware_model.laser_float.
   laser_health`; both :func:`~firmware_model.laser_float.judge_reading`), each laser on
   its own;
3. a good reading of a trusted laser corrects the next estimate by its column of ``L`` and
   the remembered estimates of both axles by its column of ``C_e Phi^m M``; a reading that
   is missing or refused contributes nothing (its innovation is taken as zero: the other
   axle's reading still corrects, with the gain designed for the pair, which
   :func:`firmware_model.half_laser.single_laser_error` checks is stable alone);
4. the integrators: with :attr:`~firmware_model.tuning.IntegralSource.LASER` an axle whose
   laser is trusted integrates, at each of its good readings, ``T_laser (z_laser - z_set -
   raise)`` (its measured ride height against its set point; the set point of the sample
   the reading arrives at, which moves less than a micrometre over the latency); with
   ``ESTIMATE``, or while its laser is not trusted, every sample on its estimate, its set
   point raised by ``raise`` and, while degraded, by ``degraded_raise`` more.

Each axle's trust is its own (:class:`~firmware_model.laser_float.LaserState` per axle):
one lost laser moves its own axle's integrator to the estimate and leaves the other's on
its laser.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from firmware_model.half_design import HalfControllerDesign
from firmware_model.half_laser import HalfLaserGain, design_half_laser
from firmware_model.laser_float import (
    RING_MASK,
    LaserState,
    judge_reading,
    trust_settings,
)
from firmware_model.tuning import IntegralSource, LaserTuning
from plant_sim.jit import jit_inline
from plant_sim.laser import LaserSpec

N_AXLES = 2
"""Front (0) and rear (1)."""


class HalfLaserController(NamedTuple):
    """Constants of the two lasers' path (module docstring); ``on`` false: unused."""

    on: bool
    l_gain: np.ndarray  # (8, 2) L: next estimate per metre of innovation, per axle
    c_phi: np.ndarray  # (D, 2, 2) correction of the remembered estimates, per metre
    ce: np.ndarray  # (2, 8) C_e: the ride heights' deviations from the design point's
    lsb_m: float  # metres per laser count
    z0_m: np.ndarray  # (2,) the reading [m] of a floor at the design point: standoff + z*
    latency: int  # samples from measurement to delivery
    period: int  # samples between readings
    ts_laser: float  # period x sample time [s]
    ts: float  # the sample time [s]
    raise_m: float  # the set points' raise [m]
    degraded_raise_m: float  # the further raise while an axle's laser is not trusted [m]
    from_laser: bool  # the integral on the lasers (IntegralSource.LASER)
    timeout: int  # samples without a good reading before degrading
    recover: int  # consecutive good readings before trusting again
    disagree_m: float  # a larger innovation refuses the reading [m]
    stuck: int  # this many consecutive valid readings of one count: stuck
    rate_base_m: float  # the rate bound's noise margin [m]
    rate_per_m: float  # the rate bound's growth per sample since the last good reading [m]


class AxleReading(NamedTuple):
    """What one axle's laser delivered at a sample (``fresh`` false: nothing)."""

    fresh: bool
    valid: bool
    counts: int  # the distance in counts


def half_laser_controller(gain: HalfLaserGain, *, design: HalfControllerDesign,
                          laser: LaserSpec, ts: float, tuning: LaserTuning
                          ) -> HalfLaserController:
    """The float path of ``gain`` for two lasers of ``laser``'s resolution and standoff
    (the reading of a floor at height 0 is ``standoff_m``), at the design point
    ``design.op``; the rate bound's noise margin ``rate_sigmas sqrt(2) sigma`` with the
    tuning's ``sigma_m`` or the data sheet's (:attr:`~plant_sim.laser.LaserSpec.
    design_sigma_m`)."""
    sigma_m = tuning.sigma_m or laser.design_sigma_m
    return HalfLaserController(
        on=True, l_gain=np.ascontiguousarray(gain.L, dtype=float),
        c_phi=np.ascontiguousarray(gain.c_phi, dtype=float),
        ce=np.ascontiguousarray(design.model.Ce, dtype=float), lsb_m=laser.lsb_m,
        z0_m=np.ascontiguousarray(laser.standoff_m + design.op.ride_star_m, dtype=float),
        latency=gain.latency_samples, period=gain.period_samples,
        ts_laser=gain.period_samples * ts, ts=ts, raise_m=tuning.ref_raise_m,
        degraded_raise_m=tuning.degraded_raise_m,
        from_laser=tuning.integral is IntegralSource.LASER,
        **trust_settings(tuning, period=gain.period_samples, ts=ts, sigma_m=sigma_m),
    )


def realise_half_laser(design: HalfControllerDesign, *, phi: np.ndarray, laser: LaserSpec,
                       ts: float, tuning: LaserTuning) -> HalfLaserController:
    """The two lasers' float path for ``design`` run with the observer matrix ``phi``:
    designed (:func:`~firmware_model.half_laser.design_half_laser`) for ``laser``'s rate,
    latency and data-sheet noise, never a particular laser's errors."""
    gain = design_half_laser(design, phi=phi, ts=ts, period_samples=laser.period_samples(ts),
                             latency_samples=int(laser.latency_samples),
                             sigma_m=laser.design_sigma_m, tuning=tuning)
    return half_laser_controller(gain, design=design, laser=laser, ts=ts, tuning=tuning)


def no_half_laser() -> HalfLaserController:
    """Constants of a loop without the lasers (the compiled loop takes them all the same)."""
    return HalfLaserController(
        on=False, l_gain=np.zeros((8, N_AXLES)), c_phi=np.zeros((1, N_AXLES, N_AXLES)),
        ce=np.zeros((N_AXLES, 8)), lsb_m=1.0, z0_m=np.zeros(N_AXLES), latency=0, period=1,
        ts_laser=0.0, ts=0.0, raise_m=0.0, degraded_raise_m=0.0, from_laser=False, timeout=1,
        recover=1, disagree_m=0.0, stuck=2, rate_base_m=0.0, rate_per_m=0.0)


def fill_rings(states: tuple[LaserState, LaserState], lc: HalfLaserController,
               xh0: np.ndarray) -> None:
    """Every remembered estimate of both rings set to the starting estimate's ride heights
    (a loop started in steady state: the samples before it had the same estimate)."""
    for i, ls in enumerate(states):
        ls.pred[:] = float(lc.ce[i] @ xh0)


@jit_inline
def remember(ls: LaserState, axle: int, tick: int, xh: np.ndarray,
             lc: HalfLaserController) -> None:
    """Step 1 for ``axle``: its estimate at sample ``tick`` into its ring."""
    ls.pred[tick & RING_MASK] = estimate(axle, xh, lc)


@jit_inline
def estimate(axle: int, xh: np.ndarray, lc: HalfLaserController) -> float:
    """``C_e[axle] x^`` [m] (``xh`` may be longer than the state: its first 8 are read)."""
    est = 0.0
    for m in range(lc.ce.shape[1]):
        est += lc.ce[axle, m] * xh[m]
    return est


@jit_inline
def innovation(ls: LaserState, axle: int, tick: int, count: int,
               lc: HalfLaserController) -> float:
    """A reading's innovation [m] against the remembered estimate of the sample it
    describes (``latency`` samples before ``tick``)."""
    return count * lc.lsb_m - lc.z0_m[axle] - ls.pred[(tick - lc.latency) & RING_MASK]


@jit_inline
def correct(front: LaserState, rear: LaserState, axle: int, innov: float, tick: int,
            new: np.ndarray, lc: HalfLaserController) -> None:
    """Step 3: ``axle``'s innovation [m] into the next estimate ``new`` and both rings."""
    for m in range(new.shape[0]):
        new[m] += lc.l_gain[m, axle] * innov
    for m in range(lc.period, lc.latency + 1, lc.period):
        slot = (tick - lc.latency + m) & RING_MASK
        front.pred[slot] += lc.c_phi[m - 1, 0, axle] * innov
        rear.pred[slot] += lc.c_phi[m - 1, 1, axle] * innov


@jit_inline
def eta_increment(use: bool, trusted: bool, measured_m: float, estimate_m: float,
                  set_point_m: float, lc: HalfLaserController) -> float:
    """Step 4: an axle's integrator increment [m s]; ``measured_m`` its reading's
    ride-height deviation from the design point's (``count lsb - z0``), ``estimate_m``
    its estimate's (``C_e[i] x^``, before the update), ``set_point_m`` its set point's."""
    if lc.from_laser and trusted:
        if use:
            return lc.ts_laser * (measured_m - set_point_m - lc.raise_m)
        return 0.0
    target = set_point_m + lc.raise_m
    if not trusted:
        target += lc.degraded_raise_m
    return lc.ts * (estimate_m - target)


@jit_inline
def half_laser_sample(front: LaserState, rear: LaserState, rf: AxleReading, rr: AxleReading,
                      tick: int, xh: np.ndarray, new: np.ndarray, set_point: np.ndarray,
                      eta_step: np.ndarray, trusted: np.ndarray,
                      lc: HalfLaserController) -> None:
    """Steps 2-4 of sample ``tick`` (step 1, :func:`remember`, came before the update):
    both axles' readings judged, the good ones of trusted lasers into ``new`` (the next
    estimate) and the rings, each axle's integrator increment into ``eta_step`` and its
    trust into ``trusted`` (1.0 or 0.0); ``xh`` the estimate before the update,
    ``set_point`` the set points' deviations from the design point's [m]."""
    innov_f = innovation(front, 0, tick, rf.counts, lc)
    innov_r = innovation(rear, 1, tick, rr.counts, lc)
    good_f, trust_f = judge_reading(front, rf.fresh, rf.valid, rf.counts, innov_f, lc)
    good_r, trust_r = judge_reading(rear, rr.fresh, rr.valid, rr.counts, innov_r, lc)
    use_f, use_r = good_f and trust_f, good_r and trust_r
    if use_f:
        correct(front, rear, 0, innov_f, tick, new, lc)
    if use_r:
        correct(front, rear, 1, innov_r, tick, new, lc)
    eta_step[0] = eta_increment(use_f, trust_f, rf.counts * lc.lsb_m - lc.z0_m[0],
                                estimate(0, xh, lc), set_point[0], lc)
    eta_step[1] = eta_increment(use_r, trust_r, rr.counts * lc.lsb_m - lc.z0_m[1],
                                estimate(1, xh, lc), set_point[1], lc)
    trusted[0] = 1.0 if trust_f else 0.0
    trusted[1] = 1.0 if trust_r else 0.0

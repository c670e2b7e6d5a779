"""The computed gates of ``porpoise check``'s fixed-against-float comparison.

For each (float, fixed) run pair, :func:`pair_bound` bounds ``|z_fixed - z_float|`` and
``|F_fixed - F_float|`` by :func:`firmware_model.error_bound.deviation_bound`: the
rounding of every store, the two loops' sensor quantisation and the coefficient
quantisation (the firmware's effective tables against the float ones, evaluated on the float
run: :func:`firmware_model.error_replay.perturbation`), through the l1 gains of the error
system of every table the run may use (the calibration's, or a schedule's tables at its grid
and at ``SWEEP_POINTS - 1`` speeds inside each interval, each with the plant linearised at
that speed). The bound holds while the loop is linear; a run in which either controller
saturates its command or a sensor count is clamped is reported as not covered, and fails.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from firmware_model.calibration import Calibration
from firmware_model.design import ControllerDesign, DesignInputs, design
from firmware_model.discretise import DiscreteController, Discretisation, realise
from firmware_model.error_bound import (
    CHANNELS,
    OUTPUTS,
    Gains,
    Injections,
    deviation_bound,
    rounding_magnitudes,
    worst_gains,
)
from firmware_model.error_replay import Perturbation, new_perturbation, perturbation
from firmware_model.errors import FirmwareError
from firmware_model.float_controller import float_init
from firmware_model.schedule import design_schedule
from firmware_model.schedule_cal import ScheduledCalibration, mps_of, speed_counts
from firmware_model.schedule_float import controller_at, float_tables
from hil.loop.simulation import SimResult, held_speed

SWEEP_POINTS = 10
"""Intervals per grid interval at which a schedule's error systems are formed (as the
frozen-speed sweep of :mod:`firmware_model.schedule_checks`)."""


class BoundError(FirmwareError):
    """The float controller replayed on its run's counts does not give back its commands."""


@dataclass(frozen=True)
class Reference:
    """What a run pair is bounded with: the firmware's tables (one calibration, or a
    schedule with its float design) and the gains of every table it may use."""

    cal: Calibration
    gains: Gains
    schedule: ScheduledCalibration | None = None
    float_tables_: Any = None


def reference(ctrl: ControllerDesign, cal: Calibration, *,
              schedule: ScheduledCalibration | None = None,
              eps1_scales: tuple[float, ...] = (),
              method: Discretisation = Discretisation.ZOH) -> Reference:
    """The gains and float tables for bounding runs of ``cal`` or of ``schedule``."""
    if schedule is None:
        return Reference(cal=cal, gains=worst_gains([ctrl], [cal]))
    floats = design_schedule(schedule.speeds_kmh, eps1_scales=eps1_scales, method=method)
    grid = np.asarray(schedule.speeds_kmh)
    speeds = np.unique(np.concatenate([np.linspace(a, b, SWEEP_POINTS + 1)
                                       for a, b in itertools.pairwise(grid)]))
    counts = [speed_counts(float(v)) for v in speeds]
    plants = [design(replace(DesignInputs(), v_star_mps=mps_of(c))) for c in counts]
    tables = [schedule.table_at(c) for c in counts]
    return Reference(cal=schedule.points[0], gains=worst_gains(plants, tables),
                     schedule=schedule,
                     float_tables_=(float_tables(floats), floats.controllers[0]))


def _replay(ref: Reference, run: SimResult, kf: DiscreteController) -> Perturbation:
    """The float run's step differences (:func:`perturbation`), table by table."""
    n = run.acc_counts.shape[0]
    out, state = new_perturbation(n), float_init()
    acc = np.ascontiguousarray(run.acc_counts)
    pot = np.ascontiguousarray(run.pot_counts)
    if ref.schedule is None:
        perturbation(state, acc, pot, kf, ref.cal.effective(), out, 0, n)
        return out
    ft, fb = ref.float_tables_
    sched = ref.schedule
    held = held_speed(run.config)
    effective: dict[int, DiscreteController] = {}
    begin = 0
    while begin < n:
        end = begin + 1
        while end < n and held[end] == held[begin]:
            end += 1
        v = int(held[begin])
        if v not in effective:
            effective[v] = sched.table_at(v).effective()
        perturbation(state, acc, pot, controller_at(ft, v, fb), effective[v], out, begin, end)
        begin = end
    return out


def pair_bound(ref: Reference, ctrl: ControllerDesign, float_run: SimResult,
               fixed_run: SimResult) -> dict[str, Any]:
    """The bound of one run pair (module docstring), JSON-ready: ``height_bound_m``,
    ``force_bound_n``, ``covered`` (no saturation nor clamp in either run) and the largest
    per-sample injections (coefficient-made, in RUN; rounding) per channel.

    Raises
    ------
    BoundError
        If the replay does not reproduce the float run's commands bit for bit.
    """
    rep = _replay(ref, float_run, float_realisation(ctrl, float_run))
    if not np.array_equal(rep.commands, float_run.commands):
        worst = float(np.abs(rep.commands - float_run.commands).max())
        raise BoundError(f"the float controller replayed on its run's counts should give "
                         f"back its commands exactly, got a difference of {worst!r} N")
    delta = np.abs(rep.delta)
    run_d = delta[rep.running].max(axis=0) if rep.running.any() else np.zeros(6)
    warm_d = (delta[~rep.running, :4].max(axis=0) if (~rep.running).any() else np.zeros(4))
    mags = rounding_magnitudes(ref.cal)
    inj = Injections(run=mags + np.concatenate([run_d, [0.0, 0.0]]),
                     warmup=mags[:4] + warm_d, entry_eta=float(rep.entry_eta[0]))
    eta_round = 0.5 * 2.0**-ref.cal.eta_frac_bits
    height, force = deviation_bound(ref.gains, inj, eta_round=eta_round)
    terms = ref.gains.l1 * (inj.run * ref.gains.units)
    diag = fixed_run.firmware_diagnostics or {}
    cal = ref.cal
    float_clamps = bool(np.any(np.abs(float_run.acc_counts) > cal.acc_max)
                        or np.any(float_run.pot_counts < 0)
                        or np.any(float_run.pot_counts > cal.pot_max))
    clamped = bool(diag.get("output_saturations", 0) or diag.get("input_clamps", 0)
                   or rep.saturated.any() or float_clamps)
    return {"height_bound_m": float(height), "force_bound_n": float(force),
            "covered": not clamped,
            "coefficient_injection": [float(v) for v in run_d],
            "rounding_injection": [float(v) for v in mags],
            "bound_terms": {out: {**{ch: float(v) for ch, v in zip(CHANNELS, row, strict=True)},
                                  "entry": float(total - row.sum())}
                            for out, row, total in zip(OUTPUTS, terms, (height, force),
                                                       strict=True)}}


def float_realisation(ctrl: ControllerDesign, run: SimResult) -> DiscreteController:
    """The float realisation an unscheduled float ``run`` used (as ``simulate`` makes it)."""
    cfg = run.config
    return realise(ctrl, sensors=cfg.sensors, actuator=cfg.actuator, ts=cfg.dt_s,
                   method=cfg.discretisation, ref_raise_m=cfg.ref_raise_m,
                   delay=cfg.delay_samples, warmup_s=cfg.warmup_s, bumpless=True)

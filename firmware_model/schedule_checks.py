"""The offline checks of a speed schedule in fixed point (``porpoise check --schedule``).

* **Frozen speed**: at every grid point and at ``points_per_interval - 1`` speeds inside
  each interval, the loop of the plant linearised at that speed and the *quantised* table
  the firmware interpolates there (``ScheduledCalibration.table_at``), with the one-sample
  delay, is stable (:func:`firmware_model.schedule.frozen_speed_sweep`).
* **Varying speed**: the speed changes while the car runs, so a frozen check is not
  enough. Two statements: for *arbitrary* variation (no bound on the speed's rate of
  change is assumed), the largest norm of those loops in one eigenvector basis bounds their
  joint spectral radius; below 1, the loop is stable however the speed moves, assuming the
  plant is its linear design model at each speed (:class:`firmware_model.schedule.
  SweepResult`; a floating-point statement over the swept speeds). And for the speed
  updates the ECU makes (a held speed at least 10 ms, steps within the speed input's
  plausibility limit): :mod:`firmware_model.schedule_dwell`. Either one below 1 passes.
* **Overflow**: the proof of :func:`firmware_model.checks.overflow_check` on the same
  footing, for the step running on any table between two grid points: the state bounds
  hold while the tables switch at any rate (:func:`firmware_model.ranges.switching_bounds`,
  rigorous when the quantised observer dynamics are the same at every point, which the
  check requires), every coefficient at its largest magnitude over the grid, one number
  format for the state across the table; and the interpolation's own step within its bound.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from firmware_model.checks import overflow_report
from firmware_model.fixed import SPAN_MAX
from firmware_model.ranges import InputRanges, RangeError, switching_bounds
from firmware_model.schedule import KMH, Schedule, SweepResult, frozen_speed_sweep
from firmware_model.schedule_cal import ScheduledCalibration, field_steps, speed_counts
from firmware_model.schedule_dwell import DwellResult, dwell_check


def quantised_sweep(schedule: Schedule, sched: ScheduledCalibration, *,
                    points_per_interval: int = 10) -> SweepResult:
    """:func:`frozen_speed_sweep` of the quantised tables (at the speed count nearest)."""
    return frozen_speed_sweep(
        schedule, points_per_interval=points_per_interval,
        controller_at=lambda v: sched.table_at(speed_counts(v * KMH)).effective())


def quantised_dwell(schedule: Schedule, sched: ScheduledCalibration) -> DwellResult:
    """:func:`~firmware_model.schedule_dwell.dwell_check` of the quantised tables."""
    return dwell_check(
        schedule, controller_at=lambda v: sched.table_at(speed_counts(v * KMH)).effective())


def schedule_overflow_check(sched: ScheduledCalibration) -> dict[str, Any]:
    """The overflow proof for the scheduled step (see the module docstring)."""
    effs = [p.effective() for p in sched.points]
    cal = sched.points[0]
    ranges = InputRanges.of(effs[0], force_lsb_n=cal.sensors["force_lsb_n"])
    fx = np.array(cal.state_frac_bits, dtype=float)
    try:
        bounds = switching_bounds(effs, ranges, rounding_lsb=2.0**-fx)
    except RangeError as exc:
        return {"proved": False, "reason": str(exc), "variables": [], "headroom_bits": None,
                "state_bound": "none"}
    rep = overflow_report(list(sched.points), bounds, ranges)
    step = max(step for step, *_ in field_steps(sched.speeds, sched.points))
    limit = SPAN_MAX - 1
    head = int(np.floor(np.log2(limit / step))) if step else 62
    rep["variables"].append({"name": "interpolation step |hi - lo| (largest)",
                             "word_bits": 63, "bound": float(step), "limit": float(limit),
                             "headroom_bits": head, "clamped": False})
    rep["headroom_bits"] = min(rep["headroom_bits"], head)
    rep["proved"] = bool(rep["proved"] and step < SPAN_MAX)
    rep["state_bound"] = "while the tables switch at any rate (shared observer dynamics)"
    return rep


def _sweep_dict(sweep: SweepResult) -> dict[str, Any]:
    rho, at = sweep.worst
    return {"speeds_kmh": list(sweep.speeds_kmh), "spectral_radii": list(sweep.spectral_radii),
            "worst_spectral_radius": rho, "worst_at_kmh": at, "stable": sweep.stable,
            "switching_bound": sweep.switching_bound, "basis_kmh": sweep.basis_kmh,
            "basis_condition": sweep.basis_condition,
            "stable_while_varying": sweep.stable_while_varying}


def schedule_check(schedule: Schedule, sched: ScheduledCalibration, *,
                   points_per_interval: int = 10) -> dict[str, Any]:
    """Every check of the module docstring, JSON-ready, with a ``passed`` verdict."""
    sweep = quantised_sweep(schedule, sched, points_per_interval=points_per_interval)
    overflow = schedule_overflow_check(sched)
    frozen = _sweep_dict(sweep)
    dwell = quantised_dwell(schedule, sched)
    return {
        "grid_kmh": list(schedule.speeds_kmh), "grid_counts": list(sched.speeds),
        "eps1_scales": list(schedule.eps1_scales) or [1.0] * len(schedule.speeds_kmh),
        "hash32": f"{sched.hash32:08x}", "frozen_speed": frozen, "overflow": overflow,
        "varying_speed_assumes": "arbitrary variation of the speed (no rate bound); the "
                                 "plant linear at each speed; a floating-point bound over "
                                 "the swept speeds",
        "speed_updates": dwell.as_dict(),
        "passed": bool(frozen["stable"] and (frozen["stable_while_varying"] or dwell.stable)
                       and overflow["proved"]),
    }

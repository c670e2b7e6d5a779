"""Speed schedules for the tests: the study's design on a grid, and one whose every
scheduled field changes between points (the study's design changes only the offsets)."""

from __future__ import annotations

import functools
from dataclasses import replace

import numpy as np

from firmware_model.schedule import design_schedule
from firmware_model.schedule_cal import (
    SCHEDULED_FIELDS,
    ScheduledCalibration,
    build_schedule_calibration,
)

GRID_KMH = (100.0, 200.0, 300.0)


@functools.cache
def study_schedule() -> ScheduledCalibration:
    """The study's design at 100, 200 and 300 km/h, in fixed point."""
    return build_schedule_calibration(design_schedule(GRID_KMH))


def _perturbed(value, rng, *, rel: float):
    a = np.asarray(value, dtype=np.int64)
    step = np.round(a * rng.uniform(-rel, rel, a.shape)).astype(np.int64) + rng.integers(
        -3, 4, a.shape)
    out = a + step
    if a.ndim == 0:
        return int(out) or 1
    return tuple(map(tuple, out.tolist())) if a.ndim == 2 else tuple(out.tolist())


@functools.cache
def varied_schedule(seed: int = 1, *, rel: float = 0.1) -> ScheduledCalibration:
    """The study's schedule with every scheduled field of every point but the first moved
    by up to ``rel`` of its value (and a few counts), formats and limits kept."""
    base = study_schedule()
    rng = np.random.default_rng(seed)
    points = [base.points[0]] + [
        replace(p, **{f: _perturbed(getattr(p, f), rng, rel=rel) for f in SCHEDULED_FIELDS})
        for p in base.points[1:]]
    return ScheduledCalibration(speeds=base.speeds, points=tuple(points))

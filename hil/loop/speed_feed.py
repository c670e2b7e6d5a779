"""The speed the scheduled firmware runs on, sample by sample, in the compiled loop.

The ECU learns the vehicle's ground speed from a frame at a fixed period (not the airspeed
the aerodynamics see: a headwind is unknown to it), in counts of
:data:`firmware_model.schedule_cal.SPEED_LSB_KMH`. :func:`held_speed_counts` gives, for
every sample, the count it holds then: the ground speed at the last frame, rounded and held
(zero-order) until the next. :class:`SpeedSchedule` carries them with the schedule's
tables into :func:`hil.loop.cosim_kernel.run_loop`, with the speed of the table each sample
steps on (:func:`firmware_model.schedule_fill.table_speeds`: the ECU fills a new held
speed's table in slices, one per sample, and switches when the last is done, so a new count
reaches the controller :data:`~firmware_model.schedule_fill.FILL_SLICES` samples after the
sample that holds it); the loop re-interpolates the firmware's tables
(:func:`firmware_model.schedule_cal.coefficients_at`) at every sample whose table speed
differs from the one before; the firmware's state carries over.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from firmware_model.calibration import FixedCoefficients
from firmware_model.controller import fw_idle
from firmware_model.discretise import DiscreteController, idle_controller
from firmware_model.schedule_cal import (
    KMH,
    SPEED_LSB_KMH,
    ScheduledCalibration,
    ScheduleTables,
)
from firmware_model.schedule_fill import table_speeds
from firmware_model.schedule_float import FloatScheduleTables, float_tables

if TYPE_CHECKING:
    from firmware_model.schedule import Schedule

SPEED_MAX_COUNTS = 0xFFFF
SPEED_PERIOD_S = 0.01
"""The period of the speed the ECU receives [s] (100 Hz)."""


class SpeedSchedule(NamedTuple):
    """The schedule's tables, the coefficients it starts from, the held speed per sample;
    the float realisations' tables and base for the float reference controller."""

    on: bool
    tables: ScheduleTables
    base: FixedCoefficients
    speed: np.ndarray  # int64 counts held, one per sample (unused when not on)
    ftables: FloatScheduleTables
    fbase: DiscreteController
    table_speed: np.ndarray  # int64 counts of the table each sample steps on


def held_speed_counts(ground_mps: np.ndarray, *, period_samples: int) -> np.ndarray:
    """The speed count held at each sample: ``ground_mps`` (one value per sample) taken
    every ``period_samples`` samples from sample 0, rounded to counts, clamped to uint16."""
    if period_samples < 1:
        raise ValueError(f"the speed period must be at least one sample, got {period_samples}")
    frames = np.asarray(ground_mps, dtype=float)[::period_samples]
    counts = np.clip(np.round(frames * KMH / SPEED_LSB_KMH), 0, SPEED_MAX_COUNTS)
    return np.repeat(counts.astype(np.int64), period_samples)[:len(ground_mps)]


def speed_schedule(sched: ScheduledCalibration, speed_counts: np.ndarray, *,
                   floats: Schedule | None = None) -> SpeedSchedule:
    """The scheduled firmware's inputs to the loop (and the float reference's, from the
    float schedule ``floats``, when it is to run)."""
    ft, fb = (float_tables(floats), floats.controllers[0]) if floats else _no_floats()
    held = np.ascontiguousarray(speed_counts, dtype=np.int64)
    return SpeedSchedule(on=True, tables=sched.tables(), base=sched.points[0].coefficients(),
                         speed=held, ftables=ft, fbase=fb,
                         table_speed=table_speeds(held, sched.speeds[0]))


def _no_floats() -> tuple[FloatScheduleTables, DiscreteController]:
    z = np.zeros
    return (FloatScheduleTables(z(2), z((2, 4, 4)), z((2, 4, 4)), z((2, 4)), z((2, 4)), z(2),
                                z(2), z((2, 4))), idle_controller())


def no_schedule() -> SpeedSchedule:
    """Inputs for an unscheduled run (the same types, never read)."""
    _, k = fw_idle()
    i64 = np.int64
    z = np.zeros
    tables = ScheduleTables(speed=z(2, i64), a=z((2, 4, 4), i64), b=z((2, 4, 4), i64),
                            bias=z((2, 4), i64), ks=z((2, 4), i64), ki=z(2, i64),
                            u0=z(2, i64), ce=z((2, 4), i64), e0=z(2, i64))
    ft, fb = _no_floats()
    return SpeedSchedule(on=False, tables=tables, base=k, speed=z(1, i64), ftables=ft,
                         fbase=fb, table_speed=z(1, i64))

"""The speed schedule in fixed point: one table per grid speed, interpolated in integers.

:func:`build_schedule_calibration` quantises a :class:`~firmware_model.schedule.Schedule`:
every grid point's realisation becomes a :class:`~firmware_model.calibration.Calibration`,
all in one set of formats (:func:`firmware_model.formats.formats_for` over the grid points
and the float-interpolated realisations at ``points_per_interval - 1`` speeds inside each
interval), so that one number format holds each state across the whole table and every
table interpolated between two points. The grid is in speed counts of
:data:`SPEED_LSB_KMH`, the resolution the ECU receives the speed in.

:func:`coefficients_at` is the firmware's interpolation (C: ``porpoise_sched_at``): the
speed bracketed in the grid (held at the ends), its exact weight as the ratio of two counts
(:func:`bracket_counts`) and every scheduled field (:data:`SCHEDULED_FIELDS`) interpolated
by :func:`lerp_counts`, rounded once to nearest; the other fields (formats, limits,
warm-up) are the same at every point (:func:`check_points`). At a grid speed the result is
that point's table exactly, and it is continuous in speed, so the command has no step where
the speed crosses a grid point; the firmware's state (observer, integrator) is kept as it
is when the tables change.

The weight is exact, not a Q15 fraction: a weight rounded down to ``2^-15`` of the interval
put the table up to ``2^-15`` of each field's step below the float schedule's at the same
speed count, which for the equilibrium force ``u0`` of the study's 200-300 km/h interval
(5749 N) is 0.175 N on every command, and 8.8e-7 m/s per sample on the velocity estimates
through ``bias``: the largest coefficient-made difference of the scheduled firmware from its
float reference. Interpolated exactly, each field is within half an LSB of the exact
interpolation of the integer tables, which are within half an LSB of the float ones.

What the formats rest on: the state bounds are the range analysis of each *frozen*
realisation (a numerical sweep of the speeds, not an interval proof); the accumulator shifts
hold every interpolated table (each coefficient lies between its two neighbours').
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, replace
from typing import Any, NamedTuple

import numpy as np

from firmware_model.calibration import (
    Calibration,
    CalibrationError,
    FixedCoefficients,
    build_calibration,
    content_hash,
    design_info,
)
from firmware_model.discretise import ActuatorSpec, Discretisation
from firmware_model.fixed import SPAN_MAX, div_round
from firmware_model.formats import formats_for
from firmware_model.schedule import KMH, Schedule, interpolate
from plant_sim.jit import jit

SCHEMA = "porpoise-schedule/1"
SPEED_LSB_KMH = 0.01
"""Resolution of the speed the firmware schedules on [km/h per count] (uint16: 655 km/h)."""
SCHEDULED_FIELDS = ("a", "b", "bias", "ks", "ki", "u0", "ce", "e0")
"""The fields of a point's table that change with speed; every other is the same."""
MAX_POINTS = 16
"""Most grid points a schedule holds (``PORPOISE_SCHED_MAX_POINTS``)."""


def speed_counts(kmh: float) -> int:
    """``kmh`` in counts of :data:`SPEED_LSB_KMH`, rounded to nearest."""
    return round(kmh / SPEED_LSB_KMH)


@dataclass(frozen=True)
class ScheduledCalibration:
    """The grid in speed counts and each point's table, in increasing speed."""

    speeds: tuple[int, ...]
    points: tuple[Calibration, ...]

    def __post_init__(self) -> None:
        check_points(self.speeds, self.points)

    def content(self) -> dict[str, Any]:
        """The hashed content: the grid and every point's own content."""
        return {"schema": SCHEMA, "speed_lsb_kmh": SPEED_LSB_KMH, "speeds": list(self.speeds),
                "points": [p.content() for p in self.points]}

    @property
    def content_hash(self) -> str:
        """SHA-256 of the canonical JSON of :meth:`content`."""
        return content_hash(self.content())

    @property
    def hash32(self) -> int:
        """The schedule's identity on the wire: its content hash's first 32 bits, which
        every point's C table carries (:meth:`c_points`)."""
        return int(self.content_hash[:8], 16)

    @property
    def speeds_kmh(self) -> tuple[float, ...]:
        """The grid in km/h (a run's ``SimConfig.schedule_kmh``)."""
        return tuple(kmh_of(v) for v in self.speeds)

    def c_points(self) -> list[dict[str, Any]]:
        """Each point's ``porpoise_cal_t`` fields, with the schedule's ``hash32``."""
        return [p.c_values(hash32=self.hash32) for p in self.points]

    def table_at(self, v_counts: int) -> Calibration:
        """The table the firmware runs at speed ``v_counts`` (:func:`coefficients_at`), as a
        calibration: the first point's with every scheduled field interpolated (its
        ``c_values(hash32=self.hash32)`` are what ``porpoise_sched_at`` writes, its
        effective values the float realisation the integers stand for)."""
        k = coefficients_at(self.tables(), v_counts, self.points[0].coefficients())
        fields: dict[str, Any] = {}
        for name in SCHEDULED_FIELDS:
            x = np.asarray(getattr(k, name))
            fields[name] = (int(x) if x.ndim == 0 else tuple(int(v) for v in x) if x.ndim == 1
                            else tuple(tuple(int(v) for v in row) for row in x))
        return replace(self.points[0], **fields)

    def tables(self) -> ScheduleTables:
        """The integer arrays :func:`coefficients_at` takes."""
        i64 = np.int64
        ks = [p.coefficients() for p in self.points]
        return ScheduleTables(
            speed=np.array(self.speeds, i64), a=np.array([k.a for k in ks]),
            b=np.array([k.b for k in ks]), bias=np.array([k.bias for k in ks]),
            ks=np.array([k.ks for k in ks]), ki=np.array([k.ki for k in ks], i64),
            u0=np.array([k.u0 for k in ks], i64), ce=np.array([k.ce for k in ks]),
            e0=np.array([k.e0 for k in ks], i64))


def check_points(speeds: Sequence[int], points: Sequence[Calibration]) -> None:
    """Refuse a grid or tables the firmware's interpolation does not hold (the checks of
    ``porpoise_sched_check``).

    Raises
    ------
    CalibrationError
        Fewer than 2 or more than :data:`MAX_POINTS` points, speeds not strictly increasing
        within uint16, a point whose formats or limits differ from the first's, or a
        scheduled field whose step between neighbours reaches ``2^62``.
    """
    if not 2 <= len(points) <= MAX_POINTS or len(speeds) != len(points):
        raise CalibrationError(f"a schedule holds 2 to {MAX_POINTS} points with a speed each, "
                               f"got {len(points)} tables and {len(speeds)} speeds")
    if not all(0 <= a < b <= 0xFFFF for a, b in itertools.pairwise(speeds)):
        raise CalibrationError(f"schedule speeds must increase strictly within 0..65535 "
                               f"counts, got {list(speeds)}")
    first = _fixed_part(points[0])
    for v, p in zip(speeds[1:], points[1:], strict=True):
        if _fixed_part(p) != first:
            diff = sorted(k for k, x in _fixed_part(p).items() if first[k] != x)
            raise CalibrationError(f"the table at {v} counts differs from the first in "
                                   f"{diff}: every point must share formats and limits")
    for span, name, va, vb in field_steps(speeds, points):
        if span >= SPAN_MAX:
            raise CalibrationError(f"{name} changes by {span} between {va} and {vb} "
                                   f"counts: expected below 2^62 (the interpolation's "
                                   f"product bound)")


def field_steps(speeds: Sequence[int], points: Sequence[Calibration]
                ) -> Iterator[tuple[int, str, int, int]]:
    """For each pair of neighbouring points and each scheduled field, the largest step of
    its values between them: ``(step, field, speed below, speed above)``."""
    for (va, pa), (vb, pb) in itertools.pairwise(zip(speeds, points, strict=True)):
        for name in SCHEDULED_FIELDS:
            lo, hi = np.ravel(getattr(pa, name)), np.ravel(getattr(pb, name))
            yield (max(abs(int(h) - int(lo_)) for lo_, h in zip(lo, hi, strict=True)),
                   name, va, vb)


def _fixed_part(cal: Calibration) -> dict[str, Any]:
    c = cal.content()
    return {k: v for k, v in c.items() if k not in SCHEDULED_FIELDS and k != "design"}


def build_schedule_calibration(schedule: Schedule, *, actuator: ActuatorSpec | None = None,
                               method: Discretisation = Discretisation.ZOH,
                               points_per_interval: int = 10) -> ScheduledCalibration:
    """Quantise ``schedule`` in one set of formats (see the module docstring).

    Raises
    ------
    CalibrationError
        If two grid speeds fall on one speed count, or the tables fail :func:`check_points`.
    """
    actuator = actuator or ActuatorSpec()
    speeds = tuple(speed_counts(v) for v in schedule.speeds_kmh)
    grid = np.asarray(schedule.speeds_mps)
    between = [interpolate(schedule, float(v)) for a, b in itertools.pairwise(grid)
               for v in np.linspace(a, b, points_per_interval + 1)[1:-1]]
    fmt = formats_for([*schedule.controllers, *between], actuator=actuator)
    points = tuple(build_calibration(dc, sensors=schedule.sensors, actuator=actuator,
                                     design_info=design_info(d, method=method), formats=fmt)
                   for d, dc in zip(schedule.designs, schedule.controllers, strict=True))
    return ScheduledCalibration(speeds=speeds, points=points)


class ScheduleTables(NamedTuple):
    """The scheduled fields of every point, stacked (first axis: the grid), and the grid."""

    speed: np.ndarray
    a: np.ndarray
    b: np.ndarray
    bias: np.ndarray
    ks: np.ndarray
    ki: np.ndarray
    u0: np.ndarray
    ce: np.ndarray
    e0: np.ndarray


GRID_SPAN_MAX = 0xFFFF
"""Largest interval between two grid speeds [counts] (uint16 speeds)."""


@jit
def bracket_counts(speed: np.ndarray, v: int) -> tuple[int, int, int]:
    """The grid interval ``i`` of speed ``v`` [counts] and its weight ``num / den``: the
    exact fraction of the interval below ``v``; held at the ends.

    Scaling and overflow
    --------------------
    ``v`` and the grid are uint16 counts; ``num = v - speed[i]`` and
    ``den = speed[i + 1] - speed[i]`` are counts, ``0 <= num <= den <= 65535`` and
    ``den >= 1`` (the grid increases strictly): ``(0, 0, 1)`` at or below the first point,
    ``(n - 2, 1, 1)`` at or above the last. Differences of non-negative counts only.
    """
    n = speed.shape[0]
    if v <= speed[0]:
        return 0, 0, 1
    if v >= speed[n - 1]:
        return n - 2, 1, 1
    i = 0
    while speed[i + 1] <= v:
        i += 1
    return i, v - speed[i], speed[i + 1] - speed[i]


@jit
def lerp_counts(lo: int, hi: int, num: int, den: int) -> int:
    """``lo + (hi - lo) num / den``, rounded to nearest (ties away from ``lo``).

    Scaling and overflow
    --------------------
    ``lo`` and ``hi`` share one scaling, which the result keeps; ``num / den`` is the weight
    of :func:`bracket_counts`, ``0 <= num <= den``, ``1 <= den <= 65535``;
    ``|hi - lo| < 2^62`` (checked when the tables are built). The product of the step and
    ``num`` may not fit int64, so the step's magnitude ``m = |hi - lo|`` is split as
    ``q den + r`` with ``q = m // den`` and ``0 <= r < den``: the rounded step is
    ``q num + div_round(r num, den)`` (non-negative operands only), equal to the exactly
    rounded ``m num / den``, with ``q num <= m < 2^62`` and ``r num < 2^32``. It lies
    between 0 and ``m``, so the result lies between ``lo`` and ``hi``: it fits whatever type
    both do, is ``lo`` at ``num = 0`` and ``hi`` at ``num = den``. The error is within half
    an LSB of the field. (The C takes the same quotient and remainder by 32-bit divisions
    only: for an int64 field ``m // den`` in four 16-bit digits, for an int32 field, whose
    step is below 2^32, in one.)
    """
    d = hi - lo
    if (d >= SPAN_MAX or d <= -SPAN_MAX or den < 1 or den > GRID_SPAN_MAX or num < 0
            or num > den):
        raise OverflowError("lerp_counts operands outside |hi - lo| < 2^62, "
                            "0 <= num <= den <= 65535, den >= 1")
    m = -d if d < 0 else d
    step = (m // den) * num + div_round((m % den) * num, den)
    return lo - step if d < 0 else lo + step


@jit
def _lerp_into(out: np.ndarray, lo: np.ndarray, hi: np.ndarray, num: int, den: int) -> None:
    for j in range(out.size):
        out.flat[j] = lerp_counts(lo.flat[j], hi.flat[j], num, den)


@jit
def coefficients_at(t: ScheduleTables, v: int, k: FixedCoefficients) -> FixedCoefficients:
    """The table at speed ``v`` [counts]: ``k`` (any point's coefficients: its formats and
    limits) with every scheduled field interpolated between the two points around ``v``.

    Scaling and overflow
    --------------------
    Each field keeps its own format (the same at every point): the int32 coefficients
    ``a``, ``b``, ``ks``, ``ki``, ``ce`` and the int64 offsets ``bias``, ``u0``, ``e0``.
    :func:`lerp_counts` rounds to nearest and never leaves the interval between the two
    points' values, so an interpolated coefficient fits the type and the accumulator bounds
    both points' do; the steps are below 2^62 (:func:`check_points`).
    """
    i, num, den = bracket_counts(t.speed, v)
    a, b = np.empty_like(t.a[0]), np.empty_like(t.b[0])
    bias, ks, ce = np.empty_like(t.bias[0]), np.empty_like(t.ks[0]), np.empty_like(t.ce[0])
    _lerp_into(a, t.a[i], t.a[i + 1], num, den)
    _lerp_into(b, t.b[i], t.b[i + 1], num, den)
    _lerp_into(bias, t.bias[i], t.bias[i + 1], num, den)
    _lerp_into(ks, t.ks[i], t.ks[i + 1], num, den)
    _lerp_into(ce, t.ce[i], t.ce[i + 1], num, den)
    return FixedCoefficients(a, b, bias, k.sh_x, ks, lerp_counts(t.ki[i], t.ki[i + 1], num, den),
                             lerp_counts(t.u0[i], t.u0[i + 1], num, den), k.sh_u, ce,
                             lerp_counts(t.e0[i], t.e0[i + 1], num, den), k.sh_e, k.eta_max,
                             k.u_lim, k.acc_max, k.pot_max, k.warmup, k.delay, k.eta_extra)


def kmh_of(counts: int) -> float:
    """Speed counts in km/h."""
    return counts * SPEED_LSB_KMH


def mps_of(counts: int) -> float:
    """Speed counts in m/s."""
    return counts * SPEED_LSB_KMH / KMH

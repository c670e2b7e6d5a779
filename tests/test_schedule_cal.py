"""The speed schedule in fixed point (firmware_model/schedule_cal.py): one format across the
table, the grid point's table exactly at a grid speed, interpolation rounded to nearest and
held between neighbours, continuous across grid points, and every refusal."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from schedules import GRID_KMH, study_schedule, varied_schedule

from firmware_model.calibration import CalibrationError
from firmware_model.discretise import ActuatorSpec
from firmware_model.fixed import WEIGHT_BITS
from firmware_model.formats import formats_for
from firmware_model.schedule import design_schedule, interpolate
from firmware_model.schedule_cal import (
    SCHEDULED_FIELDS,
    ScheduledCalibration,
    bracket_counts,
    coefficients_at,
    speed_counts,
)

FIELDS = ("a", "b", "bias", "ks", "ki", "u0", "ce", "e0")  # FixedCoefficients' names
WHOLE = 1 << WEIGHT_BITS


def _at(sched: ScheduledCalibration, v: int):
    return coefficients_at(sched.tables(), v, sched.points[0].coefficients())


def _fields(k) -> dict[str, np.ndarray]:
    return {f: np.asarray(getattr(k, f), dtype=object) for f in FIELDS}


def test_the_grid_is_in_hundredths_of_a_km_h():
    assert study_schedule().speeds == (10000, 20000, 30000)
    assert speed_counts(252.004) == 25200 and speed_counts(0.006) == 1


def test_every_point_shares_the_formats_chosen_over_the_grid_and_between():
    sched = design_schedule(GRID_KMH)
    between = [interpolate(sched, v) for v in np.linspace(100, 300, 21)[1:-1] / 3.6]
    fmt = formats_for([*sched.controllers, *between], actuator=ActuatorSpec())
    for p in study_schedule().points:
        assert (p.state_frac_bits, p.eta_frac_bits, p.obs_shift, p.u_shift, p.e_shift) == (
            fmt.state_frac_bits, fmt.eta_frac_bits, fmt.obs_shift, fmt.u_shift, fmt.e_shift)
        assert p.eta_max == fmt.eta_hi_max << 30


@pytest.mark.parametrize("sched", [study_schedule(), varied_schedule()], ids=["study", "varied"])
def test_at_a_grid_speed_the_table_is_that_point_s_and_held_beyond_the_ends(sched):
    for v, p in zip(sched.speeds, sched.points, strict=True):
        want = _fields(p.coefficients())
        for name, got in _fields(_at(sched, v)).items():
            assert got.tolist() == want[name].tolist(), (v, name)
    for v, p in ((0, sched.points[0]), (sched.speeds[0] - 1, sched.points[0]),
                 (sched.speeds[-1] + 1, sched.points[-1]), (0xFFFF, sched.points[-1])):
        assert _fields(_at(sched, v))["u0"] == p.u0 and _at(sched, v).a.tolist() == list(
            map(list, p.a))


@settings(max_examples=60, deadline=None)
@given(v=st.integers(10000, 30000))
def test_between_points_every_field_is_the_rounded_interpolation(v):
    sched = varied_schedule()
    i, w = bracket_counts(sched.tables().speed, v)
    lo, hi = _fields(sched.points[i].coefficients()), _fields(sched.points[i + 1]
                                                              .coefficients())
    for name, got in _fields(_at(sched, v)).items():
        exact = lo[name] * WHOLE + (hi[name] - lo[name]) * w  # times 2^15, exact ints
        err = got * WHOLE - exact
        assert all(-WHOLE // 2 < e <= WHOLE // 2 for e in np.ravel(err)), name
        assert all(min(a, b) <= g <= max(a, b) for a, b, g in zip(
            np.ravel(lo[name]), np.ravel(hi[name]), np.ravel(got), strict=True)), name


@pytest.mark.parametrize(("point", "side"), [(0, 1), (1, -1), (1, 1), (2, -1)])
def test_no_step_where_the_speed_crosses_a_grid_point(point, side):
    """One count beside a grid speed moves every field by at most one count's share of the
    step to the neighbouring point on that side, plus the Q15 weight's resolution (2^-15 of
    the step: the weight is rounded down) and a count of rounding: what one count moves it
    anywhere inside an interval, so crossing a grid point is no step."""
    sched = varied_schedule()
    v, here = sched.speeds[point], _fields(_at(sched, sched.speeds[point]))
    other = _fields(sched.points[point + side].coefficients())
    near = _fields(_at(sched, v + side))
    dv = abs(sched.speeds[point + side] - v)
    for name in FIELDS:
        bound = np.abs(other[name] - here[name]) * (1 / dv + 1 / WHOLE) + 1
        assert np.all(np.abs(near[name] - here[name]) <= bound), name


def test_the_bracket_at_and_around_every_grid_speed():
    speed = study_schedule().tables().speed
    assert bracket_counts(speed, 9999) == (0, 0) and bracket_counts(speed, 10000) == (0, 0)
    assert bracket_counts(speed, 10001) == (0, WHOLE // 10000)
    assert bracket_counts(speed, 19999) == (0, (9999 * WHOLE) // 10000)
    assert bracket_counts(speed, 20000) == (1, 0)
    assert bracket_counts(speed, 29999) == (1, (9999 * WHOLE) // 10000)
    assert bracket_counts(speed, 30000) == bracket_counts(speed, 65535) == (1, WHOLE)


def test_the_study_s_design_schedules_the_equilibrium_and_little_else():
    """dC_L/dz = 0 at z_max: the linearisation is the same at every speed, so the LQI's gains
    are too; the observer's input row moves by under 1e-5 of itself (its ARE sees the
    speed's disturbance column); the offsets (equilibrium force, observer bias) change."""
    pts = study_schedule().points
    for name in ("a", "ks", "ki", "ce", "e0"):
        assert len({getattr(p, name) for p in pts}) == 1, name
    b = np.array([p.b for p in pts], dtype=float)
    assert 0 < np.max(np.abs(b - b[0])) <= 1e-5 * np.max(np.abs(b[0]))
    assert len({p.u0 for p in pts}) == 3 and len({p.bias for p in pts}) == 3


def test_the_points_carry_the_schedule_s_identity_and_a_valid_crc():
    from firmware_model.cal_layout import table_crc32

    sched = study_schedule()
    for c in sched.c_points():
        assert c["hash32"] == sched.hash32 and c["crc32"] == table_crc32(c)
    moved = ScheduledCalibration(speeds=(10000, 20000, 30001), points=sched.points)
    assert moved.hash32 != sched.hash32


def _refused(match, **change):
    sched = study_schedule()
    with pytest.raises(CalibrationError, match=match):
        ScheduledCalibration(**{"speeds": sched.speeds, "points": sched.points, **change})


def test_a_grid_the_firmware_cannot_interpolate_is_refused():
    pts = study_schedule().points
    _refused("2 to 16 points", speeds=(10000,), points=pts[:1])
    _refused("2 to 16 points", speeds=tuple(range(17)), points=(pts[0],) * 17)
    _refused("2 to 16 points", speeds=(1, 2), points=pts)
    _refused("increase strictly", speeds=(10000, 10000, 30000))
    _refused("increase strictly", speeds=(30000, 20000, 10000))
    _refused("increase strictly", speeds=(-1, 20000, 30000))
    _refused("increase strictly", speeds=(10000, 20000, 65536))
    _refused(r"differs from the first in \['u_shift'\]",
             points=(pts[0], replace(pts[1], u_shift=pts[1].u_shift - 1), pts[2]))
    _refused(r"warmup", points=(pts[0], pts[1], replace(pts[2], warmup=7)))
    big = (1 << 62) - 1
    _refused("u0 changes by", points=(replace(pts[0], u0=-1), replace(pts[1], u0=big), pts[2]))
    ScheduledCalibration(speeds=(1, 2), points=(replace(pts[0], u0=0),
                                               replace(pts[1], u0=big)))  # just inside


def test_scheduled_fields_are_the_ones_that_change():
    assert set(SCHEDULED_FIELDS) == set(FIELDS)


@pytest.mark.parametrize("v", [0, 9999, 10000, 12345, 20000, 29999, 30000, 65535])
def test_the_compiled_float_reference_is_the_float_interpolation_at_the_held_speed(v):
    from firmware_model.schedule_float import controller_at, float_tables

    sched = design_schedule(GRID_KMH)
    got = controller_at(float_tables(sched), v, sched.controllers[0])
    want = interpolate(sched, v * 0.01 / 3.6)
    for name in want._fields:
        assert np.allclose(np.asarray(getattr(got, name), float),
                           np.asarray(getattr(want, name), float), rtol=1e-12, atol=0), name

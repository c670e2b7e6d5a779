"""The speed schedule in fixed point (firmware_model/schedule_cal.py): one format across the
table, the grid point's table exactly at a grid speed, interpolation at the exact weight
rounded to nearest and held between neighbours, within a table LSB of the float schedule,
continuous across grid points, and every refusal."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from schedules import GRID_KMH, study_schedule, varied_schedule

from firmware_model.calibration import CalibrationError
from firmware_model.discretise import ActuatorSpec
from firmware_model.formats import formats_for
from firmware_model.schedule import design_schedule, interpolate
from firmware_model.schedule_cal import (
    SCHEDULED_FIELDS,
    ScheduledCalibration,
    bracket_counts,
    coefficients_at,
    lerp_counts,
    speed_counts,
)

FIELDS = ("a", "b", "bias", "ks", "ki", "u0", "ce", "e0")  # FixedCoefficients' names
B62 = (1 << 62) - 1
"""The largest step between two points' values that the interpolation takes."""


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
def test_between_points_every_field_is_the_rounded_exact_interpolation(v):
    """Each field within half an LSB of ``lo + (hi - lo) (v - v0) / (v1 - v0)``, the exact
    weight (exact integer arithmetic, times ``2 den``), and between its neighbours."""
    sched = varied_schedule()
    i, num, den = bracket_counts(sched.tables().speed, v)
    lo, hi = _fields(sched.points[i].coefficients()), _fields(sched.points[i + 1]
                                                              .coefficients())
    for name, got in _fields(_at(sched, v)).items():
        exact = lo[name] * den + (hi[name] - lo[name]) * num  # times den, exact ints
        err = 2 * (got * den - exact)
        assert all(-den <= e <= den for e in np.ravel(err)), name
        assert all(min(a, b) <= g <= max(a, b) for a, b, g in zip(
            np.ravel(lo[name]), np.ravel(hi[name]), np.ravel(got), strict=True)), name


@settings(max_examples=300, deadline=None)
@given(lo=st.integers(-(1 << 62), 1 << 62), d=st.integers(-(1 << 62) + 1, (1 << 62) - 1)
       | st.integers(-70000, 70000), den=st.integers(1, 0xFFFF), data=st.data())
def test_lerp_counts_is_the_exactly_rounded_value_ties_away_from_lo(lo, d, den, data):
    hi = lo + d
    num = data.draw(st.sampled_from([0, 1, den // 2, (den + 1) // 2, den - 1, den])
                    | st.integers(0, den))
    num = min(max(num, 0), den)
    got = lerp_counts(lo, hi, num, den)
    m = abs(d) * num
    step = (m + den // 2) // den  # half up on the magnitude: ties away from lo
    assert got == (lo + step if d >= 0 else lo - step)
    assert min(lo, hi) <= got <= max(lo, hi)


@pytest.mark.parametrize(("lo", "hi", "num", "den", "want"), [
    (0, 1, 1, 2, 1), (0, -1, 1, 2, -1), (5, 5, 3, 7, 5), (0, 3, 1, 2, 2), (0, -3, 1, 2, -2),
    (0, 10, 1, 3, 3), (0, 10, 2, 3, 7), (7, 9, 0, 1, 7), (7, 9, 1, 1, 9),
    (-B62, 0, 0xFFFE, 0xFFFF, -70369817935872), (B62, 0, 0xFFFF, 0xFFFF, 0),
    (0, B62, 1, 0xFFFF, 70369817935872), (0, -B62, 0x8000, 0xFFFF, -2305878194122661888)])
def test_lerp_counts_at_the_edges(lo, hi, num, den, want):
    assert lerp_counts(lo, hi, num, den) == want


@pytest.mark.parametrize(("lo", "hi", "num", "den"), [
    (0, 1 << 62, 1, 2), (1 << 62, 0, 1, 2), (0, 1, 3, 2), (0, 1, -1, 2), (0, 1, 0, 0),
    (0, 1, 1, 0x10000)])
def test_lerp_counts_refuses_operands_outside_its_domain(lo, hi, num, den):
    with pytest.raises(OverflowError, match="lerp_counts operands"):
        lerp_counts(lo, hi, num, den)


@pytest.mark.parametrize(("point", "side"), [(0, 1), (1, -1), (1, 1), (2, -1)])
def test_no_step_where_the_speed_crosses_a_grid_point(point, side):
    """One count beside a grid speed moves every field by at most one count's share of the
    step to the neighbouring point on that side and a count of rounding: what one count
    moves it anywhere inside an interval, so crossing a grid point is no step."""
    sched = varied_schedule()
    v, here = sched.speeds[point], _fields(_at(sched, sched.speeds[point]))
    other = _fields(sched.points[point + side].coefficients())
    near = _fields(_at(sched, v + side))
    dv = abs(sched.speeds[point + side] - v)
    for name in FIELDS:
        bound = np.abs(other[name] - here[name]) / dv + 1
        assert np.all(np.abs(near[name] - here[name]) <= bound), name


def test_the_bracket_at_and_around_every_grid_speed():
    speed = study_schedule().tables().speed
    assert bracket_counts(speed, 9999) == (0, 0, 1) and bracket_counts(speed, 10000) == (0, 0, 1)
    assert bracket_counts(speed, 10001) == (0, 1, 10000)
    assert bracket_counts(speed, 19999) == (0, 9999, 10000)
    assert bracket_counts(speed, 20000) == (1, 0, 10000)
    assert bracket_counts(speed, 29999) == (1, 9999, 10000)
    assert bracket_counts(speed, 30000) == bracket_counts(speed, 65535) == (1, 1, 1)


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


FLOAT_ULPS = 16
"""The float interpolation ``(1 - w) lo + w hi`` (:func:`controller_at`) rounds: its weight
(the count in m/s, the grid in m/s, their difference and quotient: about five roundings,
on a step of up to twice the field's magnitude) and the two products and the sum (three):
fewer than 16 roundings of the field's largest magnitude."""


def _lsbs(cal) -> dict[str, np.ndarray]:
    """One LSB of each scheduled offset and gain of ``cal``, in the float realisation's
    units (:meth:`Calibration.effective` of a table of ones)."""
    ones = {f: np.ones_like(np.asarray(getattr(cal, f))) for f in ("a", "b", "bias", "ks")}
    unit = replace(cal, a=tuple(map(tuple, ones["a"].tolist())),
                   b=tuple(map(tuple, ones["b"].tolist())), bias=tuple(ones["bias"].tolist()),
                   ks=tuple(ones["ks"].tolist()), ki=1, u0=1).effective()
    return {"phi": unit.phi, "g_in": unit.g_in, "bias": unit.bias, "k_s": unit.k_s,
            "k_i": np.asarray(unit.k_i), "u_star": np.asarray(unit.u_star)}


@settings(max_examples=40, deadline=None)
@given(v=st.integers(10000, 30000) | st.sampled_from(
    [10000 + d for d in range(-2, 3)] + [20000 + d for d in range(-2, 3)]
    + [30000 + d for d in range(-2, 3)] + [10185, 21026]))
def test_the_firmware_table_is_the_float_schedule_s_to_one_lsb_at_every_speed(v):
    """The integer tables interpolated (:func:`coefficients_at`) stand for the float
    schedule's interpolated realisation at the same held speed to within one LSB of every
    field: half an LSB quantising each grid point, half interpolating; and the float side's
    own rounding, :data:`FLOAT_ULPS` of the field's largest magnitude. (A weight rounded
    down to 2^-15 of the interval missed by 2^-15 of the step: 0.175 N of ``u*`` at 21026
    counts.)"""
    from firmware_model.schedule_float import controller_at, float_tables

    floats = design_schedule(GRID_KMH)
    sched = study_schedule()
    got = sched.table_at(v).effective()
    want = controller_at(float_tables(floats), v, floats.controllers[0])
    lsb = _lsbs(sched.points[0])
    for name, unit in lsb.items():
        err = np.abs(np.asarray(getattr(got, name)) - np.asarray(getattr(want, name)))
        size = np.max([np.abs(getattr(c, name)) for c in floats.controllers], axis=0)
        assert np.all(err <= unit + FLOAT_ULPS * np.finfo(float).eps * size), (
            name, float(np.max(err / unit)))

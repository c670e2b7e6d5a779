"""Kerbs (plant_sim/kerbs.py): the profiles' shapes, their placement by time and by
distance, and the specs a user writes, dense around every edge."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from plant_sim.errors import ParameterError
from plant_sim.kerbs import KERBS, Kerb, KerbShape, Where, parse_kerb, road_height

FLAT, SAUSAGE = KERBS["flat25"], KERBS["sausage40"]
EPS = 1e-9


def _edges(profile):
    """Dense values around every edge of a profile (outside, on, just inside)."""
    points = [0.0, profile.length_m, profile.length_m / 2]
    if profile.shape is KerbShape.FLAT:
        points += [profile.ramp_m, profile.length_m - profile.ramp_m]
    return np.array(sorted({p + d for p in points for d in (-1e-3, -EPS, 0.0, EPS, 1e-3)}))


@pytest.mark.parametrize("profile", list(KERBS.values()), ids=list(KERBS))
def test_a_kerb_is_zero_off_it_continuous_and_never_above_its_height(profile):
    s = _edges(profile)
    r = profile.height(s)
    assert np.all(r[(s < 0) | (s > profile.length_m)] == 0.0)
    assert np.all((r >= 0.0) & (r <= profile.height_m))
    fine = np.linspace(-0.1, profile.length_m + 0.1, 200_001)
    assert np.max(np.abs(np.diff(profile.height(fine)))) < 1e-5  # no step anywhere


def test_the_flat_kerb_has_its_top_between_its_ramps_and_the_sausage_its_peak_mid_way():
    top = np.linspace(FLAT.ramp_m, FLAT.length_m - FLAT.ramp_m, 101)
    assert np.all(FLAT.height(top) == pytest.approx(0.025))
    assert FLAT.height(np.array([FLAT.ramp_m / 2]))[0] == pytest.approx(0.0125)
    assert SAUSAGE.height(np.array([0.2]))[0] == pytest.approx(0.040)
    assert SAUSAGE.height(np.array([0.1]))[0] == pytest.approx(0.020)


@pytest.mark.parametrize(("text", "name", "at", "where"), [
    ("flat25@12.5", "flat25", 12.5, Where.TIME), ("sausage40@850m", "sausage40", 850.0,
                                                   Where.DISTANCE),
    (" FLAT25 @ 0 ", "flat25", 0.0, Where.TIME), ("sausage40@1e2m", "sausage40", 100.0,
                                                  Where.DISTANCE)])
def test_a_kerb_spec_names_a_profile_and_a_time_or_a_distance(text, name, at, where):
    k = parse_kerb(text)
    assert (k.profile.name, k.at, k.where) == (name, at, where)
    assert parse_kerb(k.spec) == k


@pytest.mark.parametrize(("text", "match"), [
    ("flat25", "PROFILE@SECONDS"), ("@3", "PROFILE@SECONDS"), ("kerb99@3", "unknown kerb"),
    ("flat25@x", "must be a number"), ("flat25@-1", ">= 0 s"), ("flat25@-1m", ">= 0 m"),
    ("flat25@nan", ">= 0 s")])
def test_a_bad_kerb_spec_says_what_was_expected(text, match):
    with pytest.raises(ParameterError, match=match):
        parse_kerb(text)


def test_a_kerb_by_time_is_met_when_its_time_comes_and_by_distance_where_it_lies():
    dt, v = 1e-4, 50.0
    ground = np.full(30_001, v)  # 3 s
    by_time = road_height(ground, (Kerb(SAUSAGE, 1.0),), dt_s=dt, trace_start_s=0.5)
    by_distance = road_height(ground, (Kerb(SAUSAGE, 50.0, Where.DISTANCE),), dt_s=dt,
                              trace_start_s=0.5)
    t = np.arange(ground.size) * dt
    first = t[np.nonzero(by_time)[0][0]]
    assert first == pytest.approx(1.5, abs=2 * dt)
    assert np.allclose(by_time, by_distance, atol=1e-12)  # 1 s at 50 m/s is 50 m
    assert t[np.nonzero(by_time)[0][-1]] == pytest.approx(1.5 + 0.4 / v, abs=2 * dt)


def test_no_kerb_is_a_flat_track():
    assert not np.any(road_height(np.full(11, 30.0), (), dt_s=0.1, trace_start_s=0.0))


@pytest.mark.parametrize("kerb", [Kerb(FLAT, 3.0), Kerb(FLAT, 200.0, Where.DISTANCE)])
def test_a_kerb_past_the_runs_end_is_refused(kerb):
    with pytest.raises(ParameterError, match="past the trace's end"):
        road_height(np.full(21, 50.0), (kerb,), dt_s=0.1, trace_start_s=0.0)


@given(st.floats(0.0, 1.5), st.floats(10.0, 90.0))
def test_every_kerb_is_crossed_whole_at_any_speed(at, v):
    dt = 1e-4
    ground = np.full(int(2.5 / dt) + 1, v)
    r = road_height(ground, (Kerb(FLAT, at),), dt_s=dt, trace_start_s=0.0)
    on = np.nonzero(r)[0]
    crossed_m = (on[-1] - on[0] + 1) * dt * v
    assert crossed_m == pytest.approx(FLAT.length_m, abs=2 * dt * v)
    assert r.max() == pytest.approx(FLAT.height_m)
    assert math.isclose(on[0] * dt, at, abs_tol=2 * dt)

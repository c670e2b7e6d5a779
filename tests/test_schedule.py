"""The speed-scheduled design (firmware_model/schedule.py): the grid, the interpolation (no
step at a grid point, held outside), the frozen-speed sweep, and what changes with speed."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_model.design import DesignInputs, design
from firmware_model.discretise import ActuatorSpec, realise
from firmware_model.errors import DesignError
from firmware_model.schedule import (
    INTERPOLATED,
    KMH,
    bracket,
    design_schedule,
    frozen_speed_sweep,
    interpolate,
    parse_speeds,
)
from plant_sim.sensors import SensorSuite

GRID = (100.0, 200.0, 300.0)


@pytest.fixture(scope="module")
def schedule():
    return design_schedule(GRID)


@pytest.mark.parametrize(("text", "match"), [
    ("250", "at least two speeds"), ("100,x", "separated by commas"), ("0,100", "above 0"),
    ("100,450", "at most 400"), ("200,100", "increase strictly"), ("100,100", "increase"),
    ("100,nan", "above 0")])
def test_a_bad_grid_is_refused_with_what_was_expected(text, match):
    with pytest.raises(DesignError, match=match):
        parse_speeds(text)


def test_a_grid_parses_with_spaces():
    assert parse_speeds(" 80, 160 ,320") == (80.0, 160.0, 320.0)


def test_each_point_is_the_studys_design_at_its_speed(schedule):
    for v, c in zip(GRID, schedule.controllers, strict=True):
        ref = realise(design(DesignInputs(v_star_mps=v / KMH)), sensors=SensorSuite(),
                      actuator=ActuatorSpec())
        for name in INTERPOLATED:
            assert np.array_equal(np.asarray(getattr(c, name)), np.asarray(getattr(ref, name)))


@pytest.mark.parametrize("v_kmh", [100.0, 200.0, 300.0])
def test_at_a_grid_point_the_interpolation_is_that_point(schedule, v_kmh):
    k = GRID.index(v_kmh)
    got = interpolate(schedule, v_kmh / KMH)
    for name in INTERPOLATED:
        assert np.allclose(getattr(got, name), getattr(schedule.controllers[k], name),
                           rtol=1e-12, atol=0.0)


@pytest.mark.parametrize("v_kmh", [100.0, 200.0, 300.0])
def test_no_step_where_the_speed_crosses_a_grid_point(schedule, v_kmh):
    eps = 1e-9
    below, above = (interpolate(schedule, (v_kmh + d) / KMH) for d in (-eps, eps))
    for name in INTERPOLATED:
        a, b = np.asarray(getattr(below, name)), np.asarray(getattr(above, name))
        assert np.allclose(a, b, rtol=1e-8, atol=1e-9 * max(1.0, float(np.max(np.abs(a)))))


@pytest.mark.parametrize(("v_kmh", "k"), [(0.0, 0), (99.9, 0), (300.1, 2), (400.0, 2)])
def test_outside_the_grid_the_end_points_hold(schedule, v_kmh, k):
    got = interpolate(schedule, v_kmh / KMH)
    assert got.u_star == schedule.controllers[k].u_star


@settings(max_examples=60, deadline=None)
@given(st.floats(100.0, 300.0))
def test_the_feed_forward_lies_between_its_neighbours(v_kmh):
    speeds = tuple(v / KMH for v in GRID)
    i, w = bracket(speeds, v_kmh / KMH)
    assert 0 <= i < len(GRID) - 1 and 0.0 <= w <= 1.0
    assert GRID[i] <= v_kmh + 1e-9 and (v_kmh <= GRID[i + 1] + 1e-9)
    assert math.isclose(speeds[i] + w * (speeds[i + 1] - speeds[i]), v_kmh / KMH,
                        rel_tol=1e-12)


def test_with_the_studys_design_model_only_the_operating_point_changes_with_speed(schedule):
    """The study linearises the aero as a speed disturbance at z_max, where the attached
    C_L peaks (dFz/dz = 0): the gains come out the same at every speed."""
    d = schedule.designs
    for x in d[1:]:
        assert np.allclose(x.K_S, d[0].K_S, rtol=1e-6)
        assert np.allclose(x.K_I, d[0].K_I, rtol=1e-6)
        assert np.allclose(x.K_O, d[0].K_O, rtol=1e-5, atol=1e-6)  # to the ARE solver's noise
    u = [x.op.u_star_n for x in d]
    assert u[0] < u[1] < u[2]  # more downforce to hold: the actuator pushes harder


def test_the_frozen_speed_sweep_is_stable_and_covers_the_grid(schedule):
    sweep = frozen_speed_sweep(schedule, points_per_interval=4)
    assert len(sweep.speeds_kmh) == 2 * 4 + 1
    assert sweep.speeds_kmh[0] == pytest.approx(100.0)
    assert sweep.speeds_kmh[-1] == pytest.approx(300.0)
    assert sweep.stable and 0.99 < sweep.worst[0] < 1.0


def test_the_command_reports_each_point_and_the_sweep(capsys):
    import json

    from hil.cli import main

    assert main(["design", "--schedule", "100,250", "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert [p["v_kmh"] for p in rep["points"]] == [100.0, 250.0]
    assert rep["frozen_speed_sweep"]["stable"] is True
    assert rep["relative_spread"]["K_S"] < 1e-6 < rep["relative_spread"]["u_star"]


def test_a_bad_schedule_on_the_command_line_is_exit_2(capsys):
    from hil.cli import main

    with pytest.raises(SystemExit) as exc:  # a usage error, as argparse reports one
        main(["design", "--schedule", "300,100"])
    assert exc.value.code == 2 and "increase strictly" in capsys.readouterr().err


def test_the_varying_speed_bound_is_a_norm_bound_above_every_spectral_radius(schedule):
    sweep = frozen_speed_sweep(schedule, points_per_interval=4)
    assert all(n >= r - 1e-9 for n, r in zip(sweep.norms, sweep.spectral_radii, strict=True))
    assert sweep.stable_while_varying and sweep.switching_bound < 1.0
    assert sweep.basis_kmh == pytest.approx(200.0) and sweep.basis_condition > 1.0


def test_a_schedule_with_an_unstable_point_has_neither_verdict(schedule):
    from dataclasses import replace as dc_replace

    bad = schedule.controllers[2]._replace(k_i=-schedule.controllers[2].k_i)  # wrong sign
    broken = dc_replace(schedule, controllers=(*schedule.controllers[:2], bad))
    sweep = frozen_speed_sweep(broken, points_per_interval=4)
    assert not sweep.stable and sweep.worst[1] == pytest.approx(300.0)
    assert not sweep.stable_while_varying and sweep.switching_bound > 1.0

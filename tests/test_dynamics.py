import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_model.linearise import operating_point
from plant_sim.dynamics import (
    derivative,
    ground_impact,
    open_loop_equilibrium,
    rk4_step,
    sprung_acceleration,
    starting_equilibrium,
    tyre_force,
)
from plant_sim.errors import ParameterError
from plant_sim.params import PlantParams

P = PlantParams()
C = P.constants()


@pytest.mark.parametrize("kmh", [0.0, 1.0, 100.0, 250.0, 280.0, 285.0])
def test_open_loop_equilibrium_is_a_fixed_point(kmh):
    x = open_loop_equilibrium(kmh / 3.6, P)
    d = derivative(x[0], x[1], x[2], x[3], 0.0, kmh / 3.6, 0.0, False, C)
    assert np.abs(d).max() < 1e-9
    assert x[0] + x[2] - C.h > C.z_stall


def test_static_equilibrium_is_the_unloaded_heights():
    x = open_loop_equilibrium(0.0, P)
    assert x[0] + x[2] == pytest.approx(0.2, abs=1e-12)
    assert x[2] == pytest.approx(0.1, abs=1e-12)


def test_design_operating_point_is_a_fixed_point_with_u_star():
    op = operating_point(P)
    x = op.x_star
    d = derivative(x[0], x[1], x[2], x[3], op.u_star_n, op.v_star_mps, 0.0, False, C)
    assert np.abs(d).max() < 1e-9
    assert x[0] + x[2] - C.h == pytest.approx(C.z_max)


def test_no_attached_equilibrium_above_the_onset_and_the_fallback_start():
    with pytest.raises(ParameterError, match=r"no attached-flow equilibrium at 300\.0 km/h"):
        open_loop_equilibrium(300 / 3.6, P)
    x, v = starting_equilibrium(300 / 3.6, P)
    assert 285 / 3.6 < v < 290 / 3.6
    assert x[0] + x[2] - C.h > C.z_stall
    with pytest.raises(ParameterError, match="speed must be >= 0"):
        open_loop_equilibrium(-1e-9, P)


def test_rk4_is_fourth_order():
    x0 = open_loop_equilibrium(200 / 3.6, P) + np.array([0.002, 0.0, 0.0, 0.0])

    def run(dt, n):
        x = tuple(x0)
        for _ in range(n):
            x = rk4_step(*x, 0.0, 55.0, 55.0, 55.0, 0.0, 0.0, 0.0, False, dt, C)
        return np.array(x)

    ref = run(1.25e-5, 800)
    e1 = np.abs(run(1e-4, 100) - ref).max()
    e2 = np.abs(run(5e-5, 200) - ref).max()
    assert 10 < e1 / e2 < 22  # 2^4 = 16


def test_ground_impact_mirrors_floor_and_reverses_sprung_velocity():
    x1, x2, x3, x4 = 0.03, -0.5, 0.09, 0.1  # floor at -5 mm, sprung velocity -0.4 m/s
    z = x1 + x3 - C.h
    assert z < 0
    n1, n2, n3, n4, hit = ground_impact(x1, x2, x3, x4, C)
    assert hit
    assert n1 + n3 - C.h == pytest.approx(-z)
    assert n2 + n4 == pytest.approx(0.4)
    assert (n3, n4) == (x3, x4)


@pytest.mark.parametrize("dz", [0.0, 1e-12, 1e-3])
def test_no_impact_at_or_above_ground(dz):
    x3 = 0.09
    x1 = C.h - x3 + dz
    assert ground_impact(x1, -1.0, x3, 0.0, C)[4] is False


@pytest.mark.parametrize(("x3", "lifted"), [(0.1, False), (C.lt - 1e-9, False), (C.lt, True),
                                             (C.lt + 1e-9, True)])
def test_tyre_force_sign_marks_lift_off(x3, lifted):
    assert (tyre_force(x3, 0.0, C) <= 0.0) is lifted


@settings(max_examples=50)
@given(kmh=st.floats(0, 280), u=st.floats(-20000, 20000))
def test_sprung_acceleration_matches_the_derivative(kmh, u):
    x = open_loop_equilibrium(kmh / 3.6, P)
    d = derivative(x[0], x[1], x[2], x[3], u, kmh / 3.6, 0.0, False, C)
    a = sprung_acceleration(x[0], x[1], x[2], x[3], u, kmh / 3.6, False, C)
    assert a == pytest.approx(d[1] + d[3], abs=1e-6)

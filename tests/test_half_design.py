"""The half-car's MIMO design (firmware_model/half_*.py) and its float closed loop
(hil/half/closed_loop.py): set points, linear model, gains, poles, the nonlinear car."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from firmware_model.errors import DesignError
from firmware_model.half_design import HalfDesignInputs, design_half
from firmware_model.half_linearise import MEASURED, half_operating_point, off_the_stops
from firmware_model.half_loop import (
    half_continuous_closed_loop,
    half_discrete_closed_loop,
    half_realise,
)
from firmware_model.half_reference import (
    reference_balance,
    reference_table,
    stop_lengths,
)
from firmware_model.loop_analysis import spectral_radius
from hil.half.closed_loop import AXLE_FORCE_LIMIT_N, run_half_closed_loop
from plant_sim.half_dynamics import derivative
from plant_sim.half_equilibrium import equilibrium_branch, equilibrium_loss_kmh
from plant_sim.half_params import HalfCarParams
from plant_sim.half_run import N_LOG, Log, run_open_loop

CAR = HalfCarParams()
C = CAR.constants()
DT = 1e-4


@pytest.fixture(scope="module")
def design():
    return design_half()


def _accelerations(x, u, v):
    d = derivative(tuple(float(e) for e in x), float(u[0]), float(u[1]), v, 0.0, 0.0, False, C)
    return np.array([d[1], d[3], d[5], d[7]])


@pytest.mark.parametrize("kmh", [0.0, 100.0, 200.0, 252.0, 260.0, 270.0, 290.0, 320.0, 400.0])
def test_each_set_point_balances_at_z_max_or_clear_of_its_stop(kmh):
    b = reference_balance(CAR, kmh / 3.6)
    assert np.max(np.abs(_accelerations(b.x, b.u_n, kmh / 3.6))) <= 1e-9
    shortest = stop_lengths(CAR)
    z_max = C.floor.z_max
    for axle in range(2):
        at_z_max = abs(b.rides_m[axle] - z_max) <= 1e-12
        at_clearance = abs(b.springs_m[axle] - shortest[axle]) <= 1e-12
        assert at_z_max or at_clearance  # one of the two conditions holds it
        assert b.springs_m[axle] >= shortest[axle] - 1e-12  # never nearer the stop
        assert b.rides_m[axle] >= z_max - 1e-12  # never below the peak's height
        if at_clearance and not at_z_max:
            assert b.rides_m[axle] > z_max  # raised, not lowered, to clear the stop


def test_the_set_points_rise_at_low_speed_and_reach_z_max_before_the_onset():
    speeds, rides = reference_table(CAR)
    assert np.all(np.diff(rides, axis=0) <= 1e-12)  # never higher at a higher speed
    z_max = C.floor.z_max
    onset_kmh = equilibrium_loss_kmh(CAR)  # the open-loop onset: z_max holds from there on
    assert np.allclose(rides[speeds * 3.6 >= onset_kmh], z_max, atol=1e-12, rtol=0)
    assert np.all(rides[speeds * 3.6 <= 250.0] > z_max)


def test_the_design_point_is_the_set_points_balance(design):
    op = design.op
    assert np.max(np.abs(_accelerations(op.x_star, op.u_star_n, op.v_star_mps))) <= 1e-9
    assert np.allclose(op.ride_star_m, reference_balance(CAR, op.v_star_mps).rides_m)
    assert np.allclose(op.y_star[:2], 0.0, atol=1e-9)  # the accelerometers: at rest


def test_the_linear_model_has_the_equations_exact_input_and_sensor_rows(design):
    m = design.model
    ms, iyy = CAR.sprung_mass_kg, 1.0 / C.inv_iyy
    expected_b1 = np.zeros((8, 2))
    expected_b1[1] = 1.0 / ms
    expected_b1[3] = (-C.a / iyy, C.b / iyy)
    expected_b1[5, 0], expected_b1[7, 1] = -1.0 / C.front.mu, -1.0 / C.rear.mu
    np.testing.assert_allclose(m.B1, expected_b1, rtol=1e-7, atol=1e-12)
    pot = m.C[[MEASURED.index("pot_f"), MEASURED.index("pot_r")]]
    np.testing.assert_allclose(pot, [[1, 0, -C.a, 0, -1, 0, 0, 0], [1, 0, C.b, 0, 0, 0, -1, 0]],
                               atol=1e-7)
    # the body rows of A hold the off-stop suspension: the main spring, no stop rate
    np.testing.assert_allclose(m.A[5, 4], -(C.front.ks + C.front.kt) / C.front.mu, rtol=1e-6)


def test_the_design_model_has_no_bump_stops():
    open_car = off_the_stops(CAR)
    for axle in (open_car.front, open_car.rear):
        assert axle.bump_rate_n_per_m == 0.0 and axle.bump_rate2_n_per_m2 == 0.0
    assert open_car.front.k_s == CAR.front.k_s and open_car.wheelbase_m == CAR.wheelbase_m


def test_everything_is_reachable_and_observable_from_each_axle_alone(design):
    assert design.ranks() == {"reachable_extended": 10, "observable": 8,
                              "observable_front_only": 8, "observable_rear_only": 8,
                              "observable_accelerometers_only": 8,
                              "observable_potentiometers_only": 8}


def test_the_poles_lie_left_of_the_shifts_and_separate(design):
    alpha, alpha_d = design.inputs.lqi.alpha, design.inputs.observer.alpha_d
    assert design.eig_closed_loop().real.max() < -alpha  # the ARE's alpha shift
    assert design.eig_observer().real.max() < -alpha_d
    whole = np.linalg.eigvals(half_continuous_closed_loop(design))
    parts = np.concatenate([design.eig_closed_loop(), design.eig_observer()])
    scale = np.abs(parts).max()
    assert max(np.abs(whole - p).min() for p in parts) <= 1e-9 * scale


@pytest.mark.parametrize("delay", [0, 1])
def test_the_loop_discretised_at_10_khz_is_stable(design, delay):
    r = half_realise(design)
    rho = spectral_radius(half_discrete_closed_loop(design, r, delay=delay))
    slowest = np.exp(np.concatenate([design.eig_closed_loop(),
                                     design.eig_observer()]).real.max() * DT)
    assert rho < 1.0
    assert rho == pytest.approx(slowest, abs=1e-6)  # the slowest pole, sampled


def test_bad_design_inputs_are_refused_with_what_was_expected():
    with pytest.raises(DesignError, match="v_star must be > 0"):
        half_operating_point(CAR, v_star_mps=0.0)
    with pytest.raises(DesignError, match="free to pitch"):
        design_half(HalfDesignInputs(params=dataclasses.replace(CAR, pitch_locked=True)))
    with pytest.raises(DesignError, match="delay must be 0 or 1"):
        half_discrete_closed_loop(design_half(), half_realise(design_half()), delay=2)


def _ramp(*kmh_at: tuple[float, float], seconds: float) -> np.ndarray:
    n = round(seconds / DT)
    t = np.arange(2 * n + 1) * DT / 2
    times, speeds = zip(*kmh_at, strict=True)
    return np.interp(t, times, np.array(speeds) / 3.6)


@pytest.fixture(scope="module")
def ramps(design):
    r = half_realise(design)
    v0 = design.op.v_star_mps * 3.6
    runs = {}
    for name, top in (("up", 330.0), ("down", 100.0)):
        v = _ramp((0.0, v0), (0.2, v0), (3.2, top), (4.2, top), (7.2, v0), seconds=10.2)
        z = np.zeros_like(v)
        runs[name] = (v, run_half_closed_loop(design, r, airspeed_half=v, road_front_half=z,
                                              road_rear_half=z))
    return runs


@pytest.mark.parametrize("name", ["up", "down"])
def test_the_loop_holds_the_floor_off_its_stops_from_100_to_330_kmh(design, ramps, name):
    _, run = ramps[name]
    assert not run.stalled.any() and run.plank_impacts == 0
    assert not run.saturated.any() and np.abs(run.force_n).max() < AXLE_FORCE_LIMIT_N
    on_stop = np.array([a.l_static - a.gap for a in (C.front, C.rear)])
    assert np.all(run.springs_m > on_stop)  # the design model's open stops: never closed


@pytest.mark.parametrize("name", ["up", "down"])
def test_the_loop_returns_to_its_design_point(design, ramps, name):
    # back at v* for 3 s: the design point is the closed loop's equilibrium (the table passes
    # through it: its error 0), and the slowest pole (8.5 1/s) leaves exp(-25) of any
    # transient: a micrometre left would be a loop that does not return
    _, run = ramps[name]
    assert np.abs(run.front_ride_m[-1] - design.op.ride_star_m[0]) < 1e-6
    assert np.abs(run.rear_ride_m[-1] - design.op.ride_star_m[1]) < 1e-6


def test_without_the_loop_the_same_ramp_porpoises(ramps):
    v, _ = ramps["up"]
    n = (v.size - 1) // 2
    x0, _ = equilibrium_branch(float(v[0]), CAR)
    log = np.empty((n, N_LOG))
    z = np.zeros_like(v)
    impacts = run_open_loop(x0, v, z, z, DT, C, log)
    assert log[:, Log.STALLED].any() and impacts > 0


def test_porpoise_design_model_half_reports_the_design_it_computes(capsys, design):
    import json

    from hil.cli import main

    assert main(["design", "--model", "half", "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["model"] == "half" and rep["measured"] == list(MEASURED)
    np.testing.assert_allclose(rep["K_S"], design.K_S)
    np.testing.assert_allclose(rep["K_O"], design.K_O)
    assert rep["ranks"] == design.ranks()
    assert 0 < rep["discrete_spectral_radius"]["delay_1"] < 1
    speeds, rides = reference_table(CAR, through_mps=design.op.v_star_mps)
    np.testing.assert_allclose(rep["set_points"]["speed_kmh"], speeds * 3.6)
    np.testing.assert_allclose(rep["set_points"]["front_mm"], rides[:, 0] * 1e3)
    # a set-up option reaches the design: a stiffer front spring, another gain
    assert main(["design", "--model", "half", "--spring-rate", "4e5,330000", "--json"]) == 0
    stiff = json.loads(capsys.readouterr().out)
    assert stiff["spring_rate_n_per_m"] == [4e5, 330000.0] and stiff["K_S"] != rep["K_S"]
    assert main(["design", "--model", "half"]) == 0
    assert "half-car MIMO design at 252.0 km/h" in capsys.readouterr().out


@pytest.mark.parametrize("extra, says", [
    (["--schedule", "100,200,300"], "--schedule: the half-car's design is not scheduled"),
])
def test_porpoise_design_model_half_refuses_what_it_does_not_design(capsys, extra, says):
    from hil.cli import main

    assert main(["design", "--model", "half", *extra]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and says in err


def test_each_draw_lands_on_its_own_parameter():
    from firmware_model.half_robust import perturbed_car

    car = perturbed_car(CAR, {"k_s:front": 0.1, "cl_max": -0.05, "rear_wing_cla_m2": 0.1,
                              "radius_of_gyration_m": 0.1, "front_weight_fraction": -0.02})
    assert car.front.k_s == pytest.approx(1.1 * CAR.front.k_s) and car.rear.k_s == CAR.rear.k_s
    assert car.floor.cl_max == pytest.approx(0.95 * CAR.floor.cl_max)
    assert car.aero.rear_wing_cla_m2 == pytest.approx(1.1 * CAR.aero.rear_wing_cla_m2)
    assert car.aero.front_wing_cla_m2 == CAR.aero.front_wing_cla_m2
    assert car.radius_of_gyration_m == pytest.approx(1.32)
    assert car.front_weight_fraction == pytest.approx(0.441)


def test_the_draws_stay_within_their_ranges_and_repeat_with_their_seed():
    from firmware_model.half_robust import HALF_VARY, PER_AXLE, perturbed_cars

    cars = perturbed_cars(CAR, n=50, seed=3)
    again = perturbed_cars(CAR, n=50, seed=3)
    assert [d for _, d in cars] == [d for _, d in again]
    keys = set(cars[0][1])
    assert keys == {f"{k}:{a}" for k in PER_AXLE for a in ("front", "rear")} | (
        set(HALF_VARY) - set(PER_AXLE))
    for _, draws in cars:
        for key, d in draws.items():
            assert abs(d) <= HALF_VARY[key.partition(":")[0]] / 100.0


def test_the_nominal_loop_holds_every_perturbed_car_at_every_speed(design):
    # a car unstable at one speed would be a finding: the float design is judged on them
    from firmware_model.half_robust import CHECK_SPEEDS_KMH, check_car, robustness

    nominal = check_car(design, CAR, {})
    assert set(nominal.max_real) == set(CHECK_SPEEDS_KMH) and nominal.stable
    # at v* the nominal car at its set point is the design's own loop
    assert nominal.max_real[252.0] == pytest.approx(
        np.linalg.eigvals(half_continuous_closed_loop(design)).real.max(), abs=1e-6)
    checks = robustness(design, n=100, seed=11)
    assert all(c.stable for c in checks)


def test_a_car_the_loop_cannot_hold_is_found(design):
    # the check can fail: stops 20 % nearer (28 mm, not 35) close at the nominal set points,
    # which clear the nominal stops by 2 mm, and the loop designed off them is unstable
    # there (docs/half-car.md: unstable from 2.5 mm nearer)
    from firmware_model.half_robust import check_car, perturbed_car

    near = perturbed_car(CAR, {"bump_gap_m:front": -0.2, "bump_gap_m:rear": -0.2})
    assert near.front.bump_gap_m == pytest.approx(0.028)
    assert not check_car(design, near, {}).stable


def test_porpoise_design_model_half_reports_its_perturbed_cars(capsys):
    import json

    from hil.cli import main

    assert main(["design", "--model", "half", "--cars", "20", "--seed", "4", "--json"]) == 0
    rob = json.loads(capsys.readouterr().out)["robustness"]
    assert rob["cars"] == 20 and rob["seed"] == 4 and rob["unstable"] == 0
    assert rob["unstable_share_95_upper"] == pytest.approx(3 / 20)
    assert rob["worst_max_real"] == max(rob["worst_max_real_per_speed"].values()) < 0
    assert main(["design", "--model", "half", "--cars", "0", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["robustness"] is None
    for bad in (["--cars", "5"], ["--seed", "1"], ["--model", "half", "--cars", "-1"]):
        assert main(["design", *bad]) == 2
        assert capsys.readouterr().err.count("\n") == 1

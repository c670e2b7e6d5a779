"""The half-car: its parameters, plank impact, kerbs per axle, equilibrium, CLI and table."""

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hil.cli import main
from hil.half.simulation import simulate_half
from hil.loop.simulation import SimConfig, speed_samples
from plant_sim.environment import Environment
from plant_sim.errors import ParameterError
from plant_sim.half_equilibrium import equilibrium_loss_kmh, open_loop_equilibrium
from plant_sim.half_inputs import half_inputs
from plant_sim.half_params import HalfCarParams
from plant_sim.half_run import Log
from plant_sim.half_suspension import AxleParams, bump_force
from plant_sim.kerbs import parse_kerb
from plant_sim.plank import point_impact
from plant_sim.scenarios import parse_scenario
from plant_sim.sensors import SensorSuite

README = Path(__file__).resolve().parents[1] / "README.md"
RECORDS = Path(__file__).resolve().parent / "files" / "half_car.json"


def test_the_weight_distribution_places_the_centre_of_gravity():
    car = HalfCarParams()
    b = car.wheelbase_m - car.cg_to_front_m
    front = car.sprung_mass_kg * b / car.wheelbase_m + car.front.unsprung_mass_kg
    assert front / car.total_mass_kg == pytest.approx(car.front_weight_fraction, rel=1e-12)
    with pytest.raises(ParameterError, match="within the wheelbase"):
        HalfCarParams(front_weight_fraction=0.01)


@pytest.mark.parametrize("into_mm", [-1.0, -1e-9, 0.0, 1e-9, 1.0, 10.0])
def test_the_bump_stop_engages_at_its_gap(into_mm):
    c = HalfCarParams().constants().front
    f = bump_force(c.l_static - c.gap - into_mm * 1e-3, c)
    into = max(into_mm * 1e-3, 0.0)
    assert f == pytest.approx(c.kb * into + c.kb2 * into**2, abs=1e-9)
    assert (f > 0) == (into_mm > 0)


@given(vs=st.floats(-3, 3), om=st.floats(-3, 3), lever=st.floats(-2, 2),
       z_c=st.floats(-5e-3, -1e-6))
@settings(max_examples=200, deadline=None)
def test_a_plank_impact_reverses_the_contact_point_and_keeps_the_energy(vs, om, lever, z_c):
    m, i = 720.0, 1036.8
    zs, vs2, th, om2 = point_impact(0.1, vs, 0.0, om, z_c, lever, 1 / m, 1 / i)
    v_c, v_c2 = vs + lever * om, vs2 + lever * om2
    assert v_c2 == pytest.approx(abs(v_c), abs=1e-12)
    assert zs + lever * th - 0.1 == pytest.approx(-2 * z_c, rel=1e-9)  # mirrored
    energy = 0.5 * m * vs**2 + 0.5 * i * om**2
    assert 0.5 * m * vs2**2 + 0.5 * i * om2**2 == pytest.approx(energy, rel=1e-9, abs=1e-12)


def test_the_rear_tyre_meets_a_kerb_a_wheelbase_later():
    cfg = SimConfig(profile=parse_scenario("const:200:2"), closed_loop=False, hold_s=0.5,
                    environment=Environment(kerbs=(parse_kerb("sausage40@1"),)))
    car = HalfCarParams()
    inputs = half_inputs(cfg.environment, speed_samples(cfg), dt_s=0.5 * cfg.dt_s,
                         trace_start_s=cfg.pre_roll_s, wheelbase_m=car.wheelbase_m)
    first_f = np.flatnonzero(inputs.road_front_m > 0)[0]
    first_r = np.flatnonzero(inputs.road_rear_m > 0)[0]
    lag_s = (first_r - first_f) * 0.5 * cfg.dt_s
    assert lag_s == pytest.approx(car.wheelbase_m / (200 / 3.6), abs=0.5 * cfg.dt_s)
    assert inputs.road_rear_m.max() == pytest.approx(inputs.road_front_m.max(), rel=1e-6)
    r = simulate_half(cfg, car)
    peak_f = r.t_s[np.argmax(r.log[:, Log.FRONT_TYRE])]
    peak_r = r.t_s[np.argmax(r.log[:, Log.REAR_TYRE])]
    assert peak_r - peak_f == pytest.approx(car.wheelbase_m / (200 / 3.6), abs=5e-3)


def test_the_equilibrium_is_a_static_balance_and_is_lost_at_the_onset():
    car = HalfCarParams()
    loss = equilibrium_loss_kmh(car)
    x = open_loop_equilibrium((loss - 1) / 3.6, car)
    assert x[0] > 0 and x[4] > 0
    with pytest.raises(ParameterError, match="no attached-flow equilibrium"):
        open_loop_equilibrium((loss + 1) / 3.6, car)


def test_altitude_lowers_the_downforce():
    base = SimConfig(profile=parse_scenario("const:250:1"), closed_loop=False, hold_s=0.2)
    from plant_sim.atmosphere import Atmosphere

    high = SimConfig(profile=base.profile, closed_loop=False, hold_s=0.2,
                     environment=Environment(atmosphere=Atmosphere(altitude_m=2285.0)))
    f0 = simulate_half(base).log[-1, Log.DOWNFORCE]
    f1 = simulate_half(high).log[-1, Log.DOWNFORCE]
    assert f1 < 0.85 * f0


def test_sim_half_refuses_its_firmware_and_runs_open_loop(capsys):
    for controller in ("fixed", "c"):
        assert main(["sim", "--model", "half", "--scenario", "const:250:1",
                     "--controller", controller]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "fixed-point firmware is still to come" in err
    assert main(["sim", "--scenario", "const:250:1", "--open-loop",
                 "--spring-rate", "4e5,4e5"]) == 2
    assert "only with --model half" in capsys.readouterr().err
    assert main(["sim", "--model", "half", "--open-loop", "--scenario", "const:250:1",
                 "--ride-height-offset", "5,-2", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["model"] == "half" and report["ride_height_offset_mm"] == [5.0, -2.0]
    assert report["porpoising"] is False


def test_onset_half_finds_the_onset_near_the_equilibrium_loss(capsys):
    assert main(["onset", "--model", "half", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    onset, loss = report["onset_kmh"], report["equilibrium_loss_kmh"]
    assert onset is not None and abs(onset - loss) <= 0.5 + 1.0  # the sweep's tolerance
    assert main(["onset", "--table"]) == 2


def test_the_readme_half_car_table_is_the_stored_records():
    from hil.study.half_car import SETUPS, markdown

    rows = json.loads(RECORDS.read_text())["rows"]
    assert [r["setup"]["name"] for r in rows] == [s.name for s in SETUPS]
    table = markdown(rows).splitlines()
    lines = README.read_text().splitlines()
    start = lines.index(table[0])
    assert lines[start:start + len(table)] == table


def test_the_stored_baseline_row_is_what_the_code_computes():
    """The baseline's straight and 300 km/h runs rerun (the onset is checked above)."""
    from hil.study.half_car import CONSTANT_KMH, STRAIGHT, constant_speed_run

    stored = json.loads(RECORDS.read_text())["rows"][0]
    car = HalfCarParams()
    straight = simulate_half(SimConfig(profile=parse_scenario(STRAIGHT), closed_loop=False),
                             car).metrics.as_dict()
    constant = constant_speed_run(CONSTANT_KMH, car).as_dict()
    for got, want in ((straight, stored["straight"]), (constant, stored["constant"])):
        for key in ("porpoising_frequency_hz", "heave_accel_amplitude_g", "heave_amplitude_mm",
                    "pitch_amplitude_mrad"):
            assert got[key] == pytest.approx(want[key], rel=1e-6), key
        assert np.allclose(got["front_ride_mm"], want["front_ride_mm"], rtol=1e-6)


def test_axle_parameters_are_checked():
    with pytest.raises(ParameterError, match="k_s must be > 0"):
        AxleParams(k_s=0.0)
    with pytest.raises(ParameterError, match="within \\+-50 mm"):
        AxleParams(ride_height_offset_m=0.06)


def test_sim_half_in_closed_loop_holds_the_floor_where_open_loop_porpoises(capsys):
    ramp = ["--scenario", "ramp:250:330:4", "--json"]
    assert main(["sim", "--model", "half", "--open-loop", *ramp]) == 0
    open_loop = json.loads(capsys.readouterr().out)
    assert main(["sim", "--model", "half", *ramp]) == 0  # --controller float, the default
    closed = json.loads(capsys.readouterr().out)
    assert open_loop["porpoising"] and open_loop["plank_impacts"] > 0
    assert closed["closed_loop"] and closed["controller"] == "float"
    assert not closed["porpoising"] and closed["stall_onsets"] == 0
    assert closed["plank_impacts"] == 0 and closed["saturated_samples"] == 0
    assert closed["min_floor_height_mm"] > 1e3 * HalfCarParams().floor.z_stall_m


def test_the_closed_loop_takes_a_kerb_at_each_axle_a_wheelbase_apart():
    cfg = SimConfig(profile=parse_scenario("const:300:2"), hold_s=0.5,
                    environment=Environment(kerbs=(parse_kerb("sausage40@1"),)))
    car = HalfCarParams()
    r = simulate_half(cfg, car)
    assert r.config.closed_loop and r.ctl is not None
    peak_f = r.t_s[np.argmax(r.log[:, Log.FRONT_TYRE])]
    peak_r = r.t_s[np.argmax(r.log[:, Log.REAR_TYRE])]
    assert peak_r - peak_f == pytest.approx(car.wheelbase_m / (300 / 3.6), abs=5e-3)
    assert r.metrics.as_dict()["stall_onsets"] == 0
    base = simulate_half(SimConfig(profile=parse_scenario("const:300:2"), hold_s=0.5), car)
    assert not np.array_equal(r.ctl, base.ctl)  # the loop answered the kerb


@pytest.mark.parametrize("noise_scale", [1.0, 100.0])  # 100: the study's robustness test
def test_the_closed_loop_reads_the_quarter_cars_sensors_at_each_axle(noise_scale):
    cfg = SimConfig(profile=parse_scenario("ramp:250:330:4"), hold_s=0.5,
                    sensors=SensorSuite(noise_scale=noise_scale), seed=5)
    r = simulate_half(cfg, HalfCarParams())
    m = r.metrics.as_dict()
    assert m["stall_onsets"] == 0 and r.plank_impacts == 0 and not m["porpoising"]
    assert m["min_floor_height_mm"] > 1e3 * HalfCarParams().floor.z_stall_m
    again = simulate_half(cfg, HalfCarParams())
    np.testing.assert_array_equal(r.log, again.log)  # the seed's noise, repeated
    other = simulate_half(replace(cfg, seed=6), HalfCarParams())
    assert not np.array_equal(r.log, other.log)


QUARTER_ONLY = ("cosim", "hil", "ecu", "plant", "check", "calibrate", "report", "bench")
"""The issue's commands that do not run the half car yet."""


@pytest.mark.parametrize("command", QUARTER_ONLY)
def test_a_command_without_the_half_car_refuses_it_in_one_line(command, capsys):
    from hil.cli import build_parser, main

    required = ["--scenario", "constant:250"] if command == "plant" else []
    assert build_parser().parse_args([command, *required]).model == "quarter"
    assert main([command, *required, "--model", "half"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"porpoise {command}: error: --model half: "
                                               "expected the quarter car here")
    assert "`porpoise sim --model half`" in err[0]

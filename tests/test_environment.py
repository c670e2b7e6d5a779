"""Wind and altitude (plant_sim/wind.py, plant_sim/atmosphere.py): the ISA density against an
independent implementation (ambiance), the 1-cosine gust's shape, the airspeed, and runs that
are bit-identical to today's when the air is the study's."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import ambiance
import numpy as np
import plant_digest
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hil.loop.simulation import simulate
from plant_sim.atmosphere import ALTITUDE_RANGE_M, TEMPERATURE_RANGE_C, Atmosphere
from plant_sim.environment import Environment
from plant_sim.errors import ParameterError
from plant_sim.kerbs import parse_kerb
from plant_sim.scenarios import parse_scenario
from plant_sim.wind import MAX_WIND_MPS, Gust, Wind, distance_travelled, parse_gust

RHO = 1.225


# -- atmosphere ------------------------------------------------------------------------------
def test_the_study_air_is_its_density_exactly():
    assert Atmosphere().density(RHO) == RHO
    assert Atmosphere(temperature_c=15.0).density(RHO) == RHO


@pytest.mark.parametrize("altitude_m", [-500.0, 0.0, 1.0, 760.0, 2285.0, 4999.0, 5000.0])
def test_the_isa_density_matches_an_independent_implementation(altitude_m):
    ref = float(ambiance.Atmosphere(altitude_m).density[0])
    assert Atmosphere(altitude_m=altitude_m).density(RHO) == pytest.approx(ref, rel=2e-4)


def test_mexico_city_is_a_fifth_thinner_and_a_hot_day_thinner_still():
    cold, isa, hot = (Atmosphere(altitude_m=2285.0, temperature_c=t).density(RHO)
                      for t in (-10.0, None, 30.0))
    assert isa == pytest.approx(0.978, abs=1e-3)  # ICAO Doc 7488: 0.9781 at 2285 m
    assert cold > isa > hot
    p = float(ambiance.Atmosphere(2285.0).pressure[0])
    assert hot == pytest.approx(p / (287.05287 * (30.0 + 273.15)), rel=2e-4)  # ideal gas


@pytest.mark.parametrize("altitude_m", [ALTITUDE_RANGE_M[0] - 1.0, ALTITUDE_RANGE_M[1] + 1.0,
                                        math.nan, math.inf])
def test_an_altitude_out_of_range_is_refused_with_the_range(altitude_m):
    with pytest.raises(ParameterError, match=r"altitude must be within -500\.\.5000 m"):
        Atmosphere(altitude_m=altitude_m)


@pytest.mark.parametrize("t", [TEMPERATURE_RANGE_C[0] - 0.1, TEMPERATURE_RANGE_C[1] + 0.1,
                               math.nan])
def test_a_temperature_out_of_range_is_refused(t):
    with pytest.raises(ParameterError, match="temperature must be within"):
        Atmosphere(temperature_c=t)


@given(st.floats(*ALTITUDE_RANGE_M), st.floats(*TEMPERATURE_RANGE_C))
def test_density_falls_with_altitude_and_with_temperature(h, t):
    here = Atmosphere(altitude_m=h, temperature_c=t).density(RHO)
    assert Atmosphere(altitude_m=min(h + 100.0, 5000.0), temperature_c=t).density(RHO) <= here
    assert Atmosphere(altitude_m=h, temperature_c=min(t + 1.0, 60.0)).density(RHO) <= here


# -- wind ------------------------------------------------------------------------------------
def test_the_gust_is_a_one_minus_cosine_over_its_length():
    g = Gust(amplitude_mps=8.0, length_m=60.0, start_s=0.0)
    s = np.array([-1.0, 0.0, 15.0, 30.0, 45.0, 60.0, 60.1])
    assert np.allclose(g.speed_mps(s), [0.0, 0.0, 4.0, 8.0, 4.0, 0.0, 0.0], atol=1e-12)


@pytest.mark.parametrize(("text", "want"), [("8:60@1.5", (8.0, 60.0, 1.5)),
                                            (" -5 : 30 @ 0 ", (-5.0, 30.0, 0.0)),
                                            ("1e1:2e1@1e-1", (10.0, 20.0, 0.1))])
def test_a_gust_parses_from_amplitude_length_and_time(text, want):
    g = parse_gust(text)
    assert (g.amplitude_mps, g.length_m, g.start_s) == want


@pytest.mark.parametrize(("text", "match"), [
    ("8:60", "AMPLITUDE_MPS:LENGTH_M@T_S"), ("8@1", "AMPLITUDE_MPS"), ("a:60@1", "numbers"),
    ("8:0@1", "length must be > 0 m"), ("8:60@-1", "start must be >= 0 s"),
    (f"{MAX_WIND_MPS + 1}:60@1", "amplitude must be within"), ("8:nan@1", "length")])
def test_a_bad_gust_says_what_was_expected(text, match):
    with pytest.raises(ParameterError, match=match):
        parse_gust(text)


@pytest.mark.parametrize("w", [-MAX_WIND_MPS - 0.01, MAX_WIND_MPS + 0.01, math.nan])
def test_a_wind_out_of_range_is_refused(w):
    with pytest.raises(ParameterError, match="wind must be within"):
        Wind(headwind_mps=w)


def test_calm_air_is_the_ground_speed_itself():
    v = np.linspace(50.0, 90.0, 101)
    assert Wind().airspeed(v, dt_s=1e-3, trace_start_s=0.0) is v


def test_a_headwind_adds_and_a_tailwind_never_blows_the_car_backwards():
    v = np.array([0.0, 5.0, 20.0, 80.0])
    assert np.array_equal(Wind(headwind_mps=10.0).airspeed(v, dt_s=0.1, trace_start_s=0.0),
                          v + 10.0)
    assert np.array_equal(Wind(headwind_mps=-10.0).airspeed(v, dt_s=0.1, trace_start_s=0.0),
                          [0.0, 0.0, 10.0, 70.0])


def test_the_car_meets_the_gust_peak_half_its_length_after_entering_it():
    dt, v0 = 1e-4, 80.0
    v = np.full(40_001, v0)  # 4 s at 80 m/s
    wind = Wind(gust=Gust(amplitude_mps=6.0, length_m=40.0, start_s=1.0))
    air = wind.airspeed(v, dt_s=dt, trace_start_s=0.5)
    t = np.arange(v.size) * dt
    assert np.all(air[t < 1.5] == v0)
    t_peak = t[int(np.argmax(air))]
    assert t_peak == pytest.approx(1.5 + 20.0 / v0, abs=2 * dt)
    assert air.max() == pytest.approx(v0 + 6.0, abs=1e-6)
    assert np.all(air[t > 1.5 + 40.0 / v0 + dt] == v0)


def test_the_distance_is_the_trapezoid_of_the_speed():
    v = np.array([0.0, 10.0, 10.0, 20.0])
    assert np.allclose(distance_travelled(v, dt_s=0.5), [0.0, 2.5, 7.5, 15.0])


# -- whole runs ------------------------------------------------------------------------------
GOLDEN_RUNS = Path(__file__).parent / "files" / "plant_runs.json"
BASE = plant_digest.config(plant_digest.RUNS["barcelona-straight, shipped firmware"])


def test_in_the_study_environment_every_run_is_bit_identical_to_the_code_before_it():
    """tests/files/plant_runs.json was made by the code before wind, altitude and kerbs."""
    golden = json.loads(GOLDEN_RUNS.read_text())
    assert set(golden) == set(plant_digest.RUNS)
    for name, run in plant_digest.RUNS.items():
        assert plant_digest.digest(plant_digest.config(run)) == golden[name], name


def _run(cfg=BASE, **env):
    return simulate(replace(cfg, environment=Environment(**env)))


def test_a_headwind_is_airspeed_as_the_same_extra_ground_speed_would_be():
    windy, calm = _run(wind=Wind(headwind_mps=5.0)), _run()
    assert np.allclose(windy.speed_mps, calm.speed_mps + 5.0)
    assert windy.start_speed_used_mps == pytest.approx(calm.start_speed_used_mps + 5.0)
    const = replace(BASE, profile=parse_scenario("const:240:0.5"), run_up_from_kmh=300.0)
    by_wind = _run(const, wind=Wind(headwind_mps=10.0 / 3.6))
    by_speed = _run(replace(const, profile=parse_scenario("const:250:0.5")))
    assert np.allclose(by_wind.floor_height_m, by_speed.floor_height_m, atol=1e-9)


def test_thin_air_lowers_the_downforce_so_the_car_rides_higher():
    sea, high = _run(), _run(atmosphere=Atmosphere(altitude_m=2285.0))
    assert np.median(high.floor_height_m[:5000]) > np.median(sea.floor_height_m[:5000])


def test_before_a_kerb_the_run_is_the_flat_tracks_and_on_it_the_tyre_is_loaded():
    flat = _run()
    kerbed = _run(kerbs=(parse_kerb("sausage40@0.5"),))
    t_kerb = BASE.pre_roll_s + 0.5
    k = round(t_kerb / BASE.dt_s)
    assert np.array_equal(kerbed.floor_height_m[:k], flat.floor_height_m[:k])
    on = slice(k, k + 200)  # 0.4 m at about 80 m/s: 50 samples, then the car's response
    extra = kerbed.tyre_force_n[on] - flat.tyre_force_n[on]
    # the tyre spring over the kerb's 40 mm at most, less what the unsprung mass rises
    assert 1000.0 < extra.max() <= BASE.plant.car.k_t * 0.040
    assert not np.array_equal(kerbed.floor_height_m[on], flat.floor_height_m[on])


# -- the command line ------------------------------------------------------------------------
def test_sim_takes_wind_air_and_kerbs_and_reports_them(capsys):
    from hil.cli import main

    code = main(["sim", "--scenario", "const:190:0.4", "--hold", "0.3", "--wind", "10",
                 "--gust", "5:30@0.1", "--altitude", "2285", "--temperature", "20",
                 "--kerb", "sausage40@0.2", "--kerb", "flat25@20m", "--json"])
    assert code == 0
    rep = json.loads(capsys.readouterr().out)
    env = rep["environment"]
    assert env["kerbs"] == ["sausage40@0.2", "flat25@20m"]
    assert "+10 m/s headwind" in env["wind"] and "1-cosine gust +5 m/s over 30 m" in env["wind"]
    assert env["air_density_kg_m3"] == pytest.approx(0.912, abs=1e-3)
    assert rep["start_speed_kmh"] == pytest.approx(190.0 + 36.0)  # the airspeed


@pytest.mark.parametrize(("argv", "says"), [
    (["--gust", "8:60"], "AMPLITUDE_MPS:LENGTH_M@T_S"),
    (["--kerb", "kerb99@1"], "unknown kerb profile"),
    (["--kerb", "flat25"], "PROFILE@SECONDS"),
])
def test_a_malformed_option_is_a_usage_error_naming_what_was_expected(argv, says, capsys):
    from hil.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["sim", "--scenario", "const:250:0.2", *argv])
    assert exc.value.code == 2 and says in capsys.readouterr().err


@pytest.mark.parametrize(("argv", "says"), [
    (["--altitude", "9000"], "altitude must be within -500..5000 m, got 9000.0"),
    (["--wind", "50"], "wind must be within +-40 m/s, got 50.0"),
    (["--temperature", "-80"], "temperature must be within -30..60 degC"),
    (["--kerb", "flat25@99"], "kerb flat25@99: past the trace's end"),
])
def test_a_value_out_of_range_is_refused_with_exit_2(argv, says, capsys):
    from hil.cli import main

    assert main(["sim", "--scenario", "const:250:0.2", "--hold", "0.1", *argv]) == 2
    err = capsys.readouterr().err
    assert says in err and "Traceback" not in err


def test_the_c_firmware_in_the_loop_answers_as_the_model_with_wind_air_and_a_kerb():
    from firmware_model.calibration import shipped_calibration
    from hil.loop.simulation import ControllerKind

    env = Environment(wind=Wind(gust=parse_gust("6:50@0.1")),
                      atmosphere=Atmosphere(altitude_m=1500.0, temperature_c=35.0),
                      kerbs=(parse_kerb("flat25@0.2"),))
    runs = [simulate(replace(BASE, environment=env, controller=kind),
                     calibration=shipped_calibration())
            for kind in (ControllerKind.FIXED, ControllerKind.C)]
    assert np.array_equal(runs[0].commands, runs[1].commands)
    assert np.array_equal(runs[0].tyre_force_n, runs[1].tyre_force_n)
    assert np.any(runs[0].commands != 0)


def test_a_plot_title_names_what_differs_from_the_studys_air():
    assert Environment().label() == ""
    env = Environment(wind=Wind(headwind_mps=5.0), atmosphere=Atmosphere(altitude_m=2285.0),
                      kerbs=(parse_kerb("sausage40@0.2"),))
    assert env.label() == "+5 m/s headwind; 2285 m, 0.2 degC (ISA); kerbs sausage40@0.2"

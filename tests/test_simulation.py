import json
import os
import subprocess
import sys

import numpy as np
import pytest

from hil.errors import SimulationError
from hil.loop.simulation import SimConfig, simulate
from plant_sim.scenarios import parse_scenario
from plant_sim.sensors import SensorSuite

PURE = """
import json, sys
from hil.loop.simulation import SimConfig, simulate
from plant_sim.scenarios import parse_scenario
out = {}
for name, closed in (("ramp:200:320:1", True), ("const:300", False)):
    r = simulate(SimConfig(profile=parse_scenario(name), closed_loop=closed, duration_s=0.6,
                           hold_s=0.1, seed=3))
    out[name] = {"z": r.floor_height_m.tolist(), "f": r.force_n.tolist(),
                 "acc": r.acc_counts.tolist(), "pot": r.pot_counts.tolist(),
                 "stalled": r.stalled.tolist()}
json.dump(out, sys.stdout)
"""


def test_compiled_and_pure_python_paths_agree():
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    pure = json.loads(subprocess.run([sys.executable, "-c", PURE], env=env, check=True,
                                     capture_output=True, text=True).stdout)
    for name, closed in (("ramp:200:320:1", True), ("const:300", False)):
        r = simulate(SimConfig(profile=parse_scenario(name), closed_loop=closed, duration_s=0.6,
                               hold_s=0.1, seed=3))
        p = pure[name]
        np.testing.assert_array_equal(r.acc_counts, p["acc"])
        np.testing.assert_array_equal(r.pot_counts, p["pot"])
        np.testing.assert_array_equal(r.stalled, p["stalled"])
        np.testing.assert_allclose(r.floor_height_m, p["z"], rtol=0, atol=1e-12)
        np.testing.assert_allclose(r.force_n, p["f"], rtol=1e-9, atol=1e-6)
    assert any(pure["const:300"]["stalled"])  # the stall branch was exercised


def test_runs_are_deterministic_per_seed():
    cfg = SimConfig(profile=parse_scenario("const:250"), duration_s=0.5, hold_s=0.0, seed=5)
    a, b = simulate(cfg), simulate(cfg)
    np.testing.assert_array_equal(a.force_n, b.force_n)
    c = simulate(SimConfig(profile=parse_scenario("const:250"), duration_s=0.5, hold_s=0.0,
                           seed=6))
    assert not np.array_equal(a.acc_counts, c.acc_counts)


def test_open_loop_hold_stays_at_its_equilibrium():
    r = simulate(SimConfig(profile=parse_scenario("const:200"), closed_loop=False,
                           duration_s=0.5, hold_s=1.0))
    assert np.ptp(r.floor_height_m) < 1e-9
    assert np.all(r.force_n == 0.0)


@pytest.mark.parametrize("delay", [0, 1])
@pytest.mark.parametrize("raise_m", [0.0, 0.004])
def test_closed_loop_settles_on_the_reference(delay, raise_m):
    r = simulate(SimConfig(profile=parse_scenario("const:250"), duration_s=3.0,
                           delay_samples=delay, ref_raise_m=raise_m,
                           sensors=SensorSuite(noise_scale=0.0)))
    last = r.t_s > r.t_s[-1] - 0.5
    assert np.abs(r.floor_height_m[last] - (0.023 + raise_m)).max() < 1e-5  # one pot LSB


def test_closed_loop_suppresses_porpoising_that_the_open_loop_shows():
    prof = parse_scenario("ramp:250:330:2")
    ol = simulate(SimConfig(profile=prof, closed_loop=False, duration_s=6.0))
    cl = simulate(SimConfig(profile=prof, duration_s=6.0))
    assert ol.metrics.porpoising_frequency_hz is not None and ol.metrics.accel_amplitude_g > 0.6
    assert not cl.metrics.stalled and cl.metrics.accel_amplitude_g < 0.6
    assert abs(cl.metrics.final_floor_height_m - 0.023) < 1e-4


def test_closed_loop_cannot_recover_a_floor_that_starts_stalled():
    # Finding (README): started at 310 km/h from the 288 km/h equilibrium (no run-up), the
    # floor stalls in the first milliseconds; the LQI then regulates the mean height to
    # z_max, below z_recovery, so the hysteresis flag never clears and a limit cycle remains.
    r = simulate(SimConfig(profile=parse_scenario("const:310"), duration_s=2.0,
                           run_up_from_kmh=400.0))
    assert r.config.run_up_s == 0.0
    assert r.metrics.stalled
    after = r.t_s > 3.0
    assert r.stalled[after].all()
    assert r.floor_height_m[after].max() < 0.033
    # with the default run-up from 200 km/h the same trace never stalls
    ok = simulate(SimConfig(profile=parse_scenario("const:310"), duration_s=2.0))
    assert ok.config.run_up_s == pytest.approx((310 - 200) / 3.6 / 5.0)
    assert not ok.metrics.stalled and not ok.stalled.any()


@pytest.mark.parametrize("kmh", [199.0, 200.0, 201.0, 330.0])
def test_run_up_is_smooth_and_only_above_its_threshold(kmh):
    from hil.loop.simulation import speed_samples

    cfg = SimConfig(profile=parse_scenario(f"const:{kmh:g}"), duration_s=1.0)
    v = speed_samples(cfg)
    assert v[-1] == pytest.approx(kmh / 3.6)
    if kmh <= 200.0:
        assert cfg.run_up_s == 0.0 and np.ptp(v) < 1e-12
        return
    assert v[0] == pytest.approx(200 / 3.6)
    accel = np.diff(v) / 0.5e-4
    assert accel.min() >= -1e-9
    assert accel.max() <= np.pi / 2 * 5.0 * 1.001  # half-cosine peak of a 5 m/s^2 mean


def test_aggressive_height_weight_lifts_the_tyre_as_the_study_reports():
    from firmware_model.design import DesignInputs, LqiTuning

    r = simulate(SimConfig(profile=parse_scenario("max-accel"), duration_s=1.0,
                           design_inputs=DesignInputs(lqi=LqiTuning(eps1_max_m=1.3e-5))))
    assert r.metrics.tyre_lift_off
    assert r.metrics.tyre_lift_off_time_s is not None and r.metrics.tyre_lift_off_time_s < 3.0


def test_open_loop_ground_impacts_keep_the_floor_above_the_tarmac():
    r = simulate(SimConfig(profile=parse_scenario("const:350"), closed_loop=False,
                           duration_s=3.0))
    assert r.ground_impacts > 0
    assert r.ground_impacts == r.metrics.ground_impacts
    assert r.floor_height_m.min() >= 0.0


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [({"duration_s": 0.0}, "duration"), ({"duration_s": -1.0}, "duration"),
     ({"duration_s": float("nan")}, "duration"), ({"hold_s": -0.1}, "hold"),
     ({"delay_samples": 2}, "delay_samples"), ({"duration_s": 4000.0}, "at most")],
)
def test_invalid_configs_are_rejected(kwargs, match):
    with pytest.raises(SimulationError, match=match):
        SimConfig(profile=parse_scenario("const:100"), **kwargs)


def test_a_fixed_point_run_on_a_given_calibration_needs_no_float_realisation(monkeypatch):
    import numba

    import hil.loop.simulation as sim
    from firmware_model.calibration import shipped_calibration
    from firmware_model.design import design
    from firmware_model.discretise import idle_controller
    from hil.loop.simulation import ControllerKind

    cfg = SimConfig(profile=parse_scenario("const:250"), hold_s=0.0, duration_s=0.05,
                    controller=ControllerKind.FIXED)
    cal = shipped_calibration()
    before = simulate(cfg, calibration=cal)

    def no_realise(*_, **__):
        raise AssertionError("realise() called")

    monkeypatch.setattr(sim, "realise", no_realise)
    after = simulate(cfg, calibration=cal)
    np.testing.assert_array_equal(before.commands, after.commands)
    monkeypatch.undo()
    # the same numba types as realise()'s tables: the compiled loop is not specialised again
    ref = sim.realise(design(cfg.design_inputs), sensors=cfg.sensors, actuator=cfg.actuator)
    assert numba.typeof(idle_controller()) == numba.typeof(ref)


def test_firmware_runs_report_the_firmwares_own_counters():
    # a 2 kN actuator limit on max-accel: the command saturates, the stores never do;
    # the C firmware counts exactly what the model counts
    from firmware_model.discretise import ActuatorSpec
    from hil.loop.simulation import ControllerKind

    results = {}
    for kind in (ControllerKind.FIXED, ControllerKind.C, ControllerKind.FLOAT):
        cfg = SimConfig(profile=parse_scenario("max-accel"), controller=kind, duration_s=4.0,
                        actuator=ActuatorSpec(force_limit_n=2000.0))
        results[kind] = simulate(cfg)
    fixed = results[ControllerKind.FIXED].firmware_diagnostics
    assert fixed is not None and fixed["output_saturations"] > 0
    assert fixed["store_saturations"] == 0
    at_limit = int(np.sum(np.abs(results[ControllerKind.FIXED].commands) >= 2000))
    # counted when the computed command went past the limit; one landing on it is not
    assert 0.95 * at_limit <= fixed["output_saturations"] <= at_limit
    assert results[ControllerKind.C].firmware_diagnostics == fixed
    assert results[ControllerKind.FLOAT].firmware_diagnostics is None

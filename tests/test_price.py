"""``porpoise price``: each row is the controller it names, the failed laser fails when and
only when it says, a raise is the raise, and the table is computed from the records."""

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from firmware_model.tuning import LaserTuning, SensorSet
from hil.campaign.runner import CampaignError, CampaignSpec, sample_spec
from hil.campaign.summary import wilson_interval
from hil.campaign.worker import (
    SampleSpec,
    _context,
    calibration_hash,
    raised_calibration,
    sample_config,
)
from hil.loop.laser_loop import NOT_DELIVERED
from hil.loop.simulation import ControllerKind, SimConfig, simulate
from hil.study.price import (
    HEAD,
    HOLD_S,
    LASER_FAIL_AT_S,
    ROWS,
    SCENARIOS,
    PriceRow,
    given_up_at_rest,
    markdown,
    price,
    row_figures,
    row_spec,
)
from plant_sim.errors import ParameterError
from plant_sim.laser import LaserSpec, LaserStatus
from plant_sim.laser_plan import laser_plan
from plant_sim.sensors import PotentiometerSpec

POT_LSB_M = PotentiometerSpec().lsb_m
"""One count of the height sensor: the finest height the loop can be asked to hold."""
DT = 1e-4


def _settled(**kw):
    """Mean floor height [m] over the last 0.5 s of a nominal car held at 250 km/h."""
    spec = SampleSpec(index=0, factors=(), scenario="const:250", noise_seed=3, duration_s=3.0,
                      hold_s=1.5, **kw)
    cfg, cal = sample_config(spec)
    r = simulate(cfg, controller=_context()[0], calibration=cal)
    return float(r.floor_height_m[-5000:].mean()), cfg, r


def test_every_row_runs_the_controller_it_names():
    assert [r.name for r in ROWS] == [
        "study design", "study design, +2 mm", "study design, +4 mm", "study design, +6 mm",
        "laser design", f"laser design, laser failed at {LASER_FAIL_AT_S:g} s"]
    for row in ROWS:
        spec = row_spec(row)
        assert spec.scenarios == SCENARIOS and spec.hold_s == HOLD_S
        for i in range(len(SCENARIOS)):
            cfg, cal = sample_config(sample_spec(spec, i))
            assert cfg.ref_raise_m == row.ref_raise_m
            assert cfg.sensor_set is row.sensors
            assert cfg.laser.fail_at_s == row.laser_fail_at_s
            assert cfg.profile.name == SCENARIOS[i]
            if row.laser:
                assert cfg.controller is ControllerKind.FIXED and cal is None
            else:
                assert cfg.controller is ControllerKind.FIXED
                assert cal is raised_calibration(row.ref_raise_m)


def test_the_study_hold_is_simconfigs_default():
    from hil.loop.simulation import SimConfig
    from plant_sim.scenarios import parse_scenario

    assert SimConfig(profile=parse_scenario("const:200")).hold_s == HOLD_S


def test_a_raise_runs_a_calibration_built_for_it_and_the_campaign_checks_its_hash():
    from firmware_model.calibration import calibrate, shipped_calibration
    from firmware_model.discretise import ActuatorSpec
    from plant_sim.sensors import SensorSuite

    assert raised_calibration(0.0) is _context()[1] == shipped_calibration()
    raised = raised_calibration(0.004)
    assert raised.content_hash != shipped_calibration().content_hash
    assert raised == calibrate(_context()[0], sensors=SensorSuite(), actuator=ActuatorSpec(),
                               ref_raise_m=0.004)
    spec = CampaignSpec(vary={}, ref_raise_m=0.004)
    assert spec.calibration_hash == calibration_hash(ref_raise_m=0.004) == raised.content_hash
    laser = CampaignSpec(vary={}, ref_raise_m=0.004, sensors=SensorSet.ACC_POT_LASER.value)
    # the laser firmware builds its own calibration: the spec keeps the shipped one's hash
    assert laser.calibration_hash == shipped_calibration().content_hash
    wrong = replace(sample_spec(spec, 0), calibration_hash=shipped_calibration().content_hash)
    with pytest.raises(Exception, match="expects calibration"):
        sample_config(wrong)


def test_a_raise_of_4_mm_holds_the_floor_4_mm_higher():
    """Same car, same noise: the regulated heights differ by the raise, to within one count
    of the height sensor."""
    base, _, _ = _settled()
    raised, cfg, _ = _settled(ref_raise_m=0.004)
    assert cfg.ref_raise_m == 0.004
    assert abs(raised - base - 0.004) <= POT_LSB_M
    assert abs(base - _context()[0].params.aero.z_max_m) <= POT_LSB_M


def test_the_failed_laser_is_failed_after_its_time_and_only_after():
    z_laser, _, ok = _settled(sensors="acc,pot,laser")
    z_failed, cfg, failed = _settled(sensors="acc,pot,laser", laser_fail_at_s=0.5)
    k_fail = round((cfg.pre_roll_s + 0.5) / DT)
    latency = cfg.laser.latency_samples
    log = failed.laser_log
    delivered = np.flatnonzero(log[:, 1] != NOT_DELIVERED)
    before = delivered[delivered < k_fail + latency]
    after = delivered[delivered >= k_fail + latency]
    assert after.size > 0 and before.size > 0
    assert np.all(log[after, 1] == LaserStatus.DROPOUT) and np.all(log[after, 0] == 0)
    # before the failure: the readings of the same laser that never fails
    assert np.array_equal(log[:k_fail + latency], ok.laser_log[:k_fail + latency])
    assert np.any(log[before, 1] == LaserStatus.VALID)
    # degraded: the two-sensor estimate with the degraded raise, on a nominal car exact
    tuning = LaserTuning()
    assert abs(z_laser - _context()[0].params.aero.z_max_m - tuning.ref_raise_m) <= POT_LSB_M
    assert abs(z_failed - z_laser - tuning.degraded_raise_m) <= POT_LSB_M


@pytest.mark.parametrize("fail_at", [0.0, 0.3, 0.30004, 0.99])
def test_the_plan_fails_from_the_sample_nearest_the_time(fail_at):
    n, start = 20_000, 1.0
    spec = LaserSpec(fail_at_s=fail_at)
    plan = laser_plan(spec, n_samples=n, dt_s=DT, seed=5, trace_start_s=start)
    clean = laser_plan(LaserSpec(), n_samples=n, dt_s=DT, seed=5)
    k = round((start + fail_at) / DT)
    assert not plan.failed[:k].any() and plan.failed[k:].all()
    assert np.array_equal(plan.dropped[:k], clean.dropped[:k]) and plan.dropped[k:].all()
    assert np.array_equal(plan.unit_noise, clean.unit_noise)


def test_a_failure_outside_the_run_or_negative_is_refused():
    with pytest.raises(ParameterError, match="fail_at_s"):
        laser_plan(LaserSpec(fail_at_s=1.0), n_samples=100, dt_s=DT, seed=0)
    laser_plan(LaserSpec(fail_at_s=99 * DT), n_samples=100, dt_s=DT, seed=0)  # last sample
    for bad in (-1e-9, math.nan, math.inf, True):
        with pytest.raises(ParameterError, match="fail_at_s"):
            LaserSpec(fail_at_s=bad)


@pytest.mark.parametrize(("raise_m", "ok"), [(0.0, True), (0.02, True), (-1e-9, False),
                                             (0.02 + 1e-9, False), (math.nan, False)])
def test_the_campaign_raise_boundaries(raise_m, ok):
    if ok:
        assert CampaignSpec(vary={}, ref_raise_m=raise_m).ref_raise_m == raise_m
    else:
        with pytest.raises(CampaignError, match="reference raise"):
            CampaignSpec(vary={}, ref_raise_m=raise_m)


def test_a_laser_failure_needs_the_laser_and_a_time_within_every_trace(tmp_path):
    from hil.campaign.runner import run_campaign

    with pytest.raises(CampaignError, match="needs the laser"):
        CampaignSpec(vary={}, laser_fail_at_s=1.0)
    with pytest.raises(CampaignError, match=">= 0 s"):
        CampaignSpec(vary={}, sensors="acc,pot,laser", laser_fail_at_s=-0.1)
    spec = CampaignSpec(vary={}, sensors="acc,pot,laser", laser_fail_at_s=2.2,
                        scenarios=("ramp:220:320:2.2",))
    with pytest.raises(CampaignError, match=r"within the 2\.2 s trace"):
        run_campaign(spec, samples=1, out=tmp_path, workers=1)


def test_the_new_options_stay_out_of_campaign_json_at_their_defaults():
    """A folder written before them resumes: its spec file has the same keys."""
    d = CampaignSpec(vary={"k_s": 10.0}).as_dict()
    assert "ref_raise_m" not in d and "laser_fail_at_s" not in d
    d = CampaignSpec(vary={}, sensors="acc,pot,laser", laser_fail_at_s=1.0,
                     ref_raise_m=0.002).as_dict()
    assert d["laser_fail_at_s"] == 1.0 and d["ref_raise_m"] == 0.002


def _rec(i, *, stalled, margin, peak, rms, cl, given, error=None):
    return {"index": i, "scenario": "s", "stalled": stalled, "margin_to_stall_m": margin,
            "accel_amplitude_g": peak, "accel_rms_g": rms, "floor_cl_mean": cl,
            "floor_cl_given_up": given, "error": error}


def test_a_row_from_hand_made_records():
    recs = [_rec(0, stalled=True, margin=-0.007, peak=2.0, rms=0.5, cl=1.2, given=0.3),
            _rec(1, stalled=False, margin=0.002, peak=0.02, rms=0.003, cl=1.9, given=0.0),
            _rec(2, stalled=False, margin=0.001, peak=0.04, rms=0.004, cl=1.8, given=0.06),
            {"index": 3, "error": "ValueError: x"}]
    row = PriceRow("laser design, laser failed at 1 s", SensorSet.ACC_POT_LASER,
                   laser_fail_at_s=1.0)
    f = row_figures(row, recs)
    assert (f["samples"], f["ran"], f["stalled"]) == (4, 3, 1)
    assert f["stall_probability"] == pytest.approx(1 / 3)
    assert f["stall_ci95"] == list(wilson_interval(1, 3))
    assert f["worst_margin_mm"] == pytest.approx(-7.0)
    assert (f["peak_accel_g_p50"], f["peak_accel_g_max"]) == (0.04, 2.0)
    assert f["rms_accel_g_mean"] == pytest.approx(0.507 / 3)
    assert f["floor_cl_mean"] == pytest.approx(4.9 / 3)
    assert f["cl_given_up_pct"] == pytest.approx(12.0)
    assert f["reference_mm"] == pytest.approx(2.0)
    assert f["reference_after_failure_mm"] == pytest.approx(6.0)
    assert f["cl_given_up_at_rest_pct"] == pytest.approx(given_up_at_rest(0.006) * 100)
    lines = markdown({"rows": [f]}).splitlines()
    assert len(lines) == 3 and lines[0].count("|") == len(HEAD) + 1
    assert "| 2, then 6 | 33.3 % (" in lines[2] and "| -7.00 |" in lines[2]


def test_cl_given_up_at_rest_is_the_floor_model_at_the_raised_height():
    from plant_sim.params import AeroParams

    a = AeroParams()
    z = a.z_max_m + 0.004
    cl = z * a.cl_max / a.z_max_m * math.exp((a.z_max_m - z) / a.z_max_m)
    assert given_up_at_rest(0.0) == 0.0
    assert given_up_at_rest(0.004) == pytest.approx(1 - cl / a.cl_max)


def test_price_runs_the_rows_as_campaigns_and_resumes(tmp_path):
    rows = (ROWS[2], ROWS[5])
    first = price(samples=1, out=tmp_path, workers=1, rows=rows)
    assert [r["row"] for r in first["rows"]] == [r.name for r in rows]
    assert all(r["ran"] == 1 for r in first["rows"])
    again = price(samples=1, out=tmp_path, workers=1, rows=rows)  # resumed: nothing to run
    assert again["rows"] == first["rows"]
    spec = json.loads((tmp_path / rows[1].slug / "campaign.json").read_text())
    assert spec["laser_fail_at_s"] == LASER_FAIL_AT_S and spec["sensors"] == "acc,pot,laser"
    assert json.loads((tmp_path / rows[0].slug / "campaign.json").read_text())[
        "ref_raise_m"] == 0.004


@pytest.mark.parametrize("samples", ["0", "-1"])
def test_cli_rejects_a_bad_sample_count(capsys, samples):
    from hil.cli import main

    assert main(["price", "--samples", samples, "--out", "/nonexistent/x"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"got {samples}" in err[0]


def test_the_simconfig_of_a_failed_laser_refuses_a_time_after_the_trace():
    from plant_sim.scenarios import parse_scenario

    cfg = SimConfig(profile=parse_scenario("const:200"), duration_s=0.2, hold_s=0.1,
                    sensor_set=SensorSet.ACC_POT_LASER, laser=LaserSpec(fail_at_s=0.5))
    with pytest.raises(ParameterError, match="fail_at_s within the trace"):
        simulate(cfg)

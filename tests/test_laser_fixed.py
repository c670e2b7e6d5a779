"""The laser firmware in integers: its proof, its agreement with the float reference, and no
intermediate leaving its word."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from firmware_model.design import design
from firmware_model.laser_fixed import fixed_coefficient
from firmware_model.laser_proof import prove_laser
from firmware_model.ranges import RangeError
from firmware_model.tuning import SensorSet
from hil.campaign.worker import perturbed_plant
from hil.checks.laser_fixed_float import comparison_config, laser_reference, laser_row
from hil.loop.simulation import ControllerKind, SimConfig, simulate
from plant_sim.scenarios import parse_scenario
from tests.laser_tables import laser_tables
from tests.pure_run import assert_pure_file_passes

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("value", [1e-12, 0.3, 1.0, 12.2, 2.0**29 + 0.4, -7.5e5])
def test_a_coefficient_keeps_its_value_below_the_bound(value):
    q, sh = fixed_coefficient(value)
    assert abs(q) < 2**30 and 0 <= sh <= 62
    assert abs(q * 2.0**-sh - value) <= 0.5 * 2.0**-sh


def test_a_coefficient_too_large_is_refused():
    with pytest.raises(RangeError, match="laser coefficient"):
        fixed_coefficient(2.0**31)


def test_the_shipped_laser_tables_are_proven():
    dc, cal, lc, lk = laser_tables()
    proof = prove_laser(lk, lc, cal, dc, period_samples=10, force_lsb_n=1.0)
    assert proof["ok"], proof["holds"]


def test_the_proof_fails_when_a_refusal_bound_no_longer_holds_the_states():
    """The same tables with readings accepted up to 50 cm off: the corrections could drive
    the states out of their words, and the proof says so."""
    dc, cal, lc, lk = laser_tables()
    wide = lk._replace(disagree=round(0.5 / lc.lsb_m * 2**12))
    proof = prove_laser(wide, lc, cal, dc, period_samples=10, force_lsb_n=1.0)
    assert not proof["ok"] and not proof["holds"]["state"]


@pytest.mark.parametrize("change, holds", [
    ({"rate_base": 2**29}, "rate_int32"), ({"rate_per": 2**29}, "rate_int32"),
    ({"rate_per": -1}, "rate_int32"), ({"stuck": 1}, "stuck_uint32")])
def test_the_proof_fails_when_the_screen_s_constants_leave_their_words(change, holds):
    """The rate bound ``rate_base + rate_per (age + 1)`` stays below ``2^62`` only with both
    constants below ``2^29``; a stuck run of one reading is no run."""
    dc, cal, lc, lk = laser_tables()
    assert prove_laser(lk, lc, cal, dc, period_samples=10, force_lsb_n=1.0)["holds"][holds]
    proof = prove_laser(lk._replace(**change), lc, cal, dc, period_samples=10,
                        force_lsb_n=1.0)
    assert not proof["ok"] and not proof["holds"][holds]


@pytest.mark.parametrize("scenario, accel, factors", [
    ("ramp:220:320:2.2", 1.0, {}), ("max-accel", 2.0, {"k_s": 1.1, "k_t": 0.9})])
def test_the_firmware_follows_its_float_reference(scenario, accel, factors):
    """Within the computed bound (hil/checks/laser_fixed_float.py: the rounding's bound
    through the periodic error system of the run's plant, plus the coefficients' measured
    deviation), the laser's random dropouts off (the bound's pattern, every reading used)."""
    base = comparison_config("const:250", noise=1.0, duration_s=None)
    config = dataclasses.replace(base, profile=parse_scenario(scenario, accel_scale=accel),
                                 hold_s=0.6, plant=perturbed_plant(factors))
    row = laser_row(scenario, config, laser_reference(design(), config))
    assert row["covered"]
    assert row["rounding"]["height_deviation_m"] <= row["rounding"]["height_bound_m"]
    assert row["rounding"]["force_deviation_n"] <= row["rounding"]["force_bound_n"]
    assert row["max_deviation_m"] <= row["height_bound_m"]
    assert row["max_force_deviation_n"] <= row["force_bound_n"]
    assert row["fixed_diagnostics"] == {"store_saturations": 0, "input_clamps": 0,
                                        "output_saturations": 0}


def test_the_laser_firmware_refuses_a_calibration_made_for_another_design():
    from firmware_model.calibration import shipped_calibration

    config = SimConfig(profile=parse_scenario("const:250:1"), controller=ControllerKind.FIXED,
                       sensor_set=SensorSet.ACC_POT_LASER)
    with pytest.raises(Exception, match="calibration it builds"):
        simulate(config, calibration=shipped_calibration())


def test_no_overflow_on_python_ints_for_any_input_sequence():
    assert_pure_file_passes("tests/pure/test_laser_on_python_ints.py")


def test_the_c_port_is_allowed_and_a_schedule_still_refused():
    base = SimConfig(profile=parse_scenario("const:250:1"))
    config = dataclasses.replace(base, controller=ControllerKind.C,
                                 sensor_set=SensorSet.ACC_POT_LASER)
    assert config.controller is ControllerKind.C  # tests/test_c_laser_loop.py runs it
    with pytest.raises(Exception, match="laser design runs unscheduled"):
        dataclasses.replace(config, schedule_kmh=(150.0, 250.0))

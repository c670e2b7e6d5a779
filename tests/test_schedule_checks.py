"""The checks of a schedule in fixed point (firmware_model/schedule_checks.py,
``porpoise check --schedule``): frozen and varying speed on the quantised tables, and the
overflow proof on the footing of the unscheduled one."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
from schedules import GRID_KMH, study_schedule, varied_schedule

from firmware_model.calibration import shipped_calibration
from firmware_model.checks import overflow_check
from firmware_model.schedule import design_schedule, frozen_speed_sweep
from firmware_model.schedule_cal import ScheduledCalibration
from firmware_model.schedule_checks import (
    quantised_sweep,
    schedule_check,
    schedule_overflow_check,
)
from hil.cli import main

CAL = shipped_calibration()


@pytest.fixture(scope="module")
def schedule():
    return design_schedule(GRID_KMH)


def test_the_study_s_schedule_passes_every_check(schedule):
    rep = schedule_check(schedule, study_schedule(), points_per_interval=4)
    assert rep["passed"] and rep["overflow"]["proved"]
    f = rep["frozen_speed"]
    assert f["stable"] and f["stable_while_varying"] and len(f["speeds_kmh"]) == 9
    assert f["switching_bound"] >= f["worst_spectral_radius"]


def test_the_quantised_loops_are_the_float_ones_within_the_quantisation(schedule):
    q = quantised_sweep(schedule, study_schedule(), points_per_interval=4)
    f = frozen_speed_sweep(schedule, points_per_interval=4)
    assert q.speeds_kmh == f.speeds_kmh
    assert np.allclose(q.spectral_radii, f.spectral_radii, atol=1e-6)


def test_a_grid_point_s_quantised_table_is_that_point_s_calibration():
    sched = study_schedule()
    for v, p in zip(sched.speeds, sched.points, strict=True):
        assert sched.table_at(v) == replace(p, design=sched.points[0].design)


def test_one_table_everywhere_has_the_unscheduled_proof():
    """The same footing: a schedule of the shipped table at both ends gives the rows of
    overflow_check(shipped), plus the interpolation's step (0 here)."""
    rep = schedule_overflow_check(ScheduledCalibration(speeds=(1, 2), points=(CAL, CAL)))
    plain = overflow_check(CAL)
    assert rep["variables"][:-1] == plain["variables"] and rep["proved"] and plain["proved"]
    assert rep["variables"][-1]["bound"] == 0.0


def test_an_offset_beyond_the_headroom_fails_the_proof():
    pts = study_schedule().points
    big = replace(pts[2], u0=1 << 61)
    rep = schedule_overflow_check(ScheduledCalibration(speeds=(10000, 20000, 30000),
                                                       points=(pts[0], pts[1], big)))
    command = next(r for r in rep["variables"] if r["name"] == "command accumulator")
    assert command["headroom_bits"] == 0 and not rep["proved"]


def test_tables_whose_observer_dynamics_differ_are_not_proved_and_say_why():
    rep = schedule_overflow_check(varied_schedule())
    assert not rep["proved"] and "same observer dynamics" in rep["reason"]


def test_the_command_checks_a_schedule(capsys):
    assert main(["check", "--schedule", "150,300", "--json", "--no-sim"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["grid_counts"] == [15000, 30000] and rep["passed"] is True
    assert "arbitrary variation" in rep["varying_speed_assumes"]
    assert "fixed_vs_float" not in rep


def test_the_command_compares_the_scheduled_firmware_with_its_float_reference(capsys):
    """Both loops on the schedule: the floor within the 10 um goals, every run's deviations
    within the bounds computed from its quantisation (interpolation included); the shipped
    schedule passes."""
    code = main(["check", "--schedule", "100,200,300", "--json"])
    rep = json.loads(capsys.readouterr().out)
    f = rep["fixed_vs_float"]
    assert [r["scenario"] for r in f["scenarios"]] == ["max-accel", "barcelona-straight",
                                                       "baku-straight", "const:250, no noise"]
    assert f["checks"]["steady_state"] and f["checks"]["limit_cycle"]
    assert f["checks"]["store_saturations"]
    assert all(r["max_deviation_m"] < 1e-5 for r in f["scenarios"][:3])  # the noisy runs
    assert all(r["max_deviation_m"] <= r["height_bound_m"] and r["covered"]
               and r["max_force_deviation_n"] <= r["force_bound_n"] for r in f["scenarios"])
    for r in f["scenarios"]:  # each part within its own bound
        for part in ("rounding", "coefficients"):
            q = r[part]
            assert q["height_deviation_m"] <= q["height_bound_m"], (r["scenario"], part)
            assert q["force_deviation_n"] <= q["force_bound_n"], (r["scenario"], part)
    assert f["passed"] == all(f["checks"].values())
    assert rep["passed"] == (f["passed"] and rep["overflow"]["proved"])
    assert code == (0 if rep["passed"] else 1)
    assert code == 0


def test_the_command_refuses_a_bad_grid(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["check", "--schedule", "150"])
    assert exc.value.code == 2 and "at least two speeds" in capsys.readouterr().err

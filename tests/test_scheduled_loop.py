"""The scheduled firmware in the compiled loop (hil/loop/speed_feed.py, cosim_kernel.py): the
speed it holds, its tables re-interpolated when that changes, and nothing else changed."""

from __future__ import annotations

import numpy as np
import pytest
from schedules import GRID_KMH, study_schedule

from firmware_model.calibration import shipped_calibration
from firmware_model.controller import fw_init, fw_step
from firmware_model.schedule_cal import ScheduledCalibration, coefficients_at
from firmware_model.schedule_fill import FILL_SLICES
from hil.errors import SimulationError
from hil.loop.simulation import ControllerKind, SimConfig, scheduled_firmware, simulate
from hil.loop.speed_feed import held_speed_counts
from plant_sim.scenarios import parse_scenario

CAL = shipped_calibration()
RAMP = SimConfig(profile=parse_scenario("ramp:150:320:3"), hold_s=0.5, duration_s=3.0,
                 controller=ControllerKind.FIXED, schedule_kmh=GRID_KMH)


def test_the_held_speed_is_the_ground_speed_at_each_frame_rounded_and_held():
    ground = np.array([0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0]) / 3.6  # km/h as m/s
    held = held_speed_counts(ground + 0.004 / 3.6, period_samples=3)
    assert held.tolist() == [0, 0, 0, 300, 300, 300, 600]
    assert held_speed_counts(np.array([-1.0, 200.0]), period_samples=1).tolist() == [0, 65535]
    with pytest.raises(ValueError, match="at least one sample"):
        held_speed_counts(ground, period_samples=0)


def test_a_schedule_of_one_table_everywhere_runs_as_the_unscheduled_firmware():
    flat = ScheduledCalibration(speeds=(10000, 30000), points=(CAL, CAL))
    plain = simulate(SimConfig(**{**RAMP.__dict__, "schedule_kmh": ()}), calibration=CAL)
    sched = simulate(RAMP, schedule=flat)
    assert np.array_equal(sched.commands, plain.commands)
    assert np.array_equal(sched.floor_height_m, plain.floor_height_m)


def test_the_loop_steps_the_firmware_on_the_tables_at_the_speed_it_holds():
    """The run's own sensor counts through fw_step, tables interpolated in Python as the
    ECU's table fill passes the held speed on (a fill of FILL_SLICES samples started by the
    first sample that holds a speed the running table is not at, the switch after its last
    slice; written out here, not the model's function): the loop's commands, to the
    count."""
    sched = study_schedule()
    run = simulate(RAMP, schedule=sched)
    _, feed = scheduled_firmware(RAMP, sched)
    speeds = feed.speed[:run.commands.size]
    assert len(set(speeds.tolist())) > 100 and speeds[0] < 16000 < 29000 < speeds[-1]
    state, _ = fw_init(sched.points[0])
    k0, tables = sched.points[0].coefficients(), sched.tables()
    out = np.empty(run.commands.size)
    running = target = sched.speeds[0]
    done, k = 0, coefficients_at(tables, running, k0)
    for i in range(run.commands.size):
        out[i] = fw_step(state, int(run.acc_counts[i]), int(run.pot_counts[i]), k)
        if done == 0 and speeds[i] != running:
            target = int(speeds[i])
        if done or speeds[i] != running:
            done += 1
        if done == FILL_SLICES:
            running, done = target, 0
            k = coefficients_at(tables, running, k0)
    assert np.array_equal(out, run.commands)
    assert np.array_equal(feed.table_speed[FILL_SLICES:FILL_SLICES + 100],
                          speeds[:100])  # the held speed FILL_SLICES samples late


def test_the_scheduled_run_differs_from_the_unscheduled_one():
    plain = simulate(SimConfig(**{**RAMP.__dict__, "schedule_kmh": ()}))
    sched = simulate(RAMP, schedule=study_schedule())
    assert not np.array_equal(sched.commands, plain.commands)


def test_a_schedule_runs_with_the_ecu_s_start_only():
    from hil.loop.simulation import StartUp

    with pytest.raises(SimulationError, match="startup study"):
        SimConfig(profile=parse_scenario("const:250"), startup=StartUp.STUDY,
                  schedule_kmh=GRID_KMH)


def test_the_float_reference_follows_the_schedule_too_and_the_firmware_stays_near_it():
    from dataclasses import replace

    fl = simulate(replace(RAMP, controller=ControllerKind.FLOAT))
    plain = simulate(replace(RAMP, controller=ControllerKind.FLOAT, schedule_kmh=()))
    fixed = simulate(RAMP, schedule=study_schedule())
    assert np.abs(fl.floor_height_m - plain.floor_height_m).max() > 1e-4
    assert np.abs(fl.floor_height_m - fixed.floor_height_m).max() < 1e-5


def test_the_c_firmware_on_the_schedule_runs_as_the_model_to_the_sample():
    from dataclasses import replace

    sched = study_schedule()
    model = simulate(RAMP, schedule=sched)
    c = simulate(replace(RAMP, controller=ControllerKind.C), schedule=sched)
    assert np.array_equal(c.commands, model.commands)
    assert np.array_equal(c.floor_height_m, model.floor_height_m)
    assert c.firmware_diagnostics == model.firmware_diagnostics

"""The closed loop with the C laser firmware (hil/loop/c_loop.py, porpoise_ctrl_step_laser
in the compiled loop) equals the laser firmware model's loop bit for bit: every command,
every floor height, every laser reading delivered, the diagnostics."""

import numpy as np
import pytest

from firmware_model.tuning import SensorSet
from hil.campaign.worker import perturbed_plant
from hil.loop.simulation import ControllerKind, SimConfig, simulate
from plant_sim.laser import LaserSpec, LaserStatus
from plant_sim.scenarios import parse_scenario


def _pair(scenario, *, accel=1.0, factors=None, laser=None):
    return [simulate(SimConfig(
        profile=parse_scenario(scenario, accel_scale=accel), hold_s=0.6, controller=kind,
        sensor_set=SensorSet.ACC_POT_LASER, plant=perturbed_plant(factors or {}),
        laser=laser or LaserSpec())) for kind in (ControllerKind.FIXED, ControllerKind.C)]


@pytest.mark.parametrize("scenario, accel, factors", [
    ("ramp:220:320:2.2", 1.0, {}), ("max-accel", 2.0, {"k_s": 1.1, "k_t": 0.9})],
    ids=["ramp", "perturbed"])
def test_the_c_laser_loop_is_the_model_s_to_the_bit(scenario, accel, factors):
    model, c = _pair(scenario, accel=accel, factors=factors)
    assert np.array_equal(model.commands, c.commands)
    assert np.array_equal(model.floor_height_m, c.floor_height_m)  # equal, not close
    assert np.array_equal(model.laser_log, c.laser_log)
    assert model.firmware_diagnostics == c.firmware_diagnostics
    assert len(np.unique(c.commands)) > 100  # the controller acted
    assert np.sum(c.laser_log[:, 0] >= 0) > 100  # readings were delivered and taken


def test_a_laser_that_fails_mid_run_degrades_alike():
    model, c = _pair("ramp:220:320:2.2", laser=LaserSpec(fail_at_s=1.0))
    delivered = c.laser_log[c.laser_log[:, 0] >= 0]
    assert np.any(delivered[:, 1] != int(LaserStatus.VALID))  # the failure was delivered
    assert np.array_equal(model.commands, c.commands)
    assert np.array_equal(model.floor_height_m, c.floor_height_m)
    assert np.array_equal(model.laser_log, c.laser_log)

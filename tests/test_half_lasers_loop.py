"""The half car's lasers in its float closed loop (:mod:`hil.half.lasers`,
:mod:`firmware_model.half_laser_float`): the integrators on the lasers' readings hold a car
that is not the model's, one lost laser leaves the other axle on its own."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from firmware_model.half_design import design_half
from firmware_model.half_laser import single_laser_error
from firmware_model.half_loop import half_realise
from firmware_model.half_robust import perturbed_car
from firmware_model.tuning import LaserTuning
from hil.half.closed_loop import HalfClosedRun, run_half_closed_loop
from hil.half.lasers import LaserSetup
from plant_sim.half_params import HalfCarParams
from plant_sim.laser import LaserSpec, LaserStatus
from plant_sim.laser_plan import REAR_LASER_STREAM, laser_plan
from plant_sim.sensors import SensorSuite

TS = 1e-4
DES = design_half()
REAL = half_realise(DES, ts=TS)
V = DES.op.v_star_mps
QUIET = LaserSpec(noise_rms_m=0.0, texture_rms_m=0.0, dropout_rate_hz=0.0)
NO_STUCK = LaserTuning(stuck_readings=2**31)
"""A noise-free laser on a steady floor repeats its count, which the stuck detector calls
stuck (as in ``tests/test_laser_design.py``): these idealised runs turn it off."""
WRONG_CAR = perturbed_car(HalfCarParams(), {"k_s:front": 0.1, "k_t:front": -0.1,
                                            "k_s:rear": -0.1, "k_t:rear": 0.1})
"""Springs and tyres 10 % off the model's, in opposite senses at the two axles."""
HALF_COUNT = 0.5 * QUIET.lsb_m
"""The only error a noise-free laser's integral leaves: its reading's rounding."""


def _run(*, seconds: float, car: HalfCarParams | None = None,
         specs: tuple[LaserSpec, LaserSpec] | None = (QUIET, QUIET),
         tuning: LaserTuning = NO_STUCK, seed: int = 0) -> HalfClosedRun:
    n = round(seconds / TS)
    v = np.full(2 * n + 1, V)
    flat = np.zeros(2 * n + 1)
    lasers = None if specs is None else LaserSetup(specs=specs, ground_half_mps=v, tuning=tuning)
    return run_half_closed_loop(DES, REAL, airspeed_half=v, road_front_half=flat,
                                road_rear_half=flat, car=car,
                                sensors=SensorSuite(noise_scale=0.0), seed=seed, lasers=lasers)


def _held_error_m(run: HalfClosedRun, *, last: int = 5000, raise_m: float) -> np.ndarray:
    """(2,) the mean ride heights' error over the last ``last`` samples against the set
    points raised by ``raise_m``."""
    target = DES.set_points_at(V) + raise_m
    rides = np.column_stack([run.front_ride_m, run.rear_ride_m])[-last:]
    return rides.mean(axis=0) - target


def test_the_integrals_on_the_lasers_hold_a_wrong_car_at_its_set_points():
    """Noise-free, so the only error left is the readings' rounding; the four-sensor design
    misses the same car by more than a millimetre at one axle."""
    raise_m = NO_STUCK.ref_raise_m
    held = _held_error_m(_run(seconds=4.0, car=WRONG_CAR), raise_m=raise_m)
    assert np.all(np.abs(held) < HALF_COUNT + 1e-6), held
    alone = _held_error_m(_run(seconds=4.0, car=WRONG_CAR, specs=None), raise_m=0.0)
    assert np.max(np.abs(alone)) > 1e-3, alone


def test_a_run_with_the_lasers_starts_steady_and_trusted():
    """The lasers were measuring before the run (its first readings arrive from its first
    samples) and the rings hold the starting estimate: nothing degrades, and the floor
    moves only as the integral on a rounded reading moves it, until the count changes
    (within one count of the set point; without the readings before the run the lasers
    would degrade 3 ms in and the set points jump by ``degraded_raise``, 4 mm)."""
    run = _run(seconds=0.2)
    assert run.trusted.all()
    target = DES.set_points_at(V) + NO_STUCK.ref_raise_m
    rides = np.column_stack([run.front_ride_m, run.rear_ride_m])
    assert np.abs(rides - target).max() < QUIET.lsb_m + 1e-6
    delivered = run.lasers[:, [0, 2]] >= 0
    assert delivered[:10].any(axis=0).all()  # a reading within the first period, both axles
    assert delivered.sum(axis=0).tolist() == [run.lasers.shape[0] // 10] * 2


def test_one_lost_laser_leaves_the_other_axle_on_its_own():
    """The rear laser fails 0.5 s in: the rear axle degrades, its integrator moves to its
    estimate with the set point raised by ``degraded_raise`` (4 mm), and its floor rises and
    settles, by less than 4 mm on this car (the estimate is biased by its springs, as the
    four-sensor design's is: measured +1.2 mm); the front stays on its laser, held at its
    set point to its reading's rounding."""
    failed = dataclasses.replace(QUIET, fail_at_s=0.5)
    run = _run(seconds=4.0, car=WRONG_CAR, specs=(QUIET, failed))
    timeout = NO_STUCK.timeout_readings * QUIET.period_samples(TS)
    lost = round(0.5 / TS) + int(QUIET.latency_samples) + timeout + 1
    assert run.trusted[:, 0].all()
    assert run.trusted[: lost - timeout - 1, 1].all() and not run.trusted[lost:, 1].any()
    assert (run.lasers[lost:, 3][run.lasers[lost:, 3] >= 0] == int(LaserStatus.DROPOUT)).all()
    held = _held_error_m(run, raise_m=NO_STUCK.ref_raise_m)
    assert abs(held[0]) < HALF_COUNT + 1e-6, held
    assert 0.0 < held[1] < NO_STUCK.degraded_raise_m, held
    earlier = _held_error_m(dataclasses.replace(run, log=run.log[:-5000]),
                            raise_m=NO_STUCK.ref_raise_m)
    assert abs(earlier[1] - held[1]) < QUIET.lsb_m, (earlier, held)  # settled


def test_the_lasers_read_with_noise_drawn_apart():
    """The rear laser's plan draws from its own streams: the same seed, another noise."""
    front = laser_plan(LaserSpec(), n_samples=1000, dt_s=TS, seed=3)
    rear = laser_plan(LaserSpec(), n_samples=1000, dt_s=TS, seed=3, stream=REAR_LASER_STREAM)
    again = laser_plan(LaserSpec(), n_samples=1000, dt_s=TS, seed=3, stream=REAR_LASER_STREAM)
    assert not np.allclose(front.unit_noise, rear.unit_noise)
    np.testing.assert_array_equal(rear.unit_noise, again.unit_noise)


def test_the_lasers_with_their_noise_keep_the_floor_on_the_barcelona_straight(capsys):
    """The shipped sensors (``porpoise sim --model half`` left without ``--sensors``): the
    lasers' noise, texture and dropouts, a laser at each axle, no stall, both trusted
    nearly all the time."""
    from hil.cli import main

    assert main(["sim", "--model", "half", "--scenario", "barcelona-straight", "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["sensors"] == "acc,pot,laser" and rep["stall_onsets"] == 0
    assert min(rep["laser_trusted_share"]) > 0.95 and rep["saturated_samples"] == 0
    assert main(["sim", "--model", "half", "--scenario", "barcelona-straight", "--json",
                 "--sensors", "acc,pot"]) == 0
    alone = json.loads(capsys.readouterr().out)
    assert alone["sensors"] == "acc,pot" and alone["laser_trusted_share"] is None


@pytest.mark.parametrize("axle", [0, 1])
def test_either_laser_alone_still_corrects_the_estimate(axle):
    """A reading missing at one axle leaves the other's column of the pair's gain: the
    error over a period still contracts, slower than with both."""
    from hil.study.half_design_report import half_laser_report

    rep = half_laser_report(DES, phi=REAL.phi, ts=TS)["lifted_error_spectral_radius"]
    alone = rep["front_laser_alone" if axle == 0 else "rear_laser_alone"]
    assert rep["with_lasers"] <= alone < rep["without"] < 1
    gain_radius = float(np.max(np.abs(np.linalg.eigvals(single_laser_error(
        _gain(), phi=REAL.phi, ce=DES.model.Ce, axle=axle)))))
    assert gain_radius == pytest.approx(alone)


def _gain():
    from firmware_model.half_laser import design_half_laser

    laser = LaserSpec()
    return design_half_laser(DES, phi=REAL.phi, ts=TS, period_samples=laser.period_samples(TS),
                             latency_samples=int(laser.latency_samples),
                             sigma_m=laser.design_sigma_m, tuning=LaserTuning())


def test_porpoise_design_model_half_reports_its_lasers_unless_told_acc_pot(capsys):
    from hil.cli import main

    assert main(["design", "--model", "half", "--cars", "0", "--json",
                 "--sensors", "acc,pot"]) == 0
    assert json.loads(capsys.readouterr().out)["lasers"] is None
    assert main(["design", "--model", "half", "--cars", "0"]) == 0
    out = capsys.readouterr().out
    assert "the front laser alone" in out and "lasers: none" not in out

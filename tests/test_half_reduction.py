"""The half-car reduces to the study's quarter car: symmetric, pitch locked, downforce at the
centre of gravity (:meth:`HalfCarParams.quarter_equivalent`), its heave is the quarter car's.

Both integrate the same equations (four quarter cars side by side) with the same RK4 and the
same step, in different variables (the quarter car's spring length and wheel height, the
half-car's body and wheel heights). Each result is then within its own integration error
of the exact solution, so the two are within the sum of those errors, each estimated by
step doubling (RK4's global error at ``dt`` is about ``|x_dt - x_2dt| / (2^4 - 1)``), plus
the rounding both accumulate: at most one unit of roundoff of the largest height per step.
The accelerations' bound is the heights' times the stiffest mode's ``omega^2``.
"""

import numpy as np
import pytest

from hil.half.simulation import simulate_half
from hil.loop.simulation import SimConfig, simulate
from plant_sim.half_params import HalfCarParams
from plant_sim.half_run import Log
from plant_sim.params import PlantParams
from plant_sim.scenarios import parse_scenario

DT_S = 1e-4
RK4_ORDER = 4
EPS = np.finfo(float).eps


def _runs(scenario: str, dt: float):
    cfg = SimConfig(profile=parse_scenario(scenario), closed_loop=False, hold_s=0.5,
                    duration_s=3.0, dt_s=dt)
    return simulate(cfg), simulate_half(cfg, HalfCarParams.quarter_equivalent())


def _richardson(fine: np.ndarray, coarse: np.ndarray) -> float:
    return float(np.abs(fine[::2] - coarse).max()) / (2**RK4_ORDER - 1)


@pytest.mark.parametrize("scenario", ["ramp:200:280:2", "ramp:250:300:2"])
def test_the_half_cars_heave_is_the_quarter_cars(scenario):
    """Below the onset (attached flow) and across it (stall, recovery, porpoising)."""
    quarter, half = _runs(scenario, DT_S)
    quarter2, half2 = _runs(scenario, 2 * DT_S)
    z_q, z_h = quarter.floor_height_m, half.log[:, Log.FLOOR_HEIGHT]
    n = z_q.size
    rounding = n * EPS * float(np.abs(half.log[:, Log.HEAVE]).max())
    bound = (_richardson(z_q, quarter2.floor_height_m)
             + _richardson(z_h, half2.log[:, Log.FLOOR_HEIGHT]) + rounding)
    assert np.abs(z_q - z_h).max() <= bound
    car = PlantParams().car
    omega2 = max(car.k_s / car.sprung_mass_kg, (car.k_s + car.k_t) / car.unsprung_mass_kg)
    assert np.abs(quarter.sprung_accel_mps2 - half.log[:, Log.HEAVE_ACCEL]).max() <= omega2 * bound
    assert np.array_equal(quarter.stalled, half.log[:, Log.STALLED] > 0.5)
    assert quarter.ground_impacts == half.plank_impacts
    assert np.all(half.log[:, Log.PITCH] == 0.0)
    if scenario == "ramp:250:300:2":
        assert quarter.metrics.stall_onsets >= 3  # the comparison covers porpoising


def test_the_symmetric_car_with_its_pitch_free_does_not_pitch():
    """Free to pitch, the symmetric car with its downforce at the centre of gravity stays level
    (to rounding): nothing in it makes a moment."""
    import dataclasses

    car = dataclasses.replace(HalfCarParams.quarter_equivalent(), pitch_locked=False)
    cfg = SimConfig(profile=parse_scenario("ramp:250:300:2"), closed_loop=False, hold_s=0.5,
                    duration_s=3.0)
    r = simulate_half(cfg, car)
    assert r.metrics.porpoising
    assert np.abs(r.log[:, Log.PITCH]).max() <= r.t_s.size * EPS

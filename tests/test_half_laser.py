"""The half car's two ride-height lasers in its observer (:mod:`firmware_model.half_laser`)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from firmware_model.errors import DesignError
from firmware_model.half_design import design_half
from firmware_model.half_laser import (
    alone_height_std_m,
    design_half_laser,
    force_bias_m,
    half_lifted_error,
    half_sample_noise,
)
from firmware_model.half_loop import half_realise
from firmware_model.laser_design import lifted_noise
from firmware_model.tuning import LaserTuning
from plant_sim.laser import LaserSpec

TS = 1e-4
LASER = LaserSpec()
DES = design_half()
PHI = half_realise(DES, ts=TS).phi
CE = DES.model.Ce
N = LASER.period_samples(TS)


def _gain(*, latency: int = int(LASER.latency_samples), tuning: LaserTuning | None = None):
    return design_half_laser(DES, phi=PHI, ts=TS, period_samples=N, latency_samples=latency,
                             sigma_m=LASER.design_sigma_m, tuning=tuning or LaserTuning())


GAIN = _gain()


def _radius(m: np.ndarray) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(m))))


def test_the_gain_has_one_column_per_laser_and_its_delayed_form():
    d = GAIN.latency_samples
    assert GAIN.M.shape == GAIN.L.shape == (8, 2) and GAIN.c_phi.shape == (d, 2, 2)
    np.testing.assert_allclose(GAIN.L, np.linalg.matrix_power(PHI, d + 1) @ GAIN.M)
    np.testing.assert_allclose(GAIN.c_phi[2], CE @ np.linalg.matrix_power(PHI, 3) @ GAIN.M)


def test_without_latency_the_correction_is_the_textbook_predictor():
    g = _gain(latency=0)
    assert g.c_phi.shape == (0, 2, 2)
    np.testing.assert_allclose(g.L, PHI @ g.M)


def test_the_lasers_speed_the_errors_decay_over_a_period():
    with_lasers = _radius(half_lifted_error(GAIN, phi=PHI, ce=CE))
    without = _radius(np.linalg.matrix_power(PHI, N))
    assert with_lasers < without < 1


def test_the_lasers_narrow_both_ride_height_estimates():
    """The prior covariance with the lasers against the four-sensor observer's own
    steady-state covariance at the same instants (the lifted Lyapunov equation, checked
    here against its definition)."""
    q = LaserTuning().q_force_n2_hz
    alone = alone_height_std_m(DES, GAIN, phi=PHI, ts=TS, q_force_n2_hz=q)
    a_n, q_n = lifted_noise(PHI, half_sample_noise(DES, q_force_n2_hz=q, ts=TS), N)
    p = scipy.linalg.solve_discrete_lyapunov(a_n, 0.5 * (q_n + q_n.T))
    np.testing.assert_allclose(a_n @ p @ a_n.T + 0.5 * (q_n + q_n.T), p, rtol=1e-6, atol=1e-18)
    assert np.all(GAIN.height_std_m(CE) < alone)


@pytest.mark.parametrize("axle", [0, 1])
def test_a_constant_force_biases_the_estimates_less_with_the_lasers(axle):
    """A constant unmodelled force between body and wheel at one axle (a spring that is
    not the model's): the steady error of both ride-height estimates before a reading,
    checked against the error simulated sample by sample, the lasers' update every N."""
    import scipy.signal

    force = np.zeros(2)
    force[axle] = 100.0
    lasers, alone = force_bias_m(DES, GAIN, phi=PHI, ts=TS, force_n=force)
    assert np.abs(alone[axle]) > 1e-4  # the four sensors alone: a bias of 0.1 mm or more
    assert np.all(np.abs(lasers) < np.abs(alone))
    _, gam, *_ = scipy.signal.cont2discrete(
        (DES.A_O, DES.model.B1, np.eye(8), np.zeros((8, 2))), TS, method="zoh")
    e = np.zeros(8)
    for _ in range(3000):  # periods: the slowest mode decays as 0.9893 per period
        e = e - GAIN.M @ (CE @ e)  # a reading's update
        for _ in range(N):
            e = PHI @ e + gam @ force
    np.testing.assert_allclose(CE @ e, lasers, rtol=1e-6)


@pytest.mark.parametrize(("period", "latency"), [(0, 0), (10, -1), (10, 64), (2.5, 0)])
def test_a_pattern_out_of_range_is_refused(period, latency):
    with pytest.raises(DesignError, match="laser"):
        design_half_laser(DES, phi=PHI, ts=TS, period_samples=period, latency_samples=latency,
                          sigma_m=1e-4, tuning=LaserTuning())

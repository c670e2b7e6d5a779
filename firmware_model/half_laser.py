"""A ride-height laser at each axle of the half car: the observer's multi-rate correction.

The quarter car's laser design (:mod:`firmware_model.laser_design`) for two lasers, one at
each axle, read together: every ``N`` samples (``period_samples``) a pair of readings
arrives describing the floor ``D`` samples ago (``latency_samples``), and the correction
is the steady-state Kalman gain of the lifted error system at the lasers' rate:

* between two readings the estimation error of the four-sensor observer (accelerometer and
  potentiometer per axle, :mod:`firmware_model.half_design`) evolves as ``e[k+1] = Phi e[k]
  + w[k]``, ``Phi`` the discrete observer matrix the loop runs
  (:func:`firmware_model.half_loop.half_realise`); ``w``: the airspeed disturbance
  (``Q_d``), the four sensors' noise through ``K_O`` and an unmodelled force between body
  and wheel at each axle (density ``q_force_n2_hz`` each, through that axle's actuator
  column: the spring or tyre of a car that is not the model), discretised exactly over one
  sample (Van Loan);
* a pair of readings is ``y = C_e x + v``, ``C_e`` the two ride heights (2 x 8),
  ``Cov(v) = sigma^2 I`` (the lasers' noises are independent);
* the discrete Riccati equation of the lifted pair gives the prior covariance ``P`` and
  ``M = P C_e' (C_e P C_e' + sigma^2 I)^-1`` (8 x 2); the delayed form is the quarter
  car's, matrix for scalar: ``L = Phi^(D+1) M``, and the remembered predictions ``m``
  samples after a reading's sample are corrected by ``C_e Phi^m M`` (2 x 2 each).

Both lasers share the quarter car's specification (:class:`plant_sim.laser.LaserSpec`) and
its tuning (:class:`firmware_model.tuning.LaserTuning`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from firmware_model.errors import DesignError
from firmware_model.half_design import HalfControllerDesign
from firmware_model.half_linearise import N_INPUTS, N_STATES
from firmware_model.laser_design import check_pattern, lifted_noise, van_loan
from firmware_model.tuning import LaserTuning


@dataclass(frozen=True)
class HalfLaserGain:
    """The two lasers' correction of the half car's observer (module docstring).

    Attributes
    ----------
    M : numpy.ndarray
        (8, 2) measurement-update gain at the readings' own sample [state per m].
    L : numpy.ndarray
        (8, 2) ``Phi^(D+1) M``: added to the next estimate per metre of innovation.
    c_phi : numpy.ndarray
        (D, 2, 2) ``C_e Phi^m M`` for ``m = 1..D``.
    P : numpy.ndarray
        (8, 8) prior error covariance at a reading.
    period_samples, latency_samples : int
        The pattern the gain was designed for.
    """

    M: np.ndarray
    L: np.ndarray
    c_phi: np.ndarray
    P: np.ndarray
    period_samples: int
    latency_samples: int

    def height_std_m(self, ce: np.ndarray) -> np.ndarray:
        """(2,) standard deviations of the front and rear ride-height estimates just before
        a reading [m]; ``ce`` the design's ``C_e``."""
        return np.sqrt(np.diag(ce @ self.P @ ce.T))


def half_sample_noise(d: HalfControllerDesign, *, q_force_n2_hz: float,
                      ts: float) -> np.ndarray:
    """(8, 8) covariance ``Q_w`` of the four-sensor observer's error noise over one sample
    (module docstring; the sensors' noise has the per-sample variance ``R_d``)."""
    m, k = d.model, d.K_O
    g = np.column_stack([m.B2[:, 0] - k @ m.D2[:, 0], -k, m.B1])
    qc = np.diag([d.Qd[0, 0], *(np.diag(d.Rd) * ts), *([q_force_n2_hz] * N_INPUTS)])
    return van_loan(d.A_O, g, qc, ts)


def design_half_laser(d: HalfControllerDesign, *, phi: np.ndarray, ts: float,
                      period_samples: int, latency_samples: int, sigma_m: float,
                      tuning: LaserTuning) -> HalfLaserGain:
    """The two lasers' correction for readings every ``period_samples`` with
    ``latency_samples`` (the parameters as :func:`firmware_model.laser_design.design_laser`'s,
    ``phi`` the half car's (8, 8)).

    Raises
    ------
    DesignError
        A pattern out of range or a Riccati equation without a stabilising solution.
    """
    import scipy.linalg

    check_pattern(period_samples=period_samples, latency_samples=latency_samples)
    q_w = half_sample_noise(d, q_force_n2_hz=tuning.q_force_n2_hz, ts=ts)
    a_n, q_n = lifted_noise(phi, q_w, period_samples)
    ce = d.model.Ce
    sigma = sigma_m if tuning.sigma_m is None else tuning.sigma_m
    r = sigma**2 * np.eye(N_INPUTS)
    try:
        P = scipy.linalg.solve_discrete_are(a_n.T, ce.T, 0.5 * (q_n + q_n.T), r)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise DesignError(f"the half car's laser Riccati equation has no stabilising "
                          f"solution: {exc}") from exc
    M = P @ ce.T @ np.linalg.inv(ce @ P @ ce.T + r)
    L = np.linalg.matrix_power(phi, latency_samples + 1) @ M
    c_phi = np.array([ce @ np.linalg.matrix_power(phi, m) @ M
                      for m in range(1, latency_samples + 1)]).reshape(-1, N_INPUTS, N_INPUTS)
    return HalfLaserGain(M=M, L=L, c_phi=c_phi, P=P, period_samples=period_samples,
                         latency_samples=latency_samples)


def half_lifted_error(gain: HalfLaserGain, *, phi: np.ndarray, ce: np.ndarray) -> np.ndarray:
    """(8, 8) the corrected error over one lasers' period, ``Phi^N (I - M C_e)`` (the
    delayed form has the same poles and ``D`` more at zero)."""
    a_n = np.linalg.matrix_power(phi, gain.period_samples)
    return a_n @ (np.eye(N_STATES) - gain.M @ ce)


def single_laser_error(gain: HalfLaserGain, *, phi: np.ndarray, ce: np.ndarray,
                       axle: int) -> np.ndarray:
    """(8, 8) the corrected error over one lasers' period when only ``axle``'s laser reads
    (0 front, 1 rear) and the other's innovation is taken as zero, as the loop does with a
    reading missing or refused (:mod:`firmware_model.half_laser_float`): ``Phi^N (I -
    M[:, axle] C_e[axle])``."""
    a_n = np.linalg.matrix_power(phi, gain.period_samples)
    return a_n @ (np.eye(N_STATES) - np.outer(gain.M[:, axle], ce[axle]))


def steady_bias_m(error: np.ndarray, *, step: np.ndarray, ce: np.ndarray) -> np.ndarray:
    """(2,) the ride-height estimates' steady error just before a reading when every lasers'
    period adds the constant error ``step`` (8,): a constant unmodelled force's, ``(I -
    error)^-1 step`` through ``C_e``."""
    return ce @ np.linalg.solve(np.eye(N_STATES) - error, step)


def force_bias_m(d: HalfControllerDesign, gain: HalfLaserGain, *, phi: np.ndarray, ts: float,
                 force_n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(2,) twice: the ride-height estimates' steady error before a reading with the lasers
    and with the four sensors alone, for a constant unmodelled force ``force_n`` (2,)
    between body and wheel at the front and the rear axle (a spring that is not the
    model's), acting on the observer's error through the actuators' columns (ZOH)."""
    import scipy.signal

    _, gam, *_ = scipy.signal.cont2discrete(
        (d.A_O, d.model.B1, np.eye(N_STATES), np.zeros((N_STATES, N_INPUTS))), ts,
        method="zoh")
    n, ce = gain.period_samples, d.model.Ce
    step = np.zeros(N_STATES)
    for i in range(n):
        step += np.linalg.matrix_power(phi, i) @ gam @ force_n
    return (steady_bias_m(half_lifted_error(gain, phi=phi, ce=ce), step=step, ce=ce),
            steady_bias_m(np.linalg.matrix_power(phi, n), step=step, ce=ce))


def alone_height_std_m(d: HalfControllerDesign, gain: HalfLaserGain, *, phi: np.ndarray,
                       ts: float, q_force_n2_hz: float) -> np.ndarray:
    """(2,) the ride-height estimates' standard deviations the four sensors alone reach at
    the same instants, with the same noise (the lifted Lyapunov equation) [m]."""
    import scipy.linalg

    a_n, q_n = lifted_noise(phi, half_sample_noise(d, q_force_n2_hz=q_force_n2_hz, ts=ts),
                            gain.period_samples)
    p = scipy.linalg.solve_discrete_lyapunov(a_n, 0.5 * (q_n + q_n.T))
    ce = d.model.Ce
    return np.sqrt(np.diag(ce @ p @ ce.T))

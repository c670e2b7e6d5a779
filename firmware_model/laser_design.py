"""The ride-height laser in the observer: a multi-rate correction designed at the laser's rate.

The study's observer (accelerometer and potentiometer, every 100 us sample) stays as it is
discretised (:mod:`firmware_model.discretise`). A laser reading arrives every ``N``
samples (``period_samples``, 10 at 1 kHz) and describes the floor ``D`` samples ago
(``latency_samples``). Its correction is designed for exactly that pattern, as a
steady-state Kalman gain of the *lifted* error system at the laser's rate:

* between two readings the estimation error of the two-sensor observer evolves as
  ``e[k+1] = Phi e[k] + w[k]``, ``Phi`` the discrete observer matrix and ``w`` the noise it
  sees: the study's speed disturbance (``Q_d``), the two sensors' noise through ``K_O``, and
  an unmodelled force between the masses of spectral density ``q`` (the spring or tyre of a
  car that is not the model), each discretised exactly over one sample (Van Loan);
* over one laser period ``e[j+1] = Phi^N e[j] + W``, ``Cov(W) = sum_{i<N} Phi^i Q_w Phi^i'``;
* a reading is ``y = C_e x + v`` (the floor height, ``Var(v) = sigma^2``); the discrete
  Riccati equation of this lifted pair gives the prior covariance ``P`` and the
  measurement-update gain ``M = P C_e' (C_e P C_e' + sigma^2)^-1``.

A reading delivered at sample ``k`` updates the estimate of sample ``k - D``; the firmware
cannot go back, so the update is propagated to the estimate it computes now,
``x^[k+1] += Phi^(D+1) M (y - C_e x^[k-D])``, with ``C_e x^[k-D]`` remembered from ``D``
samples ago. The remembered predictions of the samples after ``k - D`` did not yet see this
update: the ones the following readings will be taken against (``m = N, 2N, ... <= D``
samples after ``k - D``: the laser's rate is regular) are corrected by ``C_e Phi^m M``
times the innovation, so each innovation is taken against the estimate as it now stands.
With ``D = 0`` the two forms coincide with the textbook predictor
``x^[k+1] += Phi M (y - C_e x^[k])``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from firmware_model.design import ControllerDesign
from firmware_model.errors import DesignError
from firmware_model.tuning import LaserTuning

MAX_LATENCY_SAMPLES = 63
"""Longest latency the controller's ring of predictions holds (64 slots)."""


@dataclass(frozen=True)
class LaserGain:
    """The laser correction of the observer (see the module docstring).

    Attributes
    ----------
    M : numpy.ndarray
        (4,) measurement-update gain at the reading's own sample [state per m].
    L : numpy.ndarray
        (4,) ``Phi^(D+1) M``: added to the next estimate per metre of innovation.
    c_phi : numpy.ndarray
        (D,) ``C_e Phi^m M`` for ``m = 1..D``: the correction of the remembered
        predictions ``m`` samples after the reading's sample.
    P : numpy.ndarray
        (4, 4) prior error covariance at a reading [state units squared].
    period_samples, latency_samples : int
        The pattern the gain was designed for.
    """

    M: np.ndarray
    L: np.ndarray
    c_phi: np.ndarray
    P: np.ndarray
    period_samples: int
    latency_samples: int

    @property
    def height_std_m(self) -> float:
        """Standard deviation of the floor-height estimate just before a reading [m]."""
        return float(np.sqrt(self.P[0, 0] + 2 * self.P[0, 2] + self.P[2, 2]))


def van_loan(A: np.ndarray, G: np.ndarray, Qc: np.ndarray, ts: float) -> np.ndarray:
    """Covariance over one sample of ``x' = A x + G w``, ``E[w w'] = Qc delta``."""
    import scipy.linalg

    n = A.shape[0]
    big = np.block([[-A, G @ Qc @ G.T], [np.zeros((n, n)), A.T]]) * ts
    e = scipy.linalg.expm(big)
    phi = e[n:, n:].T
    return phi @ e[:n, n:]


def check_pattern(*, period_samples: object, latency_samples: object) -> None:
    """Refuse a laser pattern the firmware cannot run.

    Raises
    ------
    DesignError
        A period below one sample or a latency outside ``0..MAX_LATENCY_SAMPLES`` (or either
        not an integer).
    """
    if not (isinstance(period_samples, int) and period_samples >= 1):
        raise DesignError(f"the laser period must be >= 1 sample, got {period_samples!r}")
    if not (isinstance(latency_samples, int) and 0 <= latency_samples <= MAX_LATENCY_SAMPLES):
        raise DesignError(f"the laser latency must be within 0..{MAX_LATENCY_SAMPLES} "
                          f"samples, got {latency_samples!r}")


def lifted_noise(phi: np.ndarray, q_w: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """``Phi^n`` and the covariance ``sum_{i<n} Phi^i Q_w Phi^i'`` of the noise one period of
    ``n`` samples adds (``Q_w`` per sample)."""
    q_n, p_i = np.zeros_like(q_w), np.eye(phi.shape[0])
    for _ in range(n):
        q_n += p_i @ q_w @ p_i.T
        p_i = phi @ p_i
    return np.linalg.matrix_power(phi, n), q_n


def sample_noise(design: ControllerDesign, *, q_force_n2_hz: float, ts: float) -> np.ndarray:
    """Covariance ``Q_w`` of the two-sensor observer's error noise over one sample.

    The sensors' noise enters as white noise whose per-sample variance is the design's
    ``R_d`` (a continuous density ``R_d ts``); the speed disturbance with the design's
    ``Q_d``; the unmodelled force ``q_force_n2_hz`` through the actuator's input matrix.
    """
    m, k = design.model, design.K_O
    G = np.column_stack([m.B2[:, 0] - k @ m.D2[:, 0], -k[:, 0], -k[:, 1], m.B1[:, 0]])
    Qc = np.diag([design.Qd[0, 0], design.Rd[0, 0] * ts, design.Rd[1, 1] * ts, q_force_n2_hz])
    return van_loan(design.A_O, G, Qc, ts)


def design_laser(design: ControllerDesign, *, phi: np.ndarray, ts: float, period_samples: int,
                 latency_samples: int, sigma_m: float, tuning: LaserTuning) -> LaserGain:
    """The laser correction for readings every ``period_samples`` with ``latency_samples``.

    Parameters
    ----------
    design : ControllerDesign
        The continuous-time design (observer gain, noise weights).
    phi : numpy.ndarray
        (4, 4) the discretised observer matrix the firmware runs.
    ts : float
        Sample time [s].
    period_samples, latency_samples : int
        Samples between readings, and from a reading's measurement to its delivery.
    sigma_m : float
        Standard deviation of one reading [m], used where ``tuning.sigma_m`` is ``None``.
    tuning : LaserTuning
        ``q_force_n2_hz`` and ``sigma_m``.

    Raises
    ------
    DesignError
        For a pattern out of range or a Riccati equation without a stabilising solution.
    """
    import scipy.linalg

    check_pattern(period_samples=period_samples, latency_samples=latency_samples)
    q_w = sample_noise(design, q_force_n2_hz=tuning.q_force_n2_hz, ts=ts)
    a_n, q_n = lifted_noise(phi, q_w, period_samples)
    c_e = design.model.Ce
    r = np.array([[(sigma_m if tuning.sigma_m is None else tuning.sigma_m) ** 2]])
    try:
        P = scipy.linalg.solve_discrete_are(a_n.T, c_e.T, 0.5 * (q_n + q_n.T), r)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise DesignError(f"the laser's Riccati equation has no stabilising solution: "
                          f"{exc}") from exc
    M = (P @ c_e.T / float((c_e @ P @ c_e.T + r)[0, 0]))[:, 0]
    L = np.linalg.matrix_power(phi, latency_samples + 1) @ M
    c_phi = np.array([float(c_e[0] @ np.linalg.matrix_power(phi, m) @ M)
                      for m in range(1, latency_samples + 1)])
    return LaserGain(M=M, L=L, c_phi=c_phi, P=P, period_samples=period_samples,
                     latency_samples=latency_samples)


def lifted_error_radius(gain: LaserGain, *, phi: np.ndarray, c_e: np.ndarray) -> float:
    """Spectral radius of the corrected error over one laser period (below 1: stable).

    With the delay, the error of the estimate and of the ``D`` remembered predictions move
    together; for the stability of the update itself the delay-free lifted form
    ``Phi^N (I - M C_e)`` is the measure (the delayed form has the same poles plus ``D``
    at zero, since the delay only shifts where the update is applied).
    """
    n = gain.period_samples
    closed = np.linalg.matrix_power(phi, n) @ (np.eye(4) - np.outer(gain.M, c_e))
    return float(np.max(np.abs(np.linalg.eigvals(closed))))

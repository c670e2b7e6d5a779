"""The half-car's designed loop, continuous and discretised at the ECU's 10 kHz.

The quarter car's loop analysis (:mod:`firmware_model.loop_analysis`) for two actuators and
four measurements, in the same conventions: the ECU's integrators take the estimate
(``eta' = Ce x^``); the observer is discretised with the quarter car's method
(:func:`scipy.signal.cont2discrete`, ZOH by default) as ``x^+ = phi x^ + g_act u_act +
g_meas u_meas + g_y y``, ``u_meas`` the force that acted when the accelerometers were read
(one sample older than the one acting now); the plant is ZOH-discretised; a command
computed at ``k`` acts from ``k + delay``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from firmware_model.discretise import SAMPLE_TIME_S, Discretisation
from firmware_model.errors import DesignError
from firmware_model.half_design import HalfControllerDesign
from firmware_model.half_linearise import MEASURED, N_INPUTS, N_STATES, HalfLinearModel

N_Y = len(MEASURED)


@dataclass(frozen=True)
class HalfRealisation:
    """The discrete controller in deviation coordinates (physical units: N, m/s^2, m)."""

    phi: np.ndarray  # (8, 8)
    g_act: np.ndarray  # (8, 2)
    g_meas: np.ndarray  # (8, 2)
    g_y: np.ndarray  # (8, 4)
    k_s: np.ndarray  # (2, 8)
    k_i: np.ndarray  # (2, 2)
    ts_ce: np.ndarray  # (2, 8)
    ts: float


def half_realise(d: HalfControllerDesign, *, ts: float = SAMPLE_TIME_S,
                 method: Discretisation = Discretisation.ZOH) -> HalfRealisation:
    """The observer discretised at ``ts`` by ``method``, with the design's gains.

    Raises
    ------
    DesignError
        A sample time that is not positive.
    """
    import scipy.signal

    if not ts > 0:
        raise DesignError(f"sample time must be > 0 s, got {ts!r}")
    m = d.model
    b = np.hstack([m.B1, d.K_O])
    phi, gam, *_ = scipy.signal.cont2discrete(
        (d.A_O, b, np.eye(N_STATES), np.zeros((N_STATES, b.shape[1]))), ts,
        method=method.value)
    g_act, g_y = gam[:, :N_INPUTS], gam[:, N_INPUTS:]
    return HalfRealisation(phi=np.asarray(phi), g_act=g_act, g_meas=-g_y @ m.D1, g_y=g_y,
                           k_s=d.K_S, k_i=d.K_I, ts_ce=ts * m.Ce, ts=ts)


def half_continuous_closed_loop(d: HalfControllerDesign) -> np.ndarray:
    """The 18 x 18 closed loop ``[x, eta, x^]`` of plant, integrators and observer; its
    eigenvalues are the state feedback's and the observer's (separation)."""
    return mismatched_closed_loop(d, d.model)


def mismatched_closed_loop(d: HalfControllerDesign, plant: HalfLinearModel) -> np.ndarray:
    """The closed loop ``[x, eta, x^]`` of ``plant`` (another car's, or the same car
    elsewhere) with ``d``'s observer, integrators and gains, continuous: the observer runs
    on ``d``'s model, ``x^' = A x^ + B1 u + K_O (y - C x^ - D1 u)``, the measurements are
    ``plant``'s, ``y = C_p x + D1_p u``."""
    m = d.model
    n_ext = N_STATES + N_INPUTS
    u = np.zeros((N_INPUTS, n_ext + N_STATES))  # u = K_S x^ + K_I eta
    u[:, N_STATES:n_ext], u[:, n_ext:] = d.K_I, d.K_S
    x = np.zeros((N_STATES, n_ext + N_STATES))
    x[:, :N_STATES] = np.eye(N_STATES)
    xh = np.zeros((N_STATES, n_ext + N_STATES))
    xh[:, n_ext:] = np.eye(N_STATES)
    y = plant.C @ x + plant.D1 @ u
    plant_rows = plant.A @ x + plant.B1 @ u
    eta_rows = m.Ce @ xh
    obs_rows = m.A @ xh + m.B1 @ u + d.K_O @ (y - m.C @ xh - m.D1 @ u)
    return np.vstack([plant_rows, eta_rows, obs_rows])


def half_discrete_closed_loop(d: HalfControllerDesign, r: HalfRealisation, *,
                              delay: int = 1) -> np.ndarray:
    """The closed loop of the ZOH-discretised plant and ``r``: state ``[x (8), x^ (8),
    eta (2), u_{k-1} .. u_{k-delay-1} (2 each)]``.

    Raises
    ------
    DesignError
        A delay other than 0 or 1 sample.
    """
    import scipy.signal

    if delay not in (0, 1):
        raise DesignError(f"actuation delay must be 0 or 1 samples, got {delay!r}")
    m = d.model
    ad, bd, *_ = scipy.signal.cont2discrete((m.A, m.B1, m.C, m.D1), r.ts, method="zoh")
    hist = delay + 1
    n = 2 * N_STATES + N_INPUTS + N_INPUTS * hist
    X, XH = slice(0, N_STATES), slice(N_STATES, 2 * N_STATES)
    ETA = slice(2 * N_STATES, 2 * N_STATES + N_INPUTS)
    u_now = np.zeros((N_INPUTS, n))  # the command computed now
    u_now[:, XH], u_now[:, ETA] = r.k_s, r.k_i

    def command(age: int) -> np.ndarray:
        """The rows of the command computed ``age`` samples ago (0: now)."""
        if age == 0:
            return u_now
        start = ETA.stop + N_INPUTS * (age - 1)
        return np.eye(n)[start:start + N_INPUTS]

    act, meas = command(delay), command(delay + 1)
    M = np.zeros((n, n))
    M[X] = bd @ act
    M[X, X] += ad
    y = m.D1 @ meas  # the accelerometers' feed-through: the force acting when read
    y[:, X] += m.C
    M[XH] = r.g_act @ command(delay) + r.g_meas @ command(delay + 1) + r.g_y @ y
    M[XH, XH] += r.phi
    M[ETA, XH] = r.ts_ce
    M[ETA, ETA] = np.eye(N_INPUTS)
    M[ETA.stop:ETA.stop + N_INPUTS] = u_now
    for age in range(2, hist + 1):
        start = ETA.stop + N_INPUTS * (age - 1)
        M[start:start + N_INPUTS] = np.eye(n)[start - N_INPUTS:start]
    return M

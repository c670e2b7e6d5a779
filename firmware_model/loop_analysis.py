"""Linear analysis of the designed loop: continuous against discrete, float against quantised.

Everything here is built from the design's linear model (``A, B_1, C, D_1, C_e``) and a
controller realisation in the *counts-in* form of :mod:`firmware_model.discretise` (float or
the effective values of the quantised integers), so the same functions measure the
discretisation and the quantisation. Quantities are in the linearised (tilde) coordinates;
the realisation's offsets only shift the operating point.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.signal

from firmware_model.design import ControllerDesign
from firmware_model.discretise import DiscreteController


@dataclass(frozen=True)
class Realisation:
    """A controller in tilde coordinates: ``x^+ = phi x^ + g_act u_act + g_meas u_meas + g_y y``,
    ``u = k_s x^ + k_i eta``, ``eta+ = eta + ts_ce x^`` (physical units: N, m/s^2, m)."""

    phi: np.ndarray
    g_act: np.ndarray
    g_meas: np.ndarray
    g_y: np.ndarray  # (4, 2): y~1 [m/s^2], y~2 [m]
    k_s: np.ndarray
    k_i: float
    ts_ce: np.ndarray


def tilde_realisation(dc: DiscreteController, *, acc_lsb_mps2: float, pot_lsb_m: float
                      ) -> Realisation:
    """The counts-in realisation ``dc`` in tilde coordinates (offsets dropped)."""
    g_y = np.column_stack([dc.g_in[:, 2] / acc_lsb_mps2, dc.g_in[:, 3] / pot_lsb_m])
    return Realisation(phi=dc.phi, g_act=dc.g_in[:, 0], g_meas=dc.g_in[:, 1], g_y=g_y,
                       k_s=dc.k_s, k_i=dc.k_i, ts_ce=dc.ts_ce)


def continuous_closed_loop(d: ControllerDesign) -> np.ndarray:
    """The 9x9 closed loop ``[x, eta, x^]`` of plant, integrator and observer.

    The ECU's integrator takes the estimate, ``eta' = C_e x^``; with a perfect estimate
    this is the study's ``A_x`` (section 2.3), whose eigenvalues are those of the
    state-feedback loop and of the observer.
    """
    m = d.model
    A, B, C = m.A, m.B1, m.C
    ki = d.K_I[0, 0]
    top = np.hstack([A, B * ki, B @ d.K_S])
    mid = np.hstack([np.zeros((1, 4)), np.zeros((1, 1)), m.Ce])
    obs = np.hstack([d.K_O @ C, B * ki, d.A_O + B @ d.K_S])
    return np.vstack([top, mid, obs])


def discrete_closed_loop(d: ControllerDesign, r: Realisation, *, ts: float, delay: int,
                         gain: float = 1.0, extra_delay: int = 0) -> np.ndarray:
    """Closed loop of the ZOH-discretised plant and a discrete realisation.

    State ``[x (4), x^ (4), eta, u_{k-1} .. u_{k-H}]`` with ``H = delay + extra_delay + 1``.
    The realisation assumes its design's ``delay`` (0 or 1): the command computed at ``k``
    acts from ``k + delay``. The actuator may differ from that assumption: it applies
    ``gain`` times the command, ``extra_delay`` samples later still (the margins of
    :mod:`firmware_model.margins`). The accelerometer's feed-through sees the force that
    acted when it was read, one sample older than the one acting now.
    """
    m = d.model
    ad, bd, *_ = scipy.signal.cont2discrete((m.A, m.B1, m.C, m.D1), ts, method="zoh")
    lag = delay + extra_delay
    hist = lag + 1
    n = 4 + 4 + 1 + hist
    M = np.zeros((n, n))
    X, XH, ETA = slice(0, 4), slice(4, 8), 8
    u_row = np.zeros(n)  # the command computed now: u = k_s x^ + k_i eta
    u_row[XH] = r.k_s
    u_row[ETA] = r.k_i

    def command(age: int) -> np.ndarray:
        """The row of the command computed ``age`` samples ago (0: now)."""
        return u_row if age == 0 else np.eye(n)[ETA + age]

    act, meas = gain * command(lag), gain * command(lag + 1)
    M[X, :] = np.outer(bd[:, 0], act)
    M[X, X] += ad
    y1 = np.zeros(n)  # accelerometer: C1 x + D1 u_meas
    y1[X] = m.C[0]
    y1 += m.D1[0, 0] * meas
    y2 = np.zeros(n)
    y2[X] = m.C[1]
    M[XH, XH] = r.phi
    M[XH, :] += np.outer(r.g_act, command(delay)) + np.outer(r.g_meas, command(delay + 1))
    M[XH, :] += np.outer(r.g_y[:, 0], y1) + np.outer(r.g_y[:, 1], y2)
    M[ETA, XH] = r.ts_ce
    M[ETA, ETA] = 1.0
    M[ETA + 1, :] = u_row
    for age in range(2, hist + 1):
        M[ETA + age, ETA + age - 1] = 1.0
    return M


def compensator(r: Realisation) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Discrete ``(A, B, C, D)`` of the controller from ``y~`` to ``u~`` at delay 0.

    State ``[x^ (4), eta, u_prev]``: the accelerometer's feed-through is compensated with the
    previous command, the force that acted when ``y`` was read.
    """
    k = np.concatenate([r.k_s, [r.k_i]])
    A = np.zeros((6, 6))
    A[:4, :4] = r.phi + np.outer(r.g_act, r.k_s)
    A[:4, 4] = r.g_act * r.k_i
    A[:4, 5] = r.g_meas
    A[4, :4] = r.ts_ce
    A[4, 4] = 1.0
    A[5, :5] = k
    B = np.vstack([r.g_y, np.zeros((2, 2))])
    C = np.concatenate([k, [0.0]]).reshape(1, 6)
    return A, B, C, np.zeros((1, 2))


def continuous_compensator(d: ControllerDesign) -> tuple[np.ndarray, ...]:
    """Continuous controller from ``y~`` to ``u~``: observer + LQI with its integrator."""
    B, K = d.B_O, d.K_S
    A = np.zeros((5, 5))
    A[:4, :4] = d.A_O + B @ K
    A[:4, 4] = B[:, 0] * d.K_I[0, 0]
    A[4, :4] = d.model.Ce[0]
    Bc = np.vstack([d.K_O, np.zeros((1, 2))])
    C = np.hstack([K, d.K_I]).reshape(1, 5)
    return A, Bc, C, np.zeros((1, 2))


def spectral_radius(M: np.ndarray) -> float:
    """Largest eigenvalue magnitude."""
    return float(max(abs(np.linalg.eigvals(M))))


def matched_pole_error(continuous: np.ndarray, discrete: np.ndarray, ts: float) -> float:
    """Largest distance from each ``exp(s Ts)`` to its nearest discrete pole."""
    z = np.exp(np.asarray(continuous) * ts)
    return float(max(min(abs(discrete - zi)) for zi in z))


def freq_response(sys: tuple[np.ndarray, ...], f_hz: np.ndarray, *, ts: float | None
                  ) -> np.ndarray:
    """Complex response (n_f, n_out, n_in) of a continuous (``ts=None``) or discrete system."""
    A, B, C, D = sys
    n = A.shape[0]
    out = np.empty((f_hz.size, C.shape[0], B.shape[1]), dtype=complex)
    for i, f in enumerate(f_hz):
        s = 2j * np.pi * f
        z = s if ts is None else np.exp(s * ts)
        out[i] = C @ scipy.linalg.solve(z * np.eye(n) - A, B) + D
    return out

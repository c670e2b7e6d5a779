"""The coefficient quantisation's injections, evaluated on the float reference's own run.

The firmware's tables stand for an effective realisation (``Calibration.effective``, or a
schedule's ``table_at(v).effective()``, interpolation rounding included) that is not the
float one. On the same controller state and inputs, one step of each differs by

    delta_obs = (Phi' - Phi) x^ + (G' - G) w + (bias' - bias)
    delta_u   = (u*' - u*) + (K_S' - K_S) x^ + (K_I' - K_I) eta        (in RUN)
    delta_eta = (T_s C_e' - T_s C_e) x^ + (eta_bias' - eta_bias)       (while integrating)

:func:`perturbation` replays the float controller on the counts of its run (which gives back
its commands exactly: the float run is deterministic) and returns these per sample, with
the difference of the two bumpless presets at the entry into RUN and whether the float
command saturated (where the linear error system does not hold).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from firmware_model.discretise import DiscreteController
from firmware_model.float_controller import FloatState, float_step
from plant_sim.jit import jit

N_DELTA = 6
"""Columns of :attr:`Perturbation.delta`: four estimates, the command, the integrator."""


class Perturbation(NamedTuple):
    """Per sample: ``delta`` (n, 6) the step differences, ``running`` (n,) bool, ``saturated``
    (n,) bool, ``commands`` (n,) the replayed float commands [N]; ``entry_eta`` (1,) the
    presets' difference [m s]."""

    delta: np.ndarray
    running: np.ndarray
    saturated: np.ndarray
    commands: np.ndarray
    entry_eta: np.ndarray


def new_perturbation(n: int) -> Perturbation:
    """Arrays for a replay of ``n`` samples."""
    return Perturbation(np.zeros((n, N_DELTA)), np.zeros(n, np.bool_), np.zeros(n, np.bool_),
                        np.zeros(n), np.zeros(1))


@jit
def perturbation(state: FloatState, acc: np.ndarray, pot: np.ndarray, kf: DiscreteController,
                 ke: DiscreteController, out: Perturbation, begin: int, end: int) -> None:
    """Samples ``begin`` to ``end - 1``: step the float controller ``kf`` (``state`` updated
    in place) on the counts and write into ``out`` its difference from ``ke`` on the same
    state and inputs (module docstring)."""
    for k in range(begin, end):
        xh, eta, u_hist, ticks = state.xhat, state.eta, state.u_hist, state.ticks
        a = min(max(float(acc[k]), -kf.acc_max), kf.acc_max)
        p = min(max(float(pot[k]), 0.0), kf.pot_max)
        running = ticks[0] >= kf.warmup
        x0 = xh.copy()
        w = np.array([u_hist[0], u_hist[1], a, p])  # delay 1: acting, then measured
        d = out.delta[k]
        for i in range(4):
            d[i] = ke.bias[i] - kf.bias[i]
            for j in range(4):
                d[i] += (ke.phi[i, j] - kf.phi[i, j]) * x0[j]
                d[i] += (ke.g_in[i, j] - kf.g_in[i, j]) * w[j]
        u_fb_f, u_fb_e = kf.u_star, ke.u_star
        for i in range(4):
            u_fb_f += kf.k_s[i] * x0[i]
            u_fb_e += ke.k_s[i] * x0[i]
        e_f, e_e = kf.eta_bias, ke.eta_bias
        for i in range(4):
            e_f += kf.ts_ce[i] * x0[i]
            e_e += ke.ts_ce[i] * x0[i]
        entry = running and ticks[0] == kf.warmup
        if entry:
            out.entry_eta[0] = u_fb_f / kf.k_i - u_fb_e / ke.k_i
        eta0 = eta[0]
        u = float_step(state, acc[k], pot[k], kf)
        out.commands[k] = u
        out.running[k] = running
        out.saturated[k] = running and abs(u) >= kf.force_limit
        d[4] = u_fb_e - u_fb_f + (ke.k_i - kf.k_i) * eta0 if running and not entry else 0.0
        d[5] = e_e - e_f if running else 0.0

"""Float reference controller: the discretised realisation run in double precision.

This is the reference the fixed-point firmware is held against: the same inputs (the two
sensors' raw counts), the same sequence and the same state machine as
:mod:`firmware_model.controller`, without quantisation. Per sample:

1. the counts are clamped to the sensors' ranges;
2. after the warm-up (``warmup`` samples after reset, actuator passive at 0 N while the
   observer converges from the design equilibrium), the command
   ``u = u* + K_S x^ + K_I eta`` saturated at the actuator limit;
3. the observer update with the force acting over the next sample and the force that acted
   when the sensors were read;
4. the integrator, frozen during warm-up and, while the command saturates, whenever its
   increment would push the command further into saturation (anti-windup by conditional
   integration: it may always unwind).

The study integrates the plant's true regulated output and starts the observer at the
true state; an ECU has neither, so the integrator takes the estimate ``C_e x^`` and the
observer starts at the design equilibrium. The observer's accelerometer gain into ``x2'`` is
1 (it reads the aerodynamic load directly), so the estimate has no steady-state bias under
a speed change.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from firmware_model.discretise import DiscreteController
from plant_sim.jit import jit_inline


class FloatState(NamedTuple):
    """Mutable controller state (arrays updated in place by :func:`float_step`).

    ``xhat`` (4,), ``eta`` (1,), ``u_hist`` (2,): the last two forces [N], newest first;
    ``ticks`` (1,) int64: samples since reset; ``work`` (4,) scratch, so a step allocates
    nothing.
    """

    xhat: np.ndarray
    eta: np.ndarray
    u_hist: np.ndarray
    ticks: np.ndarray
    work: np.ndarray


def float_init() -> FloatState:
    """A controller state at reset: estimate at the equilibrium, integrator empty."""
    return FloatState(np.zeros(4), np.zeros(1), np.zeros(2), np.zeros(1, dtype=np.int64),
                      np.zeros(4))


@jit_inline
def float_step(state: FloatState, acc_counts: int, pot_counts: int, k: DiscreteController
               ) -> float:
    """One controller sample: counts in, force [N] out (see the module docstring).

    The state's arrays go to :func:`_step` as arguments: compiled, reading them from the
    NamedTuple inside the loops is slower (measured for
    :func:`firmware_model.controller.fw_step`, see its notes).
    """
    return _step(state.xhat, state.eta, state.u_hist, state.ticks, state.work, acc_counts,
                 pot_counts, k)


@jit_inline
def _step(xh: np.ndarray, eta: np.ndarray, u_hist: np.ndarray, ticks: np.ndarray,
          new: np.ndarray, acc_counts: int, pot_counts: int, k: DiscreteController) -> float:
    """:func:`float_step` on the fields of its :class:`FloatState`."""
    running, u, sat_dir = command_and_observe(xh, eta, ticks, acc_counts, pot_counts, new,
                                              u_hist, k)
    e = k.eta_bias
    for i in range(4):
        e += k.ts_ce[i] * xh[i]
    for i in range(4):
        xh[i] = new[i]
    if running:
        integrate(eta, e, sat_dir, k.k_i)
    advance_history(u_hist, ticks, u)
    return u


@jit_inline
def command_and_observe(xh: np.ndarray, eta: np.ndarray, ticks: np.ndarray, acc_counts: int,
                        pot_counts: int, new: np.ndarray, u_hist: np.ndarray,
                        k: DiscreteController) -> tuple[bool, float, float]:
    """Steps 1-3 of the module docstring: whether the controller runs, the command [N] and
    its saturation direction; the next estimate in ``new`` (``xh`` untouched)."""
    acc = min(max(float(acc_counts), -k.acc_max), k.acc_max)
    pot = min(max(float(pot_counts), 0.0), k.pot_max)
    running = ticks[0] >= k.warmup
    sat_dir = 0.0  # +1 / -1 while the command is clamped at the upper / lower limit
    u = 0.0
    if running:
        u_fb = k.u_star
        for i in range(4):
            u_fb += k.k_s[i] * xh[i]
        if k.bumpless and ticks[0] == k.warmup:  # bumpless: first command passive
            eta[0] = -u_fb / k.k_i
        u = u_fb + k.k_i * eta[0]
        if u > k.force_limit:
            u, sat_dir = k.force_limit, 1.0
        elif u < -k.force_limit:
            u, sat_dir = -k.force_limit, -1.0
    if k.delay == 0:
        u_act, u_meas = u, u_hist[0]
    else:
        u_act, u_meas = u_hist[0], u_hist[1]
    for i in range(4):
        acc_i = (k.bias[i] + k.g_in[i, 0] * u_act + k.g_in[i, 1] * u_meas
                 + k.g_in[i, 2] * acc + k.g_in[i, 3] * pot)
        for j in range(4):
            acc_i += k.phi[i, j] * xh[j]
        new[i] = acc_i
    return running, u, sat_dir


@jit_inline
def integrate(eta: np.ndarray, e: float, sat_dir: float, k_i: float) -> None:
    """Step 4: ``eta += e``, unless the command saturates and ``e`` would push it further."""
    if sat_dir == 0.0 or k_i * e * sat_dir < 0.0:
        eta[0] += e


@jit_inline
def advance_history(u_hist: np.ndarray, ticks: np.ndarray, u: float) -> None:
    """The command history and the sample count, at the end of a step."""
    u_hist[1] = u_hist[0]
    u_hist[0] = u
    ticks[0] += 1

"""The ECU's controller as it would be flashed: integer state, init/reset/step.

Structured as CMSIS-DSP structures its filters (``arm_pid_init_q15`` / ``arm_pid_q15``):
a state holding only integers, :func:`fw_init` (allocate from a calibration),
:func:`fw_reset` (back to power-on) and :func:`fw_step` (one 100 us sample). The step uses
only the primitives of :mod:`firmware_model.fixed`; it mirrors
:func:`firmware_model.float_controller.float_step` line by line, with the formats of
:mod:`firmware_model.calibration`.

The state machine is the start-up one: WARMUP (observer converging, actuator passive at
0 N) for ``warmup`` samples after reset, then RUN, entered bumplessly (the integrator is
preset so that the first command is the passive 0 N).
"""

from __future__ import annotations

from enum import IntEnum
from typing import NamedTuple

import numpy as np

from firmware_model.calibration import Calibration, FixedCoefficients
from firmware_model.fixed import count_up, div_round, mac, rshift_round, sat, sat32, scale_pow2
from plant_sim.jit import jit, jit_inline


class Mode(IntEnum):
    """Controller mode, as reported by :func:`fw_mode`."""

    WARMUP = 0
    RUN = 1


class Diag(IntEnum):
    """Indices of the diagnostic counters in :attr:`FirmwareState.diag`."""

    STORE_SATURATIONS = 0  # a state or integrator store hit its word limit (proof: never)
    INPUT_CLAMPS = 1  # a sensor count outside its range was clamped
    OUTPUT_SATURATIONS = 2  # the force command hit the actuator limit


class FirmwareState(NamedTuple):
    """Integer state of the firmware, updated in place (int64 arrays).

    ``s`` (4,) observer state (int32 values), ``eta`` (1,) integrator (int64, see
    :mod:`firmware_model.calibration`), ``u_hist`` (2,) last two force
    commands [counts] newest first, ``ticks`` (1,) samples since reset, ``diag`` (3,)
    counters indexed by :class:`Diag`, ``work`` (4,) scratch. ``ticks`` and ``diag``
    saturate at :data:`firmware_model.fixed.COUNTER_MAX` (uint32 in C, as
    ``firmware/include/porpoise_ctrl.h`` stores them).
    """

    s: np.ndarray
    eta: np.ndarray
    u_hist: np.ndarray
    ticks: np.ndarray
    diag: np.ndarray
    work: np.ndarray


def fw_init(cal: Calibration) -> tuple[FirmwareState, FixedCoefficients]:
    """Allocate a reset state and the coefficient tables of calibration ``cal``."""
    state, _ = fw_idle()
    return state, cal.coefficients()


def fw_idle() -> tuple[FirmwareState, FixedCoefficients]:
    """State and all-zero tables for a loop in which the firmware does not run."""
    i64 = np.int64
    z4 = np.zeros(4, i64)
    k = FixedCoefficients(np.zeros((4, 4), i64), np.zeros((4, 4), i64), z4, z4, z4, 0, 0, 0,
                          z4, 0, 0, 0, 0, 0, 0, 0, 0, 0)
    state = FirmwareState(np.zeros(4, i64), np.zeros(1, i64), np.zeros(2, i64),
                          np.zeros(1, i64), np.zeros(3, i64), np.zeros(4, i64))
    return state, k


@jit
def fw_reset(state: FirmwareState) -> None:
    """Back to power-on: estimate at the design equilibrium, integrator empty, WARMUP."""
    state.s[:] = 0
    state.eta[0] = 0
    state.u_hist[:] = 0
    state.ticks[0] = 0
    state.diag[:] = 0


@jit
def fw_mode(state: FirmwareState, k: FixedCoefficients) -> int:
    """The current :class:`Mode` (as an int)."""
    return 1 if state.ticks[0] >= k.warmup else 0


@jit_inline
def store_counted(diag: np.ndarray, x: int) -> int:
    """A state store: ``x`` saturated to int32, counted in ``diag[0]`` when it had to be.

    Scaling and overflow: keeps ``x``'s format; no rounding; the range analysis proves the
    stores never saturate (``Diag.STORE_SATURATIONS`` stays 0).
    """
    y = sat32(x)
    if y != x:
        diag[0] = count_up(diag[0])
    return y


@jit_inline
def _preset(acc: int, k: FixedCoefficients) -> int:
    """The integrator that makes the first RUN command the passive 0 N (bumpless transfer).

    Scaling and overflow: ``acc`` is the command accumulator before the integral term
    (``sh_u`` fractional bits, below ``2^62`` by the range analysis); ``-acc / ki``, rounded,
    is the integrator's top word (``f_eta`` fractional bits). It is saturated to the top
    word's bound ``eta_max / 2^eta_extra`` (exact: ``eta_max`` is a multiple of
    ``2^eta_extra``), then scaled by ``2^eta_extra`` to the int64 integrator. Equal to
    ``sat(q << eta_extra, +/-eta_max)``, but the product stays within ``+/-eta_max`` for any
    quotient, and no negative value is shifted left (undefined in C).
    """
    hi = k.eta_max >> k.eta_extra  # a positive value: the shift is exact and defined
    return scale_pow2(sat(div_round(-acc, k.ki), -hi, hi), k.eta_extra)


@jit_inline
def _command(s: np.ndarray, eta: np.ndarray, ticks: np.ndarray, diag: np.ndarray,
             k: FixedCoefficients) -> tuple[int, int]:
    """Force command [counts] and the saturation direction (+1, -1, 0) in RUN mode."""
    acc = k.u0
    for i in range(4):
        acc = mac(acc, k.ks[i], s[i])
    if ticks[0] == k.warmup:  # bumpless transfer into RUN
        eta[0] = _preset(acc, k)
    acc = mac(acc, k.ki, rshift_round(eta[0], k.eta_extra))
    u = rshift_round(acc, k.sh_u)
    if u > k.u_lim or u < -k.u_lim:
        diag[2] = count_up(diag[2])
        return sat(u, -k.u_lim, k.u_lim), 1 if u > 0 else -1
    return u, 0


@jit_inline
def fw_step(state: FirmwareState, acc_counts: int, pot_counts: int, k: FixedCoefficients
            ) -> int:
    """One 100 us sample: raw sensor counts in, force command [counts] out.

    Parameters
    ----------
    state : FirmwareState
        Updated in place.
    acc_counts, pot_counts : int
        Raw counts as they arrive (any integer: out-of-range values are clamped and
        counted).
    k : FixedCoefficients
        From :meth:`Calibration.coefficients`.

    Returns
    -------
    int
        The force command in counts, within ``[-u_lim, u_lim]``.

    Notes
    -----
    The state's arrays are handed to :func:`step_fields` one by one. Compiled, reading them
    from the NamedTuple inside the step's loops made the step twice as slow (0.24 against
    0.13 us in a compiled loop, ``firmware_step_us`` in ``BENCHMARKS.md``): numba's IR then
    holds hundreds of reference-count calls. Binding them to locals did not help; passing
    them as arguments of an inlined function did. The arithmetic is the same.
    """
    return step_fields(state.s, state.eta, state.u_hist, state.ticks, state.diag, state.work,
                       acc_counts, pot_counts, k, True, 0, 0)


@jit_inline
def step_fields(s: np.ndarray, eta: np.ndarray, u_hist: np.ndarray, ticks: np.ndarray,
                diag: np.ndarray, new: np.ndarray, acc_counts: int, pot_counts: int,
                k: FixedCoefficients, on_estimate: bool, e_offset: int, other_inc: int
                ) -> int:
    """:func:`fw_step` on the fields of its :class:`FirmwareState`, with the integrator's
    source: ``on_estimate`` integrates the estimate's error ``E0 + e_offset + CE s``
    (:func:`fw_step`: ``e_offset`` 0), otherwise the increment ``other_inc`` given in the
    integrator's int64 format (the laser's, :mod:`firmware_model.laser_fixed`; 0: none).

    Scaling and overflow: ``e_offset`` has the format of ``E0`` (``f_eta + eta_extra +
    sh_e`` fractional bits) and ``other_inc`` that of the integrator (``f_eta + eta_extra``);
    their ranges are in the laser calibration's proof. Both go through the same anti-windup
    and saturation as the estimate's increment.
    """
    acc_in = sat(acc_counts, -k.acc_max, k.acc_max)
    pot_in = sat(pot_counts, 0, k.pot_max)
    if acc_in != acc_counts or pot_in != pot_counts:
        diag[1] = count_up(diag[1])
    running = ticks[0] >= k.warmup
    u, sat_dir = 0, 0
    if running:
        u, sat_dir = _command(s, eta, ticks, diag, k)
    if k.delay == 0:
        u_act, u_meas = u, u_hist[0]
    else:
        u_act, u_meas = u_hist[0], u_hist[1]
    e = k.e0 + e_offset
    for i in range(4):
        e = mac(e, k.ce[i], s[i])
    for i in range(4):
        acc = k.bias[i]
        for j in range(4):
            acc = mac(acc, k.a[i, j], s[j])
        acc = mac(acc, k.b[i, 0], u_act)
        acc = mac(acc, k.b[i, 1], u_meas)
        acc = mac(acc, k.b[i, 2], acc_in)
        acc = mac(acc, k.b[i, 3], pot_in)
        new[i] = store_counted(diag, rshift_round(acc, k.sh_x[i]))
    for i in range(4):
        s[i] = new[i]
    inc = rshift_round(e, k.sh_e) if on_estimate else other_inc
    # anti-windup: while clamped, integrate only what moves the command back inside
    unwinds = (k.ki > 0) == (inc > 0) if sat_dir < 0 else (k.ki > 0) == (inc < 0)
    if running and inc != 0 and (sat_dir == 0 or unwinds):
        total = eta[0] + inc
        clamped = sat(total, -k.eta_max, k.eta_max)
        if clamped != total:
            diag[0] = count_up(diag[0])
        eta[0] = clamped
    u_hist[1] = u_hist[0]
    u_hist[0] = u
    ticks[0] = count_up(ticks[0])  # saturates: a wrapped count would re-enter the warm-up
    return u


@jit
def fw_step_many(state: FirmwareState, acc_counts: np.ndarray, pot_counts: np.ndarray,
                 k: FixedCoefficients, out: np.ndarray) -> None:
    """:func:`fw_step` over a block of samples (replay, benchmarks): ``out[i]`` the command."""
    for i in range(acc_counts.shape[0]):
        out[i] = fw_step(state, acc_counts[i], pot_counts[i], k)

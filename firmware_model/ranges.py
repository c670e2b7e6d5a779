"""Range analysis: worst-case bounds of every state, product and accumulator, and the formats.

The observer is a stable linear recursion driven by bounded inputs: the sensor counts are
clamped to their ranges and the force is saturated, so for *every* input sequence

    |x_i[k]| <= sum_k |(Phi^k (G w_mid + bias))_i| + sum_m l1_im * rad_m + l1_i^round / 2

where ``w_mid``, ``rad`` are the centres and half-widths of the input ranges and
``l1_im = sum_k |(Phi^k G)_im|`` is the l1 norm of the impulse response from input ``m`` to
state ``i``. The last term covers the firmware's rounding (at most half an LSB per store).
The sums run until ``|Phi^k|`` falls below ``1e-18`` (the tail is then below the rounding).
With conditional integration the integrator changes only while the command is not
saturated or while its change moves a clamped command back inside, which in both cases
keeps ``|K_I eta| <= u_lim + |u*| + sum |K_S,i| B_i`` plus one increment; the firmware also
clamps it there.

:func:`observer_error_bound` bounds the fixed-point observer's deviation from the float one
on the same inputs: the coefficient errors times the signal bounds plus half an LSB of
rounding per store, propagated by the l1 norm of the observer.

:func:`choose_formats` turns the bounds into formats: each state gets the most fractional
bits that keep ``bound * 2^headroom`` within int32, each accumulator's shift is the largest
for which every coefficient fits int32 and the accumulator's worst case stays below
``2^(63 - headroom)``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from firmware_model.discretise import DiscreteController
from firmware_model.errors import FirmwareError
from plant_sim.jit import jit

HEADROOM_BITS = 1
"""Bits kept free above every proven bound (a factor 2 of margin)."""

_INT32 = 2**31 - 1
_INT64 = 2**63 - 1


class RangeError(FirmwareError):
    """No fixed-point format satisfies the bounds (the design cannot be quantised)."""


@dataclass(frozen=True)
class InputRanges:
    """Ranges of the four observer inputs: ``u_act``, ``u_meas`` [N counts], acc, pot."""

    lo: tuple[float, float, float, float]
    hi: tuple[float, float, float, float]

    @classmethod
    def of(cls, dc: DiscreteController, *, force_lsb_n: float) -> InputRanges:
        """The ranges the firmware enforces for controller ``dc``."""
        u = dc.force_limit / force_lsb_n
        return cls((-u, -u, -dc.acc_max, 0.0), (u, u, dc.acc_max, dc.pot_max))

    @property
    def mid(self) -> np.ndarray:
        """Centres of the ranges."""
        return 0.5 * (np.array(self.lo) + np.array(self.hi))

    @property
    def rad(self) -> np.ndarray:
        """Half-widths of the ranges."""
        return 0.5 * (np.array(self.hi) - np.array(self.lo))

    @property
    def max_abs(self) -> np.ndarray:
        """Largest magnitude of each input."""
        return np.maximum(np.abs(self.lo), np.abs(self.hi))


@jit
def _l1_loop(phi: np.ndarray, g: np.ndarray, drive: np.ndarray, l1_g: np.ndarray,
             l1_drive: np.ndarray, l1_round: np.ndarray) -> int:
    power = np.eye(phi.shape[0])
    for k in range(100_000_000):
        l1_g += np.abs(power @ g)
        l1_drive += np.abs(power @ drive)
        l1_round += np.abs(power).sum(axis=1)
        power = phi @ power
        if np.abs(power).max() < 1e-18:
            return k + 1
    return -1


def l1_sums(phi: np.ndarray, g: np.ndarray, drive: np.ndarray) -> tuple[
    np.ndarray, np.ndarray, np.ndarray
]:
    """``sum_k |Phi^k G|``, ``sum_k |Phi^k drive|`` and ``sum_k |Phi^k| 1`` (row sums).

    Raises
    ------
    RangeError
        If ``Phi`` is not stable (the sums do not converge).
    """
    rho = max(abs(np.linalg.eigvals(phi)))
    if not rho < 1.0:
        raise RangeError(f"observer matrix is not stable: spectral radius {rho!r} >= 1")
    n = phi.shape[0]
    l1_g = np.zeros(g.shape)
    l1_drive, l1_round = np.zeros(n), np.zeros(n)
    terms = _l1_loop(np.ascontiguousarray(phi, dtype=float), np.ascontiguousarray(g, dtype=float),
                     np.ascontiguousarray(drive, dtype=float), l1_g, l1_drive, l1_round)
    if terms < 0:
        raise RangeError("impulse-response sums did not converge")
    return l1_g, l1_drive, l1_round


@dataclass(frozen=True)
class Bounds:
    """Worst-case magnitudes of the controller's physical quantities."""

    state: tuple[float, ...]  # |x^_i| in physical units
    eta: float  # |eta| [m s]
    eta_increment: float  # |T_s (C_e x^ - r~)|


def physical_bounds(dc: DiscreteController, ranges: InputRanges, *,
                    rounding_lsb: np.ndarray | None = None) -> Bounds:
    """Bounds of the states and the integrator for every admissible input sequence.

    ``rounding_lsb`` (per state, physical units) adds half an LSB of rounding per step.
    """
    drive = dc.g_in @ ranges.mid + dc.bias
    l1_g, l1_drive, l1_round = l1_sums(dc.phi, dc.g_in, drive)
    state = l1_drive + l1_g @ ranges.rad
    if rounding_lsb is not None:
        state = state + 0.5 * l1_round * np.max(rounding_lsb)
    inc = float(np.abs(dc.ts_ce) @ state + abs(dc.eta_bias))
    u_lim = float(ranges.max_abs[0])
    eta = (u_lim + abs(dc.u_star) + float(np.abs(dc.k_s) @ state)) / abs(dc.k_i) + inc
    return Bounds(tuple(float(b) for b in state), eta, inc)


@jit
def _switching_loop(phi: np.ndarray, gs: np.ndarray, drives: np.ndarray, rad: np.ndarray,
                    state: np.ndarray, l1_round: np.ndarray) -> int:
    power = np.eye(phi.shape[0])
    for k in range(100_000_000):
        worst = np.zeros(phi.shape[0])
        for p in range(gs.shape[0]):
            term = np.abs(power @ drives[p]) + np.abs(power @ gs[p]) @ rad
            worst = np.maximum(worst, term)
        state += worst
        l1_round += np.abs(power).sum(axis=1)
        power = phi @ power
        if np.abs(power).max() < 1e-18:
            return k + 1
    return -1


def switching_bounds(dcs: Sequence[DiscreteController], ranges: InputRanges, *,
                     rounding_lsb: np.ndarray | None = None,
                     phi: np.ndarray | None = None) -> Bounds:
    """Bounds of the states and the integrator of a controller whose tables move, at any
    time and as fast as they like, among ``dcs`` and every table between two of them.

    The tables must share the observer's dynamics ``Phi`` (the study's schedule does:
    only its input row and offsets change with speed); then
    ``x[n] = sum_k Phi^k (G[n-k] w[n-k] + bias[n-k])`` and each lag's term is bounded by its
    worst table: ``|x| <= sum_k max_p (|Phi^k (G_p w_mid + bias_p)| + |Phi^k G_p| rad)``.
    A table between two points is their convex combination, and ``|.|`` of an affine
    function is convex, so the worst is at a point. With one table it is
    :func:`physical_bounds`' bound. The integrator's bound takes the largest ``|u*|`` and
    ``|K_S|`` and the smallest ``|K_I|`` of the points (every ``K_I`` of one sign).

    ``phi`` replaces every table's own ``Phi`` (the format choice passes the first's when
    the float tables differ only by the Riccati solutions' rounding; the proof on the
    quantised tables, whose ``Phi`` are integers, passes none).

    Raises
    ------
    RangeError
        Tables with different ``Phi`` (their bound needs a common contractive norm, not
        attempted), ``K_I`` of both signs, or an unstable ``Phi``.
    """
    if phi is None:
        phi = dcs[0].phi
        if any(not np.array_equal(dc.phi, phi) for dc in dcs):
            raise RangeError("a switching bound needs the same observer dynamics Phi in "
                             "every table; these tables differ in Phi")
    k_i = np.array([float(dc.k_i) for dc in dcs])
    if not (np.all(k_i > 0) or np.all(k_i < 0)):
        raise RangeError(f"the integral gains of a schedule must share one sign, got {k_i}")
    l1_sums(phi, dcs[0].g_in, np.zeros(phi.shape[0]))  # refuses an unstable Phi
    gs = np.ascontiguousarray([dc.g_in for dc in dcs], dtype=float)
    drives = np.ascontiguousarray([dc.g_in @ ranges.mid + dc.bias for dc in dcs], dtype=float)
    state, l1_round = np.zeros(phi.shape[0]), np.zeros(phi.shape[0])
    if _switching_loop(np.ascontiguousarray(phi, dtype=float), gs, drives,
                       np.ascontiguousarray(ranges.rad, dtype=float), state, l1_round) < 0:
        raise RangeError("impulse-response sums did not converge")
    if rounding_lsb is not None:
        state = state + 0.5 * l1_round * np.max(rounding_lsb)
    inc = max(float(np.abs(dc.ts_ce) @ state + abs(dc.eta_bias)) for dc in dcs)
    u_star = max(abs(dc.u_star) for dc in dcs)
    k_s = np.max([np.abs(dc.k_s) for dc in dcs], axis=0)
    eta = (float(ranges.max_abs[0]) + u_star + float(k_s @ state)) / float(np.min(np.abs(k_i)))
    return Bounds(tuple(float(b) for b in state), eta + inc, inc)


def observer_error_bound(dc: DiscreteController, eff: DiscreteController,
                         ranges: InputRanges, *, lsb: np.ndarray) -> np.ndarray:
    """Bound of ``|x^_fixed - x^_float|`` per state, for the same inputs and force history.

    Parameters
    ----------
    dc, eff : DiscreteController
        The float realisation and the one the integers stand for.
    ranges : InputRanges
        Input ranges.
    lsb : numpy.ndarray
        State LSBs in physical units (rounding of the stores).
    """
    bounds = physical_bounds(dc, ranges, rounding_lsb=lsb)
    per_step = (np.abs(eff.phi - dc.phi) @ np.array(bounds.state)
                + np.abs(eff.g_in - dc.g_in) @ ranges.max_abs + np.abs(eff.bias - dc.bias)
                + 0.5 * lsb)
    l1_g, _, _ = l1_sums(dc.phi, np.eye(4), np.zeros(4))
    return np.asarray(l1_g @ per_step)


def frac_bits_for(bound: float, *, word: int = 32, headroom: int = HEADROOM_BITS) -> int:
    """Most fractional bits such that ``bound * 2^(f + headroom)`` fits a signed word."""
    if not bound > 0:
        raise RangeError(f"bound must be > 0, got {bound!r}")
    return math.floor(math.log2((2 ** (word - 1) - 1) / bound)) - headroom


def shift_for(coefs: np.ndarray, operand_max: np.ndarray, constant: float, *,
              headroom: int = HEADROOM_BITS) -> int:
    """Largest shift ``sh`` for an accumulator ``sum coef_j * 2^sh * operand_j + const * 2^sh``.

    Every scaled coefficient must fit int32 and the worst-case accumulator
    ``2^(63 - headroom)``.
    """
    for sh in range(62, -1, -1):
        scaled = np.round(coefs * 2.0**sh)
        if np.abs(scaled).max() > _INT32:
            continue
        worst = float(np.abs(scaled) @ operand_max) + abs(constant) * 2.0**sh + 2.0**sh
        if worst < 2.0 ** (63 - headroom):
            return sh
    raise RangeError("no accumulator shift keeps the coefficients within int32")

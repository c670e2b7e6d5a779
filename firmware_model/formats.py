"""The firmware's number formats, chosen for one realisation or for several at once.

:func:`formats_for` turns the range analysis (:mod:`firmware_model.ranges`) of one or more
:class:`~firmware_model.discretise.DiscreteController` into one :class:`Formats`: the
fractional bits of every state and of the integrator, and the shift of every accumulator.
For several realisations (the points of a speed schedule and the speeds between them,
:mod:`firmware_model.schedule_cal`) it takes, for each quantity, the format that holds all of
them: the fewest fractional bits any of them needs, alone or (when they share one observer
dynamics, as the study's schedule does) while the tables switch among them at any rate, and
for each accumulator the shift chosen for the largest magnitude every coefficient and
constant takes at any of them. A table
interpolated between two of them has every coefficient between theirs, so no larger
magnitude, and the same shifts hold it. For one realisation it is exactly its own analysis.

:func:`quantised_fields` rounds a realisation's coefficients in given formats: the integer
fields of :class:`~firmware_model.calibration.Calibration` (see its module docstring for
the arithmetic they feed).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from firmware_model.discretise import ActuatorSpec, DiscreteController
from firmware_model.errors import FirmwareError
from firmware_model.ranges import (
    Bounds,
    InputRanges,
    frac_bits_for,
    physical_bounds,
    shift_for,
    switching_bounds,
)

ETA_EXTRA_BITS = 30
"""Fractional bits of the int64 integrator below its int32 top word."""


@dataclass(frozen=True)
class Formats:
    """Fractional bits and accumulator shifts shared by every table they quantise.

    ``state_frac_bits`` per observer state, ``eta_frac_bits`` of the integrator's int32 top
    word, ``eta_hi_max`` the bound of that top word [counts], ``obs_shift`` per observer row,
    ``u_shift`` of the command and ``e_shift`` of the integrator increment.
    """

    state_frac_bits: tuple[int, ...]
    eta_frac_bits: int
    eta_hi_max: int
    obs_shift: tuple[int, ...]
    u_shift: int
    e_shift: int


class FormatsError(FirmwareError):
    """Realisations that cannot share formats (none given, or of different limits)."""


PHI_SHARED_REL = 1e-6
"""Float observer matrices this close (relative to their largest entry) count as one
dynamics for the format choice: they differ by the Riccati solutions' rounding."""


def _bounds(dcs: Sequence[DiscreteController], ranges: InputRanges,
            rounding_lsb: np.ndarray | None = None) -> list[Bounds]:
    """Each realisation's own bounds and, for several sharing one observer dynamics, the
    bound while the tables switch among them (:func:`~firmware_model.ranges.switching_bounds`)."""
    out = [physical_bounds(dc, ranges, rounding_lsb=rounding_lsb) for dc in dcs]
    phi = dcs[0].phi
    scale = float(np.max(np.abs(phi)))
    if len(dcs) > 1 and all(float(np.max(np.abs(dc.phi - phi))) <= PHI_SHARED_REL * scale
                            for dc in dcs):
        out.append(switching_bounds(dcs, ranges, rounding_lsb=rounding_lsb, phi=phi))
    return out


def _state_formats(dcs: Sequence[DiscreteController], ranges: InputRanges
                   ) -> tuple[np.ndarray, int, np.ndarray, int]:
    """Fractional bits of the states and the integrator, state maxima [counts], top-word
    bound: the worst of :func:`_bounds` (two passes: the second includes the stores'
    rounding)."""
    fx = np.min([[frac_bits_for(b) for b in bounds.state] for bounds in _bounds(dcs, ranges)],
                axis=0)
    bounds = _bounds(dcs, ranges, rounding_lsb=2.0 ** -fx.astype(float))
    state = np.max([b.state for b in bounds], axis=0)
    fx = np.array([frac_bits_for(b) for b in state])
    eta = max(b.eta for b in bounds)
    f_eta = frac_bits_for(eta)
    return fx, f_eta, state * 2.0**fx, math.ceil(eta * 2.0**f_eta)


def _rows(dc: DiscreteController, fx: np.ndarray, f_eta: int, lsb_u: float
          ) -> list[tuple[np.ndarray, float]]:
    """Each accumulator's coefficients and constant before its shift: observer rows 0-3
    (state then input coefficients), the command, the integrator increment."""
    rows = [(np.concatenate([dc.phi[i] * 2.0 ** (fx[i] - fx), dc.g_in[i] * 2.0 ** fx[i]]),
             float(dc.bias[i] * 2.0 ** fx[i])) for i in range(4)]
    rows.append((np.concatenate([dc.k_s * 2.0**-fx, [dc.k_i * 2.0**-f_eta]]) / lsb_u,
                 float(dc.u_star / lsb_u)))
    f_eta64 = f_eta + ETA_EXTRA_BITS
    rows.append((dc.ts_ce * 2.0 ** (f_eta64 - fx), float(dc.eta_bias * 2.0**f_eta64)))
    return rows


def formats_for(dcs: Sequence[DiscreteController], *, actuator: ActuatorSpec) -> Formats:
    """The formats that hold every realisation of ``dcs`` (see the module docstring).

    Raises
    ------
    FormatsError
        If ``dcs`` is empty or its realisations differ in a limit the formats rest on
        (force limit, sensor ranges).
    firmware_model.ranges.RangeError
        If no shift keeps an accumulator's coefficients within int32.
    """
    if not dcs:
        raise FormatsError("formats need at least one realisation, got none")
    limits = {(dc.force_limit, dc.acc_max, dc.pot_max) for dc in dcs}
    if len(limits) > 1:
        raise FormatsError(f"realisations sharing formats must share their force limit and "
                           f"sensor ranges, got {sorted(limits)}")
    ranges = InputRanges.of(dcs[0], force_lsb_n=actuator.lsb_n)  # the same for every one
    fx, f_eta, s_max, eta_hi_max = _state_formats(dcs, ranges)
    per_dc = [_rows(dc, fx, f_eta, actuator.lsb_n) for dc in dcs]
    operands = [np.concatenate([s_max, ranges.max_abs])] * 4
    operands += [np.concatenate([s_max, [eta_hi_max]]), s_max]
    shifts = []
    for k, ops in enumerate(operands):
        coefs = np.max([np.abs(rows[k][0]) for rows in per_dc], axis=0)
        const = max(abs(rows[k][1]) for rows in per_dc)
        shifts.append(shift_for(coefs, ops, const))
    return Formats(state_frac_bits=tuple(int(f) for f in fx), eta_frac_bits=int(f_eta),
                   eta_hi_max=int(eta_hi_max), obs_shift=tuple(shifts[:4]),
                   u_shift=shifts[4], e_shift=shifts[5])


def rounded_at(x: np.ndarray | float, bits: int) -> np.ndarray:
    """``x * 2^bits`` rounded to nearest (ties to even), as floats."""
    return np.round(np.asarray(x, dtype=float) * 2.0**bits)


def int_tuple(a: np.ndarray) -> tuple[int, ...]:
    """The entries of ``a``, flattened, as Python ints."""
    return tuple(int(v) for v in np.asarray(a).ravel())


def quantised_fields(dc: DiscreteController, fmt: Formats, *, actuator: ActuatorSpec
                     ) -> dict[str, Any]:
    """``dc``'s coefficients rounded to nearest in ``fmt``, with its formats and limits:
    the integer fields of a :class:`~firmware_model.calibration.Calibration`."""
    fx = np.array(fmt.state_frac_bits)
    rows = _rows(dc, fx, fmt.eta_frac_bits, actuator.lsb_n)
    sh_x = fmt.obs_shift
    (u_coefs, u_const), (e_coefs, e_const) = rows[4], rows[5]
    return {
        "state_frac_bits": fmt.state_frac_bits, "eta_frac_bits": fmt.eta_frac_bits,
        "obs_shift": sh_x, "u_shift": fmt.u_shift, "e_shift": fmt.e_shift,
        "a": tuple(int_tuple(rounded_at(rows[i][0][:4], sh_x[i])) for i in range(4)),
        "b": tuple(int_tuple(rounded_at(rows[i][0][4:], sh_x[i])) for i in range(4)),
        "bias": tuple(int(rounded_at(rows[i][1], sh_x[i])) for i in range(4)),
        "ks": int_tuple(rounded_at(u_coefs[:4], fmt.u_shift)),
        "ki": int(rounded_at(u_coefs[4], fmt.u_shift)),
        "u0": int(rounded_at(u_const, fmt.u_shift)),
        "ce": int_tuple(rounded_at(e_coefs, fmt.e_shift)),
        "e0": int(rounded_at(e_const, fmt.e_shift)),
        "eta_max": fmt.eta_hi_max << ETA_EXTRA_BITS,
        "u_lim": round(dc.force_limit / actuator.lsb_n),
        "acc_max": int(dc.acc_max), "pot_max": int(dc.pot_max),
    }

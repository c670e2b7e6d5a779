"""A controller of any size in the firmware's arithmetic: its bounds, formats and integers.

The quarter car's fixed-point design (:mod:`firmware_model.ranges`,
:mod:`firmware_model.formats`) written for ``n`` observer states, ``n_u`` actuators,
``n_y`` sensors and ``n_e`` integrators, so that one analysis serves both cars: the quarter
car's (:func:`mimo_from_discrete`, 4/1/2/1, whose formats and integers this module
reproduces exactly: ``tests/test_mimo.py``) and the half car's
(:mod:`firmware_model.half_counts`, 8/2/4/2). The realisation, counts in::

    x^[k+1] = Phi x^[k] + G [u_act; u_meas; y] + bias        (y: raw sensor counts)
    u[k]    = u* + K_S x^[k] + K_I eta[k]                    (each saturated at u_lim)
    eta[k+1] = eta[k] + T_s C_e x^[k] + eta_bias - T_s r~[k]  (frozen while any u saturates)

``r~`` the set points' deviations from the design point's, an input of the firmware in
:data:`REF_LSB_M` counts (the half car's set points move with speed; the quarter car's is
constant, ``n_ref`` 0).

The arithmetic (the quarter car's, :mod:`firmware_model.calibration`): int32 states with
``f_x[i]`` fractional bits, each observer row an int64 accumulator of int32 coefficients
shifted right by ``sh_x[i]``; the command rows shifted by ``sh_u[j]``; each integrator an
int64 whose int32 top word has ``f_eta[m]`` fractional bits (``ETA_EXTRA_BITS`` below it),
its increment row shifted by ``sh_e[m]``.

Bounds (the quarter car's argument, row by row): the observer is a stable linear recursion
of clamped inputs, so each state is bounded by the l1 norms of its impulse responses;
with every integrator frozen while any command saturates, an integrator changes only while
every ``|u_j| <= u_lim``, so ``|eta| <= |K_I^-1| (u_lim + |u*| + |K_S| B_x) + |increment|``
(for one integrator ``|K_I^-1| = 1 / |k_i|``: the quarter car's bound).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from firmware_model.discretise import ActuatorSpec, DiscreteController
from firmware_model.errors import FirmwareError
from firmware_model.formats import ETA_EXTRA_BITS, int_tuple, rounded_at
from firmware_model.ranges import frac_bits_for, l1_sums, shift_for

REF_LSB_M = 1e-6
"""Metres per count of a set point handed to the firmware (1 um; an assumption of this
design step, before the half car's frames exist)."""


class MimoError(FirmwareError):
    """A realisation whose dimensions or ranges do not fit together."""


@dataclass(frozen=True)
class MimoController:
    """A float realisation, counts in (module docstring); ``lo``/``hi`` the ranges the
    firmware clamps ``[u_act; u_meas; y]`` to (force counts, sensor counts), ``ref_max``
    the largest ``|r~|`` [counts of :data:`REF_LSB_M`]; ``force_lsb_n`` N per force count."""

    phi: np.ndarray  # (n, n)
    g_in: np.ndarray  # (n, 2 n_u + n_y), per count of each input
    bias: np.ndarray  # (n,)
    k_s: np.ndarray  # (n_u, n)
    k_i: np.ndarray  # (n_u, n_e)
    u_star: np.ndarray  # (n_u,) [N]
    ts_ce: np.ndarray  # (n_e, n)
    eta_bias: np.ndarray  # (n_e,)
    ts: float
    u_lim_n: float
    lo: np.ndarray
    hi: np.ndarray
    force_lsb_n: float
    ref_max: float = 0.0

    def __post_init__(self) -> None:
        n, n_u, n_e = self.phi.shape[0], self.k_s.shape[0], self.ts_ce.shape[0]
        shapes = {"phi": (self.phi.shape, (n, n)), "k_s": (self.k_s.shape, (n_u, n)),
                  "k_i": (self.k_i.shape, (n_u, n_e)), "bias": (self.bias.shape, (n,)),
                  "u_star": (self.u_star.shape, (n_u,)), "ts_ce": (self.ts_ce.shape, (n_e, n)),
                  "eta_bias": (self.eta_bias.shape, (n_e,)),
                  "lo": (self.lo.shape, (self.g_in.shape[1],)),
                  "hi": (self.hi.shape, (self.g_in.shape[1],))}
        bad = [f"{k} {got} (expected {want})" for k, (got, want) in shapes.items() if got != want]
        if bad or self.g_in.shape[0] != n or self.g_in.shape[1] < 2 * n_u or n_e != n_u:
            raise MimoError(f"a realisation's dimensions must agree (one integrator per "
                            f"actuator), got {', '.join(bad) or self.g_in.shape}")

    @property
    def n_inputs(self) -> int:
        return int(self.g_in.shape[1])

    @property
    def mid(self) -> np.ndarray:
        return 0.5 * (self.lo + self.hi)

    @property
    def rad(self) -> np.ndarray:
        return 0.5 * (self.hi - self.lo)

    @property
    def max_abs(self) -> np.ndarray:
        return np.maximum(np.abs(self.lo), np.abs(self.hi))


@dataclass(frozen=True)
class MimoBounds:
    """Worst-case magnitudes: each state (physical units), each integrator [m s] and its
    increment per sample."""

    state: np.ndarray
    eta: np.ndarray
    increment: np.ndarray


@dataclass(frozen=True)
class MimoFormats:
    """The fractional bits of the states and the integrators' top words, the top words'
    bounds [counts] and every accumulator's shift (module docstring)."""

    state_frac_bits: tuple[int, ...]
    eta_frac_bits: tuple[int, ...]
    eta_hi_max: tuple[int, ...]
    obs_shift: tuple[int, ...]
    u_shift: tuple[int, ...]
    e_shift: tuple[int, ...]


def mimo_from_discrete(dc: DiscreteController, *, actuator: ActuatorSpec) -> MimoController:
    """The quarter car's realisation as a controller of this module (one actuator, two
    sensors, one integrator, no set-point input)."""
    u = dc.force_limit / actuator.lsb_n
    per_count = np.array([actuator.lsb_n, actuator.lsb_n, 1.0, 1.0])  # its u columns: per N
    return MimoController(
        phi=dc.phi, g_in=dc.g_in * per_count, bias=dc.bias, k_s=dc.k_s[None, :],
        k_i=np.array([[dc.k_i]]), u_star=np.array([dc.u_star]), ts_ce=dc.ts_ce[None, :],
        eta_bias=np.array([dc.eta_bias]), ts=dc.ts, u_lim_n=dc.force_limit,
        lo=np.array([-u, -u, -dc.acc_max, 0.0]), hi=np.array([u, u, dc.acc_max, dc.pot_max]),
        force_lsb_n=actuator.lsb_n)


def mimo_bounds(c: MimoController, *, rounding_lsb: np.ndarray | None = None) -> MimoBounds:
    """The bounds of every admissible input sequence (module docstring); ``rounding_lsb``
    (per state, physical units) adds half an LSB of rounding per store.

    Raises
    ------
    firmware_model.ranges.RangeError
        An observer that is not stable.
    """
    drive = c.g_in @ c.mid + c.bias
    l1_g, l1_drive, l1_round = l1_sums(c.phi, c.g_in, drive)
    state = l1_drive + l1_g @ c.rad
    if rounding_lsb is not None:
        state = state + 0.5 * l1_round * np.max(rounding_lsb)
    inc = np.abs(c.ts_ce) @ state + np.abs(c.eta_bias) + c.ts * c.ref_max * REF_LSB_M
    u_lim = c.u_lim_n / c.force_lsb_n
    held = u_lim + np.abs(c.u_star / c.force_lsb_n) + np.abs(c.k_s / c.force_lsb_n) @ state
    eta = np.abs(np.linalg.inv(c.k_i / c.force_lsb_n)) @ held + inc
    return MimoBounds(state=state, eta=eta, increment=inc)


def _rows(c: MimoController, fx: np.ndarray, f_eta: np.ndarray
          ) -> list[tuple[np.ndarray, float]]:
    """Each accumulator's coefficients and constant before its shift: the observer rows,
    the command rows, the increment rows (with the set point's column when it has one)."""
    rows = [(np.concatenate([c.phi[i] * 2.0 ** (fx[i] - fx), c.g_in[i] * 2.0 ** fx[i]]),
             float(c.bias[i] * 2.0 ** fx[i])) for i in range(fx.size)]
    for j in range(c.k_s.shape[0]):
        rows.append((np.concatenate([c.k_s[j] * 2.0**-fx, c.k_i[j] * 2.0**-f_eta])
                     / c.force_lsb_n, float(c.u_star[j] / c.force_lsb_n)))
    for m in range(f_eta.size):
        f64 = f_eta[m] + ETA_EXTRA_BITS
        ref = [-c.ts * REF_LSB_M * 2.0**f64] if c.ref_max else []
        rows.append((np.concatenate([c.ts_ce[m] * 2.0 ** (f64 - fx), ref]),
                     float(c.eta_bias[m] * 2.0**f64)))
    return rows


def mimo_formats(c: MimoController) -> MimoFormats:
    """The formats of ``c`` (two passes, the second with the stores' rounding, as the
    quarter car's :func:`~firmware_model.formats.formats_for` of one realisation)."""
    first = mimo_bounds(c)
    fx = np.array([frac_bits_for(b) for b in first.state])
    b = mimo_bounds(c, rounding_lsb=2.0 ** -fx.astype(float))
    fx = np.array([frac_bits_for(v) for v in b.state])
    f_eta = np.array([frac_bits_for(v) for v in b.eta])
    s_max = b.state * 2.0**fx
    eta_hi = np.array([math.ceil(v * 2.0**f) for v, f in zip(b.eta, f_eta, strict=True)])
    rows = _rows(c, fx, f_eta)
    n, n_u = fx.size, c.k_s.shape[0]
    ops = [np.concatenate([s_max, c.max_abs])] * n + [np.concatenate([s_max, eta_hi])] * n_u
    ops += [np.concatenate([s_max, [c.ref_max] if c.ref_max else []])] * f_eta.size
    shifts = [shift_for(np.abs(coefs), op, const) for (coefs, const), op in zip(rows, ops,
                                                                                 strict=True)]
    return MimoFormats(state_frac_bits=int_tuple(fx), eta_frac_bits=int_tuple(f_eta),
                       eta_hi_max=int_tuple(eta_hi), obs_shift=tuple(shifts[:n]),
                       u_shift=tuple(shifts[n:n + n_u]), e_shift=tuple(shifts[n + n_u:]))


def quantise_mimo(c: MimoController, fmt: MimoFormats) -> dict[str, Any]:
    """``c``'s coefficients rounded to nearest in ``fmt``: the integer tables (``a``,
    ``b``, ``bias`` per observer row; ``ks``, ``ki``, ``u0`` per command row; ``ce``,
    ``e0`` and, with a set-point input, ``er`` per increment row), with the formats and
    limits."""
    fx, f_eta = np.array(fmt.state_frac_bits), np.array(fmt.eta_frac_bits)
    rows = _rows(c, fx, f_eta)
    n, n_u = fx.size, c.k_s.shape[0]
    obs, cmd, inc = rows[:n], rows[n:n + n_u], rows[n + n_u:]
    sh_x, sh_u, sh_e = fmt.obs_shift, fmt.u_shift, fmt.e_shift
    return {
        "dims": {"states": n, "actuators": n_u, "sensors": c.n_inputs - 2 * n_u,
                 "integrators": int(f_eta.size),
                 "set_point_inputs": int(f_eta.size) if c.ref_max else 0},
        "state_frac_bits": fmt.state_frac_bits, "eta_frac_bits": fmt.eta_frac_bits,
        "obs_shift": sh_x, "u_shift": sh_u, "e_shift": sh_e,
        "a": tuple(int_tuple(rounded_at(obs[i][0][:n], sh_x[i])) for i in range(n)),
        "b": tuple(int_tuple(rounded_at(obs[i][0][n:], sh_x[i])) for i in range(n)),
        "bias": tuple(int(rounded_at(obs[i][1], sh_x[i])) for i in range(n)),
        "ks": tuple(int_tuple(rounded_at(cmd[j][0][:n], sh_u[j])) for j in range(n_u)),
        "ki": tuple(int_tuple(rounded_at(cmd[j][0][n:], sh_u[j])) for j in range(n_u)),
        "u0": tuple(int(rounded_at(cmd[j][1], sh_u[j])) for j in range(n_u)),
        "ce": tuple(int_tuple(rounded_at(inc[m][0][:n], sh_e[m])) for m in range(len(inc))),
        "er": tuple(int_tuple(rounded_at(inc[m][0][n:], sh_e[m])) for m in range(len(inc))),
        "e0": tuple(int(rounded_at(inc[m][1], sh_e[m])) for m in range(len(inc))),
        "eta_max": tuple(h << ETA_EXTRA_BITS for h in fmt.eta_hi_max),
        "u_lim": round(c.u_lim_n / c.force_lsb_n),
        "lo": int_tuple(np.round(c.lo)), "hi": int_tuple(np.round(c.hi)),
    }


def effective_mimo(c: MimoController, fields: dict[str, Any]) -> MimoController:
    """The float controller the integers of :func:`quantise_mimo` stand for (their
    coefficients scaled back; for the stability and error checks after quantisation)."""
    fx = np.array(fields["state_frac_bits"], dtype=float)
    f_eta = np.array(fields["eta_frac_bits"], dtype=float)
    sh_x = np.array(fields["obs_shift"], dtype=float)[:, None]
    sh_u = np.array(fields["u_shift"], dtype=float)[:, None]
    sh_e = np.array(fields["e_shift"], dtype=float)[:, None]
    f64 = f_eta[:, None] + ETA_EXTRA_BITS
    a = np.array(fields["a"], dtype=float) * 2.0 ** (fx[None, :] - fx[:, None] - sh_x)
    b = np.array(fields["b"], dtype=float) * 2.0 ** (-fx[:, None] - sh_x)
    bias = np.array(fields["bias"], dtype=float) * 2.0 ** (-fx - sh_x[:, 0])
    lsb = c.force_lsb_n
    ks = np.array(fields["ks"], dtype=float) * 2.0 ** (fx[None, :] - sh_u) * lsb
    ki = np.array(fields["ki"], dtype=float) * 2.0 ** (f_eta[None, :] - sh_u) * lsb
    u0 = np.array(fields["u0"], dtype=float) * 2.0 ** -sh_u[:, 0] * lsb
    ce = np.array(fields["ce"], dtype=float) * 2.0 ** (fx[None, :] - f64 - sh_e)
    e0 = np.array(fields["e0"], dtype=float) * 2.0 ** (-f64[:, 0] - sh_e[:, 0])
    return MimoController(phi=a, g_in=b, bias=bias, k_s=ks, k_i=ki, u_star=u0, ts_ce=ce,
                          eta_bias=e0, ts=c.ts, u_lim_n=c.u_lim_n, lo=c.lo, hi=c.hi,
                          force_lsb_n=lsb, ref_max=c.ref_max)

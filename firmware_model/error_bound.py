"""A computed bound of the fixed-point firmware's deviation from its float reference.

``porpoise check`` runs the float controller and the firmware each in its own closed loop
with the plant (same scenario, same noise). Their difference ``e`` obeys, for a loop that
stays linear (no saturation, no clamp), the linear *error system* of the quantised loop,
``e[k+1] = M e[k] + sum_c b_c d_c[k]`` with ``M`` the closed loop of the ZOH plant and the
firmware's effective realisation (:func:`firmware_model.loop_analysis.discrete_closed_loop`,
state ``[x, x^, eta, u_{k-1}, u_{k-2}]``), and ``d_c`` the error injected at each point ``c``:

* ``x^_i`` store (``rshift_round`` by ``sh_x[i]``): half an LSB of state ``i``, ``2^-fx_i / 2``;
* the command (``rshift_round`` by ``sh_u``): half a force count; the integrator's top word
  (``rshift_round`` by ``eta_extra``) adds ``|K_I| 2^-f_eta / 2`` to it;
* the integrator increment (``rshift_round`` by ``sh_e``): ``2^-(f_eta + eta_extra) / 2``;
* each sensor's ADC: the two loops read different plant outputs, so their counts differ by
  the outputs' difference plus up to **one** LSB (each rounding within half an LSB);
* the coefficient quantisation: the firmware's tables are not the float ones, a systematic
  difference ``delta[k] = step_eff - step_float`` evaluated on the float run's own signals
  (:func:`firmware_model.error_replay.perturbation`), added to the same injection points.

For bounded injections ``|d_c| <= D_c`` the output ``y = C e`` is bounded by
``sum_c l1_c D_c`` with ``l1_c = sum_k |C M^k b_c|``, the l1 norm of the impulse response from
``c`` (attained by the input ``sign`` of the impulse response, reversed in time). The sums
reuse :func:`firmware_model.ranges.l1_sums` on ``M`` extended by one register per output.

The warm-up adds one term: the actuator is passive in both loops, so the plant is the same
and only the observers differ, by at most ``sum_k |Phi^k|`` times their injections. At the
bumpless entry into RUN that estimate error, mapped into the preset integrator
(``eta = -(u* + K_S x^) / K_I``, rounded by ``div_round``: half an LSB of the top word), is an
initial error whose effect is bounded by the impulse response's *peak* ``max_k |C M^k v|``.

The plant enters by its linearisation at the floor's design height, which is the same at
every speed (no aerodynamic stiffness at ``z_max``, errata point 6); its nonlinearity
around that point (the floor's curvature, the stall) is not in the bound.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from firmware_model.calibration import Calibration
from firmware_model.design import ControllerDesign
from firmware_model.errors import FirmwareError
from firmware_model.formats import ETA_EXTRA_BITS
from firmware_model.loop_analysis import discrete_closed_loop, tilde_realisation
from firmware_model.ranges import l1_sums

N_X, N_XH = 4, 4
XH0, ETA, U1 = N_X, N_X + N_XH, N_X + N_XH + 1
"""Indices in the loop's state: first estimate, integrator, the force acting (``u_{k-1}``)."""
OUTPUTS = ("height", "force")
CHANNELS = ("x0", "x1", "x2", "x3", "command", "integrator", "acc_adc", "pot_adc")
"""Injection points, in the order of :attr:`ErrorSystem.inject`'s columns."""
ENTRY = ("x0", "x1", "x2", "x3", "eta")
"""Directions of the error at the entry into RUN (:attr:`ErrorSystem.entry`)."""
ADC_LSBS = 1.0
"""The sensor counts of the two loops differ by at most one LSB beyond their outputs'."""
PEAK_TAIL = 1e-18
"""The impulse responses are followed until ``|M^k|`` falls below this (as ``l1_sums``)."""


class ErrorBoundError(FirmwareError):
    """The error system cannot be formed (an actuation delay other than one sample)."""


@dataclass(frozen=True)
class ErrorSystem:
    """The linear error system of one table: loop ``m``, outputs ``c`` (rows: height [m],
    force [N]), injection columns ``inject`` (:data:`CHANNELS`, per unit of each channel's
    magnitude) and entry directions ``entry`` (:data:`ENTRY`)."""

    m: np.ndarray
    c: np.ndarray
    inject: np.ndarray
    entry: np.ndarray
    phi: np.ndarray


def error_system(d: ControllerDesign, cal: Calibration) -> ErrorSystem:
    """The error system of the firmware running calibration ``cal`` (module docstring).

    Raises
    ------
    ErrorBoundError
        If the calibration's actuation delay is not one sample (the force acting is then
        the command of the same sample, with the rounding fed through; not formed here).
    """
    if cal.delay != 1:
        raise ErrorBoundError(f"the error system is formed for an actuation delay of 1 "
                              f"sample, got {cal.delay}")
    eff = cal.effective()
    r = tilde_realisation(eff, acc_lsb_mps2=cal.sensors["acc_lsb_g"] * d.params.car.g,
                          pot_lsb_m=cal.sensors["pot_lsb_m"])
    m = discrete_closed_loop(d, r, ts=cal.sample_time_s, delay=cal.delay)
    n = m.shape[0]
    c = np.zeros((len(OUTPUTS), n))
    c[0, :N_X] = d.model.Ce[0]
    c[1, U1] = 1.0
    inject = np.zeros((n, len(CHANNELS)))
    for i in range(N_XH):
        inject[XH0 + i, i] = 1.0
    inject[U1, 4] = 1.0
    inject[ETA, 5] = 1.0
    inject[XH0:ETA, 6] = r.g_y[:, 0]
    inject[XH0:ETA, 7] = r.g_y[:, 1]
    entry = np.zeros((n, len(ENTRY)))
    for i in range(N_XH):
        entry[XH0 + i, i] = 1.0
        entry[ETA, i] = -r.k_s[i] / r.k_i  # the preset integrator follows the estimate
    entry[ETA, 4] = 1.0
    return ErrorSystem(m=m, c=c, inject=inject, entry=entry, phi=eff.phi)


def rounding_magnitudes(cal: Calibration) -> np.ndarray:
    """The largest error each of :data:`CHANNELS` injects per sample by rounding alone
    (module docstring), in the channel's units (state units, N, m s, counts)."""
    eff = cal.effective()
    fx = np.array(cal.state_frac_bits, dtype=float)
    eta_hi_lsb = 2.0**-cal.eta_frac_bits
    command = 0.5 * cal.sensors["force_lsb_n"] + 0.5 * abs(eff.k_i) * eta_hi_lsb
    integrator = 0.5 * 2.0 ** -(cal.eta_frac_bits + ETA_EXTRA_BITS)
    return np.concatenate([0.5 * 2.0**-fx, [command, integrator, ADC_LSBS, ADC_LSBS]])


def adc_units(cal: Calibration, d: ControllerDesign) -> np.ndarray:
    """Per :data:`CHANNELS`, the factor from the channel's magnitude to the injection
    columns' units (the ADC columns are per m/s^2 and per m, the magnitudes in counts)."""
    return np.concatenate([np.ones(6), [cal.sensors["acc_lsb_g"] * d.params.car.g,
                                        cal.sensors["pot_lsb_m"]]])


def l1_gains(system: ErrorSystem) -> np.ndarray:
    """``sum_k |C M^k b_c|`` for every output (rows) and channel (columns).

    The outputs are appended to the loop as registers (``z[k+1] = C e[k]``), so that the
    per-state sums of :func:`firmware_model.ranges.l1_sums` hold the outputs' sums.
    """
    n, n_out = system.m.shape[0], system.c.shape[0]
    aug = np.zeros((n + n_out, n + n_out))
    aug[:n, :n] = system.m
    aug[n:, :n] = system.c
    g = np.vstack([system.inject, np.zeros((n_out, system.inject.shape[1]))])
    l1_g, _, _ = l1_sums(aug, g, np.zeros(n + n_out))
    return np.asarray(l1_g[n:])


def peak_gains(system: ErrorSystem) -> np.ndarray:
    """``max_k |C M^k v|`` for every output (rows) and entry direction ``v`` (columns)."""
    resp = system.entry.copy()
    peak = np.abs(system.c @ resp)
    tail = PEAK_TAIL * float(np.abs(resp).max())
    while float(np.abs(resp).max()) >= tail:
        resp = system.m @ resp
        peak = np.maximum(peak, np.abs(system.c @ resp))
    return peak


def observer_l1(phi: np.ndarray) -> np.ndarray:
    """``sum_k |Phi^k|`` (4x4): the warm-up's gain from each store's injection to each
    estimate (the actuator passive, the observer alone)."""
    l1_g, _, _ = l1_sums(phi, np.eye(phi.shape[0]), np.zeros(phi.shape[0]))
    return np.asarray(l1_g)


@dataclass(frozen=True)
class Gains:
    """The worst, over the tables a run may use, of each gain of the bound."""

    l1: np.ndarray  # (outputs, CHANNELS)
    peak: np.ndarray  # (outputs, ENTRY)
    observer: np.ndarray  # (4, 4)
    units: np.ndarray  # (CHANNELS,)


def worst_gains(plants: Sequence[ControllerDesign], tables: Sequence[Calibration]) -> Gains:
    """:func:`l1_gains`, :func:`peak_gains` and :func:`observer_l1` of each table (with the
    linear model of the design beside it, ``plants``), element by element at their largest:
    a frozen-table statement, the tables of a schedule taken one at a time."""
    systems = [error_system(d, t) for d, t in zip(plants, tables, strict=True)]
    return Gains(l1=np.max([l1_gains(s) for s in systems], axis=0),
                 peak=np.max([peak_gains(s) for s in systems], axis=0),
                 observer=np.max([observer_l1(s.phi) for s in systems], axis=0),
                 units=adc_units(tables[0], plants[0]))


@dataclass(frozen=True)
class Injections:
    """What a run injects: per :data:`CHANNELS` the largest per-sample error in RUN
    (``run``), per estimate the largest in the warm-up (``warmup``), and the largest
    coefficient-made integrator difference at the entry into RUN (``entry_eta``)."""

    run: np.ndarray
    warmup: np.ndarray
    entry_eta: float


def deviation_bound(gains: Gains, inj: Injections, *, eta_round: float) -> np.ndarray:
    """The bound of ``|height|`` [m] and ``|force|`` [N] (:data:`OUTPUTS`) of the module
    docstring: ``l1 . D`` over RUN plus the peak response to the error at the entry.

    ``eta_round`` is the preset's own rounding (half an LSB of the top word) [m s].
    """
    x_entry = gains.observer @ inj.warmup
    e0 = np.concatenate([x_entry, [abs(inj.entry_eta) + eta_round]])
    return gains.l1 @ (inj.run * gains.units) + gains.peak @ e0

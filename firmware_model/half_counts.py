"""The half car's discrete controller, counts in, and its fixed-point design and checks.

:func:`half_mimo` folds the half car's sensor conversions (the float loop's,
:mod:`hil.half.closed_loop`: the accelerometer's counts less the standard 1 g, the
potentiometer's less its mounting offset, each less the design point's reading) and the
design point's forces into the counts-in realisation of :mod:`firmware_model.mimo`: eight
states, two actuators (an axle's two corners, :data:`AXLE_ACTUATOR`), four sensors
(accelerometer and potentiometer per axle), two integrators, the set points' deviation from
the design point's as an input (its largest over the set-point table). The lasers' path is
not in it yet.

:func:`half_fixed_point` is the quarter car's proofs for it: the formats from the bounds,
the integers, and the loop closed with the integers' coefficients (stable, and how far its
spectral radius moved), every coefficient's rounding error.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from firmware_model.discretise import ActuatorSpec
from firmware_model.half_design import HalfControllerDesign
from firmware_model.half_loop import HalfRealisation, half_discrete_closed_loop
from firmware_model.loop_analysis import spectral_radius
from firmware_model.mimo import (
    REF_LSB_M,
    MimoController,
    MimoFormats,
    effective_mimo,
    mimo_bounds,
    mimo_formats,
    quantise_mimo,
)
from plant_sim.half_params import CORNERS_PER_AXLE
from plant_sim.sensors import SensorSuite

AXLE_ACTUATOR = ActuatorSpec(force_limit_n=CORNERS_PER_AXLE * ActuatorSpec().force_limit_n)
"""An axle's two corners' actuators: twice the quarter car's limit, its resolution."""


def half_mimo(d: HalfControllerDesign, r: HalfRealisation, *,
              sensors: SensorSuite | None = None,
              actuator: ActuatorSpec = AXLE_ACTUATOR) -> MimoController:
    """The counts-in realisation of ``r`` (module docstring)."""
    s = (sensors or SensorSuite()).constants(dt_s=r.ts)
    op, c = d.op, d.inputs.params.constants()
    lsb = actuator.lsb_n
    ls = np.array([c.front.ls, c.rear.ls])
    g_acc, g_pot = r.g_y[:, :2], r.g_y[:, 2:]
    g_in = np.hstack([r.g_act * lsb, r.g_meas * lsb, g_acc * s.acc_lsb, g_pot * s.pot_lsb])
    bias = (-(r.g_act + r.g_meas) @ op.u_star_n + g_acc @ (-s.g - op.y_star[:2])
            + g_pot @ (-s.pot_offset + ls - op.y_star[2:]))
    u = actuator.force_limit_n / lsb
    ref = np.abs(d.set_points_m - op.ride_star_m).max() / REF_LSB_M
    return MimoController(
        phi=np.asarray(r.phi), g_in=g_in, bias=bias, k_s=r.k_s, k_i=r.k_i,
        u_star=np.asarray(op.u_star_n, dtype=float), ts_ce=r.ts_ce, eta_bias=np.zeros(2),
        ts=r.ts, u_lim_n=actuator.force_limit_n,
        lo=np.array([-u, -u, -u, -u, -s.acc_max, -s.acc_max, 0.0, 0.0]),
        hi=np.array([u, u, u, u, s.acc_max, s.acc_max, s.pot_max, s.pot_max]),
        force_lsb_n=lsb, ref_max=float(np.ceil(ref)))


def realisation_of(c: MimoController, r: HalfRealisation, *,
                   sensors: SensorSuite | None = None) -> HalfRealisation:
    """The physical-units realisation ``c`` stands for (``r``'s sample time), for the
    closed-loop checks: the inverse of :func:`half_mimo`'s scaling."""
    s = (sensors or SensorSuite()).constants(dt_s=r.ts)
    lsb = c.force_lsb_n
    g = c.g_in
    return HalfRealisation(phi=c.phi, g_act=g[:, 0:2] / lsb, g_meas=g[:, 2:4] / lsb,
                           g_y=np.hstack([g[:, 4:6] / s.acc_lsb, g[:, 6:8] / s.pot_lsb]),
                           k_s=c.k_s, k_i=c.k_i, ts_ce=c.ts_ce, ts=r.ts)


@dataclass(frozen=True)
class HalfFixedPoint:
    """The half car's fixed-point design: the float controller, its formats, bounds and
    integers, and the controller the integers stand for."""

    float_ctrl: MimoController
    formats: MimoFormats
    fields: dict[str, Any]
    effective: MimoController


def half_fixed_point(d: HalfControllerDesign, r: HalfRealisation, *,
                     sensors: SensorSuite | None = None) -> HalfFixedPoint:
    """Formats and integers of the half car's controller (module docstring).

    Raises
    ------
    firmware_model.ranges.RangeError
        No format holds the bounds (an unstable observer, a coefficient beyond int32).
    """
    c = half_mimo(d, r, sensors=sensors)
    fmt = mimo_formats(c)
    fields = quantise_mimo(c, fmt)
    return HalfFixedPoint(float_ctrl=c, formats=fmt, fields=fields,
                          effective=effective_mimo(c, fields))


def _rel_error(q: np.ndarray, f: np.ndarray) -> float:
    """Largest rounding error of a table relative to its largest entry."""
    scale = float(np.abs(f).max())
    return float(np.abs(q - f).max()) / scale if scale else 0.0


def half_fixed_point_report(d: HalfControllerDesign, r: HalfRealisation, *,
                            sensors: SensorSuite | None = None) -> dict[str, Any]:
    """The formats, the bounds they rest on, the integers' rounding and the loop closed
    with them (with one sample's actuation delay, as the float loop runs)."""
    fp = half_fixed_point(d, r, sensors=sensors)
    c, e, fmt = fp.float_ctrl, fp.effective, fp.formats
    b = mimo_bounds(c, rounding_lsb=2.0 ** -np.array(fmt.state_frac_bits, dtype=float))
    quantised = realisation_of(e, r, sensors=sensors)
    return {
        "dims": fp.fields["dims"], "state_frac_bits": list(fmt.state_frac_bits),
        "eta_frac_bits": list(fmt.eta_frac_bits), "obs_shift": list(fmt.obs_shift),
        "u_shift": list(fmt.u_shift), "e_shift": list(fmt.e_shift),
        "state_bounds": [float(v) for v in b.state], "eta_bounds_m_s": [float(v) for v in b.eta],
        "set_point_max_um": c.ref_max,
        "coefficient_rel_error": {
            name: _rel_error(getattr(e, name), getattr(c, name))
            for name in ("phi", "g_in", "k_s", "k_i", "ts_ce")},
        "closed_loop_spectral_radius": {
            "float": spectral_radius(half_discrete_closed_loop(d, r, delay=1)),
            "quantised": spectral_radius(half_discrete_closed_loop(d, quantised, delay=1))},
    }

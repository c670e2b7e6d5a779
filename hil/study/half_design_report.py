"""The ``porpoise design --model half`` report: the half-car's MIMO design and its checks.

The design (:mod:`firmware_model.half_design`), its set points by speed
(:mod:`firmware_model.half_reference`) and its loop sampled at 10 kHz
(:mod:`firmware_model.half_loop`), as plain JSON values; :func:`half_design_text` is the
command's text.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from firmware_model.half_counts import half_fixed_point_report
from firmware_model.half_design import HalfControllerDesign
from firmware_model.half_laser import (
    alone_height_std_m,
    design_half_laser,
    force_bias_m,
    half_lifted_error,
    single_laser_error,
)
from firmware_model.half_linearise import MEASURED
from firmware_model.half_loop import half_discrete_closed_loop, half_realise
from firmware_model.half_reference import CLEARANCE_M
from firmware_model.half_robust import ROBUST_CARS, robustness_summary
from firmware_model.loop_analysis import spectral_radius
from firmware_model.tuning import LaserTuning
from hil.config.half_options import setup_report
from hil.study.design_report import eigen_pairs


def _rows(m: np.ndarray) -> list[list[float]]:
    return [[float(v) for v in row] for row in np.atleast_2d(m)]


def half_design_report(d: HalfControllerDesign, *, cars: int = ROBUST_CARS,
                       seed: int = 0, lasers: bool = True) -> dict[str, Any]:
    """Everything ``porpoise design --model half --json`` prints (``cars`` perturbed cars
    of :mod:`firmware_model.half_robust`, none: not checked; the lasers' correction unless
    ``lasers`` is false: ``--sensors acc,pot``)."""
    op = d.op
    r = half_realise(d)
    speeds, rides = d.set_point_speeds_mps, d.set_points_m
    return {
        **setup_report(d.inputs.params),
        "v_star_kmh": op.v_star_mps * 3.6,
        "x_star": [float(v) for v in op.x_star],
        "u_star_n": [float(v) for v in op.u_star_n],
        "ride_star_mm": [float(v) * 1e3 for v in op.ride_star_m],
        "measured": list(MEASURED),
        "eig_A": eigen_pairs(np.linalg.eigvals(d.model.A)),
        "eig_closed_loop": eigen_pairs(d.eig_closed_loop()),
        "eig_observer": eigen_pairs(d.eig_observer()),
        "K_S": _rows(d.K_S), "K_I": _rows(d.K_I), "K_O": _rows(d.K_O),
        "ranks": d.ranks(),
        "discrete_spectral_radius": {
            f"delay_{n}": spectral_radius(half_discrete_closed_loop(d, r, delay=n))
            for n in (0, 1)},
        "set_points": {"clearance_mm": CLEARANCE_M * 1e3,
                       "speed_kmh": [float(v) * 3.6 for v in speeds],
                       "front_mm": [float(v) * 1e3 for v in rides[:, 0]],
                       "rear_mm": [float(v) * 1e3 for v in rides[:, 1]]},
        "lasers": half_laser_report(d, phi=r.phi, ts=r.ts) if lasers else None,
        "fixed_point": half_fixed_point_report(d, r),
        "robustness": robustness_summary(d, n=cars, seed=seed) if cars else None,
    }


def half_laser_report(d: HalfControllerDesign, *, phi: np.ndarray, ts: float) -> dict[str, Any]:
    """The two lasers' correction (:mod:`firmware_model.half_laser`) on the quarter car's
    laser specification and tuning: its pattern, gains, the ride-height estimates' spread
    before a reading and the lifted error's spectral radius, with and without the lasers."""
    from plant_sim.laser import LaserSpec

    laser, tuning = LaserSpec(), LaserTuning()
    n = laser.period_samples(ts)
    gain = design_half_laser(d, phi=phi, ts=ts, period_samples=n,
                             latency_samples=int(laser.latency_samples),
                             sigma_m=laser.design_sigma_m, tuning=tuning)
    ce = d.model.Ce
    alone = alone_height_std_m(d, gain, phi=phi, ts=ts, q_force_n2_hz=tuning.q_force_n2_hz)
    bias = {axle: force_bias_m(d, gain, phi=phi, ts=ts, force_n=np.eye(2)[i] * BIAS_FORCE_N)
            for i, axle in enumerate(("front", "rear"))}
    return {"rate_hz": laser.rate_hz, "period_samples": n,
            "latency_samples": gain.latency_samples, "sigma_m": laser.design_sigma_m,
            "q_force_n2_hz": tuning.q_force_n2_hz, "M": _rows(gain.M),
            "height_std_before_reading_mm": {"with_lasers": _mm(gain.height_std_m(ce)),
                                             "without": _mm(alone)},
            "lifted_error_spectral_radius": {
                "with_lasers": spectral_radius(half_lifted_error(gain, phi=phi, ce=ce)),
                "front_laser_alone": spectral_radius(
                    single_laser_error(gain, phi=phi, ce=ce, axle=0)),
                "rear_laser_alone": spectral_radius(
                    single_laser_error(gain, phi=phi, ce=ce, axle=1)),
                "without": spectral_radius(np.linalg.matrix_power(phi, n))},
            "bias_force_n": BIAS_FORCE_N,
            "bias_mm": {axle: {"with_lasers": _mm(b[0]), "without": _mm(b[1])}
                        for axle, b in bias.items()}}


BIAS_FORCE_N = 100.0
"""The constant unmodelled force at one axle whose estimation bias the report shows [N]."""


def _mm(v: np.ndarray) -> list[float]:
    return [float(x) * 1e3 for x in v]


def half_design_text(rep: dict[str, Any]) -> str:
    """The report as ``porpoise design --model half`` prints it."""
    pts = rep["set_points"]
    raised = [f"{v:.0f} km/h {f:.1f}/{r:.1f} mm" for v, f, r in
              zip(pts["speed_kmh"], pts["front_mm"], pts["rear_mm"], strict=True)
              if v % 50 == 0]
    slow = max(z[0] for z in rep["eig_closed_loop"] + rep["eig_observer"])
    return "\n".join([
        f"half-car MIMO design at {rep['v_star_kmh']:.1f} km/h: ride heights "
        f"{rep['ride_star_mm'][0]:.2f}/{rep['ride_star_mm'][1]:.2f} mm (front/rear), "
        f"u* {rep['u_star_n'][0]:.0f}/{rep['u_star_n'][1]:.0f} N",
        f"eig_closed_loop: {rep['eig_closed_loop']}",
        f"eig_observer: {rep['eig_observer']}",
        f"slowest pole {slow:.2f} 1/s; at 10 kHz the loop's spectral radius "
        f"{rep['discrete_spectral_radius']['delay_1']:.6f} (one sample's delay)",
        f"K_S: {rep['K_S']}", f"K_I: {rep['K_I']}", f"ranks: {rep['ranks']}",
        "set points (front/rear, clear of the stops by "
        f"{pts['clearance_mm']:g} mm): " + ", ".join(raised), _laser_text(rep["lasers"]),
        _fixed_text(rep["fixed_point"]), _robust_text(rep["robustness"])])


def _fixed_text(fp: dict[str, Any]) -> str:
    rad = fp["closed_loop_spectral_radius"]
    err = max(fp["coefficient_rel_error"].values())
    return (f"fixed point (the four sensors' path; {fp['dims']['states']} states in int32, "
            f"their fractional bits {fp['state_frac_bits']}, integrators' top words "
            f"{fp['eta_frac_bits']}): the loop closed with the integers' coefficients has "
            f"spectral radius {rad['quantised']:.9f} (floats {rad['float']:.9f}); largest "
            f"coefficient rounding {err:.1e} of its table's largest entry")


def _laser_text(las: dict[str, Any] | None) -> str:
    if las is None:
        return "lasers: none (--sensors acc,pot)"
    std, rad = las["height_std_before_reading_mm"], las["lifted_error_spectral_radius"]
    front = las["bias_mm"]["front"]
    return (f"lasers at both axles ({las['rate_hz']:g} Hz, {las['latency_samples']} samples "
            f"late, sigma {las['sigma_m'] * 1e3:.2f} mm): ride heights known to "
            f"{std['with_lasers'][0]:.3f}/"
            f"{std['with_lasers'][1]:.3f} mm before a reading (the four sensors alone "
            f"{std['without'][0]:.3f}/{std['without'][1]:.3f}); a constant "
            f"{las['bias_force_n']:g} N at the front axle biases them "
            f"{front['with_lasers'][0]:+.3f}/{front['with_lasers'][1]:+.3f} mm (alone "
            f"{front['without'][0]:+.3f}/{front['without'][1]:+.3f}); the error's radius over "
            f"a period {rad['with_lasers']:.4f}, the front laser alone "
            f"{rad['front_laser_alone']:.4f}, the rear alone {rad['rear_laser_alone']:.4f} "
            f"(the four sensors alone {rad['without']:.4f})")


def _robust_text(rob: dict[str, Any] | None) -> str:
    if rob is None:
        return "perturbed cars: not checked (--cars 0)"
    bound = rob["unstable_share_95_upper"]
    share = "" if bound is None else f" (unstable share below {bound:.1%} at 95 %)"
    return (f"perturbed cars: {rob['unstable']} of {rob['cars']} unstable at one of "
            f"{', '.join(f'{v:g}' for v in rob['speeds_kmh'])} km/h{share}; the least damped: "
            f"largest real part {rob['worst_max_real']:.2f} 1/s")

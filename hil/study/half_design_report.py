"""The ``porpoise design --model half`` report: the half-car's MIMO design and its checks.

The design (:mod:`firmware_model.half_design`), its set points by speed
(:mod:`firmware_model.half_reference`) and its loop sampled at 10 kHz
(:mod:`firmware_model.half_loop`), as plain JSON values; :func:`half_design_text` is the
command's text.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from firmware_model.half_design import HalfControllerDesign
from firmware_model.half_linearise import MEASURED
from firmware_model.half_loop import half_discrete_closed_loop, half_realise
from firmware_model.half_reference import CLEARANCE_M
from firmware_model.half_robust import ROBUST_CARS, robustness_summary
from firmware_model.loop_analysis import spectral_radius
from hil.config.half_options import setup_report
from hil.study.design_report import eigen_pairs


def _rows(m: np.ndarray) -> list[list[float]]:
    return [[float(v) for v in row] for row in np.atleast_2d(m)]


def half_design_report(d: HalfControllerDesign, *, cars: int = ROBUST_CARS,
                       seed: int = 0) -> dict[str, Any]:
    """Everything ``porpoise design --model half --json`` prints (``cars`` perturbed cars
    of :mod:`firmware_model.half_robust`, none: not checked)."""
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
        "robustness": robustness_summary(d, n=cars, seed=seed) if cars else None,
    }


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
        f"{pts['clearance_mm']:g} mm): " + ", ".join(raised), _robust_text(rep["robustness"])])


def _robust_text(rob: dict[str, Any] | None) -> str:
    if rob is None:
        return "perturbed cars: not checked (--cars 0)"
    bound = rob["unstable_share_95_upper"]
    share = "" if bound is None else f" (unstable share below {bound:.1%} at 95 %)"
    return (f"perturbed cars: {rob['unstable']} of {rob['cars']} unstable at one of "
            f"{', '.join(f'{v:g}' for v in rob['speeds_kmh'])} km/h{share}; the least damped: "
            f"largest real part {rob['worst_max_real']:.2f} 1/s")

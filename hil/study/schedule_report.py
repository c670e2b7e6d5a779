"""``porpoise design --schedule``: the design at each speed of a grid, and what changes."""

from __future__ import annotations

from typing import Any

import numpy as np

from firmware_model.schedule import Schedule, SweepResult
from firmware_model.schedule_dwell import DwellResult
from hil.study.design_report import eigen_pairs


def _spread(values: list[np.ndarray]) -> float:
    """Largest change of an array across the grid, relative to its largest entry."""
    stack = np.stack([np.asarray(v, dtype=float) for v in values])
    scale = float(np.max(np.abs(stack))) or 1.0
    return float(np.max(np.ptp(stack, axis=0)) / scale)


def schedule_report(schedule: Schedule, sweep: SweepResult,
                    dwell: DwellResult) -> dict[str, Any]:
    """Each grid speed's operating point and gains, how much each gain changes across the
    grid, the frozen-speed sweep and the two varying-speed bounds (``dwell``: under the
    ECU's speed updates)."""
    d = schedule.designs
    points = [{"v_kmh": v, "u_star_n": des.op.u_star_n, "x_star": des.op.x_star.tolist(),
               "K_S": des.K_S[0].tolist(), "K_I": float(des.K_I[0, 0]),
               "K_O": des.K_O.tolist(),
               "eig_closed_loop": eigen_pairs(des.eig_closed_loop()),
               "eig_observer": eigen_pairs(des.eig_observer())}
              for v, des in zip(schedule.speeds_kmh, d, strict=True)]
    worst, at = sweep.worst
    return {
        "speeds_kmh": list(schedule.speeds_kmh),
        "eps1_scales": list(schedule.eps1_scales) or [1.0] * len(points),
        "points": points,
        "relative_spread": {"K_S": _spread([x.K_S for x in d]),
                            "K_I": _spread([x.K_I for x in d]),
                            "K_O": _spread([x.K_O for x in d]),
                            "u_star": _spread([np.array(x.op.u_star_n) for x in d])},
        "frozen_speed_sweep": {"speeds": len(sweep.speeds_kmh), "max_spectral_radius": worst,
                               "at_kmh": at, "stable": sweep.stable,
                               "what": "float realisation, one-sample delay, plant linearised "
                                       "at each speed; speed frozen"},
        "varying_speed": {"switching_bound": sweep.switching_bound,
                          "stable": sweep.stable_while_varying,
                          "basis_kmh": sweep.basis_kmh,
                          "basis_condition": sweep.basis_condition,
                          "what": "largest norm of the swept loops in the eigenvector basis of "
                                  "the loop at basis_kmh: a bound on their joint spectral "
                                  "radius, for arbitrary speed variation (floating point, not "
                                  "an interval proof)"},
        "speed_updates": dwell.as_dict(),
    }


def schedule_text(rep: dict[str, Any]) -> str:
    """The report for a person: one line per grid speed, the spreads, the sweep."""
    lines = [f"{'v [km/h]':>9} {'u* [N]':>9}  K_S, K_I"]
    for p in rep["points"]:
        gains = ", ".join(f"{k:.4g}" for k in p["K_S"])
        lines.append(f"{p['v_kmh']:9.1f} {p['u_star_n']:9.1f}  [{gains}], {p['K_I']:.4g}")
    s = rep["relative_spread"]
    lines.append("relative change across the grid: " + ", ".join(
        f"{k} {v:.2e}" for k, v in s.items()))
    f = rep["frozen_speed_sweep"]
    lines.append(f"frozen-speed sweep ({f['speeds']} speeds, {f['what']}): max spectral radius "
                 f"{f['max_spectral_radius']:.6f} at {f['at_kmh']:.1f} km/h: "
                 + ("stable" if f["stable"] else "UNSTABLE"))
    w = rep["varying_speed"]
    lines.append(f"varying speed: joint spectral radius <= {w['switching_bound']:.7f} (norms in "
                 f"the eigenbasis of the {w['basis_kmh']:.1f} km/h loop, condition "
                 f"{w['basis_condition']:.1e}): "
                 + ("stable under any speed variation" if w["stable"] else "NO BOUND BELOW 1"))
    u = rep["speed_updates"]
    lines.append(f"speed updates (held {u['dwell_samples']} samples, at most "
                 f"{u['step_kmh_per_period']:g} km/h per period): largest gain "
                 f"{u['bound']:.7f}: "
                 + ("stable under the ECU's speed updates" if u["stable"]
                    else "NO BOUND BELOW 1"))
    return "\n".join(lines)

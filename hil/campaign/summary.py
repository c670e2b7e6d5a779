"""What a campaign found: stall probability with its confidence interval, worst margin,
peak accelerations and each parameter's influence; the results table; the progress bar.

Statistics cover the samples that ran; failed samples are counted and listed apart.
Sensitivity of the margin to z_stall, per varied parameter:

* ``correlation``: Pearson correlation of the margin with the parameter's factor;
* ``margin_mm_per_percent``: the slope of a least-squares fit of the margin on all factors
  at once (parameters drawn independently, so each slope is that parameter's own effect):
  millimetres of margin per +1 % of the parameter;
* ``stall_probability_low`` / ``_high``: among samples below / above the nominal value.

Quantiles (min, p5, p50, p95, max) of the margin, the peak and rms sprung acceleration, the
regulated height, the mean floor ``C_L`` and the share of the peak ``C_L`` given up
(:mod:`hil.loop.metrics`).
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import binomtest

from hil.formatting import mm
from hil.plots import FIA_ACCEL_GUIDELINE_G

FIGURES = ("min_floor_height_m", "margin_to_stall_m", "stalled", "tyre_lift_off",
           "accel_amplitude_g", "accel_rms_g", "floor_cl_mean", "floor_cl_given_up",
           "final_floor_height_m", "time_stalled_s", "max_force_n", "wall_s", "error")
LATER_FIGURES = ("accel_rms_g", "floor_cl_mean", "floor_cl_given_up")
"""Figures added after campaign folders were first written: their quantiles cover the
records that have them (an older folder's records do not)."""


def wilson_interval(k: int, n: int, confidence_level: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion ``k / n``.

    Parameters
    ----------
    k, n : int
        Successes and trials.
    confidence_level : float
        Two-sided confidence level.

    Returns
    -------
    tuple of float
        ``(low, high)``, from :meth:`scipy.stats.binomtest(k, n).proportion_ci
        <scipy.stats._result_classes.BinomTestResult.proportion_ci>`; ``(0, 1)`` for
        ``n = 0`` (no sample: nothing is known), where scipy raises.
    """
    if n == 0:
        return 0.0, 1.0
    ci = binomtest(k, n).proportion_ci(confidence_level=confidence_level, method="wilson")
    return float(ci.low), float(ci.high)


def _proportion(flags: Sequence[bool]) -> dict[str, Any]:
    k, n = int(sum(flags)), len(flags)
    lo, hi = wilson_interval(k, n)
    return {"count": k, "of": n, "probability": k / n if n else None, "ci95": [lo, hi]}


def factor_matrix(ok: Sequence[dict[str, Any]], names: Sequence[str]) -> np.ndarray:
    """Factors of the samples that ran, one row per sample, one column per parameter."""
    return np.array([[rec["factors"][n] for n in names] for rec in ok]).reshape(len(ok),
                                                                                len(names))


def _correlation(x: np.ndarray, y: np.ndarray) -> float | None:
    if x.size < 3 or np.ptp(x) == 0 or np.ptp(y) == 0:
        return None
    return float(np.corrcoef(x, y)[0, 1])


def _slopes(f: np.ndarray, margin: np.ndarray) -> np.ndarray | None:
    n, p = f.shape
    if n <= p + 1:
        return None
    design = np.column_stack([np.ones(n), (f - 1.0) * 100.0])
    coef, *_ = np.linalg.lstsq(design, margin * 1e3, rcond=None)
    return np.asarray(coef[1:])


def sensitivity(ok: Sequence[dict[str, Any]], vary: dict[str, float]) -> dict[str, Any]:
    """Per parameter: range, correlation with the margin, slope, stall probability halves."""
    names = list(vary)
    f = factor_matrix(ok, names)
    margin = np.array([rec["margin_to_stall_m"] for rec in ok])
    stalled = np.array([bool(rec["stalled"]) for rec in ok])
    slopes = _slopes(f, margin) if names else None
    out: dict[str, Any] = {}
    for j, name in enumerate(names):
        low = f[:, j] < 1.0
        out[name] = {
            "percent": vary[name],
            "correlation": _correlation(f[:, j], margin),
            "margin_mm_per_percent": None if slopes is None else float(slopes[j]),
            "stall_probability_low": _proportion(list(stalled[low]))["probability"],
            "stall_probability_high": _proportion(list(stalled[~low]))["probability"],
        }
    return out


def _quantiles(values: Sequence[float]) -> dict[str, float] | None:
    if not values:
        return None
    a = np.asarray(values, dtype=float)
    return {"min": float(a.min()), "p5": float(np.percentile(a, 5)),
            "p50": float(np.median(a)), "p95": float(np.percentile(a, 95)),
            "max": float(a.max()), "mean": float(a.mean())}


def _worst(ok: Sequence[dict[str, Any]]) -> dict[str, Any] | None:
    if not ok:
        return None
    w = min(ok, key=lambda r: r["margin_to_stall_m"])
    return {k: w[k] for k in ("index", "scenario", "noise_seed", "factors",
                              "margin_to_stall_m", "min_floor_height_m", "stalled",
                              "accel_amplitude_g", "final_floor_height_m")}


def _by_scenario(ok: Sequence[dict[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name in dict.fromkeys(r["scenario"] for r in ok):
        rows = [r for r in ok if r["scenario"] == name]
        out[name] = {"stall": _proportion([bool(r["stalled"]) for r in rows]),
                     "worst_margin_m": min(r["margin_to_stall_m"] for r in rows)}
    return out


def summarise(records: Sequence[dict[str, Any]], *, spec: dict[str, Any], samples: int,
              computed: int, wall_s: float) -> dict[str, Any]:
    """The campaign's ``summary.json`` from its records (see the module docstring)."""
    ok = [r for r in records if r.get("error") is None]
    failed = [r for r in records if r.get("error") is not None]
    accel = [r["accel_amplitude_g"] for r in ok]
    return {
        "campaign": spec,
        "samples": samples, "ran": len(ok), "failed": len(failed),
        "computed_now": computed, "wall_time_s": wall_s,
        "sample_wall_time_s_mean": float(np.mean([r["wall_s"] for r in records]))
        if records else None,
        "stall": _proportion([bool(r["stalled"]) for r in ok]),
        "tyre_lift_off": _proportion([bool(r["tyre_lift_off"]) for r in ok]),
        "worst_margin_m": min((r["margin_to_stall_m"] for r in ok), default=None),
        "worst_sample": _worst(ok),
        "margin_m": _quantiles([r["margin_to_stall_m"] for r in ok]),
        "peak_accel_g": _quantiles(accel),
        "peak_accel_above_fia_0_6_g": _proportion([a > FIA_ACCEL_GUIDELINE_G for a in accel]),
        "regulated_height_m": _quantiles([r["final_floor_height_m"] for r in ok]),
        **{name: _quantiles([r[name] for r in ok if r.get(name) is not None])
           for name in LATER_FIGURES},
        "by_scenario": _by_scenario(ok),
        "sensitivity": sensitivity(ok, spec["vary"]),
        "failures": [{"index": r["index"], "error": r["error"]} for r in failed[:20]],
    }


def write_csv(records: Sequence[dict[str, Any]], names: Sequence[str], path: Path) -> Path:
    """The results table: one row per sample, one factor column per varied parameter."""
    head = ["index", "scenario", "noise_seed", *(f"factor_{n}" for n in names), *FIGURES]
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(head)
        for r in records:
            w.writerow([r["index"], r["scenario"], r["noise_seed"],
                        *(r["factors"].get(n) for n in names),
                        *("" if r.get(k) is None else r[k] for k in FIGURES)])
    return path


def _pct(p: float | None) -> str:
    return "-" if p is None else f"{p * 100:5.1f} %"


def _factors_text(factors: dict[str, float]) -> str:
    return ", ".join(f"{n} {(f - 1) * 100:+.1f} %" for n, f in factors.items())


def campaign_summary_text(s: dict[str, Any]) -> str:
    """The summary as a short report for a person."""
    st, w, acc = s["stall"], s["worst_sample"], s["peak_accel_g"]
    lo, hi = st["ci95"]
    lines = [
        f"samples {s['samples']}: {s['ran']} ran, {s['failed']} failed; "
        f"{s['computed_now']} computed now in {s['wall_time_s']:.1f} s",
        f"stall probability      {_pct(st['probability'])}  ({st['count']} of {st['of']}; "
        f"95 % CI {lo * 100:.1f}-{hi * 100:.1f} %)",
        f"tyre lift-off          {_pct(s['tyre_lift_off']['probability'])}",
        f"worst margin to z_stall {mm(s['worst_margin_m'], signed=True, unit=True)}"
        + (f"  (sample {w['index']}, {w['scenario']}: {_factors_text(w['factors'])})"
           if w else ""),
    ]
    if acc:
        lines.append(f"peak accel p50 / p95 / max  {acc['p50']:.3f} / {acc['p95']:.3f} / "
                     f"{acc['max']:.3f} g  (above 0.6 g: "
                     f"{_pct(s['peak_accel_above_fia_0_6_g']['probability'])})")
    if s.get("accel_rms_g"):
        lines.append(f"rms accel p50 / max    {s['accel_rms_g']['p50']:.4f} / "
                     f"{s['accel_rms_g']['max']:.4f} g")
    if s.get("floor_cl_given_up"):
        given = s["floor_cl_given_up"]
        lines.append(f"floor C_L given up     mean {given['mean'] * 100:.2f} %, max "
                     f"{given['max'] * 100:.2f} % of C_L_max (mean C_L "
                     f"{s['floor_cl_mean']['mean']:.4f})")
    for name, b in s["by_scenario"].items():
        lines.append(f"  {name:<24} stall {_pct(b['stall']['probability'])}  worst margin "
                     f"{mm(b['worst_margin_m'], signed=True, unit=True)}")
    lines.append(f"{'parameter':<18} {'+/-':>5}  {'corr':>6}  {'mm per +1 %':>11}  "
                 f"{'P(stall) low / high':>20}")
    for name, v in s["sensitivity"].items():
        corr = "-" if v["correlation"] is None else f"{v['correlation']:+.2f}"
        slope = "-" if v["margin_mm_per_percent"] is None else f"{v['margin_mm_per_percent']:+.3f}"
        lines.append(f"{name:<18} {v['percent']:>4g}%  {corr:>6}  {slope:>11}  "
                     f"{_pct(v['stall_probability_low']):>9} / "
                     f"{_pct(v['stall_probability_high'])}")
    lines += [f"  failed sample {f['index']}: {f['error']}" for f in s["failures"][:5]]
    return "\n".join(lines)

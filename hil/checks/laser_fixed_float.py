"""``porpoise check --sensors acc,pot,laser``: the laser firmware against its float reference,
gated on a computed bound.

Each scenario runs three loops (:mod:`hil.checks.laser_runs`): the float reference, the float
laser step on the firmware's own coefficients (``effective``) and the firmware. As for the
two-sensor firmware (:mod:`hil.checks.fixed_float_bound`) the deviation splits in two:

* ``rounding``, the firmware against ``effective``: only the roundings and the sensors'
  quantisation differ, bounded by :func:`firmware_model.laser_error_bound.
  laser_deviation_bound` (the periodic error system lifted over one laser period, every
  rounding's half LSB and each sensor's LSB; the warm-up and the entry into RUN);
* ``coefficients``, ``effective`` against the float reference: measured (the coefficients'
  own difference, :func:`firmware_model.laser_effective.laser_quantisation`), not bounded.

The firmware against the float reference is within the coefficients' measured deviation plus
the rounding's bound (the triangle inequality). A run is ``covered`` (its bounds hold) when
its loops stayed linear and regular: no command saturated, no sensor count clamped, and
every loop used every reading it was delivered from its first used one on (before the
entry into RUN), the same readings in the three, delivered every ``N`` samples. The runs are
made with the laser's random dropouts off (``DROPOUT_RATE_HZ``): a missed reading makes the
loop another system than the periodic one bounded here (the dropouts are judged by
``porpoise check --robust`` and ``porpoise faults``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np

from firmware_model.design import ControllerDesign, DesignInputs, design
from firmware_model.laser_error_bound import (
    LaserGains,
    entry_phase,
    laser_deviation_bound,
    laser_gains,
    laser_rounding,
    late_start,
)
from firmware_model.laser_error_system import CHANNELS, OUTPUTS, laser_error_system
from firmware_model.tuning import SensorSet
from hil.checks.laser_runs import Firmware, LaserRun, LaserTables, laser_runs, laser_tables_of
from hil.loop.simulation import ControllerKind, SimConfig
from plant_sim.scenarios import parse_scenario
from plant_sim.sensors import SensorSuite

COMPARISON_SCENARIOS = ("max-accel", "barcelona-straight", "baku-straight")
"""The two-sensor check's scenarios (:mod:`hil.checks.firmware_checks`)."""
STEADY_SCENARIO, STEADY_DURATION_S = "const:250", 10.0
STEADY_LABEL = f"{STEADY_SCENARIO}, no sensor noise"
"""The steady run: the accelerometer's, the potentiometer's and the laser's own noise off, so
that rounding is what the deviation shows; the track's texture under the laser (the
surface, not the sensor) stays: with none, a laser over a steady floor repeats its count and
the firmware's stuck detector (8 equal counts) rightly refuses it, each loop at other
readings, and the run is not the periodic system the bound is for."""
DROPOUT_RATE_HZ = 0.0
"""The comparison's laser has no random dropouts (module docstring)."""


def comparison_config(name: str, *, noise: float, duration_s: float | None,
                      texture: float | None = None) -> SimConfig:
    """A laser run of the comparison: the three sensors' noise scaled by ``noise``, the
    track's texture under the laser by ``texture`` (default ``noise``)."""
    base = SimConfig(profile=parse_scenario(name), controller=ControllerKind.FLOAT,
                     duration_s=duration_s, sensors=SensorSuite(noise_scale=noise),
                     sensor_set=SensorSet.ACC_POT_LASER)
    texture = noise if texture is None else texture
    laser = dataclasses.replace(base.laser, dropout_rate_hz=DROPOUT_RATE_HZ,
                                noise_scale=base.laser.noise_scale * noise,
                                texture_rms_m=base.laser.texture_rms_m * texture)
    return dataclasses.replace(base, laser=laser)


def _regular(runs: tuple[LaserRun, ...], *, period: int, warmup: int) -> tuple[bool, int]:
    """Whether the three loops used the same readings, every one delivered from the first
    used on, delivered every ``period`` samples, the first before ``warmup``; that sample."""
    used = runs[0].used
    log = runs[0].result.laser_log
    if log is None:
        return False, -1
    fresh = np.flatnonzero(log[:, 0] >= 0)
    taken = np.flatnonzero(used)
    if taken.size == 0:
        return False, -1
    first = int(taken[0])
    same = all(np.array_equal(r.used, used) for r in runs)
    every = bool(np.all(used[fresh[fresh >= first]]))
    steady = bool(np.all(np.diff(fresh) == period))
    return bool(same and every and steady and first < warmup), first


def _linear(runs: tuple[LaserRun, ...], tables: LaserTables) -> bool:
    """No command saturated in RUN, no sensor count clamped (the bounds are the linear
    loop's)."""
    cal = tables.cal
    for run in runs:
        r = run.result
        if np.any(np.abs(r.acc_counts) > cal.acc_max) or np.any(r.pot_counts < 0) \
                or np.any(r.pot_counts > cal.pot_max):
            return False
        diag = r.firmware_diagnostics
        if diag is not None:
            if diag["output_saturations"] or diag["input_clamps"]:
                return False
            continue
        running = r.t_s >= cal.warmup * cal.sample_time_s
        if np.any(np.abs(r.commands[running]) >= cal.u_lim * cal.sensors["force_lsb_n"]):
            return False
    return True


def _deviation(a: LaserRun, b: LaserRun) -> tuple[float, float]:
    """Largest height [m] and force [N] difference of two runs."""
    return (float(np.abs(a.result.floor_height_m - b.result.floor_height_m).max()),
            float(np.abs(a.result.force_n - b.result.force_n).max()))


@dataclasses.dataclass(frozen=True)
class LaserReference:
    """What every run is bounded with: the tables, the error system's gains and the design
    whose linear model is the plant's (``ctrl``: the nominal design, or the design at the
    run's plant when it is not the nominal one)."""

    tables: LaserTables
    gains: LaserGains
    ctrl: ControllerDesign


def laser_reference(ctrl: ControllerDesign, config: SimConfig) -> LaserReference:
    """The tables of ``config``'s laser firmware (designed by ``ctrl``) and the gains of its
    error system with the linear model of ``config.plant``."""
    tables = laser_tables_of(config, ctrl)
    eff = tables.cal.effective()
    if config.plant != ctrl.params:
        ctrl = design(DesignInputs(params=config.plant))  # only its linear model is used
    system = laser_error_system(ctrl, tables.cal, tables.effective_laser,
                                scale_error=config.laser.scale_error)
    gains = laser_gains(system, k_s=eff.k_s, k_i=eff.k_i,
                        phase=entry_phase(tables.effective_laser, warmup=tables.cal.warmup))
    return LaserReference(tables=tables, gains=gains, ctrl=ctrl)


def laser_row(label: str, config: SimConfig, ref: LaserReference, *,
              firmware: Firmware | None = None) -> dict[str, Any]:
    """One scenario's deviations beside their bounds, JSON-ready."""
    tables, cal = ref.tables, ref.tables.cal
    runs = laser_runs(config, tables, firmware=firmware)
    f, e, x = runs
    regular, first = _regular(runs, period=tables.fixed.period, warmup=cal.warmup)
    rounding = laser_rounding(cal, tables.effective_laser,
                              acc_lsb_mps2=cal.sensors["acc_lsb_g"] * ref.ctrl.params.car.g)
    system_late = None
    if regular:
        system = laser_error_system(ref.ctrl, cal, tables.effective_laser,
                                    scale_error=config.laser.scale_error)
        system_late = late_start(system, phi=cal.effective().phi, ce=tables.effective_laser.ce,
                                 rounding=rounding, first_used=first, warmup=cal.warmup)
    bound, terms = laser_deviation_bound(ref.gains, rounding, late=system_late)
    r_h, r_f = _deviation(x, e)
    c_h, c_f = _deviation(e, f)
    t_h, t_f = _deviation(x, f)
    return {
        "scenario": label, "max_deviation_m": t_h, "max_force_deviation_n": t_f,
        "height_bound_m": c_h + float(bound[0]), "force_bound_n": c_f + float(bound[1]),
        "rounding": {"height_deviation_m": r_h, "force_deviation_n": r_f,
                     "height_bound_m": float(bound[0]), "force_bound_n": float(bound[1]),
                     "bound_terms": {out: dict(zip((*CHANNELS, "entry"),
                                                   (float(v) for v in row), strict=True))
                                     for out, row in zip(OUTPUTS, terms, strict=True)},
                     "injection": dict(zip(CHANNELS, (float(v) for v in rounding.run),
                                           strict=True))},
        "coefficients": {"height_deviation_m": c_h, "force_deviation_n": c_f},
        "covered": bool(regular and _linear(runs, tables)),
        "readings_used": int(np.count_nonzero(x.used)), "first_reading_used": first,
        "fixed_diagnostics": x.result.firmware_diagnostics,
    }


def laser_fixed_vs_float(ctrl: ControllerDesign, *,
                         progress: Callable[[str], None] | None = None,
                         firmware: Firmware | None = None,
                         scenarios: tuple[str, ...] = COMPARISON_SCENARIOS,
                         steady: bool = True) -> dict[str, Any]:
    """The comparison over ``scenarios`` (with noise) and, with ``steady``, the 250 km/h run
    without sensor noise (:data:`STEADY_LABEL`); ``passed`` when every run is covered and
    within both bounds and no store saturated."""
    cases = [(name, comparison_config(name, noise=1.0, duration_s=None)) for name in scenarios]
    if steady:
        cases.append((STEADY_LABEL, comparison_config(
            STEADY_SCENARIO, noise=0.0, duration_s=STEADY_DURATION_S, texture=1.0)))
    first = scenarios[0] if scenarios else STEADY_SCENARIO
    ref = laser_reference(ctrl, comparison_config(first, noise=1.0, duration_s=None))
    rows = []
    for label, config in cases:
        if progress:
            progress(f"laser fixed vs float: {label}")
        rows.append(laser_row(label, config, ref, firmware=firmware))
    checks = {
        "rounding_height": all(r["rounding"]["height_deviation_m"]
                               <= r["rounding"]["height_bound_m"] for r in rows),
        "rounding_force": all(r["rounding"]["force_deviation_n"]
                              <= r["rounding"]["force_bound_n"] for r in rows),
        "total_height": all(r["max_deviation_m"] <= r["height_bound_m"] for r in rows),
        "total_force": all(r["max_force_deviation_n"] <= r["force_bound_n"] for r in rows),
        "covered": all(r["covered"] for r in rows),
        "store_saturations": all((r["fixed_diagnostics"] or {}).get("store_saturations", 0)
                                 == 0 for r in rows),
    }
    return {"scenarios": rows, "dropout_rate_hz": DROPOUT_RATE_HZ,
            "max_deviation_m": max(r["max_deviation_m"] for r in rows),
            "max_force_deviation_n": max(r["max_force_deviation_n"] for r in rows),
            "rounding_bound_m": rows[0]["rounding"]["height_bound_m"],
            "rounding_bound_n": rows[0]["rounding"]["force_bound_n"],
            "worst_ratios": {
                "rounding_height": max(r["rounding"]["height_deviation_m"]
                                       / r["rounding"]["height_bound_m"] for r in rows),
                "rounding_force": max(r["rounding"]["force_deviation_n"]
                                      / r["rounding"]["force_bound_n"] for r in rows),
                "total_height": max(r["max_deviation_m"] / r["height_bound_m"] for r in rows),
                "total_force": max(r["max_force_deviation_n"] / r["force_bound_n"]
                                   for r in rows)},
            "checks": checks, "passed": all(checks.values())}

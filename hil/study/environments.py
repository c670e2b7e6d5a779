"""The study's further work, computed: the shipped firmware in wind, at altitude and on kerbs.

``porpoise environments`` runs the closed loop with the fixed-point firmware (designed, as
shipped, at sea level in calm air) on every shipped lap and straight and on the study's
maximum-acceleration manoeuvre at x1, x2 and x3 (x3 also with the study's +4 mm reference
raise), in each of :data:`CONDITIONS` (sea level and Mexico City's 2285 m, calm and a 10 m/s
headwind and tailwind), and one lap over kerbs (:data:`KERB_LAP`). Each row gives the
metrics the study judges a run by, for the unscheduled firmware (``fixed``: the shipped
calibration, its gains designed at 252 km/h) and for the speed-scheduled one (``scheduled``:
the shipped schedule, :mod:`firmware_model.schedule_artefact`, on the ground speed the ECU
receives every 10 ms). :func:`startup_rows` measures the start-up at 0 km/h from the static
ride height, the transient the study wants softer; :func:`scheduling_effect` is what the
schedule changes, row by row.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, replace
from enum import StrEnum
from typing import TYPE_CHECKING, Any

from plant_sim.atmosphere import Atmosphere
from plant_sim.environment import Environment
from plant_sim.kerbs import parse_kerb
from plant_sim.wind import Wind

if TYPE_CHECKING:
    from firmware_model.schedule_cal import ScheduledCalibration
    from hil.loop.simulation import SimConfig

MEXICO_CITY_M = 2285.0
"""Autodromo Hermanos Rodriguez's altitude, the study's (section 3.2.5 and 4.2) [m]."""
WIND_MPS = 10.0
"""The head- and tailwind of the conditions [m/s]."""


@dataclass(frozen=True)
class Condition:
    """One environment of the study, with its name in the table."""

    name: str
    environment: Environment


CONDITIONS = tuple(
    Condition(f"{where}, {how}", Environment(wind=Wind(headwind_mps=w),
                                            atmosphere=Atmosphere(altitude_m=alt)))
    for where, alt in (("sea level", 0.0), (f"{MEXICO_CITY_M:g} m", MEXICO_CITY_M))
    for how, w in (("calm", 0.0), (f"{WIND_MPS:g} m/s headwind", WIND_MPS),
                   (f"{WIND_MPS:g} m/s tailwind", -WIND_MPS))
)
"""Sea level and 2285 m (ISA), each calm, with a headwind and with a tailwind."""


@dataclass(frozen=True)
class Case:
    """A scenario of the study's table: a name, the scenario and its reference raise."""

    name: str
    scenario: str
    ref_raise_m: float = 0.0


STRAIGHTS_AND_LAPS = tuple(Case(f"{t}-{k}", f"{t}-{k}")
                           for t in ("baku", "barcelona", "jeddah", "melbourne")
                           for k in ("lap", "straight"))
MANOEUVRES = (Case("max-accel x1", "max-accel:x1"), Case("max-accel x2", "max-accel:x2"),
              Case("max-accel x3", "max-accel:x3"),
              Case("max-accel x3, +4 mm", "max-accel:x3", ref_raise_m=0.004))
CASES = STRAIGHTS_AND_LAPS + MANOEUVRES
QUICK_CASES = (Case("barcelona-straight", "barcelona-straight"), MANOEUVRES[0])
"""``--quick``: one straight and the x1 manoeuvre."""

KERB_LAP = Case("barcelona-lap, kerbs", "barcelona-lap")
KERB_PLACES = (("sausage40", 0.15), ("flat25", 0.32), ("sausage40", 0.50), ("flat25", 0.70),
               ("sausage40", 0.88))
"""The kerbs of the kerb run, each at a fraction of its trace's duration: the shipped traces
have no track map, so where on a lap a corner's kerb lies is not known; these spread five
kerbs over it."""


def kerb_specs(duration_s: float) -> tuple[str, ...]:
    """The ``--kerb`` specs of :data:`KERB_PLACES` on a trace of ``duration_s``."""
    return tuple(f"{name}@{fraction * duration_s:.1f}" for name, fraction in KERB_PLACES)


class Firmware(StrEnum):
    """The firmware of a row: the shipped calibration, or the shipped speed schedule."""

    FIXED = "fixed"
    SCHEDULED = "scheduled"


FIRMWARES = tuple(Firmware)


def _config(case: Case, env: Environment, *, grid_kmh: tuple[float, ...] = ()) -> SimConfig:
    from hil.loop.simulation import ControllerKind, SimConfig
    from plant_sim.scenarios import parse_scenario

    return SimConfig(profile=parse_scenario(case.scenario), controller=ControllerKind.FIXED,
                     ref_raise_m=case.ref_raise_m, environment=env, schedule_kmh=grid_kmh)


@functools.cache
def _schedule(ref_raise_m: float) -> ScheduledCalibration:
    """The shipped schedule, or (for a case with a reference raise) the same grid designed
    with that raise."""
    from firmware_model.schedule import design_schedule
    from firmware_model.schedule_artefact import SHIPPED_GRID_KMH, shipped_schedule
    from firmware_model.schedule_cal import build_schedule_calibration

    if not ref_raise_m:
        return shipped_schedule()
    return build_schedule_calibration(design_schedule(SHIPPED_GRID_KMH,
                                                      ref_raise_m=ref_raise_m))


def row(case: Case, condition: Condition, *, firmware: Firmware = Firmware.FIXED
        ) -> dict[str, Any]:
    """One run's row: the study's metrics of the closed loop with the shipped firmware,
    unscheduled (``fixed``) or on the shipped schedule (``scheduled``; for a case with a
    reference raise, the schedule's grid designed with it)."""
    from hil.loop.simulation import simulate

    sched = _schedule(case.ref_raise_m) if firmware is Firmware.SCHEDULED else None
    grid = sched.speeds_kmh if sched else ()
    cfg = _config(case, condition.environment, grid_kmh=grid)
    m = simulate(cfg, schedule=sched).metrics
    return {"scenario": case.name, "condition": condition.name, "firmware": firmware.value,
            "min_floor_height_mm": m.min_floor_height_m * 1e3,
            "peak_accel_g": m.accel_amplitude_g, "rms_accel_g": m.accel_rms_g,
            "max_force_kn": m.max_force_n / 1e3, "stalled": m.stalled,
            "tyre_lift_off": m.tyre_lift_off}


def study_size(*, quick: bool = False) -> int:
    """How many runs :func:`study` makes."""
    return (len(QUICK_CASES if quick else CASES) * len(CONDITIONS) + 1) * len(FIRMWARES)


def study(*, quick: bool = False, progress: Callable[[str], None] | None = None
          ) -> list[dict[str, Any]]:
    """Every row: each case in each condition, then the kerb lap at sea level in calm air,
    each with both :data:`FIRMWARES`."""
    from plant_sim.scenarios import parse_scenario

    cases = QUICK_CASES if quick else CASES
    runs = [(c, k) for c in cases for k in CONDITIONS]
    kerb_case = QUICK_CASES[0] if quick else KERB_LAP
    duration = parse_scenario(kerb_case.scenario).duration_s
    kerbs = Condition("sea level, calm, kerbs",
                      replace(CONDITIONS[0].environment,
                              kerbs=tuple(parse_kerb(k) for k in kerb_specs(duration))))
    runs.append((kerb_case, kerbs))
    rows = []
    every = [(c, k, f) for c, k in runs for f in FIRMWARES]
    for i, (case, condition, firmware) in enumerate(every, start=1):
        if progress:
            progress(f"{i}/{len(every)} {case.name}, {condition.name}, {firmware}")
        rows.append(row(case, condition, firmware=firmware))
    return rows


def _table(head: Sequence[str], body: Iterable[Sequence[str]]) -> str:
    """A markdown table."""
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(cells) + " |" for cells in body]
    return "\n".join(lines)


def _yes(flag: bool) -> str:
    return "yes" if flag else "no"


ROW_HEAD = ("scenario", "condition", "firmware", "min floor [mm]", "peak accel [g]",
            "rms accel [g]", "max force [kN]", "stalled", "tyre lift-off")
"""The columns of a row, in the README, docs/environment.md and the report."""


def row_cells(r: dict[str, Any]) -> tuple[str, ...]:
    """One row's cells under :data:`ROW_HEAD`."""
    return (r["scenario"], r["condition"], r.get("firmware", Firmware.FIXED.value),
            f"{r['min_floor_height_mm']:.1f}",
            f"{r['peak_accel_g']:.3f}", f"{r['rms_accel_g']:.3f}", f"{r['max_force_kn']:.1f}",
            _yes(r["stalled"]), _yes(r["tyre_lift_off"]))


def markdown(rows: list[dict[str, Any]]) -> str:
    """The rows as the README's table."""
    return _table(ROW_HEAD, map(row_cells, rows))


def matrix_markdown(rows: list[dict[str, Any]]) -> str:
    """The rows as one line per scenario and firmware (the scheduled one's named so), one
    column per condition: the minimum floor height [mm], with the peak acceleration [g]
    where the floor stalled."""
    conditions = list(dict.fromkeys(r["condition"] for r in rows))
    scenarios = list(dict.fromkeys(_label(r) for r in rows))
    cell = {(_label(r), r["condition"]): r for r in rows}

    def text(r: dict[str, Any] | None) -> str:
        if r is None:
            return ""
        if r["stalled"]:
            return f"**stall** {r['min_floor_height_mm']:.1f} ({r['peak_accel_g']:.1f} g)"
        return f"{r['min_floor_height_mm']:.1f}"

    return _table(("scenario", *conditions),
                  ((s, *(text(cell.get((s, c))) for c in conditions)) for s in scenarios))


def _label(r: dict[str, Any]) -> str:
    return r["scenario"] + (", scheduled" if r.get("firmware") == Firmware.SCHEDULED else "")


EFFECT_KEYS = ("min_floor_height_mm", "peak_accel_g", "rms_accel_g", "max_force_kn")


def scheduling_effect(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per scenario and condition run with both firmwares: scheduled minus fixed for each
    of :data:`EFFECT_KEYS` (``d_...``), and each firmware's stall and tyre lift-off."""
    fixed = {(r["scenario"], r["condition"]): r for r in rows
             if r.get("firmware") == Firmware.FIXED}
    out = []
    for r in rows:
        f = fixed.get((r["scenario"], r["condition"]))
        if r.get("firmware") != Firmware.SCHEDULED or f is None:
            continue
        out.append({"scenario": r["scenario"], "condition": r["condition"],
                    **{f"d_{k}": r[k] - f[k] for k in EFFECT_KEYS},
                    "stalled": [f["stalled"], r["stalled"]],
                    "tyre_lift_off": [f["tyre_lift_off"], r["tyre_lift_off"]]})
    return out


STARTUP_SCENARIO = "const:0:4"
"""Standing still for 4 s: the controller pulls the car from its static ride height (the
study's large initial error at start-up) down to the reference."""
SETTLE_BAND_M = 0.5e-3
"""Settled: the floor height stays within this of its final value [m]."""


SOFT_START_GRID_KMH = (50.0, 100.0, 200.0, 300.0)
"""The grid of the soft-start schedules: a point below the shipped grid, softer there."""
SOFT_START_SCALES = ((1.2, 1.0, 1.0, 1.0), (4.0, 1.0, 1.0, 1.0))
"""Their ``eps1_max`` factors: the largest the speed-update check certifies (x1.2; x1.5
already fails it), and a stronger one that only the frozen-speed check passes (x4)."""


@functools.cache
def soft_start_schedule(scales: tuple[float, ...]) -> ScheduledCalibration:
    """A soft-start schedule: :data:`SOFT_START_GRID_KMH` with ``eps1_max`` scaled."""
    from firmware_model.schedule import design_schedule
    from firmware_model.schedule_cal import build_schedule_calibration

    return build_schedule_calibration(design_schedule(SOFT_START_GRID_KMH,
                                                      eps1_scales=scales))


def startup_rows() -> list[dict[str, Any]]:
    """The start-up at 0 km/h with the study's start (observer at the true state, control
    from the first sample; the float controller, as the study's Simulink) and the ECU's
    (1 s warm-up, bumpless transfer; the shipped firmware, the shipped schedule, which
    holds its lowest grid point's table at 0 km/h, and the soft-start schedules,
    :data:`SOFT_START_SCALES`): peak vertical acceleration, time from the controller's
    take-over until the floor stays within :data:`SETTLE_BAND_M` of its final height, and
    the largest force."""
    import numpy as np

    from hil.loop.simulation import ControllerKind, SimConfig, StartUp, simulate
    from plant_sim.scenarios import parse_scenario

    cases: list[tuple[StartUp, ControllerKind, ScheduledCalibration | None, str]] = [
        (StartUp.STUDY, ControllerKind.FLOAT, None, ""),
        (StartUp.ECU, ControllerKind.FIXED, None, ""),
        (StartUp.ECU, ControllerKind.FIXED, _schedule(0.0), ", scheduled")]
    cases += [(StartUp.ECU, ControllerKind.FIXED, soft_start_schedule(s),
               f", soft start x{s[0]:g} at {SOFT_START_GRID_KMH[0]:g} km/h")
              for s in SOFT_START_SCALES]
    rows = []
    for startup, kind, sched, label in cases:
        cfg = SimConfig(profile=parse_scenario(STARTUP_SCENARIO), hold_s=0.0, startup=startup,
                        controller=kind, schedule_kmh=sched.speeds_kmh if sched else ())
        r = simulate(cfg, schedule=sched)
        z = r.floor_height_m
        outside = np.flatnonzero(np.abs(z - z[-1]) > SETTLE_BAND_M)
        settled_at = (outside[-1] + 1) * cfg.dt_s if outside.size else 0.0
        takeover = 0.0 if startup is StartUp.STUDY else cfg.warmup_s
        rows.append({"startup": startup.value,
                     "controller": kind.value + label,
                     "initial_floor_height_mm": float(z[0]) * 1e3,
                     "final_floor_height_mm": float(z[-1]) * 1e3,
                     "peak_accel_g": r.metrics.accel_amplitude_g,
                     "settling_time_s": settled_at - takeover,
                     "max_force_kn": r.metrics.max_force_n / 1e3})
    return rows


STARTUP_HEAD = ("start-up", "floor [mm] from -> to", "peak accel [g]",
                "settled within 0.5 mm after take-over [s]", "max force [kN]")
"""The columns of a start-up row."""


def startup_cells(r: dict[str, Any]) -> tuple[str, ...]:
    """One start-up row's cells under :data:`STARTUP_HEAD`."""
    return (f"{r['startup']} ({r['controller']})",
            f"{r['initial_floor_height_mm']:.1f} -> {r['final_floor_height_mm']:.1f}",
            f"{r['peak_accel_g']:.3f}", f"{r['settling_time_s']:.2f}", f"{r['max_force_kn']:.1f}")


EFFECT_HEAD = ("scenario", "condition", "min floor [mm]", "peak accel [g]", "rms accel [g]",
               "max force [kN]", "stalled (fixed/scheduled)")
"""The columns of :func:`effect_markdown`: scheduled minus fixed."""


def effect_cells(e: dict[str, Any]) -> tuple[str, ...]:
    """One :func:`scheduling_effect` row's cells under :data:`EFFECT_HEAD`."""
    return (e["scenario"], e["condition"], f"{e['d_min_floor_height_mm']:+.2f}",
            f"{e['d_peak_accel_g']:+.3f}", f"{e['d_rms_accel_g']:+.4f}",
            f"{e['d_max_force_kn']:+.2f}", "/".join(map(_yes, e["stalled"])))


def effect_markdown(effects: list[dict[str, Any]]) -> str:
    """:func:`scheduling_effect` as a table of differences (scheduled minus fixed)."""
    return _table(EFFECT_HEAD, map(effect_cells, effects))


def startup_markdown(rows: list[dict[str, Any]]) -> str:
    """The start-up rows as a table."""
    return _table(STARTUP_HEAD, map(startup_cells, rows))

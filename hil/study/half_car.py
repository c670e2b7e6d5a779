"""What the half-car shows open loop: porpoising with pitch, and Gadola et al.'s set-ups.

``porpoise onset --model half`` finds the half-car's onset speed (:func:`half_onset_sweep`,
the quarter car's sweep of :func:`hil.study.reproduce.onset_sweep` on the half-car); with
``--table`` it computes every row of :data:`SETUPS` (:func:`row_figures`) and prints the
README's half-car table (:func:`markdown`), optionally storing the rows
(``tests/files/half_car.json``, which ``tests/test_readme.py`` compares with the README).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

from hil.half.metrics import HalfMetrics
from hil.half.simulation import simulate_half
from hil.loop.simulation import SimConfig
from hil.study.onset_search import onset_search
from plant_sim.half_equilibrium import equilibrium_loss_kmh
from plant_sim.half_params import HalfCarParams
from plant_sim.scenarios import parse_scenario

MM = 1e-3
RAMP_FROM_BELOW_KMH = 30.0
"""An onset run approaches its speed by a ramp from this far below (the quarter car's)."""
SETTLE_S = 6.0
"""An onset run holds its speed this long and is judged on the last half of it."""
CONSTANT_KMH = 300.0
"""The table's constant-speed column."""
STRAIGHT = "barcelona-straight"


@dataclass(frozen=True)
class HalfOnsetPoint:
    """Open-loop behaviour at one constant speed of the sweep."""

    speed_kmh: float
    porpoising: bool
    metrics: dict[str, Any]


def constant_speed_run(speed_kmh: float, car: HalfCarParams) -> HalfMetrics:
    """Approach ``speed_kmh`` by a 3 s ramp from 30 km/h below, hold it, judge the settled
    last half of the hold (:mod:`hil.study.reproduce`'s onset run)."""
    start = max(speed_kmh - RAMP_FROM_BELOW_KMH, 0.0)
    profile = parse_scenario(f"ramp:{start:g}:{speed_kmh:g}:3")
    config = SimConfig(profile=profile, closed_loop=False, duration_s=3.0 + SETTLE_S,
                       hold_s=0.5)
    return simulate_half(config, car, window_s=SETTLE_S / 2).metrics


def half_onset_sweep(
    car: HalfCarParams, *, lo_kmh: float = 250.0, hi_kmh: float = 330.0,
    step_kmh: float = 5.0, tol_kmh: float = 0.5,
    progress: Callable[[str], None] | None = None,
) -> tuple[float | None, list[HalfOnsetPoint]]:
    """Lowest constant speed with sustained open-loop porpoising, refined by bisection.

    Returns
    -------
    tuple
        The onset speed [km/h] (``None`` if none in range) and every point run.
    """
    def point(v: float) -> HalfOnsetPoint:
        m = constant_speed_run(v, car)
        return HalfOnsetPoint(v, m.porpoising, m.as_dict())

    return onset_search(point, lo_kmh=lo_kmh, hi_kmh=hi_kmh, step_kmh=step_kmh,
                        tol_kmh=tol_kmh, label="half-car onset sweep", progress=progress)


@dataclass(frozen=True)
class Setup:
    """One row of the table: static ride-height offsets and main-spring factors."""

    name: str
    offset_mm: tuple[float, float] = (0.0, 0.0)
    spring_factor: tuple[float, float] = (1.0, 1.0)

    def car(self, base: HalfCarParams | None = None) -> HalfCarParams:
        """``base`` (default the half-car's defaults) with this set-up."""
        base = base or HalfCarParams()
        return base.with_setup(
            ride_height_offset_m=(self.offset_mm[0] * MM, self.offset_mm[1] * MM),
            spring_rate_n_per_m=(base.front.k_s * self.spring_factor[0],
                                 base.rear.k_s * self.spring_factor[1]))


SETUPS = (
    Setup("baseline"),
    Setup("front +5 mm", offset_mm=(5.0, 0.0)),
    Setup("rear +5 mm", offset_mm=(0.0, 5.0)),
    Setup("both +5 mm", offset_mm=(5.0, 5.0)),
    Setup("front -5 mm", offset_mm=(-5.0, 0.0)),
    Setup("front springs x1.5", spring_factor=(1.5, 1.0)),
    Setup("rear springs x1.5", spring_factor=(1.0, 1.5)),
    Setup("both springs x1.5", spring_factor=(1.5, 1.5)),
    Setup("both springs x0.75", spring_factor=(0.75, 0.75)),
)
"""Gadola et al.'s set-up changes: static ride heights and spring rates, one at a time."""


def row_figures(setup: Setup, *, progress: Callable[[str], None] | None = None
                ) -> dict[str, Any]:
    """Every figure of ``setup``'s row: onset, equilibrium loss, the straight, 300 km/h."""
    car = setup.car()
    onset, _ = half_onset_sweep(car, progress=progress)
    straight = simulate_half(SimConfig(profile=parse_scenario(STRAIGHT), closed_loop=False),
                             car).metrics
    return {"setup": asdict(setup), "onset_kmh": onset,
            "equilibrium_loss_kmh": equilibrium_loss_kmh(car),
            "straight": straight.as_dict(),
            "constant": constant_speed_run(CONSTANT_KMH, car).as_dict()}


HEADER = ("| set-up | onset [km/h] | equilibrium lost [km/h] | straight: f [Hz] | straight: "
          "peak heave accel. [g] | straight: heave ± [mm] | straight: pitch ± [mrad] | "
          "straight: front ride [mm] | straight: rear ride [mm] | 300 km/h: f [Hz] | "
          "300 km/h: heave ± [mm] | 300 km/h: pitch ± [mrad] | 300 km/h: front ride [mm] | "
          "300 km/h: rear ride [mm] |")


def _freq(m: dict[str, Any]) -> str:
    f = m["porpoising_frequency_hz"]
    return "none" if f is None else f"{f:.2f}"


def _span(pair: list[float] | tuple[float, float]) -> str:
    return f"{pair[0]:.1f}-{pair[1]:.1f}"


def _amp(m: dict[str, Any], key: str, digits: int) -> str:
    """An oscillation's amplitude, ``-`` where the floor does not porpoise."""
    return f"{m[key]:.{digits}f}" if m["porpoising"] else "-"


def markdown_row(row: dict[str, Any]) -> str:
    """One row of the table."""
    s, c = row["straight"], row["constant"]
    onset = "none" if row["onset_kmh"] is None else f"{row['onset_kmh']:.1f}"
    cells = [row["setup"]["name"], onset, f"{row['equilibrium_loss_kmh']:.1f}", _freq(s),
             f"{s['heave_accel_amplitude_g']:.2f}", _amp(s, "heave_amplitude_mm", 1),
             _amp(s, "pitch_amplitude_mrad", 2), _span(s["front_ride_mm"]),
             _span(s["rear_ride_mm"]), _freq(c), _amp(c, "heave_amplitude_mm", 1),
             _amp(c, "pitch_amplitude_mrad", 2), _span(c["front_ride_mm"]),
             _span(c["rear_ride_mm"])]
    return "| " + " | ".join(cells) + " |"


def markdown(rows: list[dict[str, Any]]) -> str:
    """The README's half-car table."""
    sep = "|" + "---|" * (HEADER.count("|") - 1)
    return "\n".join([HEADER, sep, *(markdown_row(r) for r in rows)])

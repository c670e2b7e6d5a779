"""The half car's robustness campaign: its nominal float loop on perturbed cars, nonlinear.

``porpoise campaign --model half`` (the quarter car's campaign, :mod:`hil.campaign`, runs
its firmware; the half car's firmware is still to come, so this runs its float MIMO design
with its lasers, :mod:`hil.half.closed_loop`). Sample ``i``:

* the car: the ``i``-th of :func:`firmware_model.half_robust.perturbed_cars` (the quarter
  car's campaign parameters per axle and the half car's own: weight distribution, pitch
  inertia, aero balance; :data:`~firmware_model.half_robust.HALF_VARY`);
* each axle's laser with its own errors (the quarter car's campaign's:
  :data:`~hil.campaign.spec.DEFAULT_LASER_VARY`, uniform, drawn from ``(seed, i)``);
* the scenario ``scenarios[i mod len]``, the sensors' and lasers' noise from the sample's
  own seed;
* the controller designed once, on the nominal car at sea level, as the firmware would be.

A sample stalls when the floor's effective height reaches ``z_stall`` in the trace (after
the hold: :class:`hil.half.metrics.HalfMetrics`' ``stalled``); its margin is the lowest
floor less ``z_stall``. The summary gives the
stalled share and its Wilson 95 % interval (:func:`hil.campaign.summary.wilson_interval`),
the worst margin and its 5th percentile. It is not resumable (it takes about a second a
sample here): the quarter car's campaign is.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from firmware_model.half_robust import HALF_VARY, perturbed_cars
from firmware_model.tuning import SensorSet
from hil.campaign.spec import DEFAULT_LASER_VARY
from hil.errors import HilError
from hil.loop.simulation import SimConfig
from plant_sim.half_params import HalfCarParams
from plant_sim.laser import LaserSpec
from plant_sim.scenarios import parse_scenario
from plant_sim.sensors import SensorSuite

SAMPLE_SEED_STRIDE = 1_000_003
"""A sample's noise seed is ``seed * SAMPLE_SEED_STRIDE + i`` (a prime: campaigns of other
seeds draw other noises for up to a million samples)."""


class HalfCampaignError(HilError):
    """A half-car campaign that cannot run as asked."""


@dataclass(frozen=True)
class HalfCampaignSpec:
    """What a half-car campaign runs (module docstring)."""

    samples: int
    scenarios: tuple[str, ...]
    seed: int = 0
    hold_s: float = 0.6
    duration_s: float | None = None
    noise_scale: float = 1.0
    sensor_set: SensorSet = SensorSet.ACC_POT_LASER
    laser_vary: dict[str, float] = field(default_factory=lambda: dict(DEFAULT_LASER_VARY))

    def __post_init__(self) -> None:
        if self.samples < 1:
            raise HalfCampaignError(f"--samples: expected 1 or more, got {self.samples}")
        if not self.scenarios:
            raise HalfCampaignError("expected at least one scenario, got none")


def laser_errors(spec: HalfCampaignSpec, index: int) -> tuple[dict[str, float], ...]:
    """The front and the rear laser's errors of sample ``index``, each uniform within
    ``+/-`` its half-width (``noise_factor`` around 1)."""
    rng = np.random.default_rng((spec.seed, index))
    return tuple({k: float(rng.uniform(-w, w)) + (1.0 if k == "noise_factor" else 0.0)
                  for k, w in spec.laser_vary.items()} for _ in range(2))


def _laser(errors: dict[str, float], noise_scale: float) -> LaserSpec:
    factor = errors.get("noise_factor", 1.0)
    return replace(LaserSpec(), offset_m=errors.get("offset_m", 0.0),
                   scale_error=errors.get("scale_error", 0.0),
                   noise_scale=noise_scale * factor, texture_scale=factor)


def run_half_campaign(spec: HalfCampaignSpec, *, nominal: HalfCarParams | None = None,
                      progress: Callable[[int, int], None] = lambda done, total: None
                      ) -> dict[str, Any]:
    """Every sample of ``spec`` (module docstring) around ``nominal`` (default: the
    default car), in this process; the report."""
    from firmware_model.half_design import HalfDesignInputs, design_half
    from hil.half.simulation import simulate_half

    profiles = [parse_scenario(s) for s in spec.scenarios]
    design = design_half(HalfDesignInputs(params=nominal or HalfCarParams()))
    cars = perturbed_cars(design.inputs.params, n=spec.samples, seed=spec.seed)
    records = []
    t0 = time.perf_counter()
    for i, (car, draws) in enumerate(cars):
        front, rear = laser_errors(spec, i)
        config = SimConfig(profile=profiles[i % len(profiles)], hold_s=spec.hold_s,
                           duration_s=spec.duration_s, seed=spec.seed * SAMPLE_SEED_STRIDE + i,
                           sensors=SensorSuite(noise_scale=spec.noise_scale),
                           sensor_set=spec.sensor_set)
        lasers = (_laser(front, spec.noise_scale), _laser(rear, spec.noise_scale))
        r = simulate_half(config, car, design=design, lasers=lasers)
        m = r.metrics
        records.append({
            "index": i, "scenario": spec.scenarios[i % len(profiles)], "draws": draws,
            "laser_errors": {"front": front, "rear": rear}
            if spec.sensor_set is SensorSet.ACC_POT_LASER else None,
            "stalled": m.stalled, "min_floor_height_mm": m.min_floor_height_mm,
            "margin_to_stall_mm": m.min_floor_height_mm - car.floor.z_stall_m * 1e3,
            "plank_impacts": r.plank_impacts, "tyre_lift_off": m.tyre_lift_off})
        progress(i + 1, spec.samples)
    return campaign_report(spec, records, wall_s=time.perf_counter() - t0)


def campaign_report(spec: HalfCampaignSpec, records: list[dict[str, Any]], *,
                    wall_s: float) -> dict[str, Any]:
    """The summary of the samples' records (module docstring), with the records."""
    from hil.campaign.summary import wilson_interval

    n = len(records)
    stalled = sum(r["stalled"] for r in records)
    margins = np.array([r["margin_to_stall_mm"] for r in records])
    lo, hi = wilson_interval(stalled, n)
    return {"model": "half", "controller": "float", "samples": n, "seed": spec.seed,
            "hold_s": spec.hold_s, "duration_s": spec.duration_s,
            "noise_scale": spec.noise_scale,
            "scenarios": list(spec.scenarios), "sensors": spec.sensor_set.value,
            "vary_percent": dict(HALF_VARY), "laser_vary": spec.laser_vary
            if spec.sensor_set is SensorSet.ACC_POT_LASER else None,
            "stalled": stalled, "stall_share": stalled / n,
            "stall_share_95": [lo, hi], "worst_margin_mm": float(margins.min()),
            "margin_p5_mm": float(np.percentile(margins, 5)),
            "plank_impacts": int(sum(r["plank_impacts"] for r in records)),
            "wall_s": wall_s, "records": records}


def campaign_text(rep: dict[str, Any]) -> str:
    """The human summary of :func:`campaign_report`."""
    lo, hi = rep["stall_share_95"]
    return "\n".join([
        f"half-car campaign ({rep['controller']} MIMO design, sensors {rep['sensors']}): "
        f"{rep['samples']} perturbed cars on {', '.join(rep['scenarios'])}",
        f"  stalled {rep['stalled']} / {rep['samples']} ({rep['stall_share']:.1%}, 95 % "
        f"interval {lo:.1%}-{hi:.1%}); margin to stall: worst {rep['worst_margin_mm']:+.2f} "
        f"mm, p5 {rep['margin_p5_mm']:+.2f} mm; plank impacts {rep['plank_impacts']}",
        f"  {rep['wall_s']:.0f} s"])

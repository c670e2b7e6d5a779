"""One simulated run, timed, and its JSON report (``porpoise sim``, ``porpoise cosim``)."""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from hil.loop.simulation import SimConfig, SimResult


def timed_simulate(config: SimConfig) -> tuple[SimResult, float]:
    """Run :func:`hil.loop.simulation.simulate` on ``config``; the result and its wall time [s]."""
    from hil.loop.simulation import simulate

    t0 = time.perf_counter()
    result = simulate(config)
    return result, time.perf_counter() - t0


def run_report(r: SimResult, *, wall_s: float) -> dict[str, Any]:
    """JSON report of one run: its configuration and its metrics at the top level."""
    c = r.config
    report: dict[str, Any] = {
        "scenario": c.profile.name,
        "description": c.profile.description,
        "closed_loop": c.closed_loop,
        "controller": c.controller.value,
        "schedule_kmh": list(c.schedule_kmh), "sensors": c.sensor_set.value,
        "startup": c.startup.value,
        "duration_s": c.trace_duration_s,
        "hold_s": c.hold_s,
        "run_up_s": c.run_up_s,
        "seed": c.seed,
        "noise_scale": c.sensors.noise_scale,
        "ref_raise_m": c.ref_raise_m,
        "delay_samples": c.delay_samples,
        "environment": c.environment.describe(),
        "start_speed_kmh": float(r.speed_mps[0] * 3.6),  # airspeed (not ground speed: wind)
        "start_equilibrium_speed_kmh": r.start_speed_used_mps * 3.6,
        "samples": int(r.t_s.size),
        "wall_time_s": wall_s,
    }
    report.update(r.metrics.as_dict())
    return report

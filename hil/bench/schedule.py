"""The speed-scheduled firmware against the unscheduled one, side by side (``porpoise bench``).

* ``scheduled_step_vs_unscheduled``: the firmware step in a compiled loop with its table
  re-interpolated (:func:`firmware_model.schedule_cal.coefficients_at`) whenever the held
  speed changes, against the unscheduled step on the same readings: per sample, wall time
  over wall time. The speed changes every 100 samples (the 10 ms speed frame, a ramp across
  the grid), and, as the worst case, at every sample;
* ``scheduled_offline_vs_unscheduled``: the whole closed loop (``simulate()``) with the
  fixed-point firmware on the shipped schedule over the unscheduled one, the same scenario,
  wall time over wall time.

Goals (issue 17): the step within 2x, the closed loop within 1.5x.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from firmware_model.calibration import FixedCoefficients
from firmware_model.controller import FirmwareState, fw_init, fw_step, fw_step_many
from firmware_model.schedule_cal import ScheduleTables, coefficients_at
from plant_sim.jit import jit


@jit
def fw_step_many_scheduled(state: FirmwareState, acc: np.ndarray, pot: np.ndarray,
                           speed: np.ndarray, t: ScheduleTables, base: FixedCoefficients,
                           out: np.ndarray) -> None:
    """:func:`firmware_model.controller.fw_step_many` with the table taken at ``speed[i]``
    whenever it differs from the one before (and before the first sample)."""
    k = coefficients_at(t, speed[0], base)
    for i in range(acc.shape[0]):
        if i > 0 and speed[i] != speed[i - 1]:
            k = coefficients_at(t, speed[i], base)
        out[i] = fw_step(state, acc[i], pot[i], k)


def median_wall(fn: Callable[[], object], repeats: int) -> float:
    """The median wall time of ``repeats`` calls of ``fn`` [s]."""
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        walls.append(time.perf_counter() - t0)
    return statistics.median(walls)


def bench_scheduled_step(*, n: int, repeats: int) -> dict[str, float]:
    """Per-sample cost of the scheduled and unscheduled steps [us] and their ratios."""
    from firmware_model.schedule_artefact import shipped_schedule

    sched = shipped_schedule()
    tables, base = sched.tables(), sched.points[0].coefficients()
    acc = (2000 + np.arange(n) % 7).astype(np.int64)
    pot = (3748 - np.arange(n) % 5).astype(np.int64)
    ramp = np.linspace(8000, 32000, n).astype(np.int64)
    frame = ramp[(np.arange(n) // 100) * 100]  # a new speed every 100 samples
    out = np.empty(n, np.int64)
    state, k = fw_init(sched.points[0])
    state.ticks[0] = k.warmup + 1  # the RUN path
    fw_step_many(state, acc[:10], pot[:10], k, out[:10])  # compile / load
    fw_step_many_scheduled(state, acc[:10], pot[:10], frame[:10], tables, base, out[:10])
    plain = median_wall(lambda: fw_step_many(state, acc, pot, k, out), repeats)
    per_frame = median_wall(lambda: fw_step_many_scheduled(state, acc, pot, frame, tables,
                                                            base, out), repeats)
    every = median_wall(lambda: fw_step_many_scheduled(state, acc, pot, ramp, tables, base,
                                                        out), repeats)
    return {"unscheduled_us": plain / n * 1e6, "scheduled_us": per_frame / n * 1e6,
            "scheduled_every_sample_us": every / n * 1e6, "ratio": per_frame / plain,
            "ratio_every_sample": every / plain, "samples": float(n)}


def bench_scheduled_offline(*, scenario: str, repeats: int) -> dict[str, float]:
    """Wall time of the scheduled closed loop over the unscheduled one's, same scenario."""
    from dataclasses import replace

    from firmware_model.schedule_artefact import shipped_schedule
    from hil.loop.simulation import ControllerKind, SimConfig, simulate
    from plant_sim.scenarios import parse_scenario

    sched = shipped_schedule()
    cal = sched.points[0]
    plain_cfg = SimConfig(profile=parse_scenario(scenario), hold_s=0.0,
                          controller=ControllerKind.FIXED)
    sched_cfg = replace(plain_cfg, schedule_kmh=sched.speeds_kmh)
    simulate(plain_cfg, calibration=cal)
    simulate(sched_cfg, schedule=sched)  # compile / load both
    plain = median_wall(lambda: simulate(plain_cfg, calibration=cal), repeats)
    scheduled = median_wall(lambda: simulate(sched_cfg, schedule=sched), repeats)
    return {"unscheduled_wall_s": plain, "scheduled_wall_s": scheduled,
            "ratio": scheduled / plain}


def schedule_rows(step: dict[str, Any], offline: dict[str, Any], scenario: str) -> list[str]:
    """The BENCHMARKS.md rows."""
    return [
        f"| scheduled_step_vs_unscheduled | {step['ratio']:.2f} | <= 2 | compiled loop, "
        f"{int(step['samples'])} samples in RUN: the step with its table re-interpolated at "
        f"every new speed (every 100 samples, a ramp across the grid) "
        f"{step['scheduled_us']:.3f} us against {step['unscheduled_us']:.3f} us; a new speed "
        f"at every sample {step['scheduled_every_sample_us']:.3f} us "
        f"(x{step['ratio_every_sample']:.1f}) |",
        f"| scheduled_offline_vs_unscheduled | {offline['ratio']:.2f} | <= 1.5 | `{scenario}` "
        f"closed loop, whole `simulate()`, the shipped schedule "
        f"{offline['scheduled_wall_s']:.3f} s against the unscheduled firmware "
        f"{offline['unscheduled_wall_s']:.3f} s |",
    ]

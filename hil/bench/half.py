"""The half-car's closed loop beside the quarter car's, offline (part of ``porpoise bench``).

Issue 26 asks the half car's closed loop offline within three times the quarter car's cost.
Both run :data:`hil.bench.report.CL_SCENARIO` (10 s at 10 kHz, no hold) with their float
controllers, each designed once before timing (the quarter car's
:func:`~hil.loop.simulation.simulate` with its float reference, the half-car's
:func:`~hil.half.simulation.simulate_half` with its float MIMO design), alternately, in one
process, so that both see the same machine; ``ratio`` is the half-car's median wall time
over the quarter car's. The half-car's fixed-point firmware is still to come: this row
compares the float loops (the quarter car's firmware loop is ``offline_x_realtime``).
"""

from __future__ import annotations

import statistics
import time
from typing import Any

GOAL = 3.0


def bench_half_offline(*, scenario: str, repeats: int) -> dict[str, Any]:
    """The two loops' median wall times and their ratio (module docstring)."""
    from firmware_model.design import design
    from firmware_model.half_design import design_half
    from hil.half.simulation import simulate_half
    from hil.loop.simulation import SimConfig, simulate
    from plant_sim.scenarios import parse_scenario

    cfg = SimConfig(profile=parse_scenario(scenario), hold_s=0.0)
    quarter, half = design(), design_half()
    runs = {"quarter": lambda: simulate(cfg, controller=quarter),
            "half": lambda: simulate_half(cfg, design=half)}
    walls: dict[str, list[float]] = {k: [] for k in runs}
    for fn in runs.values():
        fn()  # compile / load the cache
    for _ in range(repeats):
        for name, fn in runs.items():
            t0 = time.perf_counter()
            fn()
            walls[name].append(time.perf_counter() - t0)
    med = {k: statistics.median(v) for k, v in walls.items()}
    simulated_s = cfg.n_steps * cfg.dt_s  # the whole run, run-up included
    return {"scenario": scenario, "runs": repeats, "median_wall_s": med,
            "simulated_s": simulated_s,
            "x_realtime": {k: simulated_s / v for k, v in med.items()},
            "ratio": med["half"] / med["quarter"]}


def half_offline_row(r: dict[str, Any]) -> str:
    """The BENCHMARKS.md row."""
    x = r["x_realtime"]
    return (f"| half_offline_vs_quarter | {r['ratio']:.2f} | <= {GOAL:g} | `{r['scenario']}` "
            f"closed loop, {r['simulated_s']:g} s at 10 kHz, both float controllers designed "
            f"before timing, alternately in one process, median of {r['runs']}: the half car "
            f"{x['half']:.0f} x realtime, the quarter car {x['quarter']:.0f} x "
            f"(`hil/bench/half.py`; the half car's firmware is still to come) |")

"""The golden laser readings: ``tests/files/laser_readings.json`` holds what the default laser
delivers over a short seeded run with a kerb, and tests/test_laser.py checks today's code
delivers the same counts and statuses (its streams and its rounding have not moved).

Regenerate (only for a change meant to move the laser's numbers, and say why in its
commit): ``python tests/laser_golden.py > tests/files/laser_readings.json``.
"""

from __future__ import annotations

import json

import numpy as np

from plant_sim.kerbs import KERBS, Kerb, road_height
from plant_sim.laser import LaserSpec, laser_reading
from plant_sim.laser_delay import laser_delay_init, laser_delay_step
from plant_sim.laser_plan import laser_plan

DT_S = 1e-4
SEED = 2022
SPEED_MPS = 70.0
N_SAMPLES = 4000
SPEC = LaserSpec(dropout_rate_hz=20.0)
"""A dropout rate 40 times the default's, so the 0.4 s hold some random dropouts too."""


def delivered() -> list[list[int]]:
    """``[k, count, status]`` of every reading delivered over the run (a floor oscillating
    about 25 mm, a 40 mm sausage kerb 0.2 s in)."""
    v = np.full(N_SAMPLES, SPEED_MPS)
    road = road_height(v, (Kerb(profile=KERBS["sausage40"], at=0.2),), dt_s=DT_S,
                       trace_start_s=0.0)
    plan = laser_plan(SPEC, n_samples=N_SAMPLES, dt_s=DT_S, seed=SEED, road_m=road,
                      ground_mps=v)
    lc = SPEC.constants(dt_s=DT_S)
    delay = laser_delay_init(SPEC.latency_samples)
    z = 0.025 + 0.004 * np.sin(2.0 * np.pi * 4.0 * np.arange(N_SAMPLES) * DT_S)
    out = []
    for k in range(N_SAMPLES):
        count, status = laser_reading(z[k], plan.ground_m[k], plan.unit_noise[k],
                                      plan.unit_texture[k], plan.dropped[k], lc)
        fresh, count, status = laser_delay_step(delay, int(plan.measure[k]), count, status)
        if fresh:
            out.append([k, int(count), int(status)])
    return out


if __name__ == "__main__":
    print(json.dumps({"seed": SEED, "delivered": delivered()}))

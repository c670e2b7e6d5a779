"""Digests of whole simulated runs: the golden file ``tests/files/plant_runs.json`` holds
those of the code before the plant took wind, altitude and kerbs, and
tests/test_environment.py checks today's runs in the study's environment give the same bits.

Regenerate (only for a change meant to move the plant's numbers, and say why in its
commit): ``python tests/plant_digest.py > tests/files/plant_runs.json``.
"""

from __future__ import annotations

import hashlib
import json

import numpy as np

from firmware_model.calibration import shipped_calibration
from hil.loop.simulation import ControllerKind, SimConfig, simulate
from plant_sim.scenarios import parse_scenario

RUNS = {
    "barcelona-straight, shipped firmware": dict(scenario="barcelona-straight",
                                                closed_loop=True, hold_s=1.2, duration_s=1.0),
    "max-accel, shipped firmware": dict(scenario="max-accel", closed_loop=True, hold_s=0.5,
                                        duration_s=2.0),
    "const:300, open loop (porpoising)": dict(scenario="const:300", closed_loop=False,
                                              hold_s=0.2, duration_s=1.5),
}
"""The runs: a shipped straight and the study's manoeuvre with the shipped firmware, and an
open loop above the onset (it porpoises). The firmware runs on the shipped calibration, its
integers read from the package: a calibration designed afresh would carry the last bits of
the Riccati solutions, which move with the BLAS's threading (a fresh machine's test worker
found a different run so), and the digest is of the plant, not of the design."""


def config(run: dict) -> SimConfig:
    """The :class:`SimConfig` of one entry of :data:`RUNS`."""
    return SimConfig(profile=parse_scenario(run["scenario"]), controller=ControllerKind.FIXED,
                     closed_loop=run["closed_loop"], hold_s=run["hold_s"],
                     duration_s=run["duration_s"])


def digest(cfg: SimConfig) -> dict[str, object]:
    """A run's traces as one SHA-256, with a few of its numbers to read."""
    r = simulate(cfg, calibration=shipped_calibration())
    traces = (r.floor_height_m, r.sprung_accel_mps2, r.force_n, r.floor_cl, r.speed_mps,
              r.tyre_force_n, r.acc_counts, r.pot_counts, r.commands)
    h = hashlib.sha256()
    for a in traces:
        h.update(np.ascontiguousarray(a).tobytes())
    return {"sha256": h.hexdigest(), "samples": int(r.t_s.size),
            "ground_impacts": r.ground_impacts,
            "min_floor_height_m": float(np.min(r.floor_height_m))}


def main() -> None:
    """Print every run's digest as JSON."""
    print(json.dumps({name: digest(config(run)) for name, run in RUNS.items()}, indent=2))


if __name__ == "__main__":
    main()

"""The laser firmware against the two-sensor firmware, side by side (``porpoise bench``).

* ``laser_step_vs_plain``: :func:`firmware_model.laser_fixed.fw_step_laser` in a compiled loop
  against :func:`firmware_model.controller.fw_step` on the same readings, a laser reading
  every 10 samples (1 kHz): per sample, wall time over wall time;
* ``laser_offline_vs_plain``: the whole closed loop (``simulate()``) with the laser
  firmware (the laser read every sample, its plan of noise and dropouts drawn) over the
  two-sensor firmware's, the same scenario;
* ``campaign_samples_per_s_per_core``: laser-design campaign samples of ``make hil``'s ramp
  per wall second in one process.

Goals (issue 24): the step within 1.5x, the closed loop within 1.3x.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from firmware_model.calibration import FixedCoefficients
from firmware_model.controller import FirmwareState, fw_init, fw_step_many
from firmware_model.laser_fixed import LaserFixed, LaserFwState, fw_step_laser, laser_fw_init
from hil.bench.schedule import median_wall
from plant_sim.jit import jit


@jit
def fw_step_many_laser(state: FirmwareState, ls: LaserFwState, acc: np.ndarray,
                       pot: np.ndarray, laser: np.ndarray, fresh: np.ndarray,
                       k: FixedCoefficients, lk: LaserFixed, out: np.ndarray) -> None:
    """:func:`firmware_model.controller.fw_step_many` for the laser firmware (every reading
    valid)."""
    for i in range(acc.shape[0]):
        out[i] = fw_step_laser(state, ls, acc[i], pot[i], laser[i], fresh[i], True, k, lk)


def _tables() -> tuple[Any, LaserFixed]:
    from firmware_model.calibration import build_calibration, design_info
    from firmware_model.design import design
    from firmware_model.discretise import ActuatorSpec, Discretisation, realise
    from firmware_model.laser_fixed import laser_fixed
    from firmware_model.laser_float import realise_laser
    from firmware_model.tuning import LaserTuning
    from plant_sim.laser import LaserSpec
    from plant_sim.sensors import SensorSuite

    d, tuning = design(), LaserTuning()
    dc = realise(d, sensors=SensorSuite(), actuator=ActuatorSpec(),
                 ref_raise_m=tuning.ref_raise_m)
    cal = build_calibration(dc, sensors=SensorSuite(), actuator=ActuatorSpec(),
                            design_info=design_info(d, method=Discretisation.ZOH))
    lc = realise_laser(d, phi=dc.phi, laser=LaserSpec(), ts=dc.ts, tuning=tuning)
    return cal, laser_fixed(lc, cal)


def bench_laser_step(*, n: int, repeats: int) -> dict[str, float]:
    """Per-sample cost of the laser and two-sensor steps [us] and their ratio."""
    cal, lk = _tables()
    acc = (2000 + np.arange(n) % 7).astype(np.int64)
    pot = (3748 - np.arange(n) % 5).astype(np.int64)
    laser = (lk.c0 >> 12) + (np.arange(n) % 9).astype(np.int64)
    fresh = np.arange(n) % 10 == 0
    out = np.empty(n, np.int64)
    state, k = fw_init(cal)
    state.ticks[0] = k.warmup + 1  # the RUN path
    ls = laser_fw_init()
    fw_step_many(state, acc[:10], pot[:10], k, out[:10])  # compile / load
    fw_step_many_laser(state, ls, acc[:10], pot[:10], laser[:10], fresh[:10], k, lk, out[:10])
    plain = median_wall(lambda: fw_step_many(state, acc, pot, k, out), repeats)
    with_laser = median_wall(lambda: fw_step_many_laser(state, ls, acc, pot, laser, fresh, k,
                                                         lk, out), repeats)
    return {"plain_us": plain / n * 1e6, "laser_us": with_laser / n * 1e6,
            "ratio": with_laser / plain, "samples": float(n)}


def bench_laser_offline(*, scenario: str, repeats: int) -> dict[str, float]:
    """Wall time of the laser firmware's closed loop over the two-sensor one's."""
    from dataclasses import replace

    from firmware_model.tuning import SensorSet
    from hil.loop.simulation import ControllerKind, SimConfig, simulate
    from plant_sim.scenarios import parse_scenario

    plain = SimConfig(profile=parse_scenario(scenario), hold_s=0.0,
                      controller=ControllerKind.FIXED)
    laser = replace(plain, sensor_set=SensorSet.ACC_POT_LASER)
    simulate(plain)
    simulate(laser)  # compile / load both
    t_plain = median_wall(lambda: simulate(plain), repeats)
    t_laser = median_wall(lambda: simulate(laser), repeats)
    return {"plain_wall_s": t_plain, "laser_wall_s": t_laser, "ratio": t_laser / t_plain}


def bench_campaign_rate(*, samples: int) -> dict[str, float]:
    """Laser-design campaign samples of the default ramp per wall second, one process."""
    from hil.campaign.runner import run_campaign
    from hil.campaign.spec import DEFAULT_LASER_VARY, DEFAULT_VARY, CampaignSpec

    spec = CampaignSpec(vary=dict(DEFAULT_VARY), sensors="acc,pot,laser",
                        laser_vary=dict(DEFAULT_LASER_VARY))
    with tempfile.TemporaryDirectory() as tmp:
        run_campaign(spec, samples=1, out=Path(tmp) / "warm", workers=1)
        t0 = time.perf_counter()
        run_campaign(spec, samples=samples, out=Path(tmp) / "c", workers=1)
        wall = time.perf_counter() - t0
    return {"samples": float(samples), "wall_s": wall, "per_s": samples / wall}


def laser_rows(step: dict[str, Any], offline: dict[str, Any], rate: dict[str, Any],
               scenario: str) -> list[str]:
    """The BENCHMARKS.md rows."""
    return [
        f"| laser_step_vs_plain | {step['ratio']:.2f} | <= 1.5 | compiled loop, "
        f"{int(step['samples'])} samples in RUN, a reading every 10: the laser firmware's "
        f"step {step['laser_us']:.3f} us against the two-sensor step {step['plain_us']:.3f} us |",
        f"| laser_offline_vs_plain | {offline['ratio']:.2f} | <= 1.3 | `{scenario}` closed "
        f"loop, whole `simulate()`: the laser firmware {offline['laser_wall_s']:.3f} s "
        f"against the two-sensor firmware {offline['plain_wall_s']:.3f} s |",
        f"| campaign_samples_per_s_per_core | {rate['per_s']:.2f} | - | laser design, "
        f"`make hil`'s ramp, {int(rate['samples'])} samples in one process in "
        f"{rate['wall_s']:.1f} s |",
    ]

"""The half-car's open-loop run of a scenario: the quarter car's :func:`simulate` for it.

A run is described by the same :class:`~hil.loop.simulation.SimConfig` as the quarter
car's (scenario, duration, hold, run-up, environment, step) and a
:class:`~plant_sim.half_params.HalfCarParams`; it starts, as the quarter car's, from the
open-loop equilibrium at the starting airspeed (or, above the equilibrium's loss, at the
highest speed that has one, reported), holds it, then follows the trace. Open loop only:
the half-car's controller is the issue's later part, and a closed-loop config is refused.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hil.errors import SimulationError
from hil.half.metrics import HalfMetrics, half_metrics
from hil.loop.simulation import SimConfig, speed_samples
from plant_sim.half_equilibrium import equilibrium_branch
from plant_sim.half_inputs import half_inputs
from plant_sim.half_params import HalfCarParams
from plant_sim.half_run import N_LOG, run_open_loop


@dataclass(frozen=True)
class HalfResult:
    """A half-car run: its log (:class:`plant_sim.half_run.Log` columns) and metrics."""

    config: SimConfig
    car: HalfCarParams
    t_s: np.ndarray
    log: np.ndarray
    plank_impacts: int
    start_speed_used_mps: float
    metrics: HalfMetrics


def simulate_half(config: SimConfig, car: HalfCarParams | None = None, *,
                  window_s: float | None = None) -> HalfResult:
    """Run ``config`` open loop on the half-car ``car`` (default: :class:`HalfCarParams`).

    Parameters
    ----------
    config : SimConfig
        The run (``closed_loop`` must be False).
    car : HalfCarParams, optional
        The car.
    window_s : float, optional
        Metrics over the run's last ``window_s`` seconds; by default over the trace after
        the pre-roll.

    Raises
    ------
    SimulationError
        A closed-loop config.
    """
    if config.closed_loop:
        raise SimulationError("the half-car runs open loop only (its controller is still to "
                              "come), got a closed-loop run")
    car = car or HalfCarParams()
    env = config.environment
    car = car.with_air_density(env.atmosphere.density(car.floor.rho))
    inputs = half_inputs(env, speed_samples(config), dt_s=0.5 * config.dt_s,
                         trace_start_s=config.pre_roll_s, wheelbase_m=car.wheelbase_m)
    x0, v_used = equilibrium_branch(float(inputs.airspeed_mps[0]), car)
    n = config.n_steps
    log = np.empty((n, N_LOG))
    impacts = run_open_loop(x0, inputs.airspeed_mps, inputs.road_front_m, inputs.road_rear_m,
                            config.dt_s, car.constants(), log)
    t = np.arange(n) * config.dt_s
    start = config.pre_roll_s if window_s is None else t[-1] - window_s
    window = t >= start - 1e-12
    metrics = half_metrics(t, log, window=window, g=car.g, z_stall_m=car.floor.z_stall_m)
    return HalfResult(config=config, car=car, t_s=t, log=log, plank_impacts=int(impacts),
                      start_speed_used_mps=v_used, metrics=metrics)

"""The half-car's open-loop run of a scenario: the quarter car's :func:`simulate` for it.

A run is described by the same :class:`~hil.loop.simulation.SimConfig` as the quarter
car's (scenario, duration, hold, run-up, environment, step) and a
:class:`~plant_sim.half_params.HalfCarParams`; it starts, as the quarter car's, from the
open-loop equilibrium at the starting airspeed (or, above the equilibrium's loss, at the
highest speed that has one, reported), holds it, then follows the trace. In closed loop
(``controller`` ``FLOAT`` only: the half-car's fixed-point firmware is still to come) the
float MIMO design runs in the loop (:mod:`hil.half.closed_loop`), designed on the car at sea
level (the firmware's design) and started bumpless where it would hold the car at the
starting airspeed; it reads the config's sensors (the quarter car's, one accelerometer and
one potentiometer per axle: noise, counts, the seed), as the quarter car's loop does, and
with the laser sensor set (the shipped default, as the quarter car's) a ride-height laser at
each axle (:mod:`hil.half.lasers`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from hil.errors import SimulationError
from hil.half.metrics import HalfMetrics, half_metrics
from hil.loop.simulation import ControllerKind, SimConfig, speed_samples
from plant_sim.half_equilibrium import equilibrium_branch
from plant_sim.half_inputs import HalfInputs, half_inputs
from plant_sim.half_params import HalfCarParams
from plant_sim.half_run import N_LOG, run_open_loop

if TYPE_CHECKING:
    from firmware_model.half_design import HalfControllerDesign
    from plant_sim.laser import LaserSpec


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
    ctl: np.ndarray | None = None  # closed loop: hil.half.closed_loop.CtlLog columns


def simulate_half(config: SimConfig, car: HalfCarParams | None = None, *,
                  window_s: float | None = None,
                  design: HalfControllerDesign | None = None,
                  lasers: tuple[LaserSpec, LaserSpec] | None = None) -> HalfResult:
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
    design : HalfControllerDesign, optional
        Closed loop: the design to run (default: designed here from ``car`` and the
        config's design inputs).
    lasers : tuple of LaserSpec, optional
        Closed loop with the laser sensor set: the front and the rear laser (default: the
        config's :attr:`~hil.loop.sim_config.SimConfig.laser` at both axles).

    Raises
    ------
    SimulationError
        A closed-loop config with another controller than ``FLOAT``.
    """
    if config.closed_loop and config.controller is not ControllerKind.FLOAT:
        raise SimulationError(f"the half-car's closed loop runs its float design only (its "
                              f"fixed-point firmware is still to come), got controller "
                              f"{config.controller.value}")
    nominal = car or HalfCarParams()
    env = config.environment
    car = nominal.with_air_density(env.atmosphere.density(nominal.floor.rho))
    ground = speed_samples(config)
    inputs = half_inputs(env, ground, dt_s=0.5 * config.dt_s,
                         trace_start_s=config.pre_roll_s, wheelbase_m=car.wheelbase_m)
    n = config.n_steps
    ctl = None
    if config.closed_loop:
        log, ctl, impacts = _closed(config, design or _design(config, nominal), car, inputs,
                                    ground, lasers or (config.laser, config.laser))
        v_used = float(inputs.airspeed_mps[0])
    else:
        x0, v_used = equilibrium_branch(float(inputs.airspeed_mps[0]), car)
        log = np.empty((n, N_LOG))
        impacts = run_open_loop(x0, inputs.airspeed_mps, inputs.road_front_m,
                                inputs.road_rear_m, config.dt_s, car.constants(), log)
    t = np.arange(n) * config.dt_s
    start = config.pre_roll_s if window_s is None else t[-1] - window_s
    window = t >= start - 1e-12
    metrics = half_metrics(t, log, window=window, g=car.g, z_stall_m=car.floor.z_stall_m)
    return HalfResult(config=config, car=car, t_s=t, log=log, plank_impacts=int(impacts),
                      start_speed_used_mps=v_used, metrics=metrics, ctl=ctl)


def _design(config: SimConfig, nominal: HalfCarParams) -> HalfControllerDesign:
    """The float design of ``nominal`` with the config's design inputs."""
    from firmware_model.half_design import HalfDesignInputs, design_half

    d = config.design_inputs
    return design_half(HalfDesignInputs(params=nominal, v_star_mps=d.v_star_mps, lqi=d.lqi,
                                        observer=d.observer))


def _closed(config: SimConfig, design: HalfControllerDesign, car: HalfCarParams,
            inputs: HalfInputs, ground_half_mps: np.ndarray,
            lasers: tuple[LaserSpec, LaserSpec]) -> tuple[np.ndarray, np.ndarray, int]:
    """The closed-loop run: ``design`` on ``car`` (module docstring), with ``lasers`` at
    the front and rear axle (the config's laser tuning) when its sensor set has the
    laser."""
    from firmware_model.half_loop import half_realise
    from firmware_model.tuning import SensorSet
    from hil.half.closed_loop import run_half_closed_loop
    from hil.half.lasers import LaserSetup

    setup = None
    if config.sensor_set is SensorSet.ACC_POT_LASER:
        setup = LaserSetup(specs=lasers, ground_half_mps=ground_half_mps,
                           tuning=config.laser_tuning, trace_start_s=config.pre_roll_s)
    run = run_half_closed_loop(design, half_realise(design, ts=config.dt_s),
                               airspeed_half=inputs.airspeed_mps,
                               road_front_half=inputs.road_front_m,
                               road_rear_half=inputs.road_rear_m, car=car,
                               sensors=config.sensors, seed=config.seed, lasers=setup)
    return run.log, run.ctl, run.plank_impacts

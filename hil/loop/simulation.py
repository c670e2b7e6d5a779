"""In-process closed- or open-loop simulation of a scenario: the reference co-simulation.

:func:`simulate` prepares everything outside the compiled loop (design, discretisation,
speed samples, seeded noise, initial equilibrium) and runs
:func:`hil.loop.cosim_kernel.run_loop`. Runs start from the open-loop equilibrium at the
scenario's starting speed and hold that speed for ``hold_s`` (3 s, as in the study) before
the trace begins; the metrics cover the trace after this pre-roll.

Run-up. Above about 288 km/h no open-loop equilibrium exists (that is the porpoising
onset), so a trace starting faster cannot start "from the open-loop equilibrium at the
starting speed". The shipped laps start at the timing line at 287-328 km/h, while the
study's own lap traces started at 170-200 km/h (its initial heights in appendix 5.1). A
trace that starts above ``run_up_from_kmh`` (200 km/h) is therefore preceded by a run-up:
the run starts at the open-loop equilibrium at 200 km/h and accelerates to the starting
speed at ``run_up_accel_mps2`` on average (half-cosine profile, no step in acceleration at
its ends), then the hold follows. Closed and open loop see the same speed trace. The
controller is reset at ``t = 0``: its observer warms up (1 s, actuator passive), then it
takes over bumplessly. Switching on at higher speed is a transient the study never runs:
from the 250 km/h equilibrium the floor dips within 2 mm of ``z_stall`` while the controller
pulls it down to the reference, and a stalled floor does not recover (README).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from firmware_model.calibration import Calibration, build_calibration, design_info
from firmware_model.controller import Diag, fw_idle, fw_init
from firmware_model.design import ControllerDesign, design
from firmware_model.discretise import (
    idle_controller,
    realise,
)
from firmware_model.float_controller import float_init
from firmware_model.laser_fixed import laser_fixed
from firmware_model.laser_float import LaserController, no_laser, realise_laser
from firmware_model.schedule_cal import ScheduledCalibration
from firmware_model.tuning import SensorSet
from hil.errors import SimulationError
from hil.loop.cosim_kernel import FIXED, FLOAT, N_LOG, run_loop
from hil.loop.laser_firmware import shipped_for
from hil.loop.laser_loop import LaserLoop, laser_loop, no_laser_loop
from hil.loop.metrics import SimMetrics, compute_metrics
from hil.loop.sim_config import (  # noqa: F401  (their old home)
    MAX_SIM_SECONDS,
    ControllerKind,
    SimConfig,
    StartUp,
)
from hil.loop.speed_feed import (
    SPEED_PERIOD_S,
    SpeedSchedule,
    held_speed_counts,
    no_schedule,
    speed_schedule,
)
from hil.tasks.plant_step import plant_init
from plant_sim.dynamics import starting_equilibrium
from plant_sim.params import PlantConstants
from plant_sim.scenarios import sample_with_hold
from plant_sim.sensors import SensorConstants


def speed_samples(config: SimConfig) -> np.ndarray:
    """Ground speed at every half step of the run: run-up, hold, then the trace [m/s]."""
    v_half = sample_with_hold(config.profile, hold_s=config.pre_roll_s, dt_s=config.dt_s,
                              n_steps=config.n_steps)
    run_up = config.run_up_s
    if run_up > 0:
        t = np.arange(v_half.size) * (0.5 * config.dt_s)
        ramp = t < run_up
        v0, v1 = config.run_up_from_kmh / 3.6, config.profile.start_speed_mps
        v_half[ramp] = v0 + (v1 - v0) * 0.5 * (1.0 - np.cos(math.pi * t[ramp] / run_up))
    return v_half


@dataclass(frozen=True)
class SimResult:
    """Traces (one row per sample ``t_k``) and metrics of a run."""

    config: SimConfig
    t_s: np.ndarray
    floor_height_m: np.ndarray
    sprung_accel_mps2: np.ndarray
    force_n: np.ndarray
    floor_cl: np.ndarray
    stalled: np.ndarray
    speed_mps: np.ndarray
    tyre_force_n: np.ndarray
    acc_counts: np.ndarray
    pot_counts: np.ndarray
    commands: np.ndarray  # controller output per sample: counts (fixed) or N (float)
    ground_impacts: int
    start_speed_used_mps: float
    metrics: SimMetrics
    firmware_diagnostics: dict[str, int] | None = None
    """The firmware's diagnostic counters at the end of the run, by
    :class:`firmware_model.controller.Diag` name in lower case (firmware runs only)."""
    laser_log: np.ndarray | None = None
    """With the laser: ``(n, 2)`` the count and status it delivered at each sample
    (:data:`hil.loop.laser_loop.NOT_DELIVERED` between readings)."""


@dataclass(frozen=True)
class PlantStart:
    """The inputs of a run's plant that take the simulator's heavier modules to compute: the
    airspeed and road traces and the starting equilibrium (scipy's root finder; a telemetry
    lap's resampling). ``porpoise hil`` computes them on the host before the VM boots and
    hands them to the plant as a file (:mod:`hil.config.plant_inputs`)."""

    v_half: np.ndarray  # airspeed at every half step [m/s]
    r_half: np.ndarray  # road height under the tyre at every half step [m]
    x0: np.ndarray
    v_used_mps: float


@dataclass(frozen=True)
class PlantRun:
    """Everything the plant side of a run needs, prepared outside the loop."""

    v_half: np.ndarray  # airspeed at every half step [m/s]
    r_half: np.ndarray  # road height under the tyre at every half step [m]
    noise: np.ndarray
    x0: np.ndarray
    v_used_mps: float
    plant: PlantConstants
    sensors: SensorConstants


def plant_start(config: SimConfig) -> PlantStart:
    """The airspeed and road traces of a run (its speed trace through its environment) and
    the initial equilibrium."""
    env = config.environment
    inputs = env.inputs(speed_samples(config), dt_s=0.5 * config.dt_s,
                        trace_start_s=config.pre_roll_s)
    x0, v_used = starting_equilibrium(float(inputs.airspeed_mps[0]),
                                      env.plant_params(config.plant))
    return PlantStart(v_half=inputs.airspeed_mps, r_half=inputs.road_m, x0=x0,
                      v_used_mps=v_used)


def prepare_plant(config: SimConfig, start: PlantStart | None = None) -> PlantRun:
    """The plant's inputs (airspeed, road height), seeded noise, initial equilibrium and
    constants of a run (the air density of its environment); ``start``: its
    :func:`plant_start`, if computed already (by the host, for the VM's plant)."""
    start = start or plant_start(config)
    params = config.environment.plant_params(config.plant)
    return PlantRun(v_half=start.v_half, r_half=start.r_half,
                    noise=config.sensors.standard_normals(config.n_steps, seed=config.seed),
                    x0=start.x0, v_used_mps=start.v_used_mps, plant=params.constants(),
                    sensors=config.sensors.constants(dt_s=config.dt_s))


def result_from_log(config: SimConfig, *, log: np.ndarray, counts: np.ndarray,
                    commands: np.ndarray, impacts: int, v_used_mps: float) -> SimResult:
    """Traces and metrics of a run from its log arrays (in-process or HIL)."""
    n = log.shape[0]
    t = np.arange(n) * config.dt_s
    stalled = log[:, 4] > 0.5
    metrics = compute_metrics(
        t_s=t, floor_height_m=log[:, 0], sprung_accel_mps2=log[:, 1], force_n=log[:, 2],
        floor_cl=log[:, 3], stalled=stalled, tyre_force_n=log[:, 6],
        hold_s=config.pre_roll_s, z_stall_m=config.plant.aero.z_stall_m,
        cl_max=config.plant.aero.cl_max, g=config.plant.car.g,
        ground_impacts=impacts,
    )
    return SimResult(
        config=config, t_s=t, floor_height_m=log[:, 0], sprung_accel_mps2=log[:, 1],
        force_n=log[:, 2], floor_cl=log[:, 3], stalled=stalled, speed_mps=log[:, 5],
        tyre_force_n=log[:, 6], acc_counts=counts[:, 0], pot_counts=counts[:, 1],
        commands=commands, ground_impacts=impacts, start_speed_used_mps=v_used_mps,
        metrics=metrics,
    )


def scheduled_firmware(config: SimConfig, schedule: ScheduledCalibration | None = None
                       ) -> tuple[ScheduledCalibration | None, SpeedSchedule]:
    """The schedule of a scheduled run (``schedule``, or designed and quantised from the
    config's grid, tunings and sensors) and its inputs to the loop (for the float
    controller, the float realisations designed from the config too); ``(None, unused)``
    for an unscheduled run."""
    if not config.schedule_kmh:
        return None, no_schedule()
    floats = None
    if schedule is None or not config.controller.is_firmware:
        from firmware_model.schedule import design_schedule
        from firmware_model.schedule_cal import build_schedule_calibration

        floats = design_schedule(
            config.schedule_kmh, eps1_scales=config.schedule_eps1_scale,
            inputs=config.design_inputs, sensors=config.sensors,
            actuator=config.actuator, ts=config.dt_s, method=config.discretisation,
            delay=config.delay_samples, ref_raise_m=config.ref_raise_m,
            warmup_s=config.warmup_s)
        schedule = schedule or build_schedule_calibration(
            floats, actuator=config.actuator, method=config.discretisation)
    return schedule, speed_schedule(schedule, held_speed(config), floats=floats)


def speed_period_samples(config: SimConfig) -> int:
    """Samples between two speeds the ECU receives (:data:`SPEED_PERIOD_S`)."""
    return round(SPEED_PERIOD_S / config.dt_s)


def held_speed(config: SimConfig) -> np.ndarray:
    """The speed count a scheduled ECU holds at each sample (the VehicleSpeed frames of a
    HIL run carry it every :func:`speed_period_samples`)."""
    ground = speed_samples(config)[0:2 * config.n_steps:2]
    return held_speed_counts(ground, period_samples=speed_period_samples(config))


def _laser(config: SimConfig, run: PlantRun, ctrl: LaserController) -> LaserLoop:
    """The laser of a run: the road under the wheel and the ground speed per sample."""
    n = config.n_steps
    return laser_loop(config.laser, n_samples=n, dt_s=config.dt_s, seed=config.seed,
                      road_m=run.r_half[0:2 * n:2], ground_mps=speed_samples(config)[0:2 * n:2],
                      ctrl=ctrl, trace_start_s=config.pre_roll_s)


def simulate(config: SimConfig, *, controller: ControllerDesign | None = None,
             calibration: Calibration | None = None,
             schedule: ScheduledCalibration | None = None) -> SimResult:
    """Run one simulation.

    Parameters
    ----------
    config : SimConfig
        What to run.
    controller : ControllerDesign, optional
        A precomputed design (saves the Riccati solutions across many runs); by default it
        is computed from ``config.design_inputs``.
    calibration : Calibration, optional
        The firmware's calibration for ``ControllerKind.FIXED``; by default it is built
        from the design (it must belong to the same design, sensors and actuator).
    schedule : ScheduledCalibration, optional
        A scheduled run's tables (``config.schedule_kmh``); by default they are built from
        the config (:func:`scheduled_firmware`).
    """
    n = config.n_steps
    schedule, sched_in = scheduled_firmware(config, schedule)
    if schedule is not None:
        calibration = schedule.points[0]  # the formats and limits every point shares
    run = prepare_plant(config)
    state = float_init()
    laser = no_laser_loop()
    with_laser = config.sensor_set is SensorSet.ACC_POT_LASER
    if with_laser and calibration is not None:
        raise SimulationError("the laser firmware runs on the calibration it builds from "
                              "the laser design, got a calibration to run")
    firmware = (shipped_for(config) if with_laser and config.controller.is_firmware
                else None)
    if firmware is not None:  # the shipped laser firmware: nothing to design or realise
        coeffs, calibration = idle_controller(), firmware.calibration
        laser = _laser(config, run, no_laser())._replace(fixed=firmware.laser)
    elif config.controller.is_firmware and calibration is not None:
        coeffs = idle_controller()  # the firmware runs on its calibration alone
    else:
        ctrl_design = controller or design(config.design_inputs)
        study = config.startup is StartUp.STUDY
        raise_m = config.ref_raise_m + (config.laser_tuning.ref_raise_m if with_laser else 0.0)
        coeffs = realise(
            ctrl_design, sensors=config.sensors, actuator=config.actuator, ts=config.dt_s,
            method=config.discretisation, ref_raise_m=raise_m,
            delay=config.delay_samples, warmup_s=0.0 if study else config.warmup_s,
            bumpless=not study,
        )
        if with_laser:
            laser = _laser(config, run, realise_laser(
                ctrl_design, phi=coeffs.phi, laser=config.laser, ts=config.dt_s,
                tuning=config.laser_tuning, ref_raise_m=config.ref_raise_m))
        if study:
            state.xhat[:] = run.x0 - ctrl_design.op.x_star
        if config.controller.is_firmware:  # built here (a laser firmware not the file's too)
            calibration = build_calibration(
                coeffs, sensors=config.sensors, actuator=config.actuator,
                design_info=design_info(ctrl_design, method=config.discretisation))
            if with_laser:
                laser = laser._replace(fixed=laser_fixed(laser.ctrl, calibration))
    if calibration is not None:
        if config.controller.is_firmware and calibration.delay != config.delay_samples:
            raise SimulationError(
                f"the calibration was made for an actuation delay of {calibration.delay} "
                f"sample(s), the run asks for {config.delay_samples}")
        fw, fk = fw_init(calibration)
    else:  # the compiled loop takes firmware tables even when the float controller runs
        fw, fk = fw_idle()
    kind = FIXED if config.controller.is_firmware else FLOAT
    log = np.empty((n, N_LOG))
    counts = np.empty((n, 2), dtype=np.int64)
    commands = np.empty(n)
    ps = plant_init(run.x0, v0=float(run.v_half[0]), c=run.plant)
    if config.controller is ControllerKind.C and config.closed_loop and calibration is not None:
        from hil.loop.c_loop import run_c  # builds the C firmware on first use

        c_state = run_c(ps, run.v_half, run.r_half, run.noise, config.dt_s, run.plant,
                        run.sensors, calibration, config.actuator.lsb_n, log, counts,
                        commands, schedule=schedule, speed=sched_in.table_speed,
                        laser=laser).state()
        fw.diag[:] = c_state[-len(Diag):]
    else:
        run_loop(
            ps, run.v_half, run.r_half, run.noise, config.dt_s, config.closed_loop, run.plant,
            run.sensors, coeffs, state, kind, fk, fw, config.actuator.lsb_n, log, counts,
            commands, sched_in, laser,
        )
    result = result_from_log(config, log=log, counts=counts, commands=commands,
                             impacts=int(ps.impacts[0]), v_used_mps=run.v_used_mps)
    if laser.on:
        result = dataclasses.replace(result, laser_log=laser.log)
    if not config.controller.is_firmware:
        return result
    return dataclasses.replace(result, firmware_diagnostics={
        d.name.lower(): int(fw.diag[d]) for d in Diag})

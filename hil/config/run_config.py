"""What a run's command-line options make: its design inputs, its :class:`SimConfig`, the
firmware calibration it runs.

Shared by the commands and the run modules that take a parsed namespace
(:mod:`hil.run.cosim_run`, :mod:`hil.run.plant_process`, :mod:`hil.run.ecu_process`,
:mod:`hil.faults.report`). The options themselves are declared in :mod:`hil.cli.options`.
The simulator and the scenarios (numba, scipy.signal) are imported by :func:`sim_config`
only: the ECU process imports this module and must start fast.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING, Any

from firmware_model.design import DesignInputs, LqiTuning, ObserverTuning
from hil.config.sensor_choice import sensors_of
from hil.errors import HilError, SimulationError

if TYPE_CHECKING:
    from firmware_model.calibration import Calibration
    from firmware_model.schedule_cal import ScheduledCalibration
    from hil.loop.simulation import SimConfig
    from plant_sim.environment import Environment


class FirmwareOptionError(HilError):
    """``--calibration`` and ``--schedule`` together: a schedule holds its own tables."""


def calibration_from(args: argparse.Namespace) -> Calibration:
    """The ``--calibration FILE`` given, or the shipped one; with ``--schedule``, the
    schedule's first point (the formats and limits every point shares)."""
    return firmware_from(args)[0]


def firmware_from(args: argparse.Namespace
                  ) -> tuple[Calibration, ScheduledCalibration | None]:
    """What the ECU runs, each file read once: the calibration (:func:`calibration_from`)
    and the schedule (:func:`schedule_from`, ``None`` when unscheduled)."""
    from firmware_model.calibration import load_calibration, shipped_calibration  # numba's
    # import with it: here, so that `porpoise hil` checks its options and starts its logger
    # first (inside the VM the runner's imports are the start phase's)

    schedule = schedule_from(args)
    if schedule is not None:
        return schedule.points[0], schedule
    cal = load_calibration(Path(args.calibration)) if args.calibration else shipped_calibration()
    return cal, None


def schedule_from(args: argparse.Namespace) -> ScheduledCalibration | None:
    """The ``--schedule [FILE]`` given (the shipped one without a file), else ``None``.

    Raises
    ------
    FirmwareOptionError
        ``--calibration`` was given too.
    CalibrationError
        The file is not a valid schedule artefact (its reason).
    """
    value = getattr(args, "schedule", None)
    if value is None:
        return None
    if getattr(args, "calibration", None):
        raise FirmwareOptionError(
            f"expected --calibration or --schedule, got both ({args.calibration}, {value}): a "
            "schedule holds its own tables")
    from firmware_model.schedule_artefact import load_schedule, shipped_schedule
    from hil.cli.options import SHIPPED_SCHEDULE

    return shipped_schedule() if value == SHIPPED_SCHEDULE else load_schedule(Path(value))


def design_inputs(args: argparse.Namespace) -> DesignInputs:
    """The :class:`DesignInputs` given by the tuning options."""
    return DesignInputs(
        v_star_mps=args.v_star,
        lqi=LqiTuning(eps1_max_m=args.eps1_max, eps3_max_g=args.eps3_max,
                      eps4_max_g=args.eps4_max, u_max_n=args.u_max, alpha=args.alpha),
        observer=ObserverTuning(sigma_acc_g=args.sigma_acc, sigma_pot_m=args.sigma_pot,
                                w_max_mps=args.w_max, alpha_d=args.alpha_d),
    )


def hil_config(args: argparse.Namespace) -> SimConfig:
    """The plant's side of a HIL run: the closed loop with the fixed-point firmware (on the
    ``--schedule``'s grid when given: the plant then sends VehicleSpeed).

    The firmware runs on its calibration alone, so a namespace without the tuning options
    (``porpoise hil`` takes none) gets the study's design inputs, which it does not use.
    """
    from dataclasses import replace

    from hil.loop.simulation import ControllerKind

    design = design_inputs(args) if hasattr(args, "v_star") else DesignInputs()
    schedule = schedule_from(args)
    return replace(sim_config(args, closed_loop=True, design=design,
                              schedule_kmh=schedule.speeds_kmh if schedule else ()),
                   controller=ControllerKind.FIXED)


def environment(args: argparse.Namespace) -> Environment:
    """The :class:`~plant_sim.environment.Environment` of ``--wind``, ``--gust``,
    ``--altitude``, ``--temperature`` and ``--kerb``.

    Raises
    ------
    ParameterError
        A value out of its range.
    """
    from plant_sim.atmosphere import Atmosphere
    from plant_sim.environment import Environment
    from plant_sim.kerbs import parse_kerb
    from plant_sim.wind import Wind, parse_gust

    return Environment(
        wind=Wind(headwind_mps=args.wind, gust=parse_gust(args.gust) if args.gust else None),
        atmosphere=Atmosphere(altitude_m=args.altitude, temperature_c=args.temperature),
        kerbs=tuple(parse_kerb(k) for k in args.kerb or ()),
    )


def sim_config(args: argparse.Namespace, *, closed_loop: bool,
               design: DesignInputs | None = None,
               schedule_kmh: tuple[float, ...] = ()) -> SimConfig:
    """A :class:`~hil.loop.simulation.SimConfig` from the run and tuning options.

    A ``--hold`` of ``None`` takes :class:`SimConfig`'s own (the study's 3 s); ``design``
    replaces the tuning options' design inputs.

    Raises
    ------
    SimulationError
        ``--duration`` is not a positive number of seconds.
    """
    from hil.loop.simulation import ControllerKind, SimConfig, StartUp
    from plant_sim.scenarios import parse_scenario
    from plant_sim.sensors import AccelerometerSpec, SensorSuite

    if args.duration is not None and not args.duration > 0:
        raise SimulationError(f"--duration must be > 0 s, got {args.duration}")
    sensors = SensorSuite(
        accelerometer=AccelerometerSpec(bandwidth_hz=args.accel_bandwidth),
        noise_scale=args.noise_scale,
    )
    optional: dict[str, Any] = {} if args.hold is None else {"hold_s": args.hold}
    return SimConfig(environment=environment(args),
        profile=parse_scenario(args.scenario, accel_scale=args.accel_scale),
        closed_loop=closed_loop, duration_s=args.duration, seed=args.seed,
        delay_samples=args.delay, ref_raise_m=args.ref_raise, sensors=sensors,
        design_inputs=design or design_inputs(args), controller=ControllerKind(args.controller),
        startup=StartUp(args.startup), schedule_kmh=schedule_kmh,
        sensor_set=sensors_of(args), **optional,
    )

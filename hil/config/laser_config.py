"""The laser firmware a command's options ask for (``--sensors acc,pot,laser``).

A command left without ``--sensors`` runs the laser design, the shipped one, unless an
option of the study's firmware alone says otherwise (:mod:`hil.config.sensor_choice`).

The laser firmware builds its calibration from the laser design
(:func:`hil.loop.laser_firmware.laser_firmware`), so ``--calibration`` and ``--schedule``
are refused beside it, and a realtime run on the compiled loops
(:func:`check_laser_frame_path`). The C ECU's executable (``--impl c``, ``--ecu-impl c``)
runs the
laser firmware it was built with (``porpoise_ecu_node --laser``,
:mod:`hil.run.c_ecu_process`); the in-process C receive path of ``porpoise replay
--firmware c`` has no laser binding and is refused with it. A command with the run
options (the plant, ``porpoise cosim``) builds it from its run's
:class:`~hil.loop.simulation.SimConfig`; a command without them (``porpoise ecu``,
``porpoise replay``) from the defaults
(:func:`default_laser_config`: the study's design inputs and sensors, the default laser and
laser tuning, no further raise), which is what ``porpoise hil`` runs unless told otherwise:
a plant built otherwise finds another hash in the ECU's CalibrationId and stops.
"""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

from firmware_model.tuning import SensorSet
from hil.config.run_config import FirmwareOptionError
from hil.config.sensor_choice import (
    C_IMPLS,
    IN_PROCESS_C,
    PYTHON_CAN,
    realtime_on_compiled_loops,
    sensors_of,
)

if TYPE_CHECKING:
    from hil.loop.laser_firmware import LaserFirmware
    from hil.loop.sim_config import SimConfig

def wants_laser(args: argparse.Namespace) -> bool:
    """Whether ``args`` ask for the laser firmware (``--sensors acc,pot,laser``)."""
    return sensors_of(args) is SensorSet.ACC_POT_LASER


def check_laser_options(args: argparse.Namespace) -> None:
    """Refuse what cannot go with ``--sensors acc,pot,laser``.

    Raises
    ------
    FirmwareOptionError
        ``--calibration``, ``--schedule`` or the in-process C ECU beside the laser.
    """
    if not wants_laser(args):
        return
    for option in ("calibration", "schedule"):
        if getattr(args, option, None):
            raise FirmwareOptionError(
                f"expected --sensors acc,pot,laser without --{option}: the laser firmware "
                f"builds its own calibration from the laser design, got --{option} "
                f"{getattr(args, option)}")
    for option in IN_PROCESS_C:
        if getattr(args, option, None) in C_IMPLS:
            flag = "--" + option.replace("_", "-")
            raise FirmwareOptionError(
                f"expected the firmware model with --sensors acc,pot,laser (the in-process C "
                f"receive path has no laser binding; the C ECU executable has the laser: "
                f"porpoise ecu --impl c), got {flag} {getattr(args, option)}")


def check_laser_frame_path(args: argparse.Namespace) -> None:
    """Refuse ``--sensors acc,pot,laser`` with ``--mode realtime`` on the compiled wire loops
    (``--frame-path auto`` on a raw interface, :data:`RAW_INTERFACES`): the compiled realtime
    loop (:mod:`hil.tasks.plant_realtime`) sends no LaserHeight. The lockstep loops carry it
    (:mod:`hil.tasks.plant_wire`, :mod:`hil.tasks.ecu_laser_wire`); a command without
    ``--mode`` (``porpoise ecu``) serves either.

    Raises
    ------
    FirmwareOptionError
        A realtime laser run on another frame path than python-can's.
    """
    if wants_laser(args) and realtime_on_compiled_loops(args):
        path = getattr(args, "frame_path", PYTHON_CAN)
        raise FirmwareOptionError(
            f"expected --frame-path {PYTHON_CAN} with --sensors acc,pot,laser --mode "
            f"{args.mode} (the compiled realtime loop does not send LaserHeight), got "
            f"--frame-path {path}")


def default_laser_config() -> SimConfig:
    """The laser run whose firmware a command without run options builds (module
    docstring); its scenario does not enter the firmware."""
    from hil.config.defaults import DEFAULT_SCENARIO
    from hil.loop.sim_config import ControllerKind, SimConfig
    from plant_sim.scenarios import parse_scenario

    return SimConfig(profile=parse_scenario(DEFAULT_SCENARIO), controller=ControllerKind.FIXED,
                     sensor_set=SensorSet.ACC_POT_LASER)


def laser_firmware_from(args: argparse.Namespace,
                        config: SimConfig | None = None) -> LaserFirmware | None:
    """The laser firmware ``args`` ask for (of ``config``), or ``None`` without ``--sensors
    acc,pot,laser``. Without ``config``: the shipped file, the firmware of
    :func:`default_laser_config` (tests/test_laser_artefact.py checks the file's recipe is
    that config's), read without building a run: a node that takes no run options (the ECU)
    imports neither the simulator nor scipy (hil/not_imported.py).

    Raises
    ------
    FirmwareOptionError
        See :func:`check_laser_options`.
    """
    if not wants_laser(args):
        return None
    check_laser_options(args)
    from hil.loop.laser_firmware import laser_firmware, shipped_laser

    return shipped_laser()[1] if config is None else laser_firmware(config)

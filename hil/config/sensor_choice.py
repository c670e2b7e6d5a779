"""Which sensors, and so which firmware, a command runs when ``--sensors`` is left out.

The laser design is the shipped one: a command left without ``--sensors`` runs it
(:func:`settle_sensors`), unless an option of the study's firmware alone says otherwise
(``--calibration``, ``--schedule``, ``check --method tustin`` or ``--plot``, the in-process C
receive path, a realtime run on the compiled wire loops): then the study's design, which is
always one option away (``--sensors acc,pot``). The half car (``--model half``) runs its
lasers whatever else is given (none of the study's firmware's options applies to it).
``porpoise replay`` and ``play`` take the sensors of their log (its LaserHeight frames).

Standard library and :mod:`firmware_model.tuning` only: read by every command line at start
(:func:`hil.cli.main`), before any node decides what it imports.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from firmware_model.tuning import SensorSet

PYTHON_CAN = "python-can"
"""python-can's frame path (:class:`hil.frames.port.FramePath`'s value): a realtime laser
run's."""
LOCKSTEP = "lockstep"
"""The ``--mode`` whose compiled loops carry LaserHeight."""
RAW_INTERFACES = ("socketcan", "fd")
"""The ``--interface`` values whose buses a node moves on the raw socket with
``--frame-path auto`` (:func:`hil.frames.port.open_port`; ``fd``: :mod:`hil.frames.fd_bus`)."""
C_IMPLS = ("c", "c-exe")
"""ECU implementations that are the C firmware (``--impl``, ``--ecu-impl``, ``--firmware``)."""
IN_PROCESS_C = ("firmware",)
"""The options whose C value is the in-process C receive path (:mod:`firmware_harness.ecu_node`,
through the SIL binding), which has no laser: refused with the laser."""


STUDY_ONLY = ("calibration", "schedule", "plot")
"""Options that only the study's two-sensor firmware takes: given, a command left without
``--sensors`` runs ``acc,pot``."""
FROM_LOG = "sensors_from_log"
"""The default a command whose ``--sensors`` follows its log sets (``replay``, ``play``)."""


def settle_sensors(args: argparse.Namespace) -> None:
    """Give ``--sensors`` its value where the command line left it out (module docstring):
    every reader of ``args.sensors`` then finds ``acc,pot`` or ``acc,pot,laser``.

    Raises
    ------
    hil.logs.log_file.ReplayInputError
        The log of ``replay`` or ``play`` cannot be read.
    """
    if getattr(args, "sensors", "") is None:
        args.sensors = default_sensors(args).value


def sensors_of(args: argparse.Namespace) -> SensorSet:
    """The sensor set ``args`` run, settling ``--sensors`` first (:func:`settle_sensors`: a
    command line parsed without :func:`hil.cli.main`, as a run's finish parses its own, left
    it out); the study's for a command without the option."""
    settle_sensors(args)
    return SensorSet(getattr(args, "sensors", SensorSet.ACC_POT.value))


def default_sensors(args: argparse.Namespace) -> SensorSet:
    """The sensor set of a command left without ``--sensors`` (module docstring)."""
    if getattr(args, FROM_LOG, False):
        return sensors_of_log(Path(args.log))
    if getattr(args, "model", "quarter") == "half":
        return SensorSet.ACC_POT_LASER  # no option of the study's firmware applies to it
    study = (any(getattr(args, o, None) for o in STUDY_ONLY)
             or getattr(args, "method", "zoh") != "zoh"
             or any(getattr(args, o, None) in C_IMPLS for o in IN_PROCESS_C)
             or realtime_on_compiled_loops(args))
    return SensorSet.ACC_POT if study else SensorSet.ACC_POT_LASER


def sensors_of_log(path: Path) -> SensorSet:
    """``acc,pot,laser`` when the log at ``path`` has a LaserHeight frame of this DBC."""
    from can_dbc import Frame, load_database
    from can_dbc.database import message
    from hil.logs.log_file import read_log_file

    laser_id = message(load_database(), Frame.LASER_HEIGHT).frame_id
    frames = read_log_file(path, allow_partial=True).frames
    if any(m.arbitration_id == laser_id and not m.is_extended_id for m in frames):
        return SensorSet.ACC_POT_LASER
    return SensorSet.ACC_POT


def realtime_on_compiled_loops(args: argparse.Namespace) -> bool:
    """A realtime run on the compiled wire loops, whose realtime plant sends no LaserHeight
    (:func:`hil.config.laser_config.check_laser_frame_path` refuses the laser there)."""
    path = getattr(args, "frame_path", PYTHON_CAN)
    raw = path != PYTHON_CAN and getattr(args, "interface", None) in RAW_INTERFACES
    return raw and getattr(args, "mode", LOCKSTEP) != LOCKSTEP

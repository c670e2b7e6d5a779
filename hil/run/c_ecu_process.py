"""``porpoise ecu --impl c``: the C firmware's own ECU executable on raw SocketCAN.

The executable is ``firmware/host/porpoise_ecu_node.c`` (built like the rest of the
project's C, :attr:`firmware.build.Artefact.ECU_NODE`), the whole protocol of the Python
ECU node in C with the C receive path; this module builds it (or takes it from the build
cache: the VM's runs find the one the host built before the boot), runs it in the
foreground and returns its report.

It runs the calibration it was compiled with, the shipped one, or with ``--schedule`` the
shipped schedule it was compiled with (``--schedule`` to the executable), or with
``--sensors acc,pot,laser`` the laser firmware it was compiled with (``--laser``:
``firmware_model/data/porpoise_laser_firmware.h``, :mod:`firmware.laser_header`): another
``--calibration`` or schedule file, or a laser firmware built here with another hash than
the compiled one, is refused here, before anything starts, rather than by the plant's
calibration check.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

from hil.errors import HilError
from hil.run.start_trace import Stage, StartTrace


class CEcuError(HilError):
    """The C ECU cannot run as asked, or it failed."""


def c_ecu_executable() -> Path:
    """The C ECU (built, or from the build cache)."""
    from firmware.build import Artefact, build

    return build(Artefact.ECU_NODE)


def _built_with(what: str, path: str, given: int, shipped: int) -> None:
    """Refuse ``path`` (a ``what`` of hash ``given``) unless it is the shipped one."""
    if given != shipped:
        raise CEcuError(f"--impl c runs the {what} it was built with (0x{shipped:08x}, the "
                        f"shipped one); {path} is 0x{given:08x}: use the model ECU "
                        f"(--impl model) for another {what}")


def check_calibration(calibration: str | None) -> None:
    """Refuse a calibration the C ECU was not built with.

    Raises
    ------
    CEcuError
        ``calibration`` names a file whose calibration is not the shipped one.
    """
    if calibration is None:
        return
    from firmware_model.calibration import load_calibration, shipped_calibration

    _built_with("calibration", calibration, load_calibration(Path(calibration)).hash32,
                shipped_calibration().hash32)


def check_schedule(schedule: str | None) -> None:
    """Refuse a schedule the C ECU was not built with.

    Raises
    ------
    CEcuError
        ``schedule`` names a file whose schedule is not the shipped one.
    """
    from hil.cli.options import SHIPPED_SCHEDULE

    if schedule is None or schedule == SHIPPED_SCHEDULE:
        return
    from firmware_model.schedule_artefact import load_schedule, shipped_schedule

    _built_with("schedule", schedule, load_schedule(Path(schedule)).hash32,
                shipped_schedule().hash32)


def check_laser(args: argparse.Namespace) -> bool:
    """Whether ``args`` ask for the laser (``--sensors acc,pot,laser``); if so, refuse a
    laser firmware the C ECU was not built with.

    Raises
    ------
    CEcuError
        The laser firmware ``args`` build here (:func:`hil.config.laser_config.laser_firmware_from`:
        the defaults) has another hash32 than the compiled-in one (the design changed since
        the header was generated, or this machine's linear algebra rounds otherwise).
    """
    from hil.config.laser_config import laser_firmware_from

    laser = laser_firmware_from(args)
    if laser is None:
        return False
    from firmware.laser_header import HEADER, shipped_laser_hash32

    shipped = shipped_laser_hash32()
    if laser.hash32 != shipped:
        raise CEcuError(f"--impl c runs the laser firmware it was built with ({HEADER}: "
                        f"0x{shipped:08x}); the laser firmware built here is "
                        f"0x{laser.hash32:08x}: regenerate the header (porpoise calibrate "
                        f"--sensors acc,pot,laser --header ...) or use --impl model")
    return True


def run_c_ecu(args: argparse.Namespace, *, trace: StartTrace) -> dict[str, Any]:
    """Serve as the C ECU on ``args.channel`` until STOP or ``--timeout`` seconds idle; the
    start-up's stages to the executable's start go to ``trace``.

    Raises
    ------
    CEcuError
        Not a SocketCAN bus, another calibration, schedule or laser firmware, or the
        executable failed.
    """
    trace.mark(Stage.IMPORTS)
    if args.interface != "socketcan":
        raise CEcuError(f"--impl c: expected --interface socketcan (the C ECU opens a raw "
                        f"AF_CAN socket), got {args.interface!r}")
    check_calibration(args.calibration)
    check_schedule(args.schedule)
    laser = check_laser(args)
    cmd = [str(c_ecu_executable()), args.channel, "--timeout", str(args.timeout)]
    trace.mark(Stage.COMPILED)  # the executable from the build cache
    trace.write()
    if args.schedule is not None:
        cmd.append("--schedule")
    if laser:
        cmd.append("--laser")
    if getattr(args, "busy_poll", False):
        cmd.append("--busy-poll")
    if args.ready_file:
        cmd += ["--ready-file", args.ready_file]
    done = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=sys.stderr, text=True,
                          check=False)
    if done.returncode != 0:
        raise CEcuError(f"the C ECU ({cmd[0]}) exited with {done.returncode}")
    try:
        report = dict(json.loads(done.stdout.strip().splitlines()[-1]))
    except (ValueError, IndexError) as exc:
        raise CEcuError(f"the C ECU printed no report: {done.stdout[-300:]!r}") from exc
    return {**report, "frame_path": "raw", "ecu_impl": "c"}

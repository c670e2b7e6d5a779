"""``porpoise calibrate``: the firmware calibration artefact from the design."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING, Any

from firmware_model.tuning import SCHEDULE_GRID_KMH
from hil.cli.options import add_schedule_grid, add_sensors
from hil.cli.output import add_json, emit, metrics_text
from hil.config.half_options import add_quarter_model

if TYPE_CHECKING:
    from hil.cli.options import Subparsers


def add_subparser(subparsers: Subparsers) -> None:
    """Add ``calibrate`` and its options."""
    p = subparsers.add_parser("calibrate", help="build the firmware calibration artefact")
    p.add_argument("--method", choices=("zoh", "tustin"), default="zoh")
    p.add_argument("--out", help="write the JSON here (default: print a summary)")
    p.add_argument("--header", help="also write a C header here")
    add_sensors(p)  # acc,pot,laser: the laser firmware of `porpoise ecu` (its content
    # JSON and the C ECU's header); acc,pot: the study's calibration, or its --schedule
    add_schedule_grid(p, help_text=(
        "build the speed schedule designed at these speeds instead (its JSON and C header; "
        f"the shipped one: {','.join(f'{v:g}' for v in SCHEDULE_GRID_KMH)})"))
    add_quarter_model(p)
    add_json(p)
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from firmware_model.calibration import c_header, calibrate
    from firmware_model.design import design
    from firmware_model.discretise import ActuatorSpec, Discretisation
    from plant_sim.sensors import SensorSuite

    method = Discretisation.ZOH if args.method == "zoh" else Discretisation.TUSTIN
    if args.sensors == "acc,pot,laser":
        return _laser(args)
    if args.schedule:
        return _schedule(args, method)
    cal = calibrate(design(), sensors=SensorSuite(), actuator=ActuatorSpec(), method=method)
    report: dict[str, Any] = {"content_hash": cal.content_hash, "hash32": f"0x{cal.hash32:08x}",
                              "state_frac_bits": list(cal.state_frac_bits),
                              "eta_frac_bits": cal.eta_frac_bits}
    return _write(args, report, json_text=cal.to_json(), header=c_header(cal))


def _write(args: argparse.Namespace, report: dict[str, Any], *, json_text: str,
           header: str) -> int:
    """Write the artefact's JSON (``--out``) and C header (``--header``), then the report."""
    if args.out:
        Path(args.out).write_text(json_text)
        report["written_to"] = args.out
    if args.header:
        Path(args.header).write_text(header)
        report["header"] = args.header
    emit(report, as_json=args.json, text=metrics_text(report))
    return 0


def _schedule(args: argparse.Namespace, method: Any) -> int:
    from firmware_model.schedule import design_schedule
    from firmware_model.schedule_artefact import c_schedule_header, schedule_json
    from firmware_model.schedule_cal import build_schedule_calibration

    sched = build_schedule_calibration(
        design_schedule(args.schedule, method=method, eps1_scales=args.schedule_eps1_scale),
        method=method)
    p = sched.points[0]
    report: dict[str, Any] = {"content_hash": sched.content_hash,
                              "hash32": f"0x{sched.hash32:08x}",
                              "grid_counts": list(sched.speeds),
                              "state_frac_bits": list(p.state_frac_bits),
                              "eta_frac_bits": p.eta_frac_bits}
    return _write(args, report, json_text=schedule_json(sched),
                  header=c_schedule_header(sched))


def _laser(args: argparse.Namespace) -> int:
    """The laser firmware of ``porpoise ecu --sensors acc,pot,laser`` (the defaults of
    :func:`hil.config.laser_config.default_laser_config`; ``--method`` and ``--schedule`` do
    not apply: refused)."""
    from firmware.laser_header import c_laser_header
    from hil.config.laser_config import default_laser_config
    from hil.errors import HilError
    from hil.loop.laser_artefact import artefact_json, recipe
    from hil.loop.laser_firmware import build_laser_firmware

    if args.schedule or args.method != "zoh":
        raise HilError("expected --sensors acc,pot,laser without --schedule and --method: "
                       "the laser firmware is the defaults' (zoh), got --method "
                       f"{args.method}" + (" --schedule" if args.schedule else ""))
    config = default_laser_config()
    fw = build_laser_firmware(config)  # from the design, never the shipped file
    report: dict[str, Any] = {"content_hash": fw.content_hash, "hash32": f"0x{fw.hash32:08x}",
                              "calibration_content_hash": fw.calibration.content_hash}
    return _write(args, report, json_text=artefact_json(fw, made_for=recipe(config)),
                  header=c_laser_header(fw))

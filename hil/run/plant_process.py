"""``porpoise plant``: the plant node as a process (``porpoise ecu`` is hil/run/ecu_process.py).

The plant process also plays the harness's part in run control: it sends START (and STOP
at the end), waits for the ECU's CalibrationId frame and checks its hash. It writes the
loop's ``summary.json`` and ``traces.npz`` into its output folder; then, unless
``--loop-only`` (``porpoise hil`` finishes the run itself, on the host when the loop ran in
the VM), :func:`hil.run.finish.finish_run` compares every actuator command with the
in-process co-simulation (``bit_identical_to_cosim``) and draws the open loop beside it.
"""

from __future__ import annotations

import argparse
import contextlib
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from can_dbc import Frame, load_database
from can_dbc.database import message
from firmware_model.calibration import Calibration
from firmware_model.schedule_cal import ScheduledCalibration
from hil.config.laser_config import check_laser_frame_path, laser_firmware_from
from hil.config.pacing import Pace
from hil.config.run_config import firmware_from
from hil.frames.port import FramePath
from hil.frames.run_control import (
    HandshakeError,
    LoopMode,
    RunCommand,
    RunController,
    decode_raw,
    wait_for_calibration_id,
)
from hil.loop.simulation import PlantStart, SimConfig
from hil.nodes.plant import PlantNode, PlantRunReport
from hil.nodes.session import CalibrationMismatchError, open_bus
from hil.not_imported import NUMBA_BLAS_PROBE, blocked_modules
from hil.run.finish import finish_run, save_loop
from hil.run.realtime import judge_report
from hil.run.start_trace import Stage, StartTrace
from plant_sim.jit import light_cache_loads


def _start(ctl: RunController, bus: Any, *, run_id: int, mode: LoopMode,
           timeout_s: float) -> int:
    """Send START (again every second) until the ECU announces its calibration."""
    deadline = time.monotonic() + timeout_s
    while True:
        ctl.send(RunCommand.START, run_id=run_id, mode=mode)
        try:
            return wait_for_calibration_id(bus, timeout_s=min(1.0, deadline - time.monotonic()))
        except HandshakeError:
            if time.monotonic() >= deadline:
                raise HandshakeError(f"no CalibrationId frame from the ECU within "
                                     f"{timeout_s} s of repeated START frames") from None


def _final_ecu_status(bus: Any, *, wait_s: float) -> dict[str, int] | None:
    status = message(load_database(), Frame.ECU_STATUS)
    found = None
    deadline = time.monotonic() + wait_s
    while (left := deadline - time.monotonic()) > 0:
        msg = bus.recv(timeout=left)
        if msg is not None and msg.arbitration_id == status.frame_id:
            found = decode_raw(status, msg.data)
    return {k.removeprefix("EcuStatus_"): v for k, v in found.items()} if found else None


def _latency(report: PlantRunReport) -> dict[str, Any]:
    lat = report.latency_percentiles_s()
    if lat is None:
        return {"latency_us": None, "deadline_misses": report.deadline_misses}
    return {"latency_us": {k: v * 1e6 for k, v in lat.items()},
            "deadline_misses": report.deadline_misses,
            "commands_received": int(report.latencies_s.size)}


def run_plant(args: argparse.Namespace, config: SimConfig,
              progress: Callable[[str], None], *,
              trace: StartTrace | None = None, start: PlantStart | None = None
              ) -> dict[str, Any]:
    """Drive one run against the ECU on the bus; write the run folder. The start-up's
    stages go to ``trace`` (:mod:`hil.run.start_trace`), written after the loop; ``start``:
    the run's plant inputs, if computed already (:mod:`hil.config.plant_inputs`)."""
    trace = trace or StartTrace(path=None)
    light_cache_loads()  # the node's code from the cache, without numba's lowering registries
    mode = LoopMode.REALTIME if args.mode == "realtime" else LoopMode.LOCKSTEP
    check_laser_frame_path(args)
    laser = laser_firmware_from(args, config)
    cal, schedule = (laser.calibration, None) if laser else firmware_from(args)
    identity = laser or schedule or cal  # what the ECU must announce
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    trace.mark(Stage.FIRMWARE)
    bus = open_bus(args.interface, args.channel)
    trace.mark(Stage.SOCKET)
    try:
        ctl = RunController(bus)
        with blocked_modules(NUMBA_BLAS_PROBE):  # its compiled code uses no BLAS
            node = PlantNode(bus=bus, config=config, reply_timeout_s=args.reply_timeout,
                             frame_path=FramePath(args.frame_path),
                             time_scale=args.time_scale, pace=Pace(args.pace), start=start)
        trace.mark(Stage.COMPILED)  # and the node's DBC parse
        announced = _start(ctl, bus, run_id=args.run_id, mode=mode, timeout_s=args.timeout)
        trace.mark(Stage.HANDSHAKE)
        if announced != identity.hash32:
            what = "schedule" if schedule else "laser firmware" if laser else "calibration"
            raise CalibrationMismatchError(
                f"expected {what} 0x{identity.hash32:08x}, "
                f"the ECU announced 0x{announced:08x}")
        n = config.n_steps
        progress(f"plant: {mode.name.lower()} run of {n} cycles ({n * config.dt_s:.1f} s "
                 f"simulated) on {args.interface}:{args.channel}")
        # given its inputs the run needs no scipy, nor does a cache miss's first compile
        # (numba's full refresh, :func:`plant_sim.jit.light_cache_loads`)
        no_scipy = (blocked_modules(NUMBA_BLAS_PROBE) if start is not None
                    else contextlib.nullcontext())
        with no_scipy:
            report = node.run(mode=mode, progress=lambda k, total: progress(
                f"plant: cycle {k}/{total} ({100 * k / total:.0f} %)"))
        loop_started_at = time.time() - report.wall_s  # the node's warm-up is start-up
        trace.mark(Stage.LOOP, at=loop_started_at)
        trace.write()
        ctl.send(RunCommand.STOP)
        ecu_status = _final_ecu_status(bus, wait_s=0.5)
    finally:
        bus.shutdown()
    return _summarise(args, config, cal, schedule, report, ecu_status, out, progress,
                      loop_started_at=loop_started_at, identity_hash=identity.content_hash)


def _summarise(args: argparse.Namespace, config: SimConfig, cal: Calibration,
               schedule: ScheduledCalibration | None, report: PlantRunReport,
               ecu_status: dict[str, int] | None, out: Path,
               progress: Callable[[str], None], *, loop_started_at: float,
               identity_hash: str) -> dict[str, Any]:
    summary: dict[str, Any] = {
        "mode": report.mode.name.lower(), "interface": args.interface, "channel": args.channel,
        "frame_path": report.frame_path,
        "scenario": config.profile.name, "environment": config.environment.describe(),
        "cycles": int(report.commands.size),
        "cycles_per_s": report.cycles_per_s, "wall_time_s": report.wall_s,
        "calibration_hash": identity_hash,  # the laser firmware's in a laser run
        "sensors": config.sensor_set.value,
        "schedule_kmh": list(config.schedule_kmh),
        "ecu_status": ecu_status,
        "ecu_rejected_frames": (sum(v for k, v in ecu_status.items() if k.startswith("Rej"))
                                if ecu_status else None),
        "plant_rejected_frames": report.rejected,
        "plant_actuator": report.actuator,  # missing commands, passive fallback cycles
        "min_floor_height_m": report.result.metrics.min_floor_height_m,
        "stalled": report.result.metrics.stalled,
        "metrics": report.result.metrics.as_dict(),
        **_latency(report),
    }
    if report.mode is LoopMode.REALTIME:
        verdict = judge_report(report, time_scale=args.time_scale)
        summary.update(verdict.as_dict(), pace=args.pace)
        if not verdict.valid:
            progress(f"plant: {verdict.reason()}")
    summary["phases_s"] = {"loop": report.wall_s}
    summary["loop_started_at"] = loop_started_at  # epoch seconds, for the caller's phases
    save_loop(out, report=report, summary=summary)
    if getattr(args, "loop_only", False):
        return summary
    return finish_run(out, config=config, calibration=cal, schedule=schedule, progress=progress)

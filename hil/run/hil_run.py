"""``porpoise hil`` / ``make hil``: vcan0, a logger, the ECU and the plant, and teardown.

1. vcan0 through the one door (:mod:`hil.vcan.door`): the host's if it exists or can be
   created, otherwise the same command is rerun inside a throwaway virtual machine with a
   real vcan0 (these machines, WSL2, macOS have no CAN in their kernel).
2. A logger (python-can's ``can.Logger``, candump ``.log`` by default, the format follows the
   extension) records every frame of the run.
3. ``porpoise ecu`` and ``porpoise plant`` as two processes, forked from this one once it
   has imported their modules (:mod:`hil.run.node_start`); if one dies the other is
   stopped, Ctrl-C stops both, and the exit code is non-zero on any failure.
4. After the loop, :func:`hil.run.finish.finish_run` (the co-simulation check, the open
   loop, the plot) runs where it is fastest: here, or on the host once the VM has returned
   (the guest runs with ``--finish caller``, so the emulated machine only runs the loop).
5. ``out/hil/<run>/`` holds ``summary.json``, ``plot.png``, ``traces.npz`` and the CAN log;
   ``out/hil/latest`` points at it. ``summary.json`` has ``phases_s``: ``boot`` (the VM:
   host start, its cache warm-up, boot and shutdown; 0 on the host), ``start`` (the nodes'
   start to the first cycle), ``loop`` and ``after`` (teardown and finishing); they add up to
   the whole run's wall time, ``total``. ``start_up_s`` splits ``start`` by process and
   stage (:mod:`hil.run.start_trace`), ``after_s`` splits ``after`` into the teardown and
   the finish, which also writes the candump log from the logger's capture.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from hil.config.defaults import FinishAt
from hil.config.run_dir import new_run_dir, point_latest
from hil.errors import HilError
from hil.logger.logger import RunLogger, loop_frames_per_s, rcvbuf_for, write_log
from hil.run.finish import finish_run, read_summary, write_summary
from hil.run.node_fork import NodeProcess
from hil.run.node_start import node_commands, start_nodes
from hil.run.start_trace import Stage, StartTrace, gather, process_started_at, stage_seconds
from hil.vcan.door import VmPolicy, open_door
from hil.vcan.vm_run import rerun_in_vm


class NodeFailedError(HilError):
    """The ECU or the plant process failed."""


class InProcessBusError(HilError):
    """The interface asked for cannot carry frames between two processes."""


IN_PROCESS_INTERFACES = frozenset({"virtual"})
"""python-can interfaces whose channels exist only inside one process."""

LOG_BUFFER_S = 1.0
"""The logger's receive buffer holds this long of the loop at its design rate: the time the
logger may be kept off the CPU (the VM's two vCPUs are shared by three processes) without
losing a frame."""

_STARTED_AT = process_started_at()
"""When this process started, its interpreter's start (for ``phases_s``: in the VM, the
runner's start-up is the start phase's, not the boot's)."""


def stop_processes(procs: Sequence[NodeProcess], *, close_pipes: bool) -> None:
    """Terminate (then kill) every child still running; close its pipe if asked."""
    for p in procs:
        if p.poll() is None:
            p.terminate()
            try:
                p.wait(timeout=5)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        if close_pipes and p.stdout:
            p.stdout.close()


def wait_ready(ecu: NodeProcess, ready: Path, *, timeout_s: float) -> None:
    """Wait until the ECU process has written its ``--ready-file`` (then remove it).

    Raises
    ------
    NodeFailedError
        The process exited first, or ``timeout_s`` passed.
    """
    deadline = time.monotonic() + timeout_s
    while not ready.exists():
        if ecu.poll() is not None:
            raise NodeFailedError(f"the ECU process exited with {ecu.returncode} before it "
                                  "was ready")
        if time.monotonic() > deadline:
            raise NodeFailedError(f"the ECU was not ready within {timeout_s} s")
        time.sleep(0.05)
    ready.unlink()


def _wait_nodes(ecu: NodeProcess, plant: NodeProcess, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    try:
        while plant.poll() is None:
            if ecu.poll() is not None and ecu.returncode != 0:
                raise NodeFailedError(f"the ECU process exited with {ecu.returncode}")
            if time.monotonic() > deadline:
                raise NodeFailedError(f"the run did not finish within {timeout_s} s")
            time.sleep(0.05)
        if plant.returncode != 0:
            raise NodeFailedError(f"the plant process exited with {plant.returncode}")
        ecu.wait(timeout=10)
        if ecu.returncode != 0:
            raise NodeFailedError(f"the ECU process exited with {ecu.returncode}")
    finally:
        stop_processes([plant, ecu], close_pipes=False)  # the caller still reads the ECU's report


def _in_vm(args: argparse.Namespace, progress: Callable[[str], None]) -> dict[str, Any] | int:
    """The loop in the VM, then the rest of the run here; an ``int`` is a failed VM run."""
    argv = [a for a in _forwarded(args) if a != "--json"]  # the guest's report is partial
    if args.log_rcvbuf is None:
        argv += ["--log-rcvbuf", str(default_log_rcvbuf())]
    if args.ecu_impl == "c":  # built here: the guest's tree and cache are read-only
        from hil.run.c_ecu_process import c_ecu_executable

        progress(f"C ECU: {c_ecu_executable()}")
    inputs = host_plant_inputs(args)
    try:
        rc = rerun_in_vm([*argv, "--finish", FinishAt.CALLER.value, "--plant-inputs",
                          str(inputs)], out=Path(args.out), timeout_s=args.timeout,
                         progress=progress, what="the HIL loop")
    finally:
        inputs.unlink(missing_ok=True)
    if rc != 0:
        return rc
    run_dir = (Path(args.out) / "latest").resolve()
    summary = read_summary(run_dir)
    phases = summary["phases_s"]
    phases["boot"] = time.time() - _STARTED_AT - (phases["start"] + phases["loop"]
                                                  + phases["after"])
    write_summary(run_dir, summary)
    return finish_here(args, run_dir, progress)


def host_plant_inputs(args: argparse.Namespace) -> Path:
    """The run's plant inputs (traces, equilibrium), computed here for the VM's plant, in
    the output folder (:mod:`hil.config.plant_inputs`); the file's path."""
    from hil.config.plant_inputs import inputs_path, write_plant_start
    from hil.config.run_config import hil_config
    from hil.loop.simulation import plant_start

    config = hil_config(args)
    path = inputs_path(Path(args.out).resolve(), config)
    return write_plant_start(path, plant_start(config), config)


def finish_here(args: argparse.Namespace, run_dir: Path,
                progress: Callable[[str], None]) -> dict[str, Any]:
    """:func:`finish_run` of a ``porpoise hil`` run folder here, its time added to
    ``after``; ``total`` set (from this process's start)."""
    from hil.config.run_config import firmware_from, hil_config

    t0 = time.time()
    loop = read_summary(run_dir)
    loop_after = loop["phases_s"]["after"]
    log = run_dir / Path(loop["log"]).name  # the VM wrote its own path: the same folder
    if write_log(log, channel=loop["channel"], frames=loop["log_frames"]):
        progress(f"wrote {log} from the logger's capture")
    cal, schedule = firmware_from(args)
    summary = finish_run(run_dir, config=hil_config(args), calibration=cal,
                         schedule=schedule, progress=progress)
    phases = summary["phases_s"]
    phases["total"] = time.time() - _STARTED_AT
    phases["after"] = loop_after + (time.time() - t0)
    summary["after_s"] = {"teardown": loop_after, "finish": time.time() - t0}  # where it went
    write_summary(run_dir, summary)
    progress("phases: " + ", ".join(f"{k} {v:.1f} s" for k, v in phases.items()))
    return summary


def _forwarded(args: argparse.Namespace) -> list[str]:
    """The ``porpoise hil`` options to repeat inside the VM (every run option, whole)."""
    from hil.cli.options import run_option_argv

    out = ["hil", "--interface", "socketcan", "--channel", args.channel,
           "--frame-path", args.frame_path, *run_option_argv(args), "--mode", args.mode,
           "--time-scale", str(args.time_scale), "--pace", args.pace,
           "--timeout", str(args.timeout),
           "--ecu-impl", args.ecu_impl]
    for name in ("calibration", "schedule", "log", "log_rcvbuf", "sched_fifo", "plant_cpu",
                 "ecu_cpu"):
        value = getattr(args, name)
        if value is not None:
            out += [f"--{name.replace('_', '-')}", str(value)]
    for flag in ("mlockall", "ecu_busy_poll"):
        if getattr(args, flag, False):
            out.append(f"--{flag.replace('_', '-')}")
    if args.json:
        out.append("--json")
    return out


def run_hil(args: argparse.Namespace, progress: Callable[[str], None], *,
            entry: Callable[[Sequence[str]], int]) -> dict[str, Any] | int:
    """The whole ``make hil`` job; an ``int`` is the exit code of a run done in the VM.
    ``entry``: the command line's entry point (``hil.cli.main``), which forked nodes run."""
    if args.interface in IN_PROCESS_INTERFACES:
        raise InProcessBusError(
            f"--interface {args.interface}: expected a bus shared between processes (the ECU "
            f"and the plant run as two), got python-can's in-process {args.interface!r} bus; "
            "use socketcan (vcan0, or --vm auto), or `porpoise cosim` for an in-process run")
    runner = StartTrace(path=None)
    runner.mark(Stage.IMPORTS)  # its interpreter and the command line
    if args.interface == "socketcan" or args.vm == VmPolicy.ALWAYS.value:
        door = open_door(args.channel, policy=VmPolicy(args.vm), progress=progress)
        if not door.on_host:
            return _in_vm(args, progress)
    runner.mark(Stage.DOOR)
    root = Path(args.out)
    run_dir = new_run_dir(root, args.scenario)
    log_path = run_dir / (args.log or "can.log")
    traces = {name: run_dir / f".start-{name}.json" for name in ("logger", "ecu", "plant")}
    logger = _start_logger(args, log_path, start_trace=traces["logger"])
    started = {"logger": logger.started_at}
    procs: list[NodeProcess] = []
    try:
        ecu, plant = start_nodes(node_commands(args, run_dir, traces), runner=runner,
                                 started=started, procs=procs, entry=entry,
                                 before_nodes=logger.wait_listening)
        progress(f"logging to {log_path}")
        _wait_nodes(ecu, plant, args.timeout)
        ecu_out = json.loads(ecu.stdout.read() or "{}") if ecu.stdout else {}
    finally:
        stop_processes(procs, close_pipes=True)
        log_check = logger.stop()
    summary = read_summary(run_dir)
    summary.update({"log": str(log_path), "run_dir": str(run_dir), "ecu_process": ecu_out,
                    "ecu_impl": args.ecu_impl,
                    **log_check.as_dict(), "log_incomplete_reason": log_check.reason(),
                    "log_cpu_s": logger.cpu_s,
                    "start_up_s": {"runner": stage_seconds(runner.marks, started_at=_STARTED_AT),
                                   **gather(traces, started)}})
    loop_end = summary.pop("loop_started_at") + summary["phases_s"]["loop"]
    summary["phases_s"].update(boot=0.0, start=loop_end - summary["phases_s"]["loop"]
                               - _STARTED_AT, after=time.time() - loop_end)
    write_summary(run_dir, summary)
    point_latest(root, run_dir)
    progress(f"wrote {run_dir} ({root}/latest points there)")
    if FinishAt(args.finish) is FinishAt.CALLER:
        return summary
    return finish_here(args, run_dir, progress)


def _start_logger(args: argparse.Namespace, path: Path, *, start_trace: Path) -> RunLogger:
    """Record every frame (:mod:`hil.logger.logger`); ``.mf4`` needs the ``mf4`` extra (checked
    before anything starts). The candump log is written by :func:`finish_here` from the
    logger's capture (on the host, when the loop ran in the VM). The receive buffer holds
    :data:`LOG_BUFFER_S` of the loop at its design rate unless ``--log-rcvbuf`` says
    otherwise."""
    from hil.logs.log_support import require_log_support

    require_log_support(path)
    return RunLogger.start(interface=args.interface, channel=args.channel, path=path,
                           rcvbuf=args.log_rcvbuf or default_log_rcvbuf(),
                           start_trace=start_trace, keep_capture=True, wait=False)


def default_log_rcvbuf() -> int:
    """The logger's receive buffer: :data:`LOG_BUFFER_S` of the loop at its design rate (the
    DBC's cycle times: the host computes it for the VM, whose runner then starts its logger
    before it imports cantools)."""
    return rcvbuf_for(frames_per_s=loop_frames_per_s(), seconds=LOG_BUFFER_S)

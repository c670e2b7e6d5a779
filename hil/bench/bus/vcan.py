"""``hil_vs_c_pingpong``: the HIL's lockstep rate against the bus's own limit.

Everything runs over the same vcan0 in the same VM boot (or on the host where the one door
to vcan0, :mod:`hil.vcan.door`, finds it there). The emulated VM's speed drifts by up to 2x
within one boot, so one ping-pong and one HIL run say little: the guest interleaves them,

    C ping-pong, python-can ping-pong, HIL segment, C ping-pong, python-can ping-pong, ...,
    HIL segment, C ping-pong, python-can ping-pong, logged HIL, C ping-pong, python-can ping-pong

and each HIL rate is divided by the mean of the two ping-pongs of a kind around it. The
figures are the medians of the segments' ratios, reported with their range.

* C ping-pong: ``firmware/host/porpoise_pingpong.c`` (:mod:`hil.bench.bus.c_pingpong`), two
  processes on raw AF_CAN sockets: the reference, ``hil_vs_c_pingpong``;
* python-can ping-pong: :mod:`hil.bench.bus.pingpong` (python-can only), kept for comparison:
  ``hil_vs_pingpong``;
* HIL segment: a ``porpoise ecu`` process and the plant node in another process
  (:func:`segment`), the very loop of ``porpoise hil``, without a logger, as the ping-pongs
  have none: two sockets on vcan0 in all three;
* after them, one session per ECU (C, model; :mod:`hil.bench.ecu_compare`): lockstep and
  realtime runs against one ECU process, each session followed by its pair of ping-pongs;
* logged HIL: a whole ``porpoise hil`` run of ``make hil``'s default scenario, with its
  logger (a third socket on vcan0), its bit-identity check against the co-simulation, its
  phases (``phases_s``: the loop is ``make hil``'s) and its peak memory; reported as
  ``hil_logged_vs_c_pingpong`` (and ``hil_logged_vs_pingpong``).

The guest side is ``python -m hil.bench.bus.vcan --guest DIR``: it imports only the standard
library (every import costs seconds under emulation) and writes ``DIR/result.json``.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from enum import StrEnum
from pathlib import Path
from typing import Any

from hil.bench.segment import segment_config
from hil.config.pacing import Pace

SEGMENTS = 9
IDLE_RCVBUF = 64 << 20  # the idle socket's buffer: a whole segment's frames, never read


class Third(StrEnum):
    """What else is on vcan0 during a HIL segment (in turn: what the logger costs)."""

    NONE = "none"  # the two nodes only, as the ping-pongs
    IDLE = "idle"  # a third socket that never reads: the kernel's copy of every frame
    LOGGER = "logger"  # the run's logger process (hil.logger.logger)


THIRDS = tuple(Third)
PINGPONG_ROUND_TRIPS = 2000
GOAL = 0.7  # hil_vs_pingpong
C_GOAL = 0.5  # hil_vs_c_pingpong
C_LOGGED_GOAL = 0.4  # hil_logged_vs_c_pingpong


def _pingpong(folder: Path, name: str) -> dict[str, Any]:
    out = folder / f"{name}.json"
    subprocess.run([sys.executable, "-B", "-m", "hil.bench.bus.pingpong", "--count",
                    str(PINGPONG_ROUND_TRIPS), "--no-fd", "--json-out", str(out)], check=False,
                   stdout=subprocess.DEVNULL)
    return json.loads(out.read_text()) if out.exists() else {"ok": False}


def _c_pingpong(exe: Path | None) -> dict[str, Any]:
    from hil.bench.bus.c_pingpong import run_c_pingpong

    if exe is None:
        return {"ok": False, "error": "no C ping-pong executable"}
    return run_c_pingpong(exe)


def _logged_hil(folder: Path) -> dict[str, Any]:
    cmd = [sys.executable, "-m", "hil", "hil", "--vm", "never", "--interface", "socketcan",
           "--channel", "vcan0", "--out", str(folder / "hil"), "--json", "--timeout", "1200"]
    t0 = time.perf_counter()
    r = subprocess.run(cmd, check=False, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        return {"ok": False, "error": r.stderr.strip()[-400:], "exit_code": r.returncode}
    s = json.loads(r.stdout.strip().splitlines()[-1])
    return {"ok": True, "cycles": s["cycles"], "cycles_per_s": s["cycles_per_s"],
            "loop_wall_s": s["wall_time_s"], "process_wall_s": wall,
            "bit_identical_to_cosim": s["bit_identical_to_cosim"],
            "ecu_rejected_frames": s["ecu_rejected_frames"], "phases_s": s["phases_s"],
            "log_complete": s.get("log_complete"), "frame_path": s.get("frame_path"),
            "peak_rss_mb": _children_peak_rss_mb()}  # the largest of hil, ecu, plant, candump


def _segment(folder: Path, name: str, third: Third) -> dict[str, Any]:
    out = folder / f"{name}.json"
    r = subprocess.run([sys.executable, "-B", "-m", "hil.bench.bus.vcan", "--segment", str(out),
                        "--third", third.value], check=False, capture_output=True, text=True)
    if not out.exists():
        return {"ok": False, "error": r.stderr.strip()[-400:], "exit_code": r.returncode}
    return dict(json.loads(out.read_text()))


@contextlib.contextmanager
def _third_socket(third: Third, out: Path) -> Iterator[dict[str, Any]]:
    """The segment's third party on vcan0 (:class:`Third`); yields what it reports after."""
    import socket

    from hil.frames.raw_port import set_rcvbuf
    from hil.logger.logger import RunLogger, loop_frames_per_s, rcvbuf_for

    found: dict[str, Any] = {"third": third.value}
    if third is Third.IDLE:
        with socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW) as s:
            found["rcvbuf"] = set_rcvbuf(s, IDLE_RCVBUF)
            s.bind(("vcan0",))
            yield found
    elif third is Third.LOGGER:
        logger = RunLogger.start(interface="socketcan", channel="vcan0",
                                 path=out.with_suffix(".log"),
                                 rcvbuf=rcvbuf_for(frames_per_s=loop_frames_per_s(), seconds=1.0))
        try:
            yield found
        finally:
            check = logger.stop()
            found.update(log_complete=check.complete, log_frames=check.log_frames,
                         log_cpu_s=logger.cpu_s)
    else:
        yield found


def segment(out: Path, third: Third = Third.NONE) -> dict[str, Any]:
    """One HIL segment (in its own process): ``porpoise ecu`` against the plant node here,
    lockstep over vcan0, with ``third`` beside them; its loop rate into ``out``."""
    import can

    from hil.frames.run_control import LoopMode, RunCommand, RunController, wait_for_calibration_id
    from hil.nodes.plant import PlantNode
    from hil.run.hil_run import stop_processes, wait_ready

    config = segment_config()
    ready = out.with_suffix(".ready")
    ecu = subprocess.Popen([sys.executable, "-B", "-m", "hil", "ecu", "--interface",
                            "socketcan", "--channel", "vcan0", "--json", "--timeout", "120",
                            "--ready-file", str(ready)], stdout=subprocess.DEVNULL,
                           text=True)
    bus = can.Bus(interface="socketcan", channel="vcan0")
    try:
        wait_ready(ecu, ready, timeout_s=600)
        node = PlantNode(bus=bus, config=config)
        ctl = RunController(bus)
        ctl.send(RunCommand.START, run_id=1, mode=LoopMode.LOCKSTEP)
        wait_for_calibration_id(bus, timeout_s=60)
        with _third_socket(third, out) as extra:
            report = node.run(mode=LoopMode.LOCKSTEP)
        ctl.send(RunCommand.STOP)
    finally:
        bus.shutdown()
        stop_processes([ecu], close_pipes=False)
    result = {"ok": report.actuator["missing_commands"] == 0, "cycles": int(report.commands.size),
              "cycles_per_s": report.cycles_per_s, "loop_wall_s": report.wall_s,
              "missing_commands": report.actuator["missing_commands"], **extra}
    out.write_text(json.dumps(result))
    return result


def _children_peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0


def guest(folder: Path, *, c_pingpong: Path | None,
          segments: int = SEGMENTS) -> dict[str, Any]:
    """Inside the VM: the interleaved sequence of the module docstring. ``result.json`` is
    rewritten after every part, so that a run cut off by the VM's timeout keeps what it
    measured (the parts not reached say so)."""
    c_pingpongs: list[dict[str, Any]] = []
    pingpongs: list[dict[str, Any]] = []
    runs: list[dict[str, Any]] = []
    sessions: list[dict[str, Any]] = []
    result = {"pingpongs": pingpongs, "c_pingpongs": c_pingpongs, "segments": runs,
              "logged": {"ok": False, "error": "not reached: the VM run was cut off before"},
              "ecu_sessions": sessions}

    def save() -> None:
        (folder / "result.json").write_text(json.dumps(result, indent=1))

    def pair(name: str) -> None:
        c_pingpongs.append(_c_pingpong(c_pingpong))
        pingpongs.append(_pingpong(folder, name))
        save()

    pair("pingpong_0")
    for i in range(1, segments + 1):
        runs.append(_segment(folder, f"segment_{i}", THIRDS[(i - 1) % len(THIRDS)]))
        pair(f"pingpong_{i}")
    result["logged"] = _logged_hil(folder)
    pair(f"pingpong_{segments + 1}")
    from hil.bench.bus.stall_probe import stall_probe

    result["vm_stalls"] = stall_probe()  # the guest's own stalls, just before the sweeps
    _ecu_sessions(folder, c_pingpong, c_pingpongs[-1], pingpongs[-1], into=sessions,
                  save=save)
    return result


def _rate(p: dict[str, Any]) -> float | None:
    return p["round_trips_per_s"] if p.get("ok") else None


def _ecu_sessions(folder: Path, c_pingpong: Path | None, c_before: dict[str, Any],
                  before: dict[str, Any], *, into: list[dict[str, Any]],
                  save: Callable[[], None]) -> None:
    """After the logged run: each ECU's session (:mod:`hil.bench.ecu_compare`), each
    followed by its own pair of ping-pongs, appended to ``into`` (``save`` after each)."""
    from hil.bench.ecu_compare import SESSIONS, run_session

    for spec in SESSIONS:
        s = run_session(folder, spec)
        c_after = _c_pingpong(c_pingpong)
        after = _pingpong(folder, f"pingpong_ecu_{spec.file_stem}")
        s["c_pingpongs_around"] = [_rate(c_before), _rate(c_after)]
        s["pingpongs_around"] = [_rate(before), _rate(after)]
        into.append(s)
        save()
        c_before, before = c_after, after


def _pair_ratios(runs: list[dict[str, Any]], pingpongs: list[dict[str, Any]]
                 ) -> list[float | None]:
    """Each run's rate over the mean of the ping-pongs just before and after it."""
    out: list[float | None] = []
    for i, run in enumerate(runs):
        around = [p["round_trips_per_s"] for p in pingpongs[i:i + 2] if p.get("ok")]
        out.append(run["cycles_per_s"] / statistics.fmean(around)
                   if run.get("ok") and around else None)
    return out


def _median(values: list[float | None]) -> float | None:
    measured = [v for v in values if v is not None]
    return statistics.median(measured) if measured else None


def _against(runs: list[dict[str, Any]], logged: dict[str, Any],
             pingpongs: list[dict[str, Any]]) -> dict[str, Any]:
    """The segments' ratios over one kind of ping-pong: every segment's, the median of the
    segments with nothing else on vcan0 (``ratio``) and of each :class:`Third`
    (``by_third``), the logged run's."""
    ratios = _pair_ratios([*runs, logged], pingpongs)
    by_third = {t.value: _median([r for r, run in zip(ratios, runs, strict=False)
                                  if run.get("third", Third.NONE.value) == t.value])
                for t in Third}
    return {"ratio": by_third[Third.NONE.value], "by_third": by_third,
            "ratios": ratios[:-1], "logged_ratio": ratios[-1],
            "round_trips_per_s": [p["round_trips_per_s"] if p.get("ok") else None
                                  for p in pingpongs]}


def summarise(raw: dict[str, Any]) -> dict[str, Any]:
    """The ratios and their inputs from the guest's ``result.json``."""
    from hil.bench.ecu_compare import summarise_sessions

    runs, logged = raw["segments"], raw["logged"]
    py = _against(runs, logged, raw["pingpongs"])
    c = _against(runs, logged, raw.get("c_pingpongs") or [{"ok": False}] * len(raw["pingpongs"]))
    measured = [r for r in py["ratios"] if r is not None]
    out: dict[str, Any] = {
        "ratio": py["ratio"], "ratios": py["ratios"], "segments": len(runs),
        "hil_cycles_per_s": [r.get("cycles_per_s") for r in runs],
        "hil_cycles": [r.get("cycles") for r in runs],
        "pingpong_round_trips_per_s": py["round_trips_per_s"], "goal": GOAL, "reason": None,
        "logged_ratio": py["logged_ratio"], "logged": logged,
        "c_ratio": c["ratio"], "c_ratios": c["ratios"], "c_logged_ratio": c["logged_ratio"],
        "c_pingpong_round_trips_per_s": c["round_trips_per_s"], "c_goal": C_GOAL,
        "c_by_third": c["by_third"], "thirds": [r.get("third", "none") for r in runs],
        "logger_cpu_s": [r.get("log_cpu_s") for r in runs if r.get("third") == "logger"],
        "c_logged_goal": C_LOGGED_GOAL,
        "peak_rss_mb": logged.get("peak_rss_mb"),
        "bit_identical": logged.get("bit_identical_to_cosim"),
        "ecu_sessions": summarise_sessions(raw.get("ecu_sessions") or []),
        "vm_stalls": raw.get("vm_stalls"),
    }
    if not measured:
        failed = next((r for r in runs if not r.get("ok")), None)
        why = (failed.get("error") or f"{failed.get('missing_commands')} missing commands"
               if failed else "the ping-pong failed")
        out["reason"] = f"not measured: {why}"
    return out


def _host_builds(progress: Callable[[str], None]) -> list[str]:
    """Build the guest's C executables here, the guest's argv for them.

    The guest sees the host's files read-only: it finds in the build cache only what was
    built before the boot (the C ping-pong, passed by path, and the C ECU that
    ``porpoise ecu --impl c`` takes from the cache). Without a compiler the rest is still
    measured and the rows say why not.
    """
    from firmware import CFirmwareError
    from hil.bench.bus.c_pingpong import build_c_pingpong
    from hil.run.c_ecu_process import c_ecu_executable

    try:
        c_argv = ["--c-pingpong", str(build_c_pingpong())]
    except CFirmwareError as exc:
        progress(f"hil_vs_c_pingpong: not measured: {exc}")
        return []
    try:
        progress(f"C ECU: {c_ecu_executable()}")
    except CFirmwareError as exc:  # its session fails in the guest and says so
        progress(f"the C ECU's session: not measured: {exc}")
    return c_argv


def bench_hil_vs_pingpong(*, progress: Callable[[str], None],
                          timeout_s: float = 4800.0) -> dict[str, Any]:
    """Run :func:`guest` where vcan0 is up (the VM here); never raises for a failed run."""
    from hil.errors import HilError
    from hil.vcan.door import VmPolicy
    from hil.vcan.vm_run import run_where_vcan

    with tempfile.TemporaryDirectory(prefix="porpoise-bench-vcan-") as tmp:
        folder = Path(tmp)
        progress(f"hil_vs_c_pingpong: {SEGMENTS} HIL segments and a logged HIL run between "
                 f"{SEGMENTS + 2} pairs of ping-pongs (C, python-can) over vcan0, then the C "
                 "and the model ECU in lockstep and realtime (in the VM: 15 to 40 minutes)")
        c_argv = _host_builds(progress)
        try:
            _, r = run_where_vcan([sys.executable, "-m", "hil.bench.bus.vcan", "--guest",
                                   str(folder), *c_argv],
                                  channel="vcan0", policy=VmPolicy.AUTO,
                                  rwdirs=[folder], env={"MPLCONFIGDIR": str(folder / ".mpl")},
                                  timeout_s=timeout_s, progress=progress, capture=True)
        except HilError as exc:
            return {"ratio": None, "reason": f"not measured: {exc}"}
        result = folder / "result.json"
        if not result.exists():
            return {"ratio": None, "reason": f"not measured: the VM run exited with "
                    f"{r.returncode}: {r.stderr.strip()[-300:]}"}
        summary = summarise(json.loads(result.read_text()))
        if r.returncode != 0:  # cut off (124: the timeout) or failed: what it measured
            summary["cut_off"] = f"the VM run exited with {r.returncode} before its end"
        return summary


def main(argv: list[str] | None = None) -> int:
    """``python -m hil.bench.bus.vcan --guest DIR`` (what the VM runs)."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--guest", type=Path, help="folder for result.json")
    g.add_argument("--segment", type=Path, help="one HIL segment's result file")
    g.add_argument("--ecu-session", type=Path, help="one ECU session's result file")
    p.add_argument("--ecu", choices=("c", "model"), default="c",
                   help="the ECU of the session (--ecu-session)")
    p.add_argument("--busy-poll", action="store_true",
                   help="the session's ECU busy-polls (--ecu-session)")
    p.add_argument("--pace", choices=[m.value for m in Pace], default=Pace.SLEEP.value,
                   help="the plant's wait for each realtime cycle (--ecu-session)")
    p.add_argument("--third", choices=[t.value for t in Third], default=Third.NONE.value,
                   help="what else is on vcan0 during the segment (--segment)")
    p.add_argument("--c-pingpong", type=Path, help="the C ping-pong executable (--guest)")
    args = p.parse_args(argv)
    sys.dont_write_bytecode = True  # the tree is read-only inside the VM
    if args.segment:
        segment(args.segment, Third(args.third))
    elif args.ecu_session:
        from hil.bench.ecu_compare import SessionSpec, ecu_session

        ecu_session(args.ecu_session, SessionSpec(args.ecu, busy_poll=args.busy_poll,
                                                  pace=Pace(args.pace)))
    else:
        guest(args.guest, c_pingpong=args.c_pingpong)
    return 0


if __name__ == "__main__":
    sys.exit(main())

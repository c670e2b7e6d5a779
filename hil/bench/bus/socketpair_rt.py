"""Realtime at 10 kHz (x1) between two processes on the host, over a socket pair: is the
VM or the code the limit? (part of ``porpoise bench``).

No kernel CAN is needed: the bench makes an ``AF_UNIX`` ``SOCK_SEQPACKET`` socket pair
and hands one end to a ``porpoise ecu --interface fd`` process (the model ECU: the C ECU's
executable opens an AF_CAN socket itself) and the other to a plant process (``python -m
hil.bench.bus.socketpair_rt --plant FD``), which sends START, waits for the CalibrationId and
runs the realtime run of :func:`hil.bench.ecu_compare.realtime_run` on it: the compiled
loops of vcan0 on ``can_frame`` records (:mod:`hil.frames.fd_bus`), judged by
:func:`hil.run.realtime.judge_realtime`. Each variant is one such pair of processes:

* ``plain``: the processes as the scheduler places them, the ECU blocking in its read;
* ``busy-poll``: the same, the ECU polling its socket (``--busy-poll``: no wake-up between a
  frame's arrival and its read);
* ``rt``: busy-polling, each on its own CPU under ``SCHED_FIFO`` with its memory locked
  (:mod:`hil.config.rt_host`), where this host permits it (else the row says why not).

The ECU runs the two-sensor firmware (``--sensors acc,pot``: the plant's realtime loop sends
no LaserHeight). Beside the variants, :func:`~hil.bench.bus.stall_probe.stall_probe` counts
this host's own stalls (``stalls``).
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

from hil.bench.ecu_compare import SESSION_SENSORS, realtime_cycles

TIME_SCALE = 1.0
RT_PRIORITY = 50
"""``--sched-fifo`` of both processes in the ``rt`` variant (mid-range of 1-99: above every
``SCHED_OTHER`` task, below the kernel's own threads at 99)."""
ECU_TIMEOUT_S = 120.0
STALLS = "stalls"
"""The key of the host's stall probe among the variants' results."""
_VARIANT_TEXT = {
    "plain": "the two processes as the scheduler places them, the ECU blocking",
    "busy-poll": "the two processes as the scheduler places them, the ECU busy-polling "
                 "(--busy-poll)",
    "rt": f"each on its own CPU, SCHED_FIFO {RT_PRIORITY}, memory locked, the ECU busy-polling",
}
"""Each variant of :func:`_variants` as its row says it."""


def _variants() -> dict[str, tuple[list[str], list[str]] | str]:
    """Each variant's host options (plant, ECU), or why it cannot run here."""
    cpus = sorted(os.sched_getaffinity(0))
    out: dict[str, tuple[list[str], list[str]] | str] = {"plain": ([], []),
                                                          "busy-poll": ([], ["--busy-poll"])}
    if len(cpus) < 2:
        out["rt"] = f"needs two CPUs in the affinity set, got {cpus}"
    else:
        rt = ["--sched-fifo", str(RT_PRIORITY), "--mlockall"]
        out["rt"] = ([*rt, "--cpu", str(cpus[0])],
                     [*rt, "--cpu", str(cpus[1]), "--busy-poll"])
    return out


def plant_side(fd: int, out: Path, *, time_scale: float, host: list[str]) -> dict[str, Any]:
    """The plant process: its host options, START, the CalibrationId, the realtime run."""
    from hil.bench.ecu_compare import realtime_run
    from hil.config.rt_host import add_host_options, apply_host_options, host_options
    from hil.frames.fd_bus import FdBus
    from hil.frames.run_control import LoopMode, RunCommand, RunController
    from hil.frames.run_control import wait_for_calibration_id as wait_id

    parser = argparse.ArgumentParser()
    add_host_options(parser)
    applied = apply_host_options(host_options(parser.parse_args(host)))
    bus = FdBus(fd)
    try:
        ctl = RunController(bus)
        ctl.send(RunCommand.START, run_id=1, mode=LoopMode.REALTIME)
        wait_id(bus, timeout_s=60)
        row = realtime_run(bus, time_scale=time_scale)
        ctl.send(RunCommand.STOP)
    finally:
        bus.shutdown()
    result = {**row, "host": applied}
    out.write_text(json.dumps(result))
    return result


def pair_run(folder: Path, name: str, *, plant_host: list[str], ecu_host: list[str],
             time_scale: float = TIME_SCALE) -> dict[str, Any]:
    """One ECU process and one plant process on a fresh socket pair; the plant's row."""
    from hil.errors import HilError
    from hil.run.hil_run import stop_processes, wait_ready

    plant_end, ecu_end = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
    ready, out = folder / f"{name}.ready", folder / f"{name}.json"
    ecu = subprocess.Popen([sys.executable, "-m", "hil", "ecu", "--sensors", SESSION_SENSORS,
                            "--interface", "fd",
                            "--channel", str(ecu_end.fileno()), "--json", "--timeout",
                            str(ECU_TIMEOUT_S), "--ready-file", str(ready), *ecu_host],
                           pass_fds=(ecu_end.fileno(),), stdout=subprocess.DEVNULL,
                           stderr=subprocess.PIPE, text=True)
    ecu_end.close()
    try:
        try:
            wait_ready(ecu, ready, timeout_s=300)
        except HilError:  # the ECU refused (its one line) or died: the row says so
            return {"ok": False, "error": (ecu.communicate(timeout=10)[1] or "").strip()}
        r = subprocess.run([sys.executable, "-m", "hil.bench.bus.socketpair_rt", "--plant",
                            str(plant_end.fileno()), "--out", str(out), "--time-scale",
                            str(time_scale), "--", *plant_host],
                           pass_fds=(plant_end.fileno(),), capture_output=True, text=True,
                           check=False, timeout=600)
    finally:
        plant_end.close()
        stop_processes([ecu], close_pipes=False)
    if r.returncode != 0 or not out.exists():
        return {"ok": False, "error": r.stderr.strip().splitlines()[-1:] or r.returncode}
    return {"ok": True, **json.loads(out.read_text())}


def bench_socketpair(*, progress: Any) -> dict[str, Any]:
    """Every variant of the module docstring at x1: ``{variant: row or reason}``."""
    progress(f"realtime x{TIME_SCALE:g} over a socket pair, two processes: "
             f"{realtime_cycles(TIME_SCALE)} cycles per variant")
    from hil.bench.bus.stall_probe import stall_probe

    results: dict[str, Any] = {STALLS: stall_probe()}
    with tempfile.TemporaryDirectory(prefix="porpoise-bench-socketpair-") as tmp:
        for name, host in _variants().items():
            if isinstance(host, str):
                results[name] = {"ok": False, "error": host}
                continue
            results[name] = pair_run(Path(tmp), name, plant_host=host[0], ecu_host=host[1])
    return results


def _ms(v: float | None) -> str:
    return "-" if v is None else f"{v:.3f}"


def socketpair_rows(results: dict[str, Any]) -> list[str]:
    """The BENCHMARKS.md rows: each variant's, then the host's stalls."""
    from hil.bench.bus.stall_probe import stall_row

    rows = []
    for name, r in results.items():
        if name == STALLS:
            continue
        what = _VARIANT_TEXT[name]
        if not r.get("ok"):
            rows.append(f"| realtime x{TIME_SCALE:g} socket pair ({name}) | not measured | "
                        f"valid | {what}: {r.get('error')} |")
            continue
        lat = r["latency_ms"]
        rows.append(
            f"| realtime x{r['time_scale']:g} socket pair ({name}) | "
            f"{r['cycles_per_s']:.0f} of {r['target_cycles_per_s']:.0f} cycles/s, "
            f"{'valid' if r['valid'] else 'invalid'} | valid | `porpoise ecu --interface fd` "
            f"(model) and the plant as two processes on an AF_UNIX SOCK_SEQPACKET pair, "
            f"{what}, on the host: latency p50 {_ms(lat['p50'])} ms, p99 {_ms(lat['p99'])} ms, "
            f"max {_ms(lat['max'])} ms; {r['deadline_misses']} of {r['cycles']} deadlines "
            f"missed, {r['missing_commands']} commands missing |")
    if STALLS in results:
        rows.append(stall_row("host, before the socket pair's runs", results[STALLS]))
    return rows


def main(argv: list[str] | None = None) -> int:
    """``python -m hil.bench.bus.socketpair_rt --plant FD --out FILE [-- HOST OPTIONS]``."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--plant", type=int, required=True, help="the socket pair's plant end")
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--time-scale", type=float, default=TIME_SCALE)
    p.add_argument("host", nargs="*", help="the plant's real-time host options")
    args = p.parse_args(argv)
    plant_side(args.plant, args.out, time_scale=args.time_scale, host=args.host)
    return 0


if __name__ == "__main__":
    sys.exit(main())

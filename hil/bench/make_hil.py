"""``make hil`` as a user runs it, from the host (its own VM boot where the kernel has no
CAN), for its phases: ``make_hil_start_vs_boot`` and ``make_hil_after_s``.

The logged run of :mod:`hil.bench.bus.vcan` runs inside the bench's own VM boot, so it has no
boot phase and finishes in the guest; this one is ``porpoise hil --json`` on the host, the
default scenario, and reads ``phases_s`` (boot, start, loop, after), ``start_up_s`` (each
process's stages, :mod:`hil.run.start_trace`) and ``after_s`` from its ``summary.json``.
The goals are the issue's: the start phase no longer than the boot phase measured in the
same run (a ratio of at most 1), the after phase within :data:`AFTER_GOAL_S`.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from collections.abc import Callable
from typing import Any

START_VS_BOOT_GOAL = 1.0
"""``phases_s.start`` over ``phases_s.boot`` of the same run: at most this."""

AFTER_GOAL_S = 10.0
"""``phases_s.after``: at most this many seconds."""

RUN_TIMEOUT_S = 1800.0
"""The whole ``porpoise hil`` run, its VM boot included [s] (its own default)."""


CONFIGS = (("model", "lockstep"), ("c", "lockstep"), ("model", "realtime"), ("c", "realtime"))
"""The ECU and the loop mode of each run: the issue's four."""

EXIT_REALTIME_INVALID = 1
"""``porpoise hil``'s exit code for a realtime run that did not hold its rate (x1 in the VM):
its summary, and its start-up, are still whole."""


def bench_make_hil_all(*, progress: Callable[[str], None]) -> list[dict[str, Any]]:
    """:func:`bench_make_hil` for every :data:`CONFIGS`, one after the other."""
    return [bench_make_hil(progress=progress, ecu_impl=ecu, mode=mode) for ecu, mode in CONFIGS]


def bench_make_hil(*, progress: Callable[[str], None], ecu_impl: str = "model",
                   mode: str = "lockstep") -> dict[str, Any]:
    """One ``porpoise hil`` run from the host; its phases, or why there are none."""
    what = f"--ecu-impl {ecu_impl} --mode {mode}"
    with tempfile.TemporaryDirectory(prefix="porpoise-bench-make-hil-") as tmp:
        progress(f"make_hil_start_vs_boot: `porpoise hil {what}` from the host (its own VM "
                 "boot where the kernel has no CAN)")
        cmd = [sys.executable, "-m", "hil", "hil", "--json", "--out", tmp, "--ecu-impl",
               ecu_impl, "--mode", mode, "--timeout", str(int(RUN_TIMEOUT_S))]
        r = subprocess.run(cmd, check=False, capture_output=True, text=True,
                           timeout=RUN_TIMEOUT_S + 60)
        lines = r.stdout.strip().splitlines()
        whole = r.returncode == 0 or (mode == "realtime" and r.returncode ==
                                      EXIT_REALTIME_INVALID and lines)
        if not whole:
            return {"ok": False, "ecu_impl": ecu_impl, "mode": mode,
                    "exit_code": r.returncode, "error": r.stderr.strip()[-400:]}
        return {"ok": True, "ecu_impl": ecu_impl, "mode": mode,
                **phases_of(json.loads(lines[-1]))}


def phases_of(summary: dict[str, Any]) -> dict[str, Any]:
    """The figures of a ``porpoise hil`` summary these rows report."""
    phases = summary["phases_s"]
    return {"phases_s": phases, "start_up_s": summary.get("start_up_s") or {},
            "after_s": summary.get("after_s") or {}, "cycles": summary["cycles"],
            "bit_identical_to_cosim": summary.get("bit_identical_to_cosim"),
            "log_complete": summary.get("log_complete"),
            "realtime_valid": summary.get("realtime_valid"),
            "start_vs_boot": phases["start"] / phases["boot"] if phases["boot"] else None}


def _stages(start_up: dict[str, Any]) -> str:
    """``ecu 5.1 s (imports 0.0, ...)``-like text of each process's stages."""
    parts = []
    for name, stages in start_up.items():
        inner = ", ".join(f"{k} {v:.1f}" for k, v in stages.items() if k not in ("total",))
        parts.append(f"{name} {stages.get('total', 0.0):.1f} s ({inner})")
    return "; ".join(parts)


def make_hil_rows(m: dict[str, Any]) -> list[str]:
    """The BENCHMARKS.md rows of :func:`bench_make_hil`'s result."""
    if not m.get("ok"):
        why = m.get("error") or m.get("reason") or "not run"
        if "ecu_impl" in m:
            why = f"`--ecu-impl {m['ecu_impl']} --mode {m.get('mode', 'lockstep')}`: {why}"
        return [f"| make_hil_start_vs_boot | not measured | <= {START_VS_BOOT_GOAL:g} | {why} |",
                f"| make_hil_after_s | not measured | <= {AFTER_GOAL_S:g} s | {why} |"]
    p, after = m["phases_s"], m["after_s"]
    ratio = "-" if m["start_vs_boot"] is None else f"{m['start_vs_boot']:.2f}"
    mode = m.get("mode", "lockstep")
    judged = (f"bit-identical: {m['bit_identical_to_cosim']}" if mode == "lockstep" else
              f"realtime valid: {m.get('realtime_valid')}")
    return [
        f"| make_hil_start_vs_boot | {ratio} | <= {START_VS_BOOT_GOAL:g} | `porpoise hil "
        f"--ecu-impl {m['ecu_impl']} --mode {mode}` from the host, the default scenario "
        f"({m['cycles']} cycles; {judged}, log complete: {m['log_complete']}): boot "
        f"{p['boot']:.1f} s, start {p['start']:.1f} s, loop {p['loop']:.1f} s, after "
        f"{p['after']:.1f} s; the start per process (`start_up_s`, "
        f"seconds of each stage, cpu_s its CPU): {_stages(m['start_up_s'])} |",
        f"| make_hil_after_s | {p['after']:.1f} s | <= {AFTER_GOAL_S:g} s | the same run: "
        f"teardown {after.get('teardown', float('nan')):.1f} s (in the VM), finish "
        f"{after.get('finish', float('nan')):.1f} s (the host: the candump log from the "
        f"capture, the co-simulation check, the open loop, the plot) |"]

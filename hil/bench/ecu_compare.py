"""The C ECU beside the model ECU over vcan0, in the same VM boot (part of ``porpoise bench``).

For each ECU (``porpoise ecu --impl c``: the C executable on raw SocketCAN; ``--impl
model``: the Python node with the compiled firmware model) one ECU process serves a series
of runs of the plant node here, each started by its own RunControl START (the ECU resets):

* one lockstep run of :data:`hil.bench.segment.SEGMENT_RUN` (10 000 cycles): its rate over the
  ping-pongs just before and after the session (``hil_vs_c_pingpong``, ``hil_vs_pingpong``
  of that ECU);
* realtime runs at each of :data:`REALTIME_SCALES` (simulated time at that many times wall
  time, :func:`realtime_cycles` cycles each: about :data:`REALTIME_WALL_S` of wall time,
  500 to 10 000 cycles): achieved rate, latency from a SensorData frame
  sent to its ActuatorCmd received (p50, p99, max), deadline misses, missing commands and
  the verdict of :func:`hil.run.realtime.judge_realtime`.

``held`` is the largest scale whose run was valid with no deadline miss at all.

Like :mod:`hil.bench.bus.vcan`'s guest, the session runs in its own process
(``python -m hil.bench.bus.vcan --ecu-session FILE --ecu IMPL``).
"""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hil.bench.segment import SEGMENT_RUN, segment_config
from hil.config.pacing import Pace

REALTIME_SCALES = (0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0)
REALTIME_WALL_S = 4.0
ECU_IMPLS = ("c", "model")


@dataclass(frozen=True)
class SessionSpec:
    """One ECU session: the ECU, whether it busy-polls, the plant's pace."""

    impl: str
    busy_poll: bool = False
    pace: Pace = Pace.SLEEP

    @property
    def label(self) -> str:
        """``c``, or ``c, busy-poll, spin``: the rows' name and the result file's."""
        if not self.busy_poll and self.pace is Pace.SLEEP:
            return self.impl
        return ", ".join([self.impl, *(["busy-poll"] if self.busy_poll else []),
                          self.pace.value])

    @property
    def file_stem(self) -> str:
        """``c`` or ``c_busy-poll_spin``: the session's result and ping-pong files."""
        return self.label.replace(", ", "_")

    def argv(self) -> list[str]:
        """The session's options of ``python -m hil.bench.bus.vcan --ecu-session``."""
        return ["--ecu", self.impl, "--pace", self.pace.value,
                *(["--busy-poll"] if self.busy_poll else [])]


SESSIONS = tuple([SessionSpec(impl) for impl in ECU_IMPLS]
                 + [SessionSpec(impl, busy_poll=True, pace=Pace.SPIN) for impl in ECU_IMPLS])
"""Each ECU as `make hil` runs it (it sleeps in its read, the plant sleeps between cycles),
then each with neither process sleeping (the ECU busy-polls, the plant spins): where a
sleep wakes up late, as in the emulated VM, the second shows what is left."""
SESSION_SENSORS = "acc,pot"
"""The ECUs' firmware in the sessions: the plant's realtime loop sends no LaserHeight, so the
realtime runs are the two-sensor firmware's (the lockstep segment's too)."""


def realtime_cycles(time_scale: float, *, dt_s: float = 1e-4) -> int:
    """Cycles of the realtime run at ``time_scale``: :data:`REALTIME_WALL_S` of wall time
    at the paced rate, within 500 .. 10 000."""
    return max(500, min(10_000, round(REALTIME_WALL_S * time_scale / dt_s)))


def realtime_config(time_scale: float, *, cycles: int | None = None) -> Any:
    """The :class:`~hil.loop.simulation.SimConfig` of the realtime run at ``time_scale``:
    ``cycles`` (default :func:`realtime_cycles`) of :data:`hil.bench.segment.SEGMENT_RUN`'s
    scenario, no run-up (shorter than the firmware's 1 s warm-up: the runs time the path,
    not control)."""
    from hil.loop.simulation import ControllerKind, SimConfig
    from plant_sim.scenarios import parse_scenario

    return SimConfig(profile=parse_scenario(SEGMENT_RUN[0]), hold_s=0.0,
                     duration_s=(cycles or realtime_cycles(time_scale)) * 1e-4,
                     controller=ControllerKind.FIXED, run_up_from_kmh=1e3)


def realtime_run(bus: Any, *, time_scale: float, cycles: int | None = None,
                 pace: Pace = Pace.SLEEP) -> dict[str, Any]:
    """One realtime run of a fresh plant node on ``bus`` (the ECU started by the caller):
    its row of the sweep (``cycles``: as :func:`realtime_config`; ``pace``: the plant's)."""
    from hil.frames.run_control import LoopMode
    from hil.nodes.plant import PlantNode
    from hil.run.realtime import judge_report

    config = realtime_config(time_scale, cycles=cycles)
    rep = PlantNode(bus=bus, config=config, time_scale=time_scale, pace=pace).run(
        mode=LoopMode.REALTIME)
    verdict = judge_report(rep, time_scale=time_scale)
    lat = rep.latency_percentiles_s()
    return {"time_scale": time_scale, "cycles": int(rep.commands.size),
            "target_cycles_per_s": verdict.target_cycles_per_s,
            "cycles_per_s": verdict.achieved_cycles_per_s,
            "deadline_misses": rep.deadline_misses,
            "missing_commands": verdict.missing_commands,
            "latency_ms": {k: None if lat is None else lat[k] * 1e3
                           for k in ("p50", "p99", "max")},
            "sleep_late_max_ms": rep.sleep_late_max_s * 1e3,
            "valid": verdict.valid,
            "reason": verdict.reason()}


def ecu_session(out: Path, spec: SessionSpec) -> dict[str, Any]:
    """One ECU process (``spec``'s), a lockstep run and the realtime sweep (the plant paced
    as ``spec`` says); results to ``out``."""
    import can

    from hil.errors import HilError
    from hil.frames.run_control import LoopMode, RunCommand, RunController, wait_for_calibration_id
    from hil.nodes.plant import PlantNode
    from hil.run.hil_run import stop_processes, wait_ready

    lockstep = segment_config()
    ready = out.with_suffix(".ready")
    ecu = subprocess.Popen([sys.executable, "-B", "-m", "hil", "ecu", "--impl", spec.impl,
                            "--sensors", SESSION_SENSORS,
                            "--interface", "socketcan", "--channel", "vcan0", "--json",
                            "--timeout", "120", "--ready-file", str(ready),
                            *(["--busy-poll"] if spec.busy_poll else [])],
                           stdout=subprocess.DEVNULL, text=True)
    bus = can.Bus(interface="socketcan", channel="vcan0")
    result: dict[str, Any] = {"impl": spec.label, "busy_poll": spec.busy_poll,
                              "pace": spec.pace.value, "realtime": []}
    try:
        wait_ready(ecu, ready, timeout_s=600)
        ctl = RunController(bus)

        def start(run_id: int, mode: LoopMode) -> None:
            ctl.send(RunCommand.START, run_id=run_id, mode=mode)
            wait_for_calibration_id(bus, timeout_s=60)

        node = PlantNode(bus=bus, config=lockstep)
        start(1, LoopMode.LOCKSTEP)
        rep = node.run(mode=LoopMode.LOCKSTEP)
        result["lockstep"] = {"ok": rep.actuator["missing_commands"] == 0,
                              "cycles": int(rep.commands.size),
                              "cycles_per_s": rep.cycles_per_s,
                              "missing_commands": rep.actuator["missing_commands"]}
        for i, scale in enumerate(REALTIME_SCALES, start=2):
            start(i, LoopMode.REALTIME)
            result["realtime"].append(realtime_run(bus, time_scale=scale, pace=spec.pace))
        ctl.send(RunCommand.STOP)
        result["ok"] = True
    except (HilError, can.CanError, OSError) as exc:  # reported: the bench goes on
        result.update(ok=False, error=f"{type(exc).__name__}: {exc}")
    finally:
        bus.shutdown()
        stop_processes([ecu], close_pipes=False)
    out.write_text(json.dumps(result))
    return result


def run_session(folder: Path, spec: SessionSpec) -> dict[str, Any]:
    """:func:`ecu_session` in its own process (as the guest runs every part)."""
    out = folder / f"ecu_{spec.file_stem}.json"
    r = subprocess.run([sys.executable, "-B", "-m", "hil.bench.bus.vcan", "--ecu-session",
                        str(out), *spec.argv()], check=False, capture_output=True, text=True)
    if not out.exists():
        return {"impl": spec.label, "ok": False, "error": r.stderr.strip()[-400:]}
    return dict(json.loads(out.read_text()))


def held_scale(realtime: list[dict[str, Any]]) -> float | None:
    """The largest time scale whose run was valid with no deadline miss (None: none)."""
    held = [r["time_scale"] for r in realtime if r["valid"] and r["deadline_misses"] == 0]
    return max(held) if held else None


def _ratio(rate: float | None, around: list[float | None]) -> float | None:
    measured = [a for a in around if a]
    return rate / (sum(measured) / len(measured)) if rate and measured else None


def summarise_sessions(sessions: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Each session with its lockstep ratios and the scale it held."""
    out = []
    for s in sessions:
        lock = s.get("lockstep") or {}
        rate = lock.get("cycles_per_s") if lock.get("ok") else None
        out.append({**s, "hil_vs_c_pingpong": _ratio(rate, s.get("c_pingpongs_around", [])),
                    "hil_vs_pingpong": _ratio(rate, s.get("pingpongs_around", [])),
                    "held_time_scale": held_scale(s.get("realtime", []))})
    return out


def _fmt(v: float | None, spec: str) -> str:
    return "-" if v is None else format(v, spec)


def ecu_rows(sessions: list[dict[str, Any]] | None) -> list[str]:
    """BENCHMARKS.md rows: lockstep ratios per ECU, then the realtime table's rows."""
    if not sessions:
        return ["| hil_ecu_c_vs_model | not measured | - | the ECU sessions did not run |"]
    rows = []
    for s in sessions:
        if not s.get("ok"):
            rows.append(f"| hil_ecu_{s['impl']} | not measured | - | {s.get('error')} |")
            continue
        lock = s["lockstep"]
        rows.append(
            f"| hil_vs_c_pingpong (ECU {s['impl']}) | {_fmt(s['hil_vs_c_pingpong'], '.2f')} | "
            f"- | one ECU process (`porpoise ecu --impl {s['impl']}`), lockstep "
            f"{lock['cycles']} cycles at {lock['cycles_per_s']:.0f} cycles/s over the C "
            f"ping-pongs around the session; over python-can's: "
            f"{_fmt(s['hil_vs_pingpong'], '.2f')} (`hil_vs_pingpong`) |")
    for s in sessions:
        if not s.get("ok"):
            continue
        for r in s["realtime"]:
            lat = r["latency_ms"]
            rows.append(
                f"| realtime x{r['time_scale']:g} (ECU {s['impl']}) | "
                f"{r['cycles_per_s']:.0f} of {r['target_cycles_per_s']:.0f} cycles/s | "
                f"{'valid' if r['valid'] else 'invalid'} | latency p50 "
                f"{_fmt(lat['p50'], '.2f')} ms, p99 {_fmt(lat['p99'], '.2f')} ms, max "
                f"{_fmt(lat['max'], '.2f')} ms; {r['deadline_misses']} of {r['cycles']} "
                f"deadlines missed, {r['missing_commands']} commands missing; the plant's "
                f"sleeps woke up to {_fmt(r.get('sleep_late_max_ms'), '.2f')} ms late |")
        rows.append(f"| realtime held (ECU {s['impl']}) | "
                    f"{_fmt(s['held_time_scale'], 'g')} | - | the largest time scale valid "
                    f"with no deadline miss (of {', '.join(map(str, REALTIME_SCALES))}) |")
    return rows


def run_wall_s(time_scale: float) -> float:
    """The wall time of the sweep's run at ``time_scale`` [s]."""
    return realtime_cycles(time_scale) * 1e-4 / time_scale


def limit_rows(probe: dict[str, Any] | None, sessions: list[dict[str, Any]] | None,
               *, where: str = "VM") -> list[str]:
    """The machine's own limit from its stall probe (:func:`~hil.bench.bus.stall_probe.
    stall_bound` for each scale of the sweep) beside the scale each session held."""
    from hil.bench.bus.stall_probe import stall_bound

    if not probe:
        return [f"| realtime limit ({where}) | not measured | - | no stall probe ran |"]
    bounds = {x: stall_bound(probe, period_ms=0.1 / x, run_s=run_wall_s(x))
              for x in REALTIME_SCALES}
    free = [x for x, b in bounds.items() if b.free]
    excluded = [x for x, b in bounds.items() if b.excluded]
    held = ", ".join(f"{s['impl']} {_fmt(s.get('held_time_scale'), 'g')}"
                     for s in sessions or [] if s.get("ok"))
    first = min(excluded) if excluded else None
    why = ("" if first is None else
           f"; from x{first:g} up stalls of two periods or more "
           f"({2 * bounds[first].period_ms:g} ms) cost at least "
           f"{bounds[first].misses_at_least:.0f} deadlines in its {run_wall_s(first):g} s run "
           f"whatever the code (x0.2: {bounds[0.2].misses_at_least:.0f})")
    return [f"| realtime limit ({where}) | {_fmt(max(free) if free else None, 'g')} | - | the "
            f"largest time scale whose period is longer than the longest stall of the probe "
            f"before the sessions ({probe['longest_ms']:.2f} ms): no stall can cost it a "
            f"deadline{why}; held by each session: {held or '-'} |"]

"""``porpoise bench``: speed of the offline co-simulation, measured side by side in one run.

* ``offline_x_realtime``: a 10 s closed-loop run (nonlinear plant + the fixed-point
  firmware at 10 kHz, ``simulate()`` whole: noise, speed samples, loop, metrics), simulated
  seconds per wall second on one core, median of several runs after one warm-up (numba
  compile); ``offline_x_realtime_float``: the same run with the float reference controller;
* ``offline_x_realtime_pure_python``: the float loop with ``NUMBA_DISABLE_JIT=1`` (same
  source, plain CPython) on a shorter run, in a subprocess;
* ``offline_vs_python_control``: the same open-loop scenario simulated by python-control's
  ``nlsys`` + ``input_output_response`` (same derivative function, plain Python, RK45) and
  by this project, ratio of wall times per simulated second. The scenario stays below the
  stall so that both integrate the same smooth system; the report gives their deviation.

* ``ecu_cycle_us``: the ECU node's whole work per sensor frame without a bus (decode, E2E
  check, firmware step, encode the answer; the EcuStatus frame every 100 frames):
  ``EcuNode.handle`` on pre-built SensorData messages of a closed-loop run, on a bus whose
  ``send`` discards; after the warm-up, median of several runs; ``plant_cycle_us``: the
  plant node's work per cycle the same way, split into what the loop waits for and what
  overlaps the ECU's step (:mod:`hil.bench.nodes`);
* ``c_receive_path_vs_model``: the C firmware's receive path per SensorData frame over the
  model's compiled ``sensor_task``, on a golden log's frames (:mod:`hil.bench.bus.receive_path`);
* ``hil_vs_pingpong``: lockstep HIL cycles per second against a bare python-can ping-pong
  over the same vcan0 in the same VM run, the median of several interleaved pairs, and
  ``hil_logged_vs_pingpong`` for a whole ``porpoise hil`` run with its logger
  (:mod:`hil.bench.bus.vcan`; about 10 minutes; not with ``--quick``);
* ``realtime x1 socket pair``: a 10 kHz realtime run between the model ECU's process and a
  plant process over an ``AF_UNIX`` socket pair on the host, no kernel CAN, plain and pinned
  under ``SCHED_FIFO`` (:mod:`hil.bench.bus.socketpair_rt`; not with ``--quick``): beside the
  VM's realtime rows, whether the VM or the code is the limit;
* ``peak_rss_mb``: this process's peak resident memory (the in-process runs), with the
  largest host subprocess and the largest process of the VM's HIL run beside it.

* ``scheduled_step_vs_unscheduled``, ``scheduled_offline_vs_unscheduled``: the speed
  schedule's step and closed loop against the unscheduled ones (:mod:`hil.bench.schedule`).

Goals: ``offline_x_realtime >= 200`` (issue "Plant simulator and control design"),
``ecu_cycle_us <= 25``, ``hil_vs_pingpong >= 0.7``, ``c_receive_path_vs_model <= 1``,
``scheduled_step_vs_unscheduled <= 2``, ``scheduled_offline_vs_unscheduled <= 1.5``.
"""

from __future__ import annotations

import datetime as dt
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from firmware_model.design import design
from hil.bench.bus.receive_path import bench_receive_path, receive_path_row
from hil.bench.bus.socketpair_rt import bench_socketpair, socketpair_rows
from hil.bench.bus.vcan import bench_hil_vs_pingpong
from hil.bench.bus.vcan_rows import vcan_rows
from hil.bench.half import GOAL as HALF_GOAL
from hil.bench.half import bench_half_offline, half_offline_row
from hil.bench.laser import (
    OFFLINE_GOAL,
    STEP_GOAL,
    bench_campaign_rate,
    bench_laser_offline,
    bench_laser_step,
    laser_rows,
)
from hil.bench.make_hil import bench_make_hil_all, make_hil_rows
from hil.bench.nodes import bench_ecu_cycle, bench_plant_cycle, ecu_row, plant_row
from hil.bench.pil import bench_pil, pil_rows
from hil.bench.schedule import bench_scheduled_offline, bench_scheduled_step, schedule_rows
from hil.loop.simulation import SimConfig, simulate
from plant_sim.scenarios import parse_scenario

CL_SCENARIO = "ramp:200:320:10"
OL_SCENARIO = "ramp:150:280:10"

_PURE_SNIPPET = """
import json, time
from hil.loop.simulation import SimConfig, simulate
from plant_sim.scenarios import parse_scenario
cfg = SimConfig(profile=parse_scenario("{scenario}"), duration_s={duration}, hold_s=0.0)
t0 = time.perf_counter(); simulate(cfg); wall = time.perf_counter() - t0
print(json.dumps({{"x_realtime": {duration} / wall}}))
"""


def _median_rate(fn: Callable[[], object], simulated_s: float, repeats: int) -> dict[str, float]:
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        walls.append(time.perf_counter() - t0)
    med = statistics.median(walls)
    return {"median_wall_s": med, "x_realtime": simulated_s / med, "runs": float(repeats)}


def bench_offline(*, repeats: int) -> dict[str, float]:
    """10 s closed loop, whole ``simulate()`` call."""
    ctrl = design()
    cfg = SimConfig(profile=parse_scenario(CL_SCENARIO), hold_s=0.0)
    simulate(cfg, controller=ctrl)  # compile / load the cache
    return _median_rate(lambda: simulate(cfg, controller=ctrl), 10.0, repeats)


def bench_pure_python(*, duration_s: float) -> float:
    """Simulated seconds per wall second of the same code with numba disabled."""
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    code = _PURE_SNIPPET.format(scenario=CL_SCENARIO, duration=duration_s)
    out = subprocess.run([sys.executable, "-c", code], env=env, check=True,
                         capture_output=True, text=True).stdout
    return float(json.loads(out.strip().splitlines()[-1])["x_realtime"])


def bench_python_control(*, duration_s: float, repeats: int) -> dict[str, float]:
    """python-control ``nlsys`` against this project on the same open-loop scenario."""
    import control as ct

    from plant_sim.dynamics import derivative, open_loop_equilibrium
    from plant_sim.params import PlantParams

    params = PlantParams()
    c = params.constants()
    profile = parse_scenario(OL_SCENARIO)
    f = getattr(derivative, "py_func", derivative)

    def updfcn(t: float, x: np.ndarray, u: np.ndarray, _p: Any) -> np.ndarray:
        return np.array(f(x[0], x[1], x[2], x[3], 0.0, u[0], 0.0, False, c))

    sys_nl = ct.nlsys(updfcn, None, inputs=1, states=4, outputs=4, name="quarter_car")
    T = np.arange(round(duration_s / 1e-4) + 1) * 1e-4
    V = profile.speed_mps(T)
    x0 = open_loop_equilibrium(float(V[0]), params)
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        resp = ct.input_output_response(sys_nl, T, V, X0=x0, solve_ivp_method="RK45")
        walls.append(time.perf_counter() - t0)
    cfg = SimConfig(profile=profile, closed_loop=False, duration_s=duration_s, hold_s=0.0)
    simulate(cfg)
    ours = _median_rate(lambda: simulate(cfg), duration_s, max(repeats, 3))
    r = simulate(cfg)
    z_ct = resp.states[0] + resp.states[2] - c.h
    dev = float(np.abs(z_ct[:-1] - r.floor_height_m).max())
    theirs = statistics.median(walls)
    return {
        "python_control_wall_s": theirs, "ours_wall_s": ours["median_wall_s"],
        "simulated_s": duration_s, "ratio": theirs / ours["median_wall_s"],
        "max_floor_height_deviation_m": dev,
    }


_PURE_FW = """
import json, time
import numpy as np
from firmware_model.calibration import shipped_calibration
from firmware_model.controller import fw_init, fw_step
state, k = fw_init(shipped_calibration())
state.ticks[0] = k.warmup + 1
n = {n}
t0 = time.perf_counter()
for i in range(n):
    fw_step(state, 2000 + (i % 7), 3748 - (i % 5), k)
print(json.dumps({{"us": (time.perf_counter() - t0) / n * 1e6}}))
"""


def bench_firmware(*, n: int, repeats: int) -> dict[str, float]:
    """Cost of one firmware step [us]: in a compiled loop, called from Python, pure Python."""
    from firmware_model.calibration import shipped_calibration
    from firmware_model.controller import fw_init, fw_step, fw_step_many

    cal = shipped_calibration()
    acc = (2000 + np.arange(n) % 7).astype(np.int64)
    pot = (3748 - np.arange(n) % 5).astype(np.int64)
    out = np.empty(n, dtype=np.int64)
    state, k = fw_init(cal)
    state.ticks[0] = k.warmup + 1  # time the RUN path
    fw_step_many(state, acc[:10], pot[:10], k, out[:10])  # compile / load
    loop = _median_rate(lambda: fw_step_many(state, acc, pot, k, out), 1.0, repeats)
    calls = 20_000

    def python_calls() -> None:
        for i in range(calls):
            fw_step(state, int(acc[i]), int(pot[i]), k)

    per_call = _median_rate(python_calls, 1.0, repeats)
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    out_pure = subprocess.run([sys.executable, "-c", _PURE_FW.format(n=2000)], env=env,
                              check=True, capture_output=True, text=True).stdout
    return {
        "compiled_loop": loop["median_wall_s"] / n * 1e6,
        "compiled_python_call": per_call["median_wall_s"] / calls * 1e6,
        "pure_python": float(json.loads(out_pure.strip().splitlines()[-1])["us"]),
    }


def bench_offline_fixed(*, repeats: int) -> float:
    """Simulated seconds per wall second of the closed loop with the fixed-point firmware."""
    from firmware_model.calibration import calibrate
    from hil.loop.simulation import ControllerKind

    ctrl = design()
    cfg = SimConfig(profile=parse_scenario(CL_SCENARIO), hold_s=0.0,
                    controller=ControllerKind.FIXED)
    cal = calibrate(ctrl, sensors=cfg.sensors, actuator=cfg.actuator)
    simulate(cfg, controller=ctrl, calibration=cal)
    return _median_rate(lambda: simulate(cfg, controller=ctrl, calibration=cal), 10.0,
                        repeats)["x_realtime"]


def _golden_logs() -> list[Path]:
    return sorted((Path(__file__).resolve().parents[2] / "tests" / "files").glob("golden_*"))


def _bench_receive(*, repeats: int) -> dict[str, Any] | None:
    """:func:`bench_receive_path` on the first golden log (None: no log; an error: why)."""
    from firmware import CFirmwareError

    logs = _golden_logs()
    if not logs:
        return None
    try:
        return bench_receive_path(logs[0], repeats=repeats)
    except CFirmwareError as exc:  # no compiler: the rest is still measured
        return {"error": f"the C firmware did not build: {exc}"}


def bench_replay(*, repeats: int) -> dict[str, float] | None:
    """``porpoise replay`` against merely reading the same log with ``can.LogReader``."""
    import can

    from firmware_model.calibration import shipped_calibration
    from hil.logs.replay import replay

    logs = _golden_logs()
    if not logs:
        return None
    log, cal = logs[0], shipped_calibration()
    replay(log, calibration=cal)  # compile / load
    frames = sum(1 for _ in can.LogReader(str(log)))
    read = _median_rate(lambda: sum(1 for _ in can.LogReader(str(log))), 1.0, repeats)
    rep = _median_rate(lambda: replay(log, calibration=cal), 1.0, repeats)
    return {"frames": float(frames), "logreader_s": read["median_wall_s"],
            "replay_s": rep["median_wall_s"],
            "ratio": read["median_wall_s"] / rep["median_wall_s"]}


def run_benchmarks(*, quick: bool = False, progress: Callable[[str], None]) -> dict[str, Any]:
    """All benchmarks; ``quick`` shortens the slow references."""
    progress("offline closed loop (numba)")
    offline = bench_offline(repeats=3 if quick else 7)
    progress("offline closed loop, fixed-point firmware")
    offline_fixed = bench_offline_fixed(repeats=3 if quick else 7)
    progress("firmware step")
    fw = bench_firmware(n=100_000, repeats=3 if quick else 7)
    progress("scheduled firmware against unscheduled: step and closed loop")
    sched_step = bench_scheduled_step(n=100_000, repeats=3 if quick else 7)
    sched_offline = bench_scheduled_offline(scenario=CL_SCENARIO, repeats=3 if quick else 7)
    progress("laser firmware against the two-sensor firmware: step, closed loop, campaign")
    laser_step = bench_laser_step(n=100_000, repeats=3 if quick else 7)
    laser_offline = bench_laser_offline(scenario=CL_SCENARIO, repeats=3 if quick else 7)
    campaign_rate = bench_campaign_rate(samples=1 if quick else 2, rounds=2 if quick else 5)
    progress("the half car's closed loop against the quarter car's (float controllers)")
    half = bench_half_offline(scenario=CL_SCENARIO, repeats=3 if quick else 7)
    progress("offline closed loop (pure Python)")
    pure = bench_pure_python(duration_s=0.2 if quick else 1.0)
    progress("replay against LogReader")
    replay_bench = bench_replay(repeats=3 if quick else 7)
    progress("ECU node per frame")
    ecu = bench_ecu_cycle(n=5_000 if quick else 20_000, repeats=3 if quick else 7)
    progress("C receive path against the model's, per frame")
    receive = _bench_receive(repeats=3 if quick else 7)
    progress("plant node per cycle")
    plant = bench_plant_cycle(n=5_000 if quick else 20_000, repeats=3 if quick else 7)
    progress("python-control nlsys reference")
    pc = bench_python_control(duration_s=1.0 if quick else 10.0, repeats=1 if quick else 3)
    progress("PIL on the emulated Cortex-M4")
    pil = bench_pil(progress=progress) if not quick else {"ok": None,
                                                           "reason": "skipped by --quick"}
    children_rss_mb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0
    vcan = ({"ratio": None, "reason": "skipped by --quick (a VM run of about 10 minutes)"}
            if quick else bench_hil_vs_pingpong(progress=progress))
    pair = ({"plain": {"ok": False, "error": "skipped by --quick"}} if quick
            else bench_socketpair(progress=progress))
    make_hil: list[dict[str, Any]] = ([{"ok": False, "reason": "skipped by --quick (four VM "
                                        "boots and loops)"}] if quick
                                      else bench_make_hil_all(progress=progress))
    import control
    import numba
    import scipy

    return {
        "date": dt.datetime.now().isoformat(timespec="seconds"),
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, {platform.platform()}",
        "versions": {"python": platform.python_version(), "numpy": np.__version__,
                     "scipy": scipy.__version__, "numba": numba.__version__,
                     "control": control.__version__},
        "quick": quick,
        "offline_x_realtime": offline_fixed,  # the figure: plant + fixed-point firmware
        "offline_x_realtime_float": offline["x_realtime"],
        "offline": offline,
        "offline_x_realtime_pure_python": pure,
        "half_offline_vs_quarter": half["ratio"], "half_offline": half,
        "firmware_step_us": fw,
        "scheduled_step_vs_unscheduled": sched_step["ratio"],
        "scheduled_step": sched_step,
        "scheduled_offline_vs_unscheduled": sched_offline["ratio"],
        "scheduled_offline": sched_offline,
        "laser_step_vs_plain": laser_step["ratio"], "laser_step": laser_step,
        "laser_offline_vs_plain": laser_offline["ratio"], "laser_offline": laser_offline,
        "campaign_samples_per_s_per_core": campaign_rate["per_s"],
        "campaign_rate": campaign_rate,
        "numba_vs_pure_python": offline["x_realtime"] / pure,
        "offline_vs_python_control": pc["ratio"],
        "python_control": pc,
        "replay_vs_logreader": replay_bench["ratio"] if replay_bench else None,
        "replay": replay_bench,
        "c_receive_path_vs_model": receive.get("ratio") if receive else None,
        "c_receive_path": receive,
        "ecu_cycle_us": ecu["median_us"],
        "ecu_cycle": ecu,
        "plant_cycle_us": plant["reply_to_send_us"] + plant["overlapped_us"],
        "plant_cycle": plant,
        "pil": pil,
        "hil_vs_pingpong": vcan["ratio"],
        "hil_vs_pingpong_detail": vcan,
        "realtime_socketpair": pair,
        "hil_logged_vs_pingpong": vcan.get("logged_ratio"),
        "hil_vs_c_pingpong": vcan.get("c_ratio"),
        "hil_logged_vs_c_pingpong": vcan.get("c_logged_ratio"),
        "make_hil_loop_s": _loop_phase(vcan),
        "make_hil_start_vs_boot": {_config(m): m.get("start_vs_boot") for m in make_hil},
        "make_hil_after_s": {_config(m): (m.get("phases_s") or {}).get("after")
                             for m in make_hil},
        "make_hil": make_hil,
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
        "peak_rss_mb_subprocesses": children_rss_mb,  # before the VM (qemu's own is not ours)
        "peak_rss_mb_vm_hil": vcan.get("peak_rss_mb"),
        "goals": {"offline_x_realtime": 200.0, "offline_vs_python_control": 20.0,
                  "ecu_cycle_us": 25.0, "hil_vs_pingpong": 0.7, "replay_vs_logreader": 0.5,
                  "hil_vs_c_pingpong": 0.5, "hil_logged_vs_c_pingpong": 0.4,
                  "make_hil_loop_s": 30.0, "c_receive_path_vs_model": 1.0,
                  "half_offline_vs_quarter": HALF_GOAL,
                  "make_hil_start_vs_boot": 1.0, "make_hil_after_s": 10.0,
                  "scheduled_step_vs_unscheduled": 2.0,
                  "scheduled_offline_vs_unscheduled": 1.5,
                  "laser_step_vs_plain": STEP_GOAL, "laser_offline_vs_plain": OFFLINE_GOAL},
    }


def _loop_phase(vcan: dict[str, Any]) -> float | None:
    """``phases_s.loop`` of the logged HIL run (``make hil``'s loop), if it ran."""
    logged: dict[str, Any] = vcan.get("logged") or {}
    phases: dict[str, float] = logged.get("phases_s") or {}
    return phases.get("loop")


def _replay_row(r: dict[str, float] | None) -> str:
    if r is None:
        return "| replay_vs_logreader | not measured | >= 0.5 | no golden log in tests/files |"
    return (f"| replay_vs_logreader | {r['ratio']:.2f} | >= 0.5 | golden log, "
            f"{int(r['frames'])} frames: LogReader {r['logreader_s']:.3f} s, "
            f"`porpoise replay` {r['replay_s']:.3f} s |")


def _config(run: dict[str, Any]) -> str:
    """``model/lockstep``-like: which of the make_hil runs ``run`` is."""
    return f"{run.get('ecu_impl', '-')}/{run.get('mode', '-')}"


def _make_hil_runs(results: dict[str, Any]) -> list[dict[str, Any]]:
    """The make_hil runs of ``results`` (one run, a dict, in results written before the four
    configurations)."""
    runs = results.get("make_hil") or [{"ok": False, "reason": "not run"}]
    return [runs] if isinstance(runs, dict) else list(runs)


def _rss_rows(results: dict[str, Any]) -> list[str]:
    vm = results["peak_rss_mb_vm_hil"]
    return [
        f"| peak_rss_mb | {results['peak_rss_mb']:.0f} MB | - | this process: every in-process "
        "run above (offline, fixed point, python-control, replay, ECU) |",
        f"| peak_rss_mb (subprocesses) | {results['peak_rss_mb_subprocesses']:.0f} MB | - | "
        "the largest host subprocess (the pure-Python runs) |",
        f"| peak_rss_mb (VM HIL run) | {f'{vm:.0f} MB' if vm else 'not measured'} | - | the "
        "largest process of the lockstep run in the VM (logger, ECU, plant with its cosim "
        "and plots) |",
    ]


def write_markdown(results: dict[str, Any], path: Path) -> Path:
    """Write ``BENCHMARKS.md`` from :func:`run_benchmarks` results."""
    pc = results["python_control"]
    lines = [
        "# Benchmarks", "",
        f"Generated by `porpoise bench{' --quick' if results['quick'] else ''}` "
        f"(`make bench`) on {results['date']}.", "",
        f"- machine: {results['machine']}",
        "- versions: " + ", ".join(f"{k} {v}" for k, v in results["versions"].items()), "",
        "| figure | value | goal | how |", "|---|---|---|---|",
        f"| offline_x_realtime | {results['offline_x_realtime']:.0f} x | >= 200 x | "
        f"`{CL_SCENARIO}` closed loop, nonlinear plant + fixed-point firmware, 10 s at 10 kHz, "
        f"whole `simulate()`, one core, median of {int(results['offline']['runs'])} |",
        f"| offline_x_realtime_float | {results['offline_x_realtime_float']:.0f} x | - | "
        "the same run with the float reference controller |",
        f"| offline_x_realtime_pure_python | {results['offline_x_realtime_pure_python']:.1f} x "
        "| - | same source, `NUMBA_DISABLE_JIT=1` |",
        half_offline_row(results["half_offline"]),
        f"| firmware_step_us (compiled loop) | {results['firmware_step_us']['compiled_loop']:.3f}"
        " us | - | `fw_step_many`, 100k samples, RUN mode |",
        f"| firmware_step_us (compiled, called from Python) | "
        f"{results['firmware_step_us']['compiled_python_call']:.2f} us | - | one `fw_step` "
        "call per sample from a Python loop |",
        f"| firmware_step_us (pure Python) | {results['firmware_step_us']['pure_python']:.1f} us "
        "| - | `NUMBA_DISABLE_JIT=1` |",
        *schedule_rows(results["scheduled_step"], results["scheduled_offline"], CL_SCENARIO),
        *laser_rows(results["laser_step"], results["laser_offline"], results["campaign_rate"],
                    CL_SCENARIO),
        f"| offline_vs_python_control | {results['offline_vs_python_control']:.0f} x | >= 20 x | "
        f"`{OL_SCENARIO}` open loop, {pc['simulated_s']:g} s: python-control "
        f"{pc['python_control_wall_s']:.2f} s vs ours {pc['ours_wall_s']:.4f} s; floor "
        f"height deviation {pc['max_floor_height_deviation_m'] * 1e6:.2f} um |",
        _replay_row(results["replay"]),
        ecu_row(results["ecu_cycle"]),
        receive_path_row(results.get("c_receive_path")),
        plant_row(results["plant_cycle"]),
        *pil_rows(results.get("pil") or {"ok": None, "reason": "not run"}),
        *vcan_rows(results["hil_vs_pingpong_detail"]),
        *(row for m in _make_hil_runs(results) for row in make_hil_rows(m)),
        *socketpair_rows(results.get("realtime_socketpair") or {}),
        *_rss_rows(results), "",
        "Ratios are measured side by side in the same run on a shared, noisy machine.", "",
    ]
    path.write_text("\n".join(lines))
    return path

"""The benchmark helpers that need no VM: the nodes' per-cycle work and the ``hil_vs_pingpong``
summary.

The VM part itself runs only in ``porpoise bench`` (minutes).
"""

import json

import numpy as np
import pytest

from hil.bench.bus.vcan import summarise
from hil.bench.bus.vcan_rows import vcan_rows
from hil.bench.nodes import bench_ecu_cycle, bench_plant_cycle, ecu_row, plant_row
from hil.bench.report import _rss_rows


def test_ecu_cycle_times_the_run_path_per_frame():
    r = bench_ecu_cycle(n=300, repeats=2)
    assert r["frames"] == 300 and r["runs"] == 2
    assert 0 < r["min_us"] <= r["median_us"] < 10_000
    assert "ecu_cycle_us" in ecu_row(r)


def test_plant_cycle_times_both_parts_and_every_reply_is_applied():
    # 302 cycles: the first run's last reply carries counter 0, as the second run's first
    # does, so a receiver not reset by begin() would refuse it as repeated
    r = bench_plant_cycle(n=302, repeats=2)
    assert r["cycles"] == 302 and r["runs"] == 2 and r["missing_commands"] == 0
    assert 0 < r["reply_to_send_us"] < 10_000 and 0 < r["overlapped_us"] < 10_000
    assert plant_row(r).startswith("| plant_cycle_us |")


def _raw(pingpongs=(600.0, 400.0, 500.0, 300.0), hils=(350.0, 360.0),
         logged_rate=240.0, segment_ok=True, c_pingpongs=(4000.0, 3000.0, 5000.0, 400.0)):
    segs = [{"ok": segment_ok, "cycles": 5000, "cycles_per_s": h, "missing_commands": 0,
             "third": "none"} for h in hils]
    logged = {"ok": True, "cycles": 10_000, "cycles_per_s": logged_rate,
              "bit_identical_to_cosim": True, "peak_rss_mb": 310.0, "log_complete": True,
              "phases_s": {"start": 50.0, "loop": 25.5, "after": 12.0}}
    return {"pingpongs": [{"ok": True, "round_trips_per_s": p} for p in pingpongs],
            "c_pingpongs": [{"ok": True, "round_trips_per_s": p} for p in c_pingpongs],
            "segments": segs, "logged": logged}


def test_each_hil_rate_is_over_the_mean_of_the_pingpongs_around_it_and_the_median_reported():
    s = summarise(_raw(hils=(350.0, 360.0)))
    # segment 1 between 600 and 400, segment 2 between 400 and 500
    assert s["ratios"] == [pytest.approx(0.7), pytest.approx(0.8)]
    assert s["ratio"] == pytest.approx(0.75)
    assert s["logged_ratio"] == pytest.approx(240.0 / 400.0)  # between 500 and 300
    assert s["peak_rss_mb"] == 310.0 and s["bit_identical"] is True
    rows = [r for r in vcan_rows(s) if "| hil_vs_pingpong |" in r
            or "| hil_logged_vs_pingpong |" in r]
    assert rows[0].startswith("| hil_vs_pingpong | 0.75 |") and "0.70, 0.80" in rows[0]
    assert rows[1].startswith("| hil_logged_vs_pingpong | 0.60 |")


def test_the_c_pingpongs_are_the_reference_of_their_own_ratios_and_the_loop_phase_reported():
    s = summarise(_raw(hils=(350.0, 400.0)))
    # segment 1 between 4000 and 3000 C round trips/s, segment 2 between 3000 and 5000
    assert s["c_ratios"] == [pytest.approx(0.1), pytest.approx(0.1)]
    assert s["c_ratio"] == pytest.approx(0.1)
    assert s["c_logged_ratio"] == pytest.approx(240.0 / 2700.0)
    rows = vcan_rows(s)
    assert rows[0].startswith("| hil_vs_c_pingpong | 0.10 | >= 0.5 |")
    assert rows[3].startswith("| hil_logged_vs_c_pingpong | 0.09 | >= 0.4 |")
    assert rows[4].startswith("| make_hil_loop_s | 25.5 s | <= 30 s |")


def test_the_segments_beside_a_third_socket_are_reported_apart():
    raw = _raw(hils=(400.0, 300.0, 200.0), pingpongs=(500.0,) * 5,
               c_pingpongs=(4000.0,) * 5)
    for seg, third in zip(raw["segments"], ("none", "idle", "logger"), strict=True):
        seg["third"] = third
    raw["segments"][2]["log_cpu_s"] = 3.5
    s = summarise(raw)
    assert s["c_ratio"] == pytest.approx(0.1)  # the bare segment only
    assert s["c_by_third"] == {"none": pytest.approx(0.1), "idle": pytest.approx(0.075),
                               "logger": pytest.approx(0.05)}
    rows = vcan_rows(s)
    assert rows[1].startswith("| hil_idle_socket_vs_c_pingpong | 0.07 |")
    assert rows[2].startswith("| hil_logger_vs_c_pingpong | 0.05 |") and "3.5 s" in rows[2]


def test_a_c_pingpong_that_did_not_run_is_not_measured_and_says_why():
    raw = _raw()
    raw["c_pingpongs"] = [{"ok": False, "error": "no C ping-pong executable"}] * 4
    s = summarise(raw)
    assert s["c_ratio"] is None and s["ratio"] is not None
    assert vcan_rows(s)[0].startswith("| hil_vs_c_pingpong | not measured |")


def test_the_median_is_not_the_mean_one_outlier_segment_does_not_move_it():
    s = summarise(_raw(pingpongs=(500.0,) * 4, hils=(350.0, 1500.0, 360.0)))
    assert s["ratio"] == pytest.approx(360.0 / 500.0)


def test_failed_segments_are_not_measured_with_their_reason():
    raw = _raw(segment_ok=False)
    raw["segments"][0]["error"] = "plant exited with 1"
    s = summarise(raw)
    assert s["ratio"] is None and "plant exited with 1" in s["reason"]
    assert "not measured" in vcan_rows(s)[0]
    rows = _rss_rows({"peak_rss_mb": 300.0, "peak_rss_mb_subprocesses": 120.0,
                      "peak_rss_mb_vm_hil": None})
    assert len(rows) == 3 and "not measured" in rows[2]


def test_the_pil_rows_say_what_was_measured_or_why_not():
    from hil.bench.pil import pil_rows

    assert pil_rows({"ok": None, "reason": "skipped by --quick"}) == [
        "| pil_mismatches | not measured | 0 | skipped by --quick |"]
    rows = pil_rows({"ok": True, "mismatches": 0, "mismatches_vs_host": 0, "qemu": "7.2",
                     "frames": 100, "instructions_per_frame_median": 900.0,
                     "instructions_per_frame_max": 1100, "share_of_period_at_168mhz": 0.0655,
                     "text_bytes": 5000, "data_bytes": 0, "bss_bytes": 0, "stack_bytes": 160})
    assert rows[0].startswith("| pil_mismatches | 0 | 0 |")
    assert rows[1].startswith("| pil_instructions_per_frame | 900 median, 1100 max |")
    assert "6.5 %" in rows[1] or "6.6 %" in rows[1]
    assert "stack 160" in rows[2]
    kinds = pil_rows({"ok": True, "mismatches": 0, "mismatches_vs_host": 0, "qemu": "7.2",
                      "frames": 100, "instructions_per_frame_median": 900.0,
                      "instructions_per_frame_max": 1100, "share_of_period_at_168mhz": 0.0655,
                      "text_bytes": 5000, "data_bytes": 0, "bss_bytes": 0, "stack_bytes": 160,
                      "budget_instructions": 3360,
                      "instructions_per_frame": {"speed": {"worst": 158, "mean": 157.7,
                                                           "records": 103}},
                      "instructions_not_frames": {"sched_at": {"worst": 9099, "mean": 5489.1,
                                                               "records": 200}}})
    assert kinds[2].startswith("| pil_instructions_speed | 158 worst, 158 mean over 103 | "
                               "<= 3360 |")
    assert kinds[3].startswith("| pil_instructions_sched_at | 9099 worst, 5489 mean over 200 "
                               "| - (no frame) |")


def test_the_c_receive_path_is_timed_on_the_same_frames_with_the_same_answers():
    from pathlib import Path

    from hil.bench.bus.receive_path import bench_receive_path, receive_path_row

    log = Path(__file__).parent / "files" / "golden_barcelona.log.gz"
    r = bench_receive_path(log, repeats=1)
    assert r["frames"] == 10600 and r["answers_equal"] is True
    assert r["c_us"] > 0 and r["model_us"] > 0
    assert r["ratio"] == pytest.approx(r["c_us"] / r["model_us"])
    row = receive_path_row(r)
    assert row.startswith("| c_receive_path_vs_model | ") and "answers equal: True" in row


def test_a_log_with_more_than_one_run_is_refused_for_the_receive_path_timing(tmp_path):
    import can

    from hil.bench.bus.receive_path import _received_frames
    from hil.errors import BenchError
    from hil.frames.run_control import RunCommand, RunController

    log = tmp_path / "two.log"
    bus = can.Bus(interface="virtual", channel="two-runs", receive_own_messages=True)
    writer = can.Logger(str(log))
    ctl = RunController(bus)
    ctl.send(RunCommand.START, run_id=1)
    ctl.send(RunCommand.START, run_id=2)
    while (m := bus.recv(0.1)) is not None:
        writer(m)
    writer.stop()
    bus.shutdown()
    with pytest.raises(BenchError, match="expected one run"):
        _received_frames(log)


def _session(impl, *, lockstep_rate, realtime):
    return {"impl": impl, "ok": True, "realtime": realtime,
            "lockstep": {"ok": True, "cycles": 10000, "cycles_per_s": lockstep_rate,
                         "missing_commands": 0},
            "c_pingpongs_around": [4000.0, 6000.0], "pingpongs_around": [300.0, 500.0]}


def _rt(scale, *, valid, misses, missing=0):
    return {"time_scale": scale, "cycles": 4000, "target_cycles_per_s": scale * 1e4,
            "cycles_per_s": scale * 1e4 * 0.99, "deadline_misses": misses,
            "missing_commands": missing, "valid": valid, "reason": None,
            "latency_ms": {"p50": 0.5, "p99": 2.0, "max": 3.0}}


def test_each_ecu_session_is_over_its_own_pingpongs_and_the_held_scale_has_no_miss():
    from hil.bench.ecu_compare import ecu_rows, summarise_sessions

    c = _session("c", lockstep_rate=2500.0, realtime=[
        _rt(0.02, valid=True, misses=0), _rt(0.05, valid=True, misses=3),
        _rt(0.1, valid=False, misses=400)])
    model = _session("model", lockstep_rate=1500.0, realtime=[
        _rt(0.02, valid=False, misses=0, missing=90), _rt(0.05, valid=False, misses=900)])
    s = summarise_sessions([c, model])
    assert s[0]["hil_vs_c_pingpong"] == pytest.approx(0.5)
    assert s[0]["hil_vs_pingpong"] == pytest.approx(6.25)
    assert s[0]["held_time_scale"] == 0.02  # 0.05 was valid but missed 3 deadlines
    assert s[1]["held_time_scale"] is None
    rows = ecu_rows(s)
    assert any(r.startswith("| hil_vs_c_pingpong (ECU c) | 0.50 |") for r in rows)
    assert any(r.startswith("| realtime held (ECU model) | - |") for r in rows)
    assert sum(r.startswith("| realtime x") for r in rows) == 5


def test_a_failed_ecu_session_is_not_measured_with_its_reason():
    from hil.bench.ecu_compare import ecu_rows, summarise_sessions

    s = summarise_sessions([{"impl": "c", "ok": False, "error": "ReplyTimeoutError: gone"}])
    assert ecu_rows(s) == ["| hil_ecu_c | not measured | - | ReplyTimeoutError: gone |"]
    assert ecu_rows([]) == ["| hil_ecu_c_vs_model | not measured | - | the ECU sessions did "
                            "not run |"]


def test_a_realtime_sweep_run_paces_a_fresh_plant_at_its_own_scale():
    # the sweep's rows on python-can's virtual bus, the model ECU in a thread: each run is
    # its own plant node at its own scale (one ECU, a START per run, as in the VM)
    import threading
    import time

    import can

    from firmware_model.calibration import shipped_calibration
    from hil.bench.ecu_compare import realtime_config, realtime_cycles, realtime_run
    from hil.frames.run_control import (
        LoopMode,
        RunCommand,
        RunController,
        wait_for_calibration_id,
    )
    from hil.nodes.ecu import EcuNode

    buses = [can.Bus(interface="virtual", channel="sweep-rows") for _ in range(3)]
    ecu_bus, plant_bus, ctl_bus = buses
    ecu = EcuNode(bus=ecu_bus, calibration=shipped_calibration())
    thread = threading.Thread(target=ecu.serve, kwargs={"timeout_s": 10.0}, daemon=True)
    thread.start()
    ctl = RunController(ctl_bus)
    rows = []
    try:
        assert realtime_config(0.02).n_steps == realtime_cycles(0.02) == 800  # 4 s
        assert realtime_cycles(0.001) == 500 and realtime_cycles(1.0) == 10_000
        for i, scale in enumerate((0.05, 0.1), start=1):
            ctl.send(RunCommand.START, run_id=i, mode=LoopMode.REALTIME)
            wait_for_calibration_id(plant_bus, timeout_s=10.0)
            t0 = time.perf_counter()
            rows.append(realtime_run(plant_bus, time_scale=scale, cycles=100))
            assert time.perf_counter() - t0 >= 99 * 1e-4 / scale  # paced, not free-running
        ctl.send(RunCommand.STOP)
        thread.join(timeout=10.0)
    finally:
        for bus in buses:
            bus.shutdown()
    for row, scale in zip(rows, (0.05, 0.1), strict=True):
        assert row["time_scale"] == scale and row["cycles"] == 100
        assert row["target_cycles_per_s"] == pytest.approx(scale * 1e4)
        assert row["latency_ms"]["p50"] is not None and row["deadline_misses"] >= 0


def test_a_guest_cut_off_keeps_what_it_measured(tmp_path, monkeypatch):
    import json

    from hil.bench.bus import vcan

    class CutOffError(Exception):
        pass

    monkeypatch.setattr(vcan, "_c_pingpong", lambda exe: {"ok": True,
                                                         "round_trips_per_s": 4000.0})
    monkeypatch.setattr(vcan, "_pingpong", lambda folder, name: {"ok": True,
                                                                "round_trips_per_s": 400.0})
    monkeypatch.setattr(vcan, "_segment", lambda folder, name, third: {
        "ok": True, "cycles": 10000, "cycles_per_s": 3000.0, "third": third.value})

    def cut(folder):
        raise CutOffError  # the VM's timeout, as far as the guest can tell

    monkeypatch.setattr(vcan, "_logged_hil", cut)
    with pytest.raises(CutOffError):
        vcan.guest(tmp_path, c_pingpong=None, segments=3)
    raw = json.loads((tmp_path / "result.json").read_text())
    assert len(raw["segments"]) == 3 and len(raw["pingpongs"]) == 4
    assert raw["logged"]["ok"] is False and "cut off" in raw["logged"]["error"]
    s = summarise(raw)
    assert s["c_ratio"] == pytest.approx(0.75) and s["logged_ratio"] is None
    s["cut_off"] = "the VM run exited with 124 before its end"
    rows = vcan_rows(s)
    assert rows[-1].startswith("| vcan_run | cut off |")
    assert any(r.startswith("| hil_logged_vs_pingpong | not measured |") for r in rows)


@pytest.mark.parametrize("missing", [None, "ecu", "pingpong"])
def test_the_guests_c_executables_are_built_before_the_boot(monkeypatch, missing):
    """The guest's tree and cache are read-only: the C ECU must be in the cache at boot
    (a fresh machine's bench found none and its C ECU session exited with 2)."""
    import subprocess

    from firmware.build import ToolMissingError
    from hil.bench.bus import c_pingpong, vcan
    from hil.run import c_ecu_process
    from hil.vcan import vm_run as door

    events: list[str] = []

    def built(what):
        def build():
            if what == missing:
                raise ToolMissingError(f"no gcc for the {what}")
            events.append(what)
            return f"/cache/{what}"
        return build

    def boot(argv, **kw):
        events.append("boot")
        events.append(" ".join(argv))
        return None, subprocess.CompletedProcess(argv, 1, "", "no result")

    monkeypatch.setattr(c_pingpong, "build_c_pingpong", built("pingpong"))
    monkeypatch.setattr(c_ecu_process, "c_ecu_executable", built("ecu"))
    monkeypatch.setattr(door, "run_where_vcan", boot)
    said: list[str] = []
    rep = vcan.bench_hil_vs_pingpong(progress=said.append)
    assert rep["ratio"] is None and "not measured" in rep["reason"]
    boot_at = events.index("boot")
    if missing is None:
        assert events[:boot_at] == ["pingpong", "ecu"]
        assert "--c-pingpong /cache/pingpong" in events[boot_at + 1]
    elif missing == "ecu":
        assert events[:boot_at] == ["pingpong"]
        assert any("C ECU's session: not measured: no gcc for the ecu" in s for s in said)
    else:  # nothing C is measured, the rest still is
        assert events[:boot_at] == [] and "--c-pingpong" not in events[boot_at + 1]
        assert any("not measured: no gcc for the pingpong" in s for s in said)


def test_python_control_integrates_the_same_derivative_to_the_same_floor_height():
    """The python-control reference calls the plant's derivative with its every argument
    (a new plant input must reach it too, or the bench breaks only when it runs)."""
    from hil.bench.report import bench_python_control

    rep = bench_python_control(duration_s=0.05, repeats=1)
    assert rep["max_floor_height_deviation_m"] < 1e-6
    assert rep["python_control_wall_s"] > 0 and rep["ours_wall_s"] > 0


def test_the_scheduled_step_loop_steps_on_the_table_at_each_held_speed():
    from firmware_model.controller import fw_init, fw_step
    from firmware_model.schedule_artefact import shipped_schedule
    from firmware_model.schedule_cal import coefficients_at
    from hil.bench.schedule import fw_step_many_scheduled

    sched = shipped_schedule()
    tables, base = sched.tables(), sched.points[0].coefficients()
    n = 400
    acc = (2000 + np.arange(n) % 7 * 300).astype(np.int64)
    pot = (3748 - np.arange(n) % 5 * 200).astype(np.int64)
    speed = np.repeat([9000, 15000, 25000, 31000], n // 4).astype(np.int64)
    state, k = fw_init(sched.points[0])
    state.ticks[0] = k.warmup - 5
    out = np.empty(n, np.int64)
    fw_step_many_scheduled(state, acc, pot, speed, tables, base, out)
    ref, _ = fw_init(sched.points[0])
    ref.ticks[0] = k.warmup - 5
    want = [fw_step(ref, int(a), int(p), coefficients_at(tables, int(v), base))
            for a, p, v in zip(acc, pot, speed, strict=True)]
    assert out.tolist() == want and len(set(want)) > 10


def test_the_schedule_rows_give_both_ratios_and_their_goals():
    from hil.bench.schedule import schedule_rows

    step = {"ratio": 1.2, "samples": 1e5, "scheduled_us": 0.3, "unscheduled_us": 0.25,
            "scheduled_every_sample_us": 0.5, "ratio_every_sample": 2.0}
    rows = schedule_rows(step, {"ratio": 1.1, "scheduled_wall_s": 0.055,
                                "unscheduled_wall_s": 0.05}, "ramp:200:320:10")
    assert rows[0].startswith("| scheduled_step_vs_unscheduled | 1.20 | <= 2 |")
    assert rows[1].startswith("| scheduled_offline_vs_unscheduled | 1.10 | <= 1.5 |")


def _make_hil_summary(boot: float, start: float, after: float) -> dict:
    return {"phases_s": {"boot": boot, "start": start, "loop": 8.0, "after": after,
                         "total": boot + start + 8.0 + after},
            "start_up_s": {"ecu": {"imports": 0.1, "compiled_code": 4.0, "total": 4.1,
                                   "cpu_s": 3.9}},
            "after_s": {"teardown": 1.5, "finish": after - 1.5}, "cycles": 39111,
            "bit_identical_to_cosim": True, "log_complete": True}


@pytest.mark.parametrize(("boot", "start", "ratio"), [(16.3, 41.2, "2.53"), (20.0, 20.0, "1.00"),
                                                      (22.0, 11.0, "0.50")])
def test_the_make_hil_rows_give_start_over_boot_and_the_after_phase(boot, start, ratio):
    from hil.bench.make_hil import make_hil_rows, phases_of

    rows = make_hil_rows({"ok": True, "ecu_impl": "c",
                          **phases_of(_make_hil_summary(boot, start, 9.5))})
    assert rows[0].startswith(f"| make_hil_start_vs_boot | {ratio} | <= 1 | `porpoise hil "
                              "--ecu-impl c --mode lockstep`")
    assert "bit-identical: True" in rows[0]
    assert "ecu 4.1 s (imports 0.1, compiled_code 4.0, cpu_s 3.9)" in rows[0]
    assert rows[1].startswith("| make_hil_after_s | 9.5 s | <= 10 s | the same run: teardown "
                              "1.5 s (in the VM), finish 8.0 s")


@pytest.mark.parametrize(("mode", "rc", "whole"), [
    ("realtime", 1, True),  # x1 in the VM: invalid, its start-up measured all the same
    ("realtime", 2, False), ("lockstep", 1, False), ("lockstep", 0, True)])
def test_a_realtime_run_that_did_not_hold_its_rate_still_gives_its_phases(monkeypatch, mode,
                                                                          rc, whole):
    import subprocess

    from hil.bench import make_hil

    summary = {**_make_hil_summary(15.0, 30.0, 4.0), "realtime_valid": False}

    def run(cmd, **kwargs):
        assert cmd[cmd.index("--mode") + 1] == mode
        return subprocess.CompletedProcess(cmd, rc, stdout=json.dumps(summary) + "\n",
                                           stderr="porpoise hil: below 95 %\n")

    monkeypatch.setattr(make_hil.subprocess, "run", run)
    m = make_hil.bench_make_hil(progress=lambda _: None, ecu_impl="model", mode=mode)
    assert m["ok"] is whole
    rows = make_hil.make_hil_rows(m)
    if whole:
        assert rows[0].startswith("| make_hil_start_vs_boot | 2.00 | <= 1 | `porpoise hil "
                                  f"--ecu-impl model --mode {mode}`")
        assert ("realtime valid: False" in rows[0]) is (mode == "realtime")
    else:
        assert rows[0] == ("| make_hil_start_vs_boot | not measured | <= 1 | `--ecu-impl "
                           f"model --mode {mode}`: porpoise hil: below 95 % |")


def test_the_bench_runs_the_four_configurations(monkeypatch):
    from hil.bench import make_hil

    seen = []
    monkeypatch.setattr(make_hil, "bench_make_hil", lambda *, progress, ecu_impl, mode:
                        seen.append((ecu_impl, mode)) or {"ok": False, "ecu_impl": ecu_impl})
    assert len(make_hil.bench_make_hil_all(progress=lambda _: None)) == 4
    assert sorted(seen) == sorted({(e, m) for e in ("model", "c")
                                   for m in ("lockstep", "realtime")})


def test_a_make_hil_run_on_a_host_with_vcan_has_no_ratio_and_a_failed_one_says_why():
    from hil.bench.make_hil import make_hil_rows, phases_of

    assert phases_of(_make_hil_summary(0.0, 3.0, 4.0))["start_vs_boot"] is None
    rows = make_hil_rows({"ok": False, "error": "the VM did not start"})
    assert rows == ["| make_hil_start_vs_boot | not measured | <= 1 | the VM did not start |",
                    "| make_hil_after_s | not measured | <= 10 s | the VM did not start |"]


def test_each_session_spec_names_its_rows_and_its_guest_command():
    from hil.bench.ecu_compare import SESSIONS, SessionSpec
    from hil.config.pacing import Pace

    assert [s.label for s in SESSIONS] == ["c", "model", "c, busy-poll, spin",
                                           "model, busy-poll, spin"]
    spec = SessionSpec("model", busy_poll=True, pace=Pace.SPIN)
    assert spec.argv() == ["--ecu", "model", "--pace", "spin", "--busy-poll"]
    assert SessionSpec("c").argv() == ["--ecu", "c", "--pace", "sleep"]


def test_the_half_car_row_is_its_loop_over_the_quarter_cars_side_by_side():
    from hil.bench.half import GOAL, bench_half_offline, half_offline_row

    r = bench_half_offline(scenario="ramp:250:300:1", repeats=1)
    walls = r["median_wall_s"]
    assert r["ratio"] == pytest.approx(walls["half"] / walls["quarter"])
    assert r["simulated_s"] == pytest.approx(1.0 + 50 / 3.6 / 5.0, abs=2e-4)  # run-up at 5 m/s^2
    assert r["x_realtime"]["half"] == pytest.approx(r["simulated_s"] / walls["half"])
    row = half_offline_row(r)
    assert row.startswith(f"| half_offline_vs_quarter | {r['ratio']:.2f} | <= {GOAL:g} |")

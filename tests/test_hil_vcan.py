"""The HIL over a real SocketCAN vcan0: two processes, lockstep, bit-identical to the cosim;
and the run's log played back with can-utils' ``canplayer`` against a live ECU process.

Both are steps of the one vcan session (tests/vcan_session.py): one VM boot where the kernel
has no CAN (these machines, and so CI), the host on a kernel with vcan. Runs alone (``make
test`` runs the ``vcan`` marker after the parallel suite).
"""

import json
import subprocess
import sys
from pathlib import Path

import pytest
from vcan_session import LASER_ECU_IMPLS, laser_step

ROOT = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.vcan


def _assert_replays_whole(log: Path, *options: str, cycles: int) -> None:
    """``porpoise replay LOG`` passes: no mismatch, the whole run, every cycle checked."""
    r = subprocess.run([sys.executable, "-m", "hil", "replay", str(log), *options, "--json"],
                       cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-2000:]
    replayed = json.loads(r.stdout)
    assert replayed["mismatches"] == 0 and replayed["complete"] is True
    assert replayed["frames_checked"] == cycles


def test_lockstep_over_vcan0_is_bit_identical_to_the_cosimulation(vcan_session):
    summary = vcan_session.report("hil")
    # inside the session's place vcan0 is up, and the command found it through the door
    assert "bus: vcan0 exists on the host" in vcan_session.stderr("hil")
    # the loop ran there, the co-simulation check and the plot here (tests/vcan_session.py)
    assert "host: co-simulation of the same run" in vcan_session.stderr("hil")
    assert set(summary["phases_s"]) == {"boot", "start", "loop", "after", "total"}
    assert summary["interface"] == "socketcan" and summary["channel"] == "vcan0"
    assert summary["mode"] == "lockstep"
    assert summary["cycles"] == 17_000  # 1.7 s of simulated time, more than the 1 s asked
    assert summary["bit_identical_to_cosim"] is True
    assert summary["ecu_rejected_frames"] == 0
    # the log is whole: the kernel dropped nothing, and it holds what vcan0 carried
    assert summary["log_complete"] is True and summary["log_dropped"] == 0
    assert summary["log_frames"] == summary["log_bus_frames"] > 2 * summary["cycles"]
    log = Path(summary["log"])
    assert log.exists() and log.stat().st_size > 100_000
    first = log.read_text().splitlines()[:3]
    assert all(line.startswith("(") and "vcan0" in line for line in first)
    # the log (can-utils' candump -L inside the VM) replays through the firmware bit for bit
    _assert_replays_whole(log, cycles=17_000)


def test_the_log_plays_with_canplayer_against_a_live_ecu_process(vcan_session):
    rep = vcan_session.report("play")
    lines = (vcan_session.out / "short.log").read_text().splitlines()
    commands = sum(" 010#" in ln for ln in lines)
    assert rep["player"] == "canplayer" and rep["channel"] == "vcan0" and rep["speed"] == 1.0
    assert rep["frames_played"] == sum(" 020#" in ln or " 040#" in ln for ln in lines)
    assert rep["commands_checked"] == commands > 2000
    assert rep["mismatches"] == 0 and rep["missing"] == 0 and rep["unexpected"] == 0
    assert rep["ecu"]["ecu"] == "porpoise ecu process"
    # at speed 1 canplayer keeps the logged timing but for the pauses longer than
    # --max-gap, which it shortens and reports (the plant's START before an ECU still
    # loading its code: 1.36 s once): the play lasts at least the span of the frames it
    # sent, read here from the log itself (a property of the VM's speed, not fixed)
    played = [float(ln.split(")")[0].lstrip("(")) for ln in lines
              if " 020#" in ln or " 040#" in ln]
    gaps = rep["shortened_gaps"]
    assert all(g["gap_s"] > g["played_s"] == rep["max_gap_s"] for g in gaps)
    cut = sum(g["gap_s"] - g["played_s"] for g in gaps)
    assert rep["log_span_s"] == pytest.approx(played[-1] - played[0] - cut, abs=1e-6)
    assert rep["wall_s"] >= rep["log_span_s"] > 0
    seconds = [vcan_session.seconds(s) for s in ("hil", "play")]
    print(f"in the VM: HIL step {seconds[0]} s, play step {seconds[1] - seconds[0]} s; "
          f"play: {json.dumps(rep)}")


def test_a_starved_logger_is_reported_and_its_log_called_incomplete(vcan_session):
    assert vcan_session.rc("starved") == 0, vcan_session.stderr("starved")[-4000:]
    summary = json.loads((vcan_session.out / "starved" / "latest" / "summary.json").read_text())
    assert summary["log_complete"] is False and summary["log_dropped"] > 0
    assert "dropped" in summary["log_incomplete_reason"]
    assert summary["log_frames"] + summary["log_dropped"] == summary["log_bus_frames"]


def _frames_by_id(log: Path) -> dict[int, list[bytes]]:
    """Every frame of a candump log, per identifier, in order, as python-can reads it."""
    import can

    out: dict[int, list[bytes]] = {}
    for msg in can.LogReader(str(log)):
        out.setdefault(msg.arbitration_id, []).append(bytes(msg.data))
    return out


def test_the_raw_path_and_python_cans_put_the_same_frames_on_vcan0(vcan_session):
    raw = vcan_session.report("hil")
    assert vcan_session.rc("hil-python-can") == 0, vcan_session.stderr("hil-python-can")[-3000:]
    run = (vcan_session.out / "hil-python-can" / "latest").resolve()
    ref = json.loads((run / "summary.json").read_text())
    assert raw["frame_path"] == "raw" and raw["ecu_process"]["frame_path"] == "raw"
    assert ref["frame_path"] == "python-can" and ref["ecu_process"]["frame_path"] == "python-can"
    assert ref["log_complete"] is True and raw["log_complete"] is True
    got, want = _frames_by_id(Path(raw["log"])), _frames_by_id(run / "can.log")
    run_control = 0x40  # the plant repeats START until the ECU answers: timing, not content
    got.pop(run_control), want.pop(run_control)
    assert sorted(got) == sorted(want)
    for ident, frames in want.items():
        assert got[ident] == frames, f"0x{ident:03X}: the two paths' frames differ"
    assert len(got[0x20]) == len(got[0x10]) == raw["cycles"] == 17_000
    print(f"frames per second: raw {raw['cycles_per_s']:.0f}, python-can "
          f"{ref['cycles_per_s']:.0f} cycles/s")


def test_the_c_pingpong_measures_vcan0s_round_trips(vcan_session):
    rep = vcan_session.report("c-pingpong")
    assert rep["round_trips"] == 5000 and rep["round_trips_per_s"] > 0
    assert 0 < rep["median_us"] <= rep["p99_us"]


def test_the_c_ecu_executable_runs_the_loop_over_vcan0_bit_identically(vcan_session):
    summary = vcan_session.report("hil-c")
    assert summary["ecu_impl"] == "c" and summary["ecu_process"]["impl"] == "c"
    assert summary["bit_identical_to_cosim"] is True
    assert summary["cycles"] == 17_000 and summary["ecu_rejected_frames"] == 0
    assert summary["ecu_process"]["cycles"] == 17_000
    assert summary["log_complete"] is True
    # its frames are the model ECU's, byte for byte (the same run on the same plant)
    model = vcan_session.report("hil")
    got, want = _frames_by_id(Path(summary["log"])), _frames_by_id(Path(model["log"]))
    for ident in (0x010, 0x100):  # ActuatorCmd, EcuStatus
        assert got[ident] == want[ident], f"0x{ident:03X}: the C ECU's frames differ"
    # CalibrationId: one per START the ECU saw (the plant repeats START every second until
    # an answer comes), so compared as answers, not counted
    assert got[0x700] and set(got[0x700]) == set(want[0x700]), "CalibrationId differs"
    print(f"C ECU: {summary['cycles_per_s']:.0f} cycles/s, model ECU "
          f"{model['cycles_per_s']:.0f} (both raw path, logged)")


SPEED_ID, ECU_SPEED_ID = 0x030, 0x110  # VehicleSpeed, EcuSpeed (can_dbc/porpoise.dbc)
LASER_ID, ECU_LASER_ID = 0x050, 0x120  # LaserHeight, EcuLaser


def test_the_c_ecu_executable_with_the_laser_is_bit_identical_over_vcan0(vcan_session):
    """``--sensors acc,pot,laser --ecu-impl c``: the C ECU's laser step on the plant's
    LaserHeight frames, bit-identical to the co-simulation with the laser firmware."""
    from firmware.laser_header import shipped_laser_hash32

    summary = vcan_session.report("hil-laser-c")
    assert summary["bit_identical_to_cosim"] is True, vcan_session.stderr("hil-laser-c")[-3000:]
    assert summary["ecu_impl"] == "c" and summary["ecu_process"]["laser"] is True
    assert summary["cycles"] == 17_000 and summary["ecu_rejected_frames"] == 0
    # a reading every 10 cycles, delivered 35 cycles after its measurement (plant_sim/laser.py)
    assert 0 < summary["ecu_process"]["laser_frames"] <= (17_000 - 35 - 1) // 10 + 1
    assert summary["log_complete"] is True
    frames = _frames_by_id(Path(summary["log"]))
    assert len(frames[LASER_ID]) == summary["ecu_process"]["laser_frames"]
    assert len(frames[ECU_LASER_ID]) == len(frames[0x100])  # after every EcuStatus
    cal_id = frames[0x700][0]
    assert int.from_bytes(bytes(cal_id[:4]), "little") == shipped_laser_hash32()


def test_a_scheduled_run_over_vcan0_is_bit_identical_and_its_log_replays(vcan_session):
    summary = vcan_session.report("hil-sched")
    assert summary["bit_identical_to_cosim"] is True, vcan_session.stderr("hil-sched")[-3000:]
    assert summary["cycles"] == 14_000 and summary["ecu_rejected_frames"] == 0
    assert summary["schedule_kmh"] == [100.0, 200.0, 300.0]
    assert summary["ecu_process"]["scheduled"] is True
    assert summary["ecu_process"]["speed"]["stale"] == 0
    assert summary["log_complete"] is True
    frames = _frames_by_id(Path(summary["log"]))
    assert len(frames[SPEED_ID]) == 140  # one every 10 ms, from cycle 0
    assert len(frames[ECU_SPEED_ID]) == 141  # every 10 ms, and STOP's
    held = [f[0] + 256 * f[1] for f in frames[ECU_SPEED_ID]]
    assert held[0] < 20_000 < held[-1]  # it crossed the grid point
    _assert_replays_whole(Path(summary["log"]), "--schedule", cycles=14_000)


def test_the_c_ecu_runs_the_schedule_over_vcan0_as_the_model_does(vcan_session):
    summary = vcan_session.report("hil-sched-c")
    assert summary["bit_identical_to_cosim"] is True, vcan_session.stderr("hil-sched-c")[-3000:]
    assert summary["ecu_impl"] == "c" and summary["ecu_process"]["scheduled"] is True
    assert summary["cycles"] == 14_000 and summary["ecu_rejected_frames"] == 0
    model = vcan_session.report("hil-sched")
    got, want = _frames_by_id(Path(summary["log"])), _frames_by_id(Path(model["log"]))
    for ident in (0x010, 0x100, ECU_SPEED_ID):
        assert got[ident] == want[ident], f"0x{ident:03X}: the C ECU's frames differ"
    # CalibrationId answers each START, and the plant repeats START every second until one
    # comes: how many depends on when each ECU began to serve, not on its firmware
    assert got[0x700] and set(got[0x700]) == set(want[0x700]), "CalibrationId differs"



LASER_ID, ECU_LASER_ID = 0x050, 0x120  # LaserHeight, EcuLaser (can_dbc/porpoise.dbc)


@pytest.mark.parametrize("impl", LASER_ECU_IMPLS)
def test_a_laser_run_over_vcan0_is_bit_identical_and_its_log_replays(vcan_session, impl):
    """LaserHeight over vcan0 on the compiled wire loops (the plant's and the laser ECU's):
    every command the co-simulation's; the log replays bit for bit on the laser firmware.
    Parametrised over the ECU implementation (tests/vcan_session.py ``LASER_ECU_IMPLS``)."""
    import shlex

    from hil.cli import build_parser
    from hil.config.run_config import hil_config

    name, argv = laser_step(impl)
    cycles = hil_config(build_parser().parse_args(shlex.split(argv))).n_steps  # its pre-roll
    summary = vcan_session.report(name)
    assert summary["ecu_impl"] == impl and summary["frame_path"] == "raw"
    assert summary["ecu_process"]["frame_path"] == "raw"
    assert summary["cycles"] == cycles and summary["ecu_rejected_frames"] == 0
    assert summary["log_complete"] is True
    laser = summary["ecu_process"]["laser"]
    assert not any(laser["rejected"].values())
    frames = _frames_by_id(Path(summary["log"]))
    assert len(frames[LASER_ID]) > 1000  # a reading every 10 cycles, after its latency
    assert len(frames[ECU_LASER_ID]) == cycles // 100 + 1  # every 10 ms, and STOP's
    # every process runs the shipped laser firmware (hil/loop/laser_artefact.py): designed in
    # the guest it had another hash than the host's and 142 of 25 111 commands differed
    assert summary["bit_identical_to_cosim"] is True, summary.get("cosim_comparison")
    _assert_replays_whole(Path(summary["log"]), "--sensors", "acc,pot,laser", cycles=cycles)

"""``porpoise play`` on python-can's virtual bus: a recorded run's frames played at their
timing against a live ECU thread, every answer compared with the log.

The runs are recorded in the tests' own folder (tests/replay_logs.py). The SocketCAN side
(``canplayer`` onto vcan0 against a ``porpoise ecu`` process) runs in tests/test_hil_vcan.py,
inside the VM.
"""

import json
import os
from pathlib import Path

import pytest
from golden_logs import edit_payload
from replay_logs import CAL, record

from hil.cli import main

IDENT = f"700#{CAL.hash32.to_bytes(4, 'little').hex().upper()}"  # the log's CalibrationId


@pytest.fixture(scope="module")
def run_log(tmp_path_factory) -> list[str]:
    """The candump lines of a 10 600-cycle lockstep run (1 s of warm-up), START to STOP."""
    path = tmp_path_factory.mktemp("run") / "run.log"
    record(path, hold_s=1.0, duration_s=0.06)
    return path.read_text().splitlines()


def _write(tmp_path: Path, lines: list[str], name: str = "run.log") -> Path:
    path = tmp_path / name
    path.write_text("\n".join(lines) + "\n")
    return path


def _play(capsys, *argv):
    code = main(["play", *map(str, argv), "--interface", "virtual", "--json"])
    out, err = capsys.readouterr()
    return code, (json.loads(out) if out else None), err


def _ids(lines: list[str], frame_id: str) -> list[int]:
    return [i for i, ln in enumerate(lines) if f" {frame_id}#" in ln]


def _played(lines: list[str]) -> list[str]:
    """The lines of the frames that drive the ECU's answers: SensorData and RunControl."""
    return [ln for ln in lines if " 020#" in ln or " 040#" in ln]


@pytest.fixture(scope="module")
def short(run_log) -> list[str]:
    """The first ~1900 cycles of the run (no STOP: the log ends mid-run)."""
    return run_log[:4000]


def test_a_recorded_run_plays_against_a_live_ecu_and_every_command_matches(
        run_log, tmp_path, capsys):
    code, rep, err = _play(capsys, _write(tmp_path, run_log))
    assert code == 0, err
    assert rep["player"] == "python-can" and rep["interface"] == "virtual"
    assert rep["frames_played"] == len(_played(run_log))
    assert rep["commands_checked"] == len(_ids(run_log, "010")) > 10_000
    assert rep["mismatches"] == 0 and rep["missing"] == 0 and rep["unexpected"] == 0
    assert rep["first_mismatch"] is None
    # played at the logged timing; the span is the recording's wall time, whatever this
    # machine's speed (a fast one records the 10 600 cycles in under 0.5 s)
    assert rep["wall_s"] >= rep["log_span_s"] > 0.0
    assert 0 <= rep["lag_ms"]["p50"] <= rep["lag_ms"]["max"]
    assert all(g["gap_s"] > rep["max_gap_s"] == g["played_s"] for g in rep["shortened_gaps"])


def test_a_tampered_command_is_a_mismatch_exit_1(short, tmp_path, capsys):
    lines = list(short)
    i = _ids(lines, "010")[1500]
    edited = bytearray()

    def flip_force_bit(data: bytearray) -> None:
        data[4] ^= 0x01  # one bit of the force
        edited[:] = data

    lines[i] = edit_payload(lines[i], flip_force_bit)
    code, rep, _ = _play(capsys, _write(tmp_path, lines))
    assert code == 1
    assert rep["mismatches"] == 1 and rep["missing"] == 0
    first = rep["first_mismatch"]
    assert first["index"] == 1500 and first["signal"] in ("ActuatorCmd_Force",
                                                            "ActuatorCmd_CRC")
    assert first["cycle"] == int.from_bytes(edited[2:4], "little")


def _answer_to_no_cycle(lines: list[str]) -> list[str]:
    last = _ids(lines, "010")[-1]

    def echo_no_cycle(data: bytearray) -> None:
        data[2:4] = (0xFFFF).to_bytes(2, "little")  # the echo of a cycle never played

    return [*lines[:last + 1], edit_payload(lines[last], echo_no_cycle), *lines[last + 1:]]


@pytest.mark.parametrize(
    ("edit", "missing", "unexpected"),
    [(_answer_to_no_cycle, 1, 0),
     (lambda ls: [ln for i, ln in enumerate(ls) if i != _ids(ls, "010")[500]], 0, 1)],
    ids=["logged-answer-never-sent", "answer-not-in-the-log"],
)
def test_answers_missing_or_not_logged_exit_1(short, tmp_path, capsys, edit, missing,
                                              unexpected):
    code, rep, _ = _play(capsys, _write(tmp_path, edit(list(short))))
    assert code == 1 and rep["mismatches"] == 0
    assert rep["missing"] == missing and rep["unexpected"] == unexpected


def test_the_issues_29_bit_sensor_frame_is_refused_live_as_in_the_replay(short, tmp_path,
                                                                          capsys):
    lines = list(short)
    i = _ids(lines, "020")[1000]
    stamp, iface, frame = lines[i].split(" ")[:3]
    lines[i] = f"{stamp} {iface} 00000020#{frame.split('#')[1]}"
    path = _write(tmp_path, lines)
    code, rep, _ = _play(capsys, path)
    assert code == 1 and rep["missing"] == 1 and rep["mismatches"] > 100
    assert main(["replay", str(path), "--json", "--allow-partial"]) == 1  # a mismatch too
    replayed = json.loads(capsys.readouterr().out)
    assert replayed["first_rejected"]["verdict"] == "identifier_kind"
    assert replayed["mismatches"] > 100


def test_speed_scales_the_timing_and_a_log_may_end_without_stop(short, tmp_path, capsys):
    path = _write(tmp_path, short)
    code, fast, err = _play(capsys, path, "--speed", "4", "--max-gap", "100")
    assert code == 0, err
    code, slow, err = _play(capsys, path, "--speed", "0.5", "--max-gap", "100")
    assert code == 0, err
    assert fast["shortened_gaps"] == slow["shortened_gaps"] == []
    assert slow["log_span_s"] == pytest.approx(8 * fast["log_span_s"], rel=1e-6)
    assert slow["wall_s"] >= slow["log_span_s"]
    assert slow["commands_checked"] == len(_ids(short, "010"))
    assert slow["unexpected"] == 0 and slow["after_log_end"] <= 1  # cut mid-cycle


def _pause(lines: list[str], at: int, pause_s: float) -> list[str]:
    """Every frame from line ``at`` on, ``pause_s`` later."""
    out = list(lines)
    for k in range(at, len(out)):
        stamp, rest = out[k].split(" ", 1)
        out[k] = f"({float(stamp[1:-1]) + pause_s:.6f}) {rest}"
    return out


@pytest.mark.parametrize("max_gap", [0.05, 0.2])
def test_a_long_pause_is_shortened_to_max_gap_and_reported(short, tmp_path, capsys, max_gap):
    at = _ids(short, "020")[1200]
    code, rep, err = _play(capsys, _write(tmp_path, _pause(short, at, 3.0)), "--max-gap",
                           max_gap)
    assert code == 0, err
    pauses = [g for g in rep["shortened_gaps"] if g["line"] == at + 1]
    assert len(pauses) == 1 and pauses[0]["frame"] == at
    assert pauses[0]["gap_s"] == pytest.approx(3.0, abs=0.01) and pauses[0]["played_s"] == max_gap
    assert rep["max_gap_s"] == max_gap and rep["wall_s"] < 3.0  # never the whole pause
    assert rep["log_span_s"] <= rep["wall_s"]


def test_a_pause_just_under_max_gap_is_played_as_logged(short, tmp_path, capsys):
    at = _ids(short, "020")[1200]
    code, rep, err = _play(capsys, _write(tmp_path, _pause(short, at, 0.29)), "--max-gap",
                           "0.3")
    assert code == 0, err
    assert all(g["line"] != at + 1 for g in rep["shortened_gaps"])


@pytest.mark.parametrize("back_s", [1e-6, 0.5])
def test_timestamps_that_run_backwards_exit_2_naming_the_line(short, tmp_path, capsys,
                                                              back_s):
    """Among the frames played: the ECU's answers are not played, and candump may log one a
    little after a later frame (docs/can-logs.md), which a play need not refuse."""
    lines = list(short)
    at = _ids(lines, "020")[700]
    prev = max(i for i in range(at) if lines[i] in _played(lines[at - 5:at]))
    before = float(lines[prev].split(" ")[0][1:-1])
    _stamp, rest = lines[at].split(" ", 1)
    lines[at] = f"({before - back_s:.6f}) {rest}"
    path = _write(tmp_path, lines)
    code, rep, err = _play(capsys, path)
    assert code == 2 and rep is None and len(err.strip().splitlines()) == 1
    assert f"{path}:{at + 1}: frame {at}: timestamp" in err and "run backwards" in err
    assert f"({path}:{prev + 1}: frame {prev})" in err


def test_an_answer_logged_after_a_later_frame_is_no_error(short, tmp_path, capsys):
    lines = list(short)
    answer = _ids(lines, "010")[700]
    after = float(lines[answer + 1].split(" ")[0][1:-1])
    lines[answer] = f"({after + 1e-6:.6f}) " + lines[answer].split(" ", 1)[1]
    code, _rep, err = _play(capsys, _write(tmp_path, lines))
    assert code == 0, err


def test_equal_timestamps_are_not_backwards(short, tmp_path, capsys):
    lines = list(short)
    at = _ids(lines, "020")[700]
    lines[at] = lines[at - 1].split(" ")[0] + " " + lines[at].split(" ", 1)[1]
    code, _, err = _play(capsys, _write(tmp_path, lines))
    assert code == 0, err


@pytest.mark.parametrize(
    ("make", "needle"),
    [
        (lambda ls, d: d / "missing.log", "no such log file"),
        (lambda ls, d: d, "is a directory, expected a log file"),
        (lambda ls, d: _write(d, [*ls[:300], ls[300][:15], *ls[301:]]),
         ":301: expected a candump line"),
        (lambda ls, d: _write(d, [ln.replace(IDENT, "700#00000000") for ln in ls]),
         "made with calibration 0x00000000"),
        (lambda ls, d: _write(d, [ln for ln in ls if " 020#" not in ln]),
         "no SensorData frames"),
        (lambda ls, d: _write(d, [ln for i, ln in enumerate(ls) if i != _ids(ls, "020")[900]]),
         "frames missing or reordered"),
    ],
    ids=["no-file", "directory", "broken-line", "other-calibration", "no-sensor-frames",
         "missing-frame"],
)
def test_unusable_input_exits_2_with_one_line(short, tmp_path, capsys, make, needle):
    code, rep, err = _play(capsys, make(list(short), tmp_path))
    assert code == 2 and rep is None
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert needle in err


@pytest.mark.parametrize(
    ("extra", "needle"),
    [(["--player", "canplayer"], "canplayer plays onto SocketCAN only"),
     (["--speed", "0"], "--speed must be a finite number > 0, got 0.0"),
     (["--max-gap", "0"], "--max-gap must be a finite number of seconds > 0, got 0.0"),
     (["--max-gap", "-1"], "--max-gap must be a finite number of seconds > 0, got -1.0"),
     (["--max-gap", "nan"], "--max-gap must be a finite number of seconds > 0, got nan")],
)
def test_bad_options_exit_2(short, tmp_path, capsys, extra, needle):
    code, rep, err = _play(capsys, _write(tmp_path, short), *extra)
    assert code == 2 and rep is None and needle in err


def test_the_command_lines_max_gap_default_is_the_plays():
    from hil.cli.play import MAX_GAP_S as CLI_DEFAULT
    from hil.logs.play import MAX_GAP_S

    assert CLI_DEFAULT == MAX_GAP_S


def test_the_canplayer_file_holds_the_plant_frames_as_logged(short, tmp_path, monkeypatch):
    """canplayer itself needs SocketCAN (tests/test_hil_vcan.py); here a stand-in on PATH
    checks what it is given: the interface mapping and a candump file of exactly the
    SensorData and RunControl frames, with the six-decimal timestamps canplayer insists
    on."""
    from hil.logs.play import make_plan, play_canplayer

    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    stub = bin_dir / "canplayer"
    stub.write_text(f'#!/bin/sh\necho "$@" > {tmp_path}/args\ncp "$2" {tmp_path}/played\n')
    stub.chmod(0o755)
    monkeypatch.setenv("PATH", f"{bin_dir}{os.pathsep}{os.environ['PATH']}")
    plan = make_plan(_write(tmp_path, short), calibration=CAL, speed=1.0, max_gap_s=100.0)
    assert play_canplayer(plan, "vcan0", tmp_path) == len(plan.frames)
    args = (tmp_path / "args").read_text().split()
    iface = short[0].split(" ")[1]
    assert args[0] == "-I" and args[2] == f"vcan0={iface}"
    played = (tmp_path / "played").read_text().splitlines()
    assert [p.split()[1:3] for p in played] == [ln.split()[1:3] for ln in _played(short)]
    assert all(p.index(")") - p.index(".") == 7 for p in played)

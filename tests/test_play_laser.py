"""``porpoise play`` of a laser run's log on python-can's virtual bus: its LaserHeight frames
played with its SensorData and RunControl frames, at their timing, against a live laser ECU
thread, every answer compared with the log; a changed reading in the log changes the live
answers (so the played readings are the ones the ECU steps on)."""

from __future__ import annotations

import json
from pathlib import Path

import can
import pytest

from firmware_model.tuning import SensorSet
from hil.cli import main
from hil.config.laser_config import default_laser_config, laser_firmware_from
from hil.frames.codec import LaserStatus, loop_codec
from hil.logger.bus_log import BusLog
from hil.loop.simulation import ControllerKind, SimConfig
from hil.nodes.session import run_pair
from plant_sim.laser import LaserSpec
from plant_sim.scenarios import parse_scenario

CODEC = loop_codec()
LASER = f" {CODEC.laser_id:03X}#"
SENSOR, RUN_CONTROL, ACTUATOR = (f" {i:03X}#" for i in (CODEC.sensor_id, 0x040,
                                                         CODEC.actuator_id))


@pytest.fixture(scope="module")
def laser_log(tmp_path_factory) -> Path:
    """A laser lockstep run with dropouts on the virtual bus, logged (candump), on the
    firmware ``porpoise play --sensors acc,pot,laser`` builds (the defaults')."""
    from argparse import Namespace

    firmware = laser_firmware_from(Namespace(sensors=SensorSet.ACC_POT_LASER.value))
    assert firmware is not None
    cfg = SimConfig(profile=parse_scenario("const:240"), duration_s=0.05, hold_s=1.0,
                    controller=ControllerKind.FIXED, sensor_set=SensorSet.ACC_POT_LASER,
                    laser=LaserSpec(dropout_rate_hz=20.0))
    assert cfg.laser_tuning == default_laser_config().laser_tuning
    path = tmp_path_factory.mktemp("laser-play") / "laser.log"
    channel = "laser-play-log"
    with can.Bus(interface="virtual", channel=channel) as bus:
        log = BusLog(bus=bus, path=path)
        try:
            run_pair(cfg, calibration=firmware.calibration, laser=firmware, channel=channel)
        finally:
            log.stop()
    return path


def _play(capsys, log: Path, *argv: str):
    code = main(["play", str(log), "--interface", "virtual", *argv, "--json"])
    out, err = capsys.readouterr()
    return code, (json.loads(out) if out else None), err


def test_a_laser_log_plays_its_laser_frames_against_a_live_laser_ecu(laser_log, capsys):
    lines = laser_log.read_text().splitlines()
    code, rep, err = _play(capsys, laser_log, "--sensors", "acc,pot,laser")
    assert code == 0, err
    played = sum(any(t in ln for t in (SENSOR, RUN_CONTROL, LASER)) for ln in lines)
    readings = sum(LASER in ln for ln in lines)
    assert readings > 1000 and rep["frames_played"] == played
    assert rep["commands_checked"] == sum(ACTUATOR in ln for ln in lines) > 10_000
    assert rep["mismatches"] == 0 and rep["missing"] == 0 and rep["unexpected"] == 0
    assert rep["ecu"]["laser"]["invalid"] > 0  # the dropouts' readings reached the live ECU


def test_a_changed_laser_reading_is_a_mismatch_exit_1(laser_log, tmp_path, capsys):
    lines = laser_log.read_text().splitlines()
    laser_lines = [i for i, ln in enumerate(lines) if LASER in ln]
    i = laser_lines[len(laser_lines) // 2]
    head, rest = lines[i].rsplit("#", 1)
    data, _, flags = rest.partition(" ")
    reading = CODEC.decode_laser(bytes.fromhex(data))
    new = CODEC.encode_laser(counter=reading.counter, height=reading.height_counts + 300,
                             status=LaserStatus.VALID)  # CRC and counter kept right
    lines[i] = f"{head}#{new.hex().upper()}" + (f" {flags}" if flags else "")
    changed = tmp_path / "changed.log"
    changed.write_text("\n".join(lines) + "\n")
    code, rep, _ = _play(capsys, changed, "--sensors", "acc,pot,laser")
    assert code == 1 and rep["mismatches"] > 0 and rep["first_mismatch"] is not None


def test_a_laser_log_is_played_against_the_laser_ecu_without_being_told(laser_log, capsys):
    """``--sensors`` left out: the log's (it has LaserHeight frames)."""
    code, rep, _ = _play(capsys, laser_log)
    assert code == 0 and rep["mismatches"] == 0


def test_a_laser_log_against_the_study_firmware_is_exit_2_with_the_hint(laser_log, capsys):
    code, rep, err = _play(capsys, laser_log, "--sensors", "acc,pot")
    assert code == 2 and rep is None
    assert err.count("\n") == 1 and "--sensors acc,pot,laser" in err
    code, _, err = _play(capsys, laser_log, "--sensors", "acc,pot,laser", "--schedule")
    assert code == 2 and err.count("\n") == 1 and "--schedule" in err


def test_the_vm_rerun_keeps_the_laser_option():
    from hil.cli import build_parser
    from hil.cli.play import _vm_argv

    args = build_parser().parse_args(["play", "x.log", "--sensors", "acc,pot,laser"])
    argv = _vm_argv(args)
    assert argv[argv.index("--sensors") + 1] == "acc,pot,laser"
    study = _vm_argv(build_parser().parse_args(["play", "x.log", "--sensors", "acc,pot"]))
    assert study[study.index("--sensors") + 1] == "acc,pot"  # settled: the VM plays the same

"""Which firmware a command runs when ``--sensors`` is left out (hil/config/sensor_choice.py):
the shipped laser design, the study's beside an option of the study's firmware alone, a
log's own for ``replay`` and ``play``; a given ``--sensors`` always wins."""

from __future__ import annotations

import can
import pytest

from can_dbc import Frame, load_database
from can_dbc.database import message
from hil.cli import build_parser
from hil.config.sensor_choice import settle_sensors

LASER, STUDY = "acc,pot,laser", "acc,pot"


def _settled(argv: list[str]) -> str:
    args = build_parser().parse_args(argv)
    settle_sensors(args)
    return args.sensors


@pytest.mark.parametrize("argv", [
    ["sim", "--scenario", "const:250:0.1"], ["cosim"], ["hil"],
    ["plant", "--scenario", "const:250:0.1"], ["ecu"],
    ["design"], ["campaign"], ["check"], ["check", "--robust"], ["calibrate"],
    ["hil", "--mode", "realtime", "--frame-path", "python-can"],  # its plant sends LaserHeight
    ["hil", "--mode", "realtime", "--interface", "virtual", "--frame-path", "auto"],
    ["ecu", "--impl", "c"],  # the C ECU executable has the laser
])
def test_left_out_the_shipped_laser_design_runs(argv):
    assert _settled(argv) == LASER


@pytest.mark.parametrize("argv", [
    ["hil", "--schedule"], ["ecu", "--calibration", "cal.json"],
    ["plant", "--scenario", "const:250:0.1", "--schedule"],
    ["check", "--method", "tustin"], ["check", "--plot", "b.png"],
    ["calibrate", "--method", "tustin"], ["calibrate", "--schedule", "150,250"],
    ["design", "--schedule", "150,250"],
    ["hil", "--mode", "realtime", "--interface", "socketcan", "--frame-path", "auto"],
    ["hil", "--mode", "realtime"],  # `make hil MODE=realtime`: vcan0's compiled loops
    ["hil", "--mode", "realtime", "--interface", "fd", "--frame-path", "auto"],
])
def test_an_option_of_the_study_firmware_alone_chooses_the_study_design(argv):
    assert _settled(argv) == STUDY


@pytest.mark.parametrize("told", [STUDY, LASER])
@pytest.mark.parametrize("argv", [["hil"], ["check", "--plot", "b.png"], ["hil", "--schedule"]])
def test_a_given_sensors_always_wins(argv, told):
    assert _settled([*argv, "--sensors", told]) == told


def test_a_command_without_sensors_gets_none():
    args = build_parser().parse_args(["busload"])
    settle_sensors(args)
    assert not hasattr(args, "sensors")


def _log(path, ids):
    with can.Logger(path) as log:
        for i, frame_id in enumerate(ids):
            log.on_message_received(can.Message(arbitration_id=frame_id, data=bytes(8),
                                                is_extended_id=False, timestamp=i * 1e-4))
    return path


@pytest.mark.parametrize("command", ["replay", "play"])
def test_replay_and_play_take_the_sensors_of_their_log(tmp_path, command):
    db = load_database()
    sensor = message(db, Frame.SENSOR_DATA).frame_id
    laser = message(db, Frame.LASER_HEIGHT).frame_id
    with_laser = _log(tmp_path / "l.log", [sensor, laser, sensor])
    without = _log(tmp_path / "s.log", [sensor, sensor, laser | 0x400])  # not this DBC's ID
    assert _settled([command, str(with_laser)]) == LASER
    assert _settled([command, str(without)]) == STUDY
    assert _settled([command, str(with_laser), "--sensors", STUDY]) == STUDY


def test_a_log_that_cannot_be_read_is_an_error_of_the_command(tmp_path, capsys):
    from hil.cli import main

    assert main(["replay", str(tmp_path / "missing.log")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "missing.log" in err[0]


def test_a_command_line_parsed_without_main_is_settled_where_it_is_read():
    """A run's finish parses its own command line (tests/vcan_session.py's finish on the
    host): the run's config, the laser decision and the nodes' options settle it alike."""
    from firmware_model.tuning import SensorSet
    from hil.cli.options import firmware_argv
    from hil.config.laser_config import wants_laser
    from hil.config.run_config import hil_config

    for argv, want in ((["hil"], SensorSet.ACC_POT_LASER),
                       (["hil", "--schedule"], SensorSet.ACC_POT),
                       (["hil", "--sensors", STUDY], SensorSet.ACC_POT)):
        parse = build_parser().parse_args
        assert hil_config(parse(argv)).sensor_set is want
        assert wants_laser(parse(argv)) is (want is SensorSet.ACC_POT_LASER)
        out = firmware_argv(parse(argv))
        assert out[out.index("--sensors") + 1] == want.value

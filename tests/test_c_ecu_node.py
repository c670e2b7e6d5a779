"""The C ECU node (firmware/host/porpoise_ecu_node.c) against the Python ECU node
(hil/nodes/ecu.py), frame for frame, on the host.

The host kernel has no AF_CAN: the C node takes one end of a datagram socket pair
(``--fd``), whose datagrams are the kernel's ``can_frame`` bytes; what it writes is compared
byte for byte with python-can's ``build_can_frame`` of what the Python node sends. On vcan0
the C node runs in the vcan session.
"""

from __future__ import annotations

import json
import re
import socket
import subprocess
import time

import can
import pytest
from bad_frames import KINDS, sensor_frame
from can.interfaces.socketcan.socketcan import build_can_frame
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from can_dbc import Frame, load_database
from can_dbc.database import DBC_VERSION, e2e_data_id, message, version_numbers
from firmware import package_dir
from firmware.build import Artefact, build
from firmware_model.calibration import shipped_calibration
from hil.frames.acceptance import RUN_CONTROL_MAX_DELTA
from hil.frames.codec import loop_codec
from hil.frames.null_bus import NullBus
from hil.frames.run_control import LoopMode, RunCommand, RunController
from hil.nodes.ecu import EcuNode

CAL = shipped_calibration()
CODEC = loop_codec()
DB = load_database()


@pytest.fixture(scope="module")
def exe():
    return build(Artefact.ECU_NODE)


def _defines(name: str, folder: str = "host") -> dict[str, int]:
    text = (package_dir(folder) / name).read_text()
    pattern = r"#define (PORPOISE_\w+) (0x[0-9A-Fa-f]+|\d+)u"
    return {m[1]: int(m[2], 0) for m in re.finditer(pattern, text)}


def test_the_c_nodes_identifiers_and_version_are_the_dbcs():
    d = _defines("porpoise_can_ids.h")
    for frame, key in ((Frame.ACTUATOR_CMD, "ACTUATOR_CMD"), (Frame.SENSOR_DATA, "SENSOR_DATA"),
                       (Frame.VEHICLE_SPEED, "VEHICLE_SPEED"), (Frame.RUN_CONTROL, "RUN_CONTROL"),
                       (Frame.ECU_STATUS, "ECU_STATUS"), (Frame.ECU_SPEED, "ECU_SPEED"),
                       (Frame.ECU_LASER, "ECU_LASER"), (Frame.LASER_HEIGHT, "LASER_HEIGHT"),
                       (Frame.PLANT_TRUTH, "PLANT_TRUTH"),
                       (Frame.CALIBRATION_ID, "CALIBRATION_ID")):
        assert d[f"PORPOISE_ID_{key}"] == message(DB, frame).frame_id, key
    assert len(DB.messages) == 10  # every frame of the DBC is known to the node
    ctl = message(DB, Frame.RUN_CONTROL)
    assert d["PORPOISE_RUN_CONTROL_DLC"] == ctl.length
    assert d["PORPOISE_RUN_CONTROL_DATA_ID"] == e2e_data_id(ctl)
    assert d["PORPOISE_ECU_STATUS_DLC"] == message(DB, Frame.ECU_STATUS).length
    assert d["PORPOISE_ECU_SPEED_DLC"] == message(DB, Frame.ECU_SPEED).length
    assert e2e_data_id(message(DB, Frame.ECU_SPEED)) is None  # no E2E on a status frame
    # the frames the firmware checks itself (porpoise_codec.h): DLCs and E2E data IDs
    codec = _defines("porpoise_codec.h", "include")
    for frame, key in ((Frame.SENSOR_DATA, "SENSOR"), (Frame.ACTUATOR_CMD, "ACTUATOR"),
                       (Frame.VEHICLE_SPEED, "VEHICLE_SPEED")):
        assert codec[f"PORPOISE_{key}_DLC"] == message(DB, frame).length, key
        assert codec[f"PORPOISE_{key}_DATA_ID"] == e2e_data_id(message(DB, frame)), key
    assert d["PORPOISE_CALIBRATION_ID_DLC"] == message(DB, Frame.CALIBRATION_ID).length
    assert d["PORPOISE_RUN_CONTROL_MAX_DELTA"] == RUN_CONTROL_MAX_DELTA
    assert {c: d[f"PORPOISE_CMD_{c.name}"] for c in RunCommand} == {c: c.value for c in RunCommand}
    assert (d["PORPOISE_DBC_MAJOR"], d["PORPOISE_DBC_MINOR"], d["PORPOISE_DBC_PATCH"]) == \
        version_numbers(DBC_VERSION)


class _Control:
    """RunControl frames as the harness sends them (E2E counter, CRC)."""

    def __init__(self) -> None:
        self.bus = NullBus()
        self.ctl = RunController(self.bus)

    def frame(self, command: RunCommand) -> can.Message:
        self.ctl.send(command, run_id=1, mode=LoopMode.LOCKSTEP)
        return self.bus.sent[-1]


def _python_ecu(frames: list[can.Message]) -> tuple[list[bytes], dict]:
    bus = NullBus()
    ecu = EcuNode(bus=bus, calibration=CAL)
    for m in frames:
        if ecu.handle(m) is RunCommand.STOP:
            ecu.send_status()  # as serve() does
            break
    r = ecu.sensor_rx.rejected
    return [build_can_frame(m) for m in bus.sent], {
        "cycles": ecu.stats.cycles, "frames_received": ecu.stats.frames_received,
        "ignored": ecu.stats.ignored, "run_controls": ecu.stats.run_controls,
        "run_control_rejected": ecu.stats.run_control_rejected,
        "rejected_frames": {k.value: v for k, v in r.items()}}


def _c_ecu(exe, frames: list[can.Message], *extra: str) -> tuple[list[bytes], dict]:
    a, b = socket.socketpair(socket.AF_UNIX, socket.SOCK_DGRAM)
    with a, b:
        proc = subprocess.Popen([str(exe), "--fd", str(b.fileno()), "--timeout", "1", *extra],
                                pass_fds=[b.fileno()], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
        for m in frames:
            a.send(build_can_frame(m))
        out, err = proc.communicate(timeout=60)
        assert proc.returncode == 0, err
        a.setblocking(False)
        sent = []
        try:
            while True:
                sent.append(a.recv(72))
        except BlockingIOError:
            pass
    rep = json.loads(out.strip().splitlines()[-1])
    return sent, {k: rep[k] for k in ("cycles", "frames_received", "ignored", "run_controls",
                                      "run_control_rejected", "rejected_frames")}


WEIGHTED = ("", "", *KINDS)  # good frames three times as likely as each bad kind


def _run(kinds: list[str], *, controls: dict[int, RunCommand]) -> list[can.Message]:
    """START, then sensor frames of ``kinds`` with RunControl frames at the given places,
    then STOP."""
    ctl = _Control()
    frames = [ctl.frame(RunCommand.START)]
    for k, kind in enumerate(kinds):
        if k in controls:
            frames.append(ctl.frame(controls[k]))
        frames.append(sensor_frame(k, kind))
    frames.append(ctl.frame(RunCommand.STOP))
    return frames


def test_a_clean_run_of_250_frames_is_the_python_nodes_byte_for_byte(exe):
    frames = _run([""] * 250, controls={})
    want, want_stats = _python_ecu(frames)
    got, got_stats = _c_ecu(exe, frames)
    assert got == want
    assert got_stats == want_stats
    ids = [int.from_bytes(f[:4], "little") for f in got]
    assert ids.count(CODEC.actuator_id) == 250 and ids.count(0x100) == 3  # 2 + at STOP
    assert ids[0] == 0x700  # the CalibrationId first


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(kinds=st.lists(st.sampled_from(WEIGHTED), min_size=0, max_size=220),
       controls=st.dictionaries(st.integers(0, 220),
                                st.sampled_from((RunCommand.NOP, RunCommand.RESET,
                                                 RunCommand.START)), max_size=3))
def test_any_run_with_bad_frames_and_resets_is_the_python_nodes(exe, kinds, controls):
    frames = _run(kinds, controls=controls)
    want, want_stats = _python_ecu(frames)
    got, got_stats = _c_ecu(exe, frames)
    assert got == want
    assert got_stats == want_stats


def test_a_busy_polling_c_ecu_is_the_python_nodes_byte_for_byte(exe):
    """``--busy-poll``: the executable polls its socket (``recv`` with ``MSG_DONTWAIT``)
    instead of blocking in its read; the same frames, and without a STOP its idle timeout
    still ends it."""
    frames = _run([""] * 250, controls={})
    want, want_stats = _python_ecu(frames)
    got, got_stats = _c_ecu(exe, frames, "--busy-poll")
    assert got == want and got_stats == want_stats
    t0 = time.perf_counter()
    idle, _ = _c_ecu(exe, frames[:-1], "--busy-poll")  # no STOP: the 1 s timeout ends it
    assert time.perf_counter() - t0 >= 1.0
    assert idle == want[:-1]  # all but the last EcuStatus, which answers the STOP


def test_status_each_frame_follows_every_sensor_frame_answered_or_refused(exe):
    # the fault harness's lockstep with the executable: one EcuStatus per SensorData frame
    # of the run; what else it sends is the Python node's, frame for frame
    kinds = ["", "crc", "dlc", ""] + [""] * 100
    frames = _run(kinds, controls={})
    got, stats = _c_ecu(exe, frames, "--status-each-frame")
    ids = [int.from_bytes(f[:4], "little") for f in got]
    status, act = message(DB, Frame.ECU_STATUS).frame_id, CODEC.actuator_id
    assert ids[:8] == [0x700, act, status, status, status, act, status, act]
    assert ids.count(status) == len(kinds) + 1  # + the last one at STOP
    want, want_stats = _python_ecu(frames)
    assert [f for f in got if int.from_bytes(f[:4], "little") != status] == [
        f for f in want if int.from_bytes(f[:4], "little") != status]
    assert stats == want_stats
    state_of = message(DB, Frame.ECU_STATUS)
    refused = [state_of.decode(f[8:16], decode_choices=False) for f in got[3:5]]
    assert [r["EcuStatus_RejBadCrc"] for r in refused] == [1, 1]
    assert [r["EcuStatus_RejBadDlc"] for r in refused] == [0, 1]


def test_refused_run_control_frames_are_counted_and_ignored(exe):
    ctl = _Control()
    start = ctl.frame(RunCommand.START)
    repeated = start  # the same counter again: E2E refuses it
    bad_crc = can.Message(arbitration_id=start.arbitration_id, is_extended_id=False,
                          data=bytes([start.data[0] ^ 1]) + bytes(start.data[1:]))
    short = can.Message(arbitration_id=start.arbitration_id, is_extended_id=False,
                        data=bytes(start.data[:6]))
    frames = [start, repeated, bad_crc, short, sensor_frame(0), ctl.frame(RunCommand.STOP)]
    want, want_stats = _python_ecu(frames)
    got, got_stats = _c_ecu(exe, frames)
    assert got == want and got_stats == want_stats
    assert got_stats["run_control_rejected"] == 3


def test_it_refuses_bad_arguments_with_its_usage(exe):
    done = subprocess.run([str(exe)], capture_output=True, text=True, check=False)
    assert done.returncode == 2 and "usage: porpoise_ecu_node" in done.stderr
    done = subprocess.run([str(exe), "no-such-can9"], capture_output=True, text=True,
                          check=False)
    assert done.returncode == 2 and "porpoise_ecu_node" in done.stderr


def test_porpoise_ecu_impl_c_refuses_a_bus_it_cannot_open_and_another_calibration(
        tmp_path, capsys):
    from hil.cli import main

    assert main(["ecu", "--impl", "c", "--interface", "virtual", "--channel", "x"]) == 2
    assert "expected --interface socketcan" in capsys.readouterr().err
    from dataclasses import replace

    path = tmp_path / "other.json"
    path.write_text(replace(CAL, warmup=CAL.warmup + 1).to_json())
    assert main(["hil", "--ecu-impl", "c", "--calibration", str(path), "--vm", "never"]) == 2
    assert "runs the calibration it was built with" in capsys.readouterr().err

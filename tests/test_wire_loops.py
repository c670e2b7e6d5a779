"""The nodes' compiled wire loops (hil/tasks/plant_wire.py, hil/tasks/ecu_wire.py) against
python-can's path, on the host.

The host kernel has no AF_CAN: a datagram socket pair carries the kernel's ``can_frame``
bytes instead, and a relay between the two nodes records every datagram each one wrote, so
the frames compared are the bytes the compiled code put on the socket. python-can's path
runs on its virtual bus, its frames turned into the same bytes by python-can's own
``build_can_frame`` (tests/wire_runs.py). On vcan0 the two paths are compared in the vcan
session.
"""

from __future__ import annotations

import can
import numpy as np
import pytest
from bad_frames import KINDS, sensor_frame
from ecu_paths import python_can_ecu, wire_ecu
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from wire_runs import python_can_run, raw_run

from firmware_model.calibration import shipped_calibration
from firmware_model.schedule_artefact import shipped_schedule
from hil.frames.codec import Rejection, loop_codec
from hil.frames.port import BusPort, FramePath, open_port
from hil.loop.simulation import ControllerKind, SimConfig, held_speed
from hil.nodes.ecu import EcuNode
from hil.nodes.session import (
    compare_with_cosim,
    cosim_reference,
    run_socket_pair,
    scheduled_config,
)
from plant_sim.atmosphere import Atmosphere
from plant_sim.environment import Environment
from plant_sim.kerbs import parse_kerb
from plant_sim.scenarios import parse_scenario
from plant_sim.wind import Wind

CAL = shipped_calibration()
SCHEDULE = shipped_schedule()
CODEC = loop_codec()


def _config(**kw) -> SimConfig:
    base = {"profile": parse_scenario("barcelona-straight"), "duration_s": 0.1, "hold_s": 1.2,
            "controller": ControllerKind.FIXED}
    return SimConfig(**{**base, **kw})


def test_on_a_bus_without_a_can_socket_the_nodes_keep_python_can():
    bus = can.Bus(interface="virtual", channel="wire-fallback")
    try:
        assert isinstance(open_port(bus), BusPort)
        assert isinstance(open_port(bus, FramePath.PYTHON_CAN), BusPort)
        assert EcuNode(bus=bus, calibration=CAL).port.path == "python-can"
    finally:
        bus.shutdown()


def test_the_command_line_offers_every_frame_path():
    from hil.cli.options import FRAME_PATHS

    assert tuple(p.value for p in FramePath) == FRAME_PATHS


WINDY_KERB = Environment(wind=Wind(headwind_mps=8.0), atmosphere=Atmosphere(altitude_m=760.0),
                         kerbs=(parse_kerb("flat25@0.02"),))


@pytest.mark.parametrize("env", [Environment(), WINDY_KERB], ids=["study", "wind-air-kerb"])
def test_the_wire_loops_are_bit_identical_to_the_cosimulation(env):
    cfg = _config(environment=env)
    report, ecu = run_socket_pair(cfg, calibration=CAL)
    assert report.frame_path == "raw"
    ref = cosim_reference(cfg, calibration=CAL)
    assert compare_with_cosim(report.commands, ref).bit_identical
    assert np.array_equal(report.result.floor_height_m, ref.floor_height_m)
    assert np.any(report.commands != 0)
    assert ecu.stats.cycles == cfg.n_steps and report.actuator["missing_commands"] == 0


@pytest.mark.parametrize("schedule", [None, SCHEDULE], ids=["unscheduled", "scheduled"])
def test_both_paths_put_the_same_bytes_on_the_wire_for_a_whole_run(schedule):
    cfg = _config(duration_s=0.05, hold_s=1.1)  # past the warm-up: the firmware acts
    raw, ref = raw_run(cfg, schedule), python_can_run(cfg, schedule)
    assert sorted(raw) == sorted(ref)
    for ident in ref:
        assert raw[ident] == ref[ident], f"0x{ident:03X}: the frames differ"
    assert len(raw[CODEC.sensor_id]) == len(raw[CODEC.actuator_id]) == cfg.n_steps
    speeds = len(raw.get(CODEC.speed_id, []))  # one every 100 cycles, in a scheduled run
    assert speeds == (0 if schedule is None else -(-cfg.n_steps // 100))


def test_the_scheduled_wire_loops_are_bit_identical_to_the_cosimulation():
    cfg = _config(profile=parse_scenario("ramp:190:215:0.5"), duration_s=0.5, hold_s=1.1)
    report, ecu = run_socket_pair(cfg, calibration=CAL, schedule=SCHEDULE)
    ref = cosim_reference(cfg, calibration=CAL, schedule=SCHEDULE)
    assert compare_with_cosim(report.commands, ref).bit_identical
    held = held_speed(scheduled_config(cfg, SCHEDULE))
    assert held[0] < 20000 < held[-1]  # it crossed a grid point
    assert ecu.scheduled is not None and ecu.scheduled.report() == {
        "held": int(held[-1]), "stale": 0, "timeouts": 0, "implausible": 0}
    assert ecu.stats.speed_frames == -(-cfg.n_steps // 100)
    unscheduled = cosim_reference(cfg, calibration=CAL)
    assert np.any(unscheduled.commands != ref.commands)  # the schedule did act


# -- bad frames: the ECU's wire loop judges them as python-can's path does -----------------
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.sampled_from(KINDS), min_size=1, max_size=160))
def test_bad_frames_on_the_wire_are_judged_as_on_python_cans_path(kinds):
    frames = [sensor_frame(k, kind) for k, kind in enumerate(kinds)]
    ref, ref_sent = python_can_ecu(frames)
    got, got_sent = wire_ecu(frames)
    assert got_sent == ref_sent
    assert got.sensor_rx.rejected == ref.sensor_rx.rejected
    for name in ("cycles", "frames_received", "ignored", "run_controls"):
        assert getattr(got.stats, name) == getattr(ref.stats, name), name
    assert np.array_equal(got.supervisor.st, ref.supervisor.st)


@pytest.mark.parametrize("kind", KINDS[1:])
def test_each_bad_frame_kind_alone_between_good_ones(kind):
    frames = [sensor_frame(0), sensor_frame(1, kind), sensor_frame(2)]
    ref, ref_sent = python_can_ecu(frames)
    got, got_sent = wire_ecu(frames)
    assert got_sent == ref_sent and got.sensor_rx.rejected == ref.sensor_rx.rejected
    assert got.stats.ignored == ref.stats.ignored


def test_the_wire_loop_skips_other_nodes_frames_and_sends_its_status_without_python():
    """PlantTruth (another node's frame) between SensorData frames is counted and skipped in
    compiled code, and the EcuStatus due every 2nd answer here is sent by the loop itself
    (the bytes cantools encodes for the node's state): the loop returns only at a frame of no
    node (an unknown identifier), with every sensor frame answered."""
    import socket

    from can.interfaces.socketcan.socketcan import build_can_frame

    from can_dbc import Frame, load_database
    from can_dbc.database import message
    from hil.frames.null_bus import NullBus
    from hil.frames.raw_port import RawPort
    from hil.tasks.ecu_wire import EcuWireStatus

    status_msg = message(load_database(), Frame.ECU_STATUS)
    frames = [sensor_frame(0), sensor_frame(1, "other-node"), sensor_frame(1),
              sensor_frame(2, "other-node"), sensor_frame(2, "other-node"), sensor_frame(2),
              sensor_frame(3)]
    a, b = socket.socketpair(socket.AF_UNIX, socket.SOCK_DGRAM)
    with a, b:
        ecu = EcuNode(bus=NullBus(keep_sent=False), calibration=CAL, use_port=RawPort(sock=b))
        ecu.reset()
        a.recv(72)  # its CalibrationId
        ecu.sensor_rx.rejected[Rejection.BAD_CRC] = 4097  # wraps to 1 in its 12 bits
        for m in [*frames, sensor_frame(4, "unknown")]:
            a.send(build_can_frame(m))
        wire = ecu._wire
        assert wire is not None
        ecu._sync_rej()
        status, _, answered = wire(b.fileno(), *ecu._wire_args(), CODEC.sensor_id,
                                   ecu._wire_rx, ecu._wire_tx, *ecu._report_args(), 0, 2, 0)
        assert (EcuWireStatus(status), answered, int(ecu._skipped[0])) == (
            EcuWireStatus.OTHER, 4, 3)
        a.setblocking(False)
        out = list(iter(lambda: _recv(a), None))
    ids = [int.from_bytes(f[:4], "little") for f in out]
    assert ids == [CODEC.actuator_id, CODEC.actuator_id, status_msg.frame_id] * 2
    assert status_msg.decode(out[-1][8:16], decode_choices=False) == {
        "EcuStatus_State": ecu.state.value, "EcuStatus_Saturated": 0,
        "EcuStatus_LastFault": 0, "EcuStatus_FaultCount": 0, "EcuStatus_RejBadCrc": 1,
        "EcuStatus_RejBadDlc": 0, "EcuStatus_RejUnknownId": 0, "EcuStatus_RejWrongSeq": 0}
    assert list(ecu._skip_ids) == sorted(ecu.acceptance.other_node_ids())
    assert CODEC.sensor_id not in ecu._skip_ids


def _recv(sock) -> bytes | None:
    try:
        return sock.recv(72)
    except BlockingIOError:
        return None


@pytest.mark.parametrize("kinds", [("", "other-node", "", "crc", "", "unknown", "")])
def test_a_busy_polling_ecu_answers_as_the_blocking_one(kinds):
    """``busy_poll``: the wire loop polls its socket (no blocking read); it answers, counts
    and refuses every frame as python-can's path does."""
    frames = [sensor_frame(k, kind) for k, kind in enumerate(kinds)]
    ref, ref_sent = python_can_ecu(frames)
    got, got_sent = wire_ecu(frames, make=lambda bus, port: EcuNode(
        bus=bus, calibration=CAL, use_port=port, busy_poll=True))
    assert got.busy_poll and got_sent == ref_sent
    assert got.sensor_rx.rejected == ref.sensor_rx.rejected
    for name in ("cycles", "frames_received", "ignored"):
        assert getattr(got.stats, name) == getattr(ref.stats, name), name


def test_the_spinning_read_gives_up_after_its_timeout():
    import socket
    import time

    from hil.frames.wire_clock import wire_spin_read

    a, b = socket.socketpair(socket.AF_UNIX, socket.SOCK_DGRAM)
    with a, b:
        buf = np.zeros(16, dtype=np.uint8)
        wire_spin_read(b.fileno(), buf, 1)  # compiled before it is timed
        t0 = time.perf_counter()
        assert wire_spin_read(b.fileno(), buf, 20_000_000) == -1
        assert time.perf_counter() - t0 >= 0.02
        a.send(bytes(range(16)))
        assert wire_spin_read(b.fileno(), buf, 20_000_000) == 16
        assert list(buf) == list(range(16))


def test_the_c_ecu_is_handed_busy_poll(monkeypatch):
    """``porpoise ecu --impl c --busy-poll`` runs the executable with ``--busy-poll``
    (tests/test_c_ecu_node.py runs it so)."""
    import subprocess

    from hil.cli import build_parser
    from hil.run import c_ecu_process
    from hil.run.start_trace import StartTrace

    ran = []
    monkeypatch.setattr(c_ecu_process, "c_ecu_executable", lambda: "porpoise_ecu_node")
    monkeypatch.setattr(c_ecu_process.subprocess, "run", lambda cmd, **kw: (
        ran.append(cmd), subprocess.CompletedProcess(cmd, 0, stdout='{"cycles": 0}\n'))[1])
    for extra, want in (([], False), (["--busy-poll"], True)):
        args = build_parser().parse_args(["ecu", "--impl", "c", "--sensors", "acc,pot",
                                          "--channel", "vcan0", *extra])
        c_ecu_process.run_c_ecu(args, trace=StartTrace(path=None))
        assert ("--busy-poll" in ran[-1]) is want

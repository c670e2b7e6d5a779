"""``--interface fd`` (hil/frames/fd_bus.py): the nodes on an AF_UNIX socket pair carrying
``can_frame`` records, no kernel CAN; its realtime run between two processes
(hil/bench/bus/socketpair_rt.py)."""

from __future__ import annotations

import socket
import threading

import can
import pytest
from can.interfaces.socketcan.socketcan import build_can_frame

from firmware_model.calibration import shipped_calibration
from hil.frames.fd_bus import FdBus, FdBusError, node_bus
from hil.frames.port import open_port
from hil.frames.raw_port import RawPort
from hil.frames.run_control import LoopMode, RunCommand, RunController, wait_for_calibration_id
from hil.loop.simulation import ControllerKind, SimConfig
from hil.nodes.ecu import ecu_node
from hil.nodes.plant import PlantNode
from hil.nodes.session import compare_with_cosim, cosim_reference
from plant_sim.scenarios import parse_scenario


@pytest.fixture
def pair():
    a, b = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
    buses = (FdBus(a.detach()), FdBus(b.detach()))
    yield buses
    for bus in buses:
        bus.shutdown()


@pytest.mark.parametrize("msg", [
    can.Message(arbitration_id=0x10, data=bytes(range(6)), is_extended_id=False),
    can.Message(arbitration_id=0x1ABCDE, data=b"\x01", is_extended_id=True),
    can.Message(arbitration_id=0x20, is_remote_frame=True, dlc=8, is_extended_id=False),
    can.Message(arbitration_id=0x7FF, data=b"", is_extended_id=False)])
def test_a_frame_crosses_as_python_cans_own_can_frame_bytes(pair, msg):
    tx, rx = pair
    tx.send(msg)
    got = rx.recv(1.0)
    assert got is not None and got.equals(msg, timestamp_delta=None, check_channel=False)
    raw = socket.socket(fileno=rx.socket.fileno())  # the bytes, as python-can packs them
    try:
        tx.send(msg)
        assert raw.recv(72) == build_can_frame(msg)
    finally:
        raw.detach()


def test_the_nodes_take_the_raw_path_on_it(pair):
    assert isinstance(open_port(pair[0]), RawPort)


def test_a_closed_other_end_reads_as_no_frame(pair):
    tx, rx = pair
    tx.shutdown()
    assert rx.recv(0.5) is None


@pytest.mark.parametrize("channel", ["x", "9999"])
def test_a_channel_that_is_no_inherited_socket_is_refused(channel):
    with pytest.raises(FdBusError, match="expected --channel to be an inherited socket"):
        node_bus("fd", channel)


def test_a_file_that_is_no_datagram_socket_is_refused(tmp_path):
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
        fd = s.fileno()
        with pytest.raises(FdBusError, match="expected an AF_UNIX SOCK_SEQPACKET"):
            FdBus(fd)


def _config(duration_s: float) -> SimConfig:
    return SimConfig(profile=parse_scenario("barcelona-straight"), duration_s=duration_s,
                     hold_s=1.2, controller=ControllerKind.FIXED)


@pytest.mark.parametrize("mode", [LoopMode.LOCKSTEP, LoopMode.REALTIME])
def test_a_run_with_run_control_over_the_pair(pair, mode):
    # the ECU in a thread on one end; START, the CalibrationId, the run and STOP on the
    # other: what the two processes of the bench do
    plant_bus, ecu_bus = pair
    cal = shipped_calibration()
    ecu = ecu_node(ecu_bus, calibration=cal)
    # a long idle timeout: a cold cache compiles the plant's loops after START (GIL held)
    thread = threading.Thread(target=ecu.serve, kwargs={"timeout_s": 300.0}, daemon=True)
    thread.start()
    ctl = RunController(plant_bus)
    ctl.send(RunCommand.START, run_id=1, mode=mode)
    assert wait_for_calibration_id(plant_bus, timeout_s=10) == cal.hash32
    cfg = _config(0.02)
    rep = PlantNode(bus=plant_bus, config=cfg, time_scale=0.05).run(mode=mode)
    ctl.send(RunCommand.STOP)
    thread.join(timeout=10)
    assert not thread.is_alive() and rep.frame_path == "raw"
    assert rep.commands.size == cfg.n_steps
    if mode is LoopMode.LOCKSTEP:
        assert compare_with_cosim(rep.commands, cosim_reference(cfg, calibration=cal)
                                  ).bit_identical
    else:
        assert rep.latencies_s.size > 0 and rep.wall_s >= (cfg.n_steps - 1) * 1e-4 / 0.05


def test_the_bench_rows_say_what_ran_and_whether_it_held():
    from hil.bench.bus.socketpair_rt import socketpair_rows

    row = {"ok": True, "time_scale": 1.0, "cycles": 10000, "target_cycles_per_s": 10000.0,
           "cycles_per_s": 9990.0, "deadline_misses": 3, "missing_commands": 7,
           "latency_ms": {"p50": 0.05, "p99": 0.09, "max": 0.4}, "valid": True}
    rows = socketpair_rows({"rt": row, "plain": {"ok": False, "error": "refused"}})
    assert rows[0].startswith("| realtime x1 socket pair (rt) | 9990 of 10000 cycles/s, valid |")
    assert "p50 0.050 ms, p99 0.090 ms, max 0.400 ms" in rows[0]
    assert "3 of 10000 deadlines missed, 7 commands missing" in rows[0]
    assert rows[1] == ("| realtime x1 socket pair (plain) | not measured | valid | the two "
                       "processes as the scheduler places them, the ECU blocking: refused |")
    stalls = {"seconds": 2.0, "longest_ms": 3.5, "per_s": {"0.1": 4.0, "10": 0.0}}
    with_probe = socketpair_rows({"plain": row, "stalls": stalls})
    assert len(with_probe) == 2 and with_probe[1].startswith(
        "| stalls (host, before the socket pair's runs) | longest 3.50 ms |")
    assert "> 0.1 ms 4.0/s, > 10 ms 0.0/s" in with_probe[1]

"""The run's logger (hil/logger/logger.py, its socket hil/logger/capture.py): its frame decoding
against python-can's own raw frame builder, its log against python-can's reader, and the
verdict on a log's completeness.

The logger on a real vcan0 (a whole log, and a starved one reported incomplete) runs in the
vcan session (tests/vcan_session.py).
"""

from __future__ import annotations

import can
import pytest
from can.interfaces.socketcan.socketcan import build_can_frame
from hypothesis import given
from hypothesis import strategies as st

from hil.logger.capture import _message
from hil.logger.logger import FRAME_BUFFER_BYTES, LogCheck, rcvbuf_for

FD_LENGTHS = (0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64)


@st.composite
def messages(draw) -> can.Message:
    extended = draw(st.booleans())
    kind = draw(st.sampled_from(("classical", "remote", "error", "fd")))
    ident = draw(st.integers(0, 0x1FFFFFFF if extended else 0x7FF))
    if kind == "fd":
        n = draw(st.sampled_from(FD_LENGTHS))
        return can.Message(arbitration_id=ident, is_extended_id=extended, is_fd=True,
                           bitrate_switch=draw(st.booleans()),
                           error_state_indicator=draw(st.booleans()),
                           data=draw(st.binary(min_size=n, max_size=n)))
    if kind == "remote":
        return can.Message(arbitration_id=ident, is_extended_id=extended,
                           is_remote_frame=True, dlc=draw(st.integers(0, 8)))
    data = draw(st.binary(min_size=0, max_size=8))
    return can.Message(arbitration_id=ident, is_extended_id=extended,
                       is_error_frame=kind == "error", data=data)


def _same(a: can.Message, b: can.Message, *, logged: bool = False) -> bool:
    """Equal as frames; ``logged``: after a candump log, where python-can writes an error
    frame's identifier as CAN_ERR_FLAG | CAN_ERR_BUSERROR and its reader keeps neither the
    identifier nor the data of an error frame: only the flag survives the round trip."""
    if logged and b.is_error_frame:
        return a.is_error_frame
    fields = ("arbitration_id", "is_extended_id", "is_remote_frame", "is_error_frame", "is_fd",
              "bitrate_switch", "error_state_indicator")
    return all(getattr(a, f) == getattr(b, f) for f in fields) and (
        a.is_remote_frame or bytes(a.data) == bytes(b.data))


@given(messages())
def test_raw_frames_decode_as_python_can_built_them(msg):
    got = _message(build_can_frame(msg), 1.5, "vcan0")
    assert _same(got, msg), (got, msg)
    assert got.timestamp == 1.5 and got.channel == "vcan0"


@given(st.lists(messages(), min_size=1, max_size=20))
def test_the_log_reads_back_with_python_cans_reader(tmp_path_factory, msgs):
    path = tmp_path_factory.mktemp("log") / "can.log"
    with can.CanutilsLogWriter(path, channel="vcan0") as w:
        for i, m in enumerate(msgs):
            w.on_message_received(_message(build_can_frame(m), 100.0 + i * 1e-4, "vcan0"))
    back = list(can.LogReader(path))
    assert len(back) == len(msgs)
    assert all(_same(b, m, logged=True) for b, m in zip(back, msgs, strict=True))


@pytest.mark.parametrize(("check", "complete", "needle"), [
    (LogCheck(log_frames=100, log_dropped=0, bus_frames=100), True, None),
    (LogCheck(log_frames=99, log_dropped=0, bus_frames=100), False, "the log holds 99"),
    (LogCheck(log_frames=101, log_dropped=0, bus_frames=100), False, "the log holds 101"),
    (LogCheck(log_frames=90, log_dropped=10, bus_frames=100), False, "dropped 10 frame"),
    (LogCheck(log_frames=100, log_dropped=1, bus_frames=None), False, "dropped 1 frame"),
    (LogCheck(log_frames=100, log_dropped=None, bus_frames=100), True, None),
    (LogCheck(log_frames=100, log_dropped=None, bus_frames=None), None, None),
    (LogCheck(log_frames=0, log_dropped=0, bus_frames=0), True, None),
])
def test_a_log_is_whole_only_if_nothing_dropped_and_it_holds_what_the_bus_carried(
        check, complete, needle):
    assert check.complete is complete
    reason = check.reason()
    assert (reason is None) == (needle is None)
    if needle:
        assert needle in reason
    assert check.as_dict()["log_complete"] is complete


def test_the_buffer_holds_the_asked_time_of_frames():
    assert rcvbuf_for(frames_per_s=21_100, seconds=1.0) == 21_100 * FRAME_BUFFER_BYTES
    assert rcvbuf_for(frames_per_s=21_100, seconds=0.0) == 0


def test_the_loop_rate_of_frames_comes_from_the_dbc():
    from hil.logger.logger import loop_frames_per_s

    # SensorData and ActuatorCmd every 100 us (20 000/s), PlantTruth every 1 ms, EcuStatus,
    # a scheduled run's VehicleSpeed and EcuSpeed, every 10 ms, a laser run's LaserHeight
    # every 1 ms and EcuLaser every 10 ms: the DBC's cycle times, summed (the buffers are
    # sized for the worst case)
    assert loop_frames_per_s() == pytest.approx(20_000 + 1_000 + 100 + 100 + 100
                                                + 1_000 + 100)


def test_porpoise_hil_exits_1_with_the_reason_when_its_log_is_incomplete(monkeypatch, capsys):
    from hil.cli import main
    from hil.run import hil_run

    check = LogCheck(log_frames=90, log_dropped=10, bus_frames=100)
    monkeypatch.setattr(hil_run, "run_hil", lambda args, progress, **_: {
        "bit_identical_to_cosim": True, **check.as_dict(),
        "log_incomplete_reason": check.reason()})
    assert main(["hil", "--json"]) == 1
    assert "dropped 10 frame(s)" in capsys.readouterr().err


@given(st.lists(messages(), min_size=0, max_size=30), st.integers(0, 400))
def test_a_capture_gives_back_every_frame_in_order_spooled_or_not(tmp_path_factory, msgs,
                                                                  spool_bytes):
    from hil.logger.capture import Capture

    folder = tmp_path_factory.mktemp("capture")
    capture = Capture(spool=folder / "can.logger-spool", spool_bytes=spool_bytes)
    frames = [(build_can_frame(m), 100.0 + i * 1e-4) for i, m in enumerate(msgs)]
    for raw, stamp in frames:
        capture.add(raw, stamp)
    assert capture.frames == len(msgs)
    assert list(capture.records()) == frames
    capture.write(folder / "can.log", "vcan0")
    assert not (folder / "can.logger-spool").exists()
    back = list(can.LogReader(folder / "can.log"))
    assert all(_same(b, m, logged=True) for b, m in zip(back, msgs, strict=True))
    assert [b.timestamp for b in back] == pytest.approx([s for _, s in frames], abs=1e-6)


@given(st.lists(messages(), min_size=0, max_size=30), st.integers(0, 400))
def test_a_kept_capture_written_later_is_the_log_the_logger_would_have_written(
        tmp_path_factory, msgs, spool_bytes):
    from hil.logger.capture import Capture
    from hil.logger.logger import capture_path, write_log

    folder = tmp_path_factory.mktemp("kept")
    frames = [(build_can_frame(m), 100.0 + i * 1e-4) for i, m in enumerate(msgs)]
    here = Capture(spool=folder / "here.logger-spool", spool_bytes=spool_bytes)
    kept = Capture(spool=capture_path(folder / "can.log"), spool_bytes=spool_bytes)
    for raw, stamp in frames:
        here.add(raw, stamp)
        kept.add(raw, stamp)
    assert here.write(folder / "here.log", "vcan0") == len(msgs)
    kept.keep()
    assert capture_path(folder / "can.log").is_file()
    assert write_log(folder / "can.log", channel="vcan0", frames=len(msgs))
    assert not capture_path(folder / "can.log").exists()
    assert (folder / "can.log").read_bytes() == (folder / "here.log").read_bytes()
    assert not write_log(folder / "can.log", channel="vcan0", frames=len(msgs))  # written


@pytest.mark.parametrize("counted", [0, 2, 4])
def test_a_kept_capture_without_the_counted_frames_is_refused(tmp_path, counted):
    from hil.logger.capture import Capture
    from hil.logger.logger import LoggerError, capture_path, write_log

    kept = Capture(spool=capture_path(tmp_path / "can.log"))
    for i in range(3):
        kept.add(build_can_frame(can.Message(arbitration_id=i, data=b"\x01")), 1.0 + i)
    kept.keep()
    with pytest.raises(LoggerError, match=f"expected the {counted} frames .* wrote 3"):
        write_log(tmp_path / "can.log", channel="vcan0", frames=counted)


def test_a_drain_takes_every_queued_frame_and_returns_when_none_is_left(tmp_path):
    import socket

    from hil.logger.capture import SO_TIMESTAMP, Capture, drain

    a, b = socket.socketpair(socket.AF_UNIX, socket.SOCK_DGRAM)
    with a, b:
        b.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMP, 1)
        b.setblocking(False)
        capture = Capture(spool=tmp_path / "spool")
        assert drain(b, capture) == (0, None)
        wires = [build_can_frame(can.Message(arbitration_id=i, data=bytes([i]) * (i % 9),
                                             is_extended_id=False)) for i in range(50)]
        for w in wires:
            a.send(w)
        assert drain(b, capture)[0] == 50
        assert [raw for raw, _ in capture.records()] == wires
        stamps = [t for _, t in capture.records()]
        assert stamps == sorted(stamps) and stamps[0] > 1e9  # the kernel's receive time


def test_the_kernels_drop_counter_is_read_from_the_socket_itself():
    import socket

    from hil.logger.capture import socket_drops

    a, b = socket.socketpair(socket.AF_UNIX, socket.SOCK_DGRAM)
    with a, b:
        assert socket_drops(b) == 0  # SO_MEMINFO: nothing refused yet


def test_a_logger_not_waited_for_is_waited_for_once_and_before_its_stop():
    """``RunLogger.start(wait=False)`` (the runner's: it imports while the logger starts)
    leaves the wait to :meth:`wait_listening`, once; :meth:`stop` waits first, so a logger
    that never listened stops with why."""
    from hil.logger.logger import LoggerError, RunLogger

    calls: list[str] = []
    logger = RunLogger(channel="vcan0", stop_logger=lambda: (calls.append("stop"), (5, 0, 1.0))[1],
                       bus_before=None, until_listening=lambda: calls.append("wait"))
    logger.wait_listening()
    logger.wait_listening()
    assert logger.stop().log_frames == 5 and calls == ["wait", "stop"]

    def never() -> None:
        raise LoggerError("the logger on vcan0 did not start listening within 120 s")

    dead = RunLogger(channel="vcan0", stop_logger=lambda: (0, 0, 0.0), bus_before=None,
                     until_listening=never)
    with pytest.raises(LoggerError, match="did not start listening"):
        dead.stop()

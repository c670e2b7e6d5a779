"""The raw SocketCAN hot path (hil/frames/raw_port.py) against python-can's own frame layout.

A datagram socket pair stands in for the CAN socket here (the host kernel has no AF_CAN):
the bytes are the kernel's ``can_frame``/``canfd_frame`` either way, and python-can's
``build_can_frame`` / ``dissect_can_frame`` are the independent reference. On vcan0 the
path runs in the vcan session.
"""

from __future__ import annotations

import socket
import struct

import can
import pytest
from can.interfaces.socketcan.constants import SO_TIMESTAMPNS
from can.interfaces.socketcan.socketcan import build_can_frame, capture_message, dissect_can_frame
from hypothesis import given
from hypothesis import strategies as st

from hil.frames.raw_port import RawPort


@pytest.fixture
def pair():
    a, b = socket.socketpair(socket.AF_UNIX, socket.SOCK_DGRAM)
    yield RawPort(sock=a), b
    a.close()
    b.close()


@given(ident=st.integers(0, 0x7FF), data=st.binary(max_size=8))
def test_a_sent_frame_is_what_python_can_builds(ident, data):
    a, b = socket.socketpair(socket.AF_UNIX, socket.SOCK_DGRAM)
    with a, b:
        RawPort(sock=a).send(ident, data)
        wire = b.recv(128)
    assert wire == build_can_frame(can.Message(arbitration_id=ident, data=data,
                                               is_extended_id=False))
    can_id, length, _flags, payload = dissect_can_frame(wire)
    assert (can_id, length, payload) == (ident, len(data), data)


@st.composite
def messages(draw) -> can.Message:
    extended = draw(st.booleans())
    ident = draw(st.integers(0, 0x1FFFFFFF if extended else 0x7FF))
    kind = draw(st.sampled_from(("data", "remote", "error", "fd")))
    if kind == "fd":
        n = draw(st.sampled_from((0, 8, 12, 16, 20, 24, 32, 48, 64)))
        return can.Message(arbitration_id=ident, is_extended_id=extended, is_fd=True,
                           bitrate_switch=draw(st.booleans()),
                           data=draw(st.binary(min_size=n, max_size=n)))
    if kind == "remote":
        return can.Message(arbitration_id=ident, is_extended_id=extended,
                           is_remote_frame=True, dlc=draw(st.integers(0, 8)))
    return can.Message(arbitration_id=ident, is_extended_id=extended,
                       is_error_frame=kind == "error", data=draw(st.binary(max_size=8)))


FIELDS = ("arbitration_id", "is_extended_id", "is_remote_frame", "is_error_frame", "is_fd",
          "bitrate_switch", "dlc")


def captured_by_python_can(wire: bytes) -> can.Message:
    """python-can's own SocketCAN receive (``capture_message``) of ``wire``."""
    a, b = socket.socketpair(socket.AF_UNIX, socket.SOCK_DGRAM)
    with a, b:
        b.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)  # capture_message expects one
        a.send(wire)
        msg = capture_message(b)
    assert msg is not None
    return msg


def raw_received(wire: bytes):
    a, b = socket.socketpair(socket.AF_UNIX, socket.SOCK_DGRAM)
    with a, b:
        port = RawPort(sock=a)
        b.send(wire)
        f = port.recv(timeout=1.0)
    assert f is port.frame
    return f


def assert_same_frame(f, msg: can.Message) -> None:
    assert {k: getattr(f, k) for k in FIELDS} == {k: getattr(msg, k) for k in FIELDS}
    assert type(f.data) is bytearray and f.data == msg.data


@given(msg=messages())
def test_a_received_frame_has_the_fields_python_can_gives_it(msg):
    wire = build_can_frame(msg)
    assert_same_frame(raw_received(wire), captured_by_python_can(wire))


@given(can_id=st.integers(0, 0xFFFFFFFF), fd=st.booleans(), data=st.data(),
       flags=st.integers(0, 255), len8_dlc=st.integers(0, 255), fill=st.integers(0, 255))
def test_any_header_is_read_as_python_can_reads_it(can_id, fd, data, flags, len8_dlc, fill):
    """Any header with a length the kernel passes (at most 8, or 64 on an FD frame):
    raw DLCs 9..15 of LEN8_DLC mode, lengths between two CAN FD sizes, flags on classical
    frames."""
    length = data.draw(st.integers(0, 64 if fd else 8))
    wire = (struct.pack("=IBBBB", can_id, length, flags, 0, len8_dlc)
            + bytes([fill]) * (64 if fd else 8))
    assert_same_frame(raw_received(wire), captured_by_python_can(wire))


def test_nothing_within_the_timeout_is_false(pair):
    port, _ = pair
    assert port.recv(timeout=0.01) is None
    assert port.recv(timeout=0.0) is None


@pytest.mark.parametrize(("ident", "n"), [(-1, 0), (0x800, 0), (0x7FF, 9), (0, 64)])
def test_only_classical_11_bit_frames_are_sent(pair, ident, n):
    port, _ = pair
    with pytest.raises(ValueError, match="expected an 11-bit identifier"):
        port.send(ident, bytes(n))


def test_a_bus_without_an_af_can_socket_keeps_python_can():
    bus = can.Bus(interface="virtual", channel="raw-port-test")
    try:
        assert RawPort.of(bus) is None
    finally:
        bus.shutdown()

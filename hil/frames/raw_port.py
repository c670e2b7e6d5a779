"""The 10 kHz hot path on SocketCAN without a :class:`can.Message` per frame.

python-can opens and configures the bus (interface, channel, filters, FD, error frames,
loopback); :meth:`RawPort.of` then takes the socket it opened and moves frames in and out
of preallocated buffers, as firmware's CAN driver would:

* :meth:`RawPort.send` writes ``struct can_frame`` (16 bytes: ``can_id``, ``len``, flags,
  a reserved byte, ``len8_dlc``, eight data bytes: the kernel's layout in ``linux/can.h``,
  packed as python-can packs it) into one buffer and sends it;
* :meth:`RawPort.recv` reads the next frame (classical: 16 bytes, FD: 72 bytes) into one
  buffer and sets :attr:`RawPort.frame` from it: identifier, its flags (extended, remote,
  error), FD, length and a view of the payload, the very fields a received
  :class:`can.Message` would have.

Any other bus (python-can's virtual bus, the tests' in-process buses, a hardware
interface) has no such socket: :meth:`RawPort.of` returns ``None`` and the nodes keep
python-can's ``send``/``recv``. The frames on the wire are the same byte for byte either way.
"""

from __future__ import annotations

import socket
import struct
from dataclasses import dataclass, field
from typing import Any

CAN_MTU = 16
CANFD_MTU = 72
CANFD_BRS = 0x01
CANFD_ESI = 0x02
DATA_OFFSET = 8
CLASSICAL_MAX_LEN = 8
MAX_RAW_DLC = 15
SFF_MASK = 0x7FF
SO_RCVBUFFORCE = 33  # linux/asm-generic/socket.h; not in Python's socket module

_TIMEVAL = struct.Struct("@ll")  # struct timeval
_HEAD = struct.Struct("=IBB1xB")  # can_id, len, flags (FD), reserved, len8_dlc
"""The header of ``struct can_frame``/``canfd_frame`` as python-can packs it (``len8_dlc``
repeats the length for a classical frame; the kernel reads it only in LEN8_DLC mode)."""


class RawFrame:
    """The last frame :meth:`RawPort.recv` read (overwritten by the next one).

    Its attributes are those of :class:`can.Message` that a node looks at, with the values
    python-can's SocketCAN bus would give them (``capture_message``), so that the acceptance
    (:mod:`hil.frames.acceptance`) judges both alike. ``data`` is a new ``bytearray`` per
    frame, the type of python-can's ``Message.data`` and of the compiled tasks' entry points.
    """

    __slots__ = ("arbitration_id", "bitrate_switch", "data", "dlc", "is_error_frame",
                 "is_extended_id", "is_fd", "is_remote_frame")

    def __init__(self) -> None:
        self.arbitration_id = 0
        self.is_extended_id = False
        self.is_remote_frame = False
        self.is_error_frame = False
        self.is_fd = False
        self.bitrate_switch = False
        self.dlc = 0
        self.data = bytearray()


@dataclass
class RawPort:
    """Frames in and out of one datagram socket in the kernel's ``can_frame`` layout."""

    sock: socket.socket
    frame: RawFrame = field(default_factory=RawFrame)
    _rx: bytearray = field(default_factory=lambda: bytearray(CANFD_MTU))
    _tx: bytearray = field(default_factory=lambda: bytearray(CAN_MTU))
    _timeout: float | None = field(default=-1.0)
    _wired: float | None = None  # the read timeout of wire(), while the socket is set so

    @classmethod
    def of(cls, bus: Any) -> RawPort | None:
        """The raw port of a python-can SocketCAN bus; ``None`` for any other bus."""
        sock = bus_socket(bus)
        return None if sock is None else cls(sock=sock)

    @property
    def path(self) -> str:
        """Always ``raw``."""
        return "raw"

    def send(self, ident: int, payload: bytes | bytearray | memoryview) -> None:
        """Send a classical data frame with an 11-bit identifier.

        Raises
        ------
        ValueError
            ``ident`` is not an 11-bit identifier or ``payload`` is longer than 8 bytes.
        """
        n = len(payload)
        if not 0 <= ident <= SFF_MASK or n > CLASSICAL_MAX_LEN:
            raise ValueError(f"expected an 11-bit identifier and at most 8 bytes, got "
                             f"0x{ident:X} with {n} bytes")
        tx = self._tx
        _HEAD.pack_into(tx, 0, ident, n, 0, n)
        tx[DATA_OFFSET:DATA_OFFSET + n] = payload
        tx[DATA_OFFSET + n:] = _ZEROS[n]
        self.sock.send(tx)

    def recv(self, timeout: float | None) -> RawFrame | None:
        """The next frame (in :attr:`frame`, overwritten by the next call); ``None`` when
        ``timeout`` seconds passed first (``None``: wait for ever)."""
        if timeout != self._timeout:
            self.sock.settimeout(timeout)
            self._timeout, self._wired = timeout, None
        try:
            n = self.sock.recv_into(self._rx)
        except (TimeoutError, BlockingIOError):  # BlockingIOError: timeout 0, nothing there
            return None
        if n == 0:  # a socket pair's other end closed (an AF_CAN socket never reads 0 bytes)
            return None
        return self.parse(self._rx, n)

    def parse(self, rx: bytearray | memoryview | Any, n: int) -> RawFrame:
        """:attr:`frame` from the ``n`` bytes the kernel put in ``rx`` (this port's buffer, or
        the one a compiled wire loop read into)."""
        can_id, length, flags, len8_dlc = _HEAD.unpack_from(rx)
        f = self.frame
        f.is_extended_id = extended = bool(can_id & _EFF)
        f.is_remote_frame = bool(can_id & _RTR)
        f.is_error_frame = bool(can_id & _ERR)
        f.arbitration_id = can_id & (_EFF_MASK if extended else SFF_MASK)
        f.is_fd = fd = n == CANFD_MTU
        f.bitrate_switch = fd and bool(flags & CANFD_BRS)
        length = _DATA_LEN[length]  # a length between two CAN FD sizes: the next one up
        f.dlc = (len8_dlc if not fd and length == CLASSICAL_MAX_LEN
                 and CLASSICAL_MAX_LEN < len8_dlc <= MAX_RAW_DLC else length)
        # (a raw DLC 9..15 of CAN_CTRLMODE_LEN8_DLC, as python-can reads it)
        # a remote frame has no payload (python-can's Message drops the buffer's bytes)
        f.data = bytearray() if can_id & _RTR else bytearray(rx[DATA_OFFSET:DATA_OFFSET + length])
        return f

    def wire(self, *, read_timeout_s: float) -> int:
        """The socket's file descriptor for a compiled wire loop (:mod:`hil.frames.wire`):
        the socket blocking, a read returning -1 after ``read_timeout_s`` without a frame."""
        if self._wired != read_timeout_s:
            self.sock.setblocking(True)
            set_read_timeout(self.sock, read_timeout_s)
            self._timeout, self._wired = -1.0, read_timeout_s  # recv sets its own again
        return self.sock.fileno()


_ZEROS = tuple(bytes(CLASSICAL_MAX_LEN - n) for n in range(CLASSICAL_MAX_LEN + 1))
_FD_SIZES = (0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64)
_DATA_LEN = tuple(min((size for size in _FD_SIZES if size >= n), default=64) for n in range(256))
"""The payload length python-can reads for a length byte (the kernel never passes one over 64)."""
_EFF, _RTR, _ERR = socket.CAN_EFF_FLAG, socket.CAN_RTR_FLAG, socket.CAN_ERR_FLAG
_EFF_MASK = socket.CAN_EFF_MASK


def set_read_timeout(sock: socket.socket, timeout_s: float) -> None:
    """``SO_RCVTIMEO``: a blocking read returns -1 (``EAGAIN``) after ``timeout_s`` without a
    frame (at least 1 us: 0 would wait for ever)."""
    sec = int(timeout_s)
    usec = max(round((timeout_s - sec) * 1e6), 0 if sec else 1)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVTIMEO, _TIMEVAL.pack(sec, usec))


def set_rcvbuf(sock: socket.socket, size: int) -> int:
    """Give ``sock`` a receive buffer of ``size`` bytes; the size the kernel granted.

    As root ``SO_RCVBUFFORCE`` passes ``net.core.rmem_max``; otherwise ``SO_RCVBUF`` is
    capped at it. The kernel doubles the value for its bookkeeping (``socket(7)``).
    """
    try:
        sock.setsockopt(socket.SOL_SOCKET, SO_RCVBUFFORCE, size)
    except PermissionError:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, size)
    return sock.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF)


def bus_socket(bus: Any) -> socket.socket | None:
    """The AF_CAN socket of a python-can SocketCAN bus, or the ``AF_UNIX`` datagram socket of
    an :class:`~hil.frames.fd_bus.FdBus` (``can_frame`` records too); ``None`` otherwise."""
    sock = getattr(bus, "socket", None)
    if not isinstance(sock, socket.socket):
        return None
    if sock.family == getattr(socket, "AF_CAN", None):
        return sock
    if sock.family == socket.AF_UNIX and sock.type in (socket.SOCK_SEQPACKET, socket.SOCK_DGRAM):
        return sock
    return None

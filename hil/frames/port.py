"""How a node moves its frames: one decision, raw SocketCAN or python-can's messages.

A node (:mod:`hil.nodes.ecu`, :mod:`hil.nodes.plant`) opens its bus with python-can and then
sends and receives every frame through a port of that bus (:func:`open_port`):

* :class:`~hil.frames.raw_port.RawPort` on a python-can SocketCAN bus: the socket python-can
  opened and configured (filters, own-message reception), frames read into and written from
  preallocated buffers, no :class:`can.Message` per frame;
* :class:`BusPort` on any other bus (python-can's virtual bus, the tests' in-process buses, a
  hardware interface), or when asked for with :attr:`FramePath.PYTHON_CAN`: python-can's
  ``send`` and ``recv``.

Both give received frames with the attributes of :class:`can.Message` a node reads
(:class:`ReceivedFrame`), with the same values, and put the same bytes on the wire.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum
from typing import Protocol

import can

from hil.frames.raw_port import RawPort


class FramePath(Enum):
    """Which path a node's frames take."""

    AUTO = "auto"  # raw on a SocketCAN bus, python-can's messages on any other
    PYTHON_CAN = "python-can"  # python-can's messages on every bus


class ReceivedFrame(Protocol):
    """What a node reads of a received frame: a :class:`can.Message` or a raw frame."""

    arbitration_id: int
    is_extended_id: bool
    is_remote_frame: bool
    is_error_frame: bool
    is_fd: bool
    dlc: int
    data: bytearray


class FramePort(Protocol):
    """Sending and receiving a node's frames."""

    @property
    def path(self) -> str:
        """``raw`` or ``python-can``."""

    def send(self, ident: int, payload: bytes | bytearray) -> None:
        """Send a classical data frame with an 11-bit identifier."""

    def recv(self, timeout: float | None) -> ReceivedFrame | None:
        """The next frame; ``None`` when ``timeout`` seconds passed first."""


@dataclass
class BusPort:
    """python-can's path: one :class:`can.Message` per frame."""

    bus: can.BusABC

    @property
    def path(self) -> str:
        """Always ``python-can``."""
        return "python-can"

    def send(self, ident: int, payload: bytes | bytearray) -> None:
        """``bus.send`` of a classical 11-bit data frame."""
        self.bus.send(can.Message(arbitration_id=ident, data=payload, is_extended_id=False))

    def recv(self, timeout: float | None) -> ReceivedFrame | None:
        """``bus.recv``."""
        return self.bus.recv(timeout=timeout)


def open_port(bus: can.BusABC, path: FramePath = FramePath.AUTO) -> FramePort:
    """The port a node uses on ``bus``: raw when ``path`` allows it and ``bus`` is a
    SocketCAN bus, else python-can's."""
    if path is FramePath.AUTO:
        raw = RawPort.of(bus)
        if raw is not None:
            return raw
    return BusPort(bus=bus)

"""End-to-end protection of control frames, AUTOSAR E2E profile 1 style, as ECU code.

Layout (``can_dbc/porpoise.dbc``): CRC in byte 0, a 4-bit alive counter (0..14, wraps 14 to
0, 15 never sent) in the low nibble of byte 1, payload after it. The CRC is CRC-8 SAE J1850
(polynomial 0x1D, initial value 0xFF, final XOR 0xFF, no reflection; check value 0x4B for
``b"123456789"``) over the frame's 16-bit data ID (low byte, then high byte: profile 1's
``BOTH`` mode) followed by bytes 1..n-1 of the frame.

The CRC is table-driven, as C firmware computes it; the tests cross-check it against the
``crccheck`` library and published check values. :class:`E2eReceiver` implements the
receiver's counter check with :class:`E2eStatus` outcomes.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np

CRC8_POLY = 0x1D
CRC8_INIT = 0xFF
CRC8_XOR_OUT = 0xFF
COUNTER_MODULO = 15  # values 0..14


def _make_table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = ((crc << 1) ^ CRC8_POLY) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
        table.append(crc)
    return tuple(table)


CRC8_TABLE = _make_table()
"""256-entry lookup table of the polynomial, as a ROM table in C."""


def crc8_sae_j1850(data: bytes | bytearray | memoryview, *, initial: int = CRC8_INIT) -> int:
    """CRC-8 SAE J1850 of ``data`` (final XOR applied)."""
    crc = initial
    table = CRC8_TABLE
    for b in data:
        crc = table[crc ^ b]
    return crc ^ CRC8_XOR_OUT


def frame_crc(data_id: int, frame: bytes | bytearray | memoryview) -> int:
    """The E2E CRC of a frame: over the data ID (low, high byte) and bytes 1..n-1."""
    crc = CRC8_INIT
    table = CRC8_TABLE
    crc = table[crc ^ (data_id & 0xFF)]
    crc = table[crc ^ ((data_id >> 8) & 0xFF)]
    for b in frame[1:]:
        crc = table[crc ^ b]
    return crc ^ CRC8_XOR_OUT


def protect(data_id: int, frame: bytearray, counter: int) -> None:
    """Write ``counter`` (0..14) into byte 1's low nibble and the CRC into byte 0, in place."""
    frame[1] = (frame[1] & 0xF0) | (counter % COUNTER_MODULO)
    frame[0] = frame_crc(data_id, frame)


RESYNC_FRAMES = 3
"""Consecutive in-order frames that re-synchronise a receiver after a discontinuity."""


class E2eStatus(Enum):
    """Receiver outcome of one check (AUTOSAR ``E2E_P01CheckStatusType`` style)."""

    OK = "ok"
    REPEATED = "repeated"
    OK_SOME_LOST = "ok_some_lost"
    WRONG_SEQUENCE = "wrong_sequence"
    WRONG_CRC = "wrong_crc"
    NO_NEW_DATA = "no_new_data"


@dataclass
class E2eReceiver:
    """Counter and CRC check of one receive channel.

    Parameters
    ----------
    data_id : int
        The frame's E2E data ID.
    max_delta_counter : int
        Largest counter jump still accepted as ``OK_SOME_LOST`` (1: every frame expected).

    Notes
    -----
    The reference counter is the last *accepted* one: a rejected frame (repeated, out of
    sequence) never moves it, so a stale or reordered frame cannot make the next good frame
    look out of sequence. After a real discontinuity (the sender restarted its counter),
    ``RESYNC_FRAMES`` frames in a row, each the successor of the one before, re-synchronise
    the receiver: the frame completing the run is accepted as ``OK_SOME_LOST``.
    """

    data_id: int
    max_delta_counter: int = 1
    last_counter: int | None = None
    last_received: int | None = None
    in_order_run: int = 0

    def check(self, frame: bytes | bytearray | memoryview | None) -> E2eStatus:
        """Check a received frame (``None``: nothing arrived this cycle)."""
        if frame is None:
            return E2eStatus.NO_NEW_DATA
        if len(frame) < 2 or frame_crc(self.data_id, frame) != frame[0]:
            return E2eStatus.WRONG_CRC
        counter = frame[1] & 0x0F
        if counter >= COUNTER_MODULO:
            return E2eStatus.WRONG_SEQUENCE
        prev, self.last_received = self.last_received, counter
        successor = prev is not None and (counter - prev) % COUNTER_MODULO == 1
        self.in_order_run = self.in_order_run + 1 if successor else 1
        last = self.last_counter
        delta = 1 if last is None else (counter - last) % COUNTER_MODULO
        if delta == 0:
            return E2eStatus.REPEATED
        if delta > self.max_delta_counter and self.in_order_run < RESYNC_FRAMES:
            return E2eStatus.WRONG_SEQUENCE
        self.last_counter = counter
        return E2eStatus.OK if last is None or delta == 1 else E2eStatus.OK_SOME_LOST

    def reset(self) -> None:
        """Forget the counters (after a run reset)."""
        self.last_counter = self.last_received = None
        self.in_order_run = 0


def frame_crcs(data_id: int, frames: np.ndarray) -> np.ndarray:
    """:func:`frame_crc` of every row of a ``(n, dlc)`` uint8 array (log replay), vectorised
    over the rows with the same table."""
    table = np.asarray(CRC8_TABLE, dtype=np.uint8)
    crc = np.full(frames.shape[0], CRC8_INIT, dtype=np.uint8)
    crc = table[crc ^ (data_id & 0xFF)]
    crc = table[crc ^ ((data_id >> 8) & 0xFF)]
    for col in range(1, frames.shape[1]):
        crc = table[crc ^ frames[:, col]]
    return crc ^ CRC8_XOR_OUT

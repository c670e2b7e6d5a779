"""Encoding and decoding of the loop frames, as the ECU and the plant do it on the wire.

The layouts come from ``can_dbc/porpoise.dbc``; :func:`loop_codec` checks at start-up that
the DBC still has the byte layout these packers assume (and fails with what it expected and
what it found), so the DBC stays the single source of truth. The packers use :mod:`struct`
(as ECU code packs bytes by hand) and the E2E functions of :mod:`firmware_model.e2e`; the
tests cross-check them against cantools' encoder and decoder.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from enum import Enum
from typing import NamedTuple

from cantools.database.can import Database

from can_dbc import Frame, load_database
from can_dbc.database import e2e_data_id, message
from firmware_model.e2e import E2eReceiver, E2eStatus, protect
from hil.errors import HilError


class FrameLayoutError(HilError):
    """The DBC no longer has the layout the frame packers implement."""


class Rejection(Enum):
    """Why a received frame was ignored (counted in the ECU status frame)."""

    UNKNOWN_ID = "unknown_id"
    BAD_DLC = "bad_dlc"
    BAD_CRC = "bad_crc"
    WRONG_SEQUENCE = "wrong_sequence"


# frame: (struct format of the whole payload, expected (signal, start, length, signed))
_SENSOR = struct.Struct("<BBHhH")
_ACTUATOR = struct.Struct("<BBHh")
_LAYOUTS = {
    Frame.SENSOR_DATA: (_SENSOR, [("CRC", 0, 8, False), ("Counter", 8, 4, False),
                                  ("CycleIndex", 16, 16, False), ("AccelZ", 32, 16, True),
                                  ("PotPosition", 48, 16, False)]),
    Frame.ACTUATOR_CMD: (_ACTUATOR, [("CRC", 0, 8, False), ("Counter", 8, 4, False),
                                     ("CycleEcho", 16, 16, False), ("Force", 32, 16, True)]),
}


class SensorSample(NamedTuple):
    """A decoded sensor frame (a NamedTuple: built once per frame on the loop's path)."""

    counter: int
    cycle: int
    acc_counts: int
    pot_counts: int


class ActuatorCommand(NamedTuple):
    """A decoded actuator frame (a NamedTuple: built once per frame on the loop's path)."""

    counter: int
    cycle_echo: int
    force_counts: int


@dataclass(frozen=True)
class LoopCodec:
    """IDs, DLCs, data IDs and packers of the two loop frames."""

    sensor_id: int
    sensor_dlc: int
    sensor_data_id: int
    actuator_id: int
    actuator_dlc: int
    actuator_data_id: int

    def encode_sensor(self, *, counter: int, cycle: int, acc: int, pot: int) -> bytearray:
        """Sensor frame payload with counter and CRC."""
        data = bytearray(_SENSOR.pack(0, 0, cycle & 0xFFFF, acc, pot))
        protect(self.sensor_data_id, data, counter)
        return data

    def encode_actuator(self, *, counter: int, cycle_echo: int, force: int) -> bytearray:
        """Actuator frame payload with counter and CRC."""
        data = bytearray(_ACTUATOR.pack(0, 0, cycle_echo & 0xFFFF, force))
        protect(self.actuator_data_id, data, counter)
        return data

    @staticmethod
    def decode_sensor(data: bytes | bytearray) -> SensorSample:
        """Fields of a sensor payload (no checks: see :class:`LoopReceiver`)."""
        _, ctr, cycle, acc, pot = _SENSOR.unpack(data)
        return SensorSample(ctr & 0x0F, cycle, acc, pot)

    @staticmethod
    def decode_actuator(data: bytes | bytearray) -> ActuatorCommand:
        """Fields of an actuator payload (no checks)."""
        _, ctr, echo, force = _ACTUATOR.unpack(data)
        return ActuatorCommand(ctr & 0x0F, echo, force)


def _check_layout(db: Database, frame: Frame) -> None:
    st, expected = _LAYOUTS[frame]
    msg = message(db, frame)
    found = sorted((s.name.split("_", 1)[1], s.start, s.length, s.is_signed)
                   for s in msg.signals)
    if sorted(expected) != found or msg.length != st.size:
        raise FrameLayoutError(
            f"{frame.value}: the packers implement {st.size} bytes with {sorted(expected)}; "
            f"the DBC has {msg.length} bytes with {found}"
        )
    if any(s.byte_order != "little_endian" for s in msg.signals):
        raise FrameLayoutError(f"{frame.value}: expected little-endian signals only")


def loop_codec(db: Database | None = None) -> LoopCodec:
    """The loop frames' codec, after checking the DBC's layout."""
    db = db or load_database()
    for frame in _LAYOUTS:
        _check_layout(db, frame)
    sensor, actuator = message(db, Frame.SENSOR_DATA), message(db, Frame.ACTUATOR_CMD)
    sid, aid = e2e_data_id(sensor), e2e_data_id(actuator)
    if not sid or not aid:
        raise FrameLayoutError("the loop frames must carry an E2EDataId attribute")
    return LoopCodec(sensor.frame_id, sensor.length, sid, actuator.frame_id, actuator.length,
                     aid)


@dataclass
class LoopReceiver:
    """Receive-side checks of one loop frame: ID, DLC, CRC, counter; counts rejections."""

    frame_id: int
    dlc: int
    data_id: int
    max_delta_counter: int = 1
    rejected: dict[Rejection, int] = field(default_factory=lambda: dict.fromkeys(Rejection, 0))
    e2e: E2eReceiver = field(init=False)

    def __post_init__(self) -> None:
        self.e2e = E2eReceiver(data_id=self.data_id, max_delta_counter=self.max_delta_counter)

    def accept(self, arbitration_id: int, data: bytes | bytearray) -> E2eStatus | Rejection:
        """Classify a received frame; only ``OK`` and ``OK_SOME_LOST`` are to be used."""
        if arbitration_id != self.frame_id:
            return self._reject(Rejection.UNKNOWN_ID)
        if len(data) != self.dlc:
            return self._reject(Rejection.BAD_DLC)
        status = self.e2e.check(data)
        if status is E2eStatus.WRONG_CRC:
            return self._reject(Rejection.BAD_CRC)
        if status in (E2eStatus.WRONG_SEQUENCE, E2eStatus.REPEATED):
            return self._reject(Rejection.WRONG_SEQUENCE)
        return status

    def _reject(self, why: Rejection) -> Rejection:
        self.rejected[why] += 1
        return why

    def reset(self) -> None:
        """Forget the counter history (a run reset); rejection counts are kept."""
        self.e2e.reset()

"""Loader of the packaged ``porpoise.dbc`` and the names other code uses instead of IDs.

The DBC file is the single source of truth for every frame and signal. This module reads it
through :mod:`importlib.resources` (so it works from a wheel as from the source tree), parses
it with cantools and, when ``strict``, checks the project's contract on top of cantools' own
checks (signals fit and do not overlap):

* the frames are exactly the members of :class:`Frame`, with 11-bit standard IDs, classical
  CAN (no FD flag) and at most 8 data bytes;
* the actuator command has the lowest ID (highest priority), the sensor frame the next one,
  every other frame a higher ID;
* every control frame (:data:`CONTROL_FRAMES`) carries ``<Frame>_CRC`` in byte 0 and
  ``<Frame>_Counter`` in the low nibble of byte 1, the AUTOSAR E2E profile 1 layout;
* ``GenMsgSendType`` is ``Cyclic`` exactly for the frames with a ``GenMsgCycleTimeUs``, and a
  ``GenMsgCycleTime`` (ms), where set, says the same time;
* the network attribute ``Baudrate`` names the classical CAN bit rate the DBC is for, and
  the version is one ``major.minor.patch`` (:mod:`can_dbc.version`).

Cycle times below one millisecond cannot be written in the standard ``GenMsgCycleTime``
attribute (integer milliseconds), so the DBC defines ``GenMsgCycleTimeUs`` (integer
microseconds); :func:`cycle_time_us` reads it.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import cantools
from cantools.database.can import Database, Message, Signal
from cantools.errors import Error as CantoolsError

from can_dbc.errors import DbcContentError, DbcLoadError
from can_dbc.resource import DBC_RESOURCE, dbc_text
from can_dbc.version import DBC_VERSION as DBC_VERSION  # re-exported
from can_dbc.version import VERSION_ATTRIBUTE, resolve_version
from can_dbc.version import version_numbers as version_numbers  # re-exported

CYCLE_TIME_US_ATTRIBUTE = "GenMsgCycleTimeUs"
"""Custom message attribute: cycle time in integer microseconds (0 = not periodic)."""

CYCLE_TIME_MS_ATTRIBUTE = "GenMsgCycleTime"
"""Standard message attribute: cycle time in integer milliseconds (0 = not set)."""

SEND_TYPE_ATTRIBUTE = "GenMsgSendType"
"""Standard message attribute: ``Cyclic`` or ``Spontaneous`` (event-driven)."""

E2E_DATA_ID_ATTRIBUTE = "E2EDataId"
"""Custom message attribute: the 16-bit E2E profile 1 data ID that the CRC covers."""

SEND_TYPE_CYCLIC = "Cyclic"
SEND_TYPE_SPONTANEOUS = "Spontaneous"

MAX_STANDARD_ID = 0x7FF
MAX_CLASSICAL_DLC = 8
MAX_CLASSICAL_BPS = 1_000_000
"""ISO 11898: classical CAN, and CAN FD's arbitration phase, run at most 1 Mbit/s."""

BAUDRATE_ATTRIBUTE = "Baudrate"
"""Network attribute (INT, bit/s): the bus the DBC is for; cantools reads it as the bus's
``baudrate``, canmatrix as the attribute."""


@dataclass(frozen=True)
class E2eLayout:
    """Positions of the E2E fields in a control frame (Intel bit numbering, unsigned).

    The defaults are AUTOSAR E2E profile 1 with ``CRCOffset = 0`` and ``CounterOffset = 8``.
    """

    crc_start_bit: int = 0
    crc_length: int = 8
    counter_start_bit: int = 8
    counter_length: int = 4
    counter_max: int = 14


E2E_PROFILE_1 = E2eLayout()


class Node(StrEnum):
    """Nodes (``BU_``) of the database."""

    ECU = "ECU"
    PLANT = "PLANT"
    HIL = "HIL"


class Frame(StrEnum):
    """Frame names of the database; other code uses these, never IDs or spelled names."""

    ACTUATOR_CMD = "ActuatorCmd"
    SENSOR_DATA = "SensorData"
    VEHICLE_SPEED = "VehicleSpeed"
    RUN_CONTROL = "RunControl"
    LASER_HEIGHT = "LaserHeight"
    ECU_STATUS = "EcuStatus"
    ECU_SPEED = "EcuSpeed"
    ECU_LASER = "EcuLaser"
    PLANT_TRUTH = "PlantTruth"
    CALIBRATION_ID = "CalibrationId"

    @property
    def counter_signal(self) -> str:
        """Name of the frame's E2E alive counter signal, ``<Frame>_Counter``."""
        return f"{self.value}_Counter"

    @property
    def crc_signal(self) -> str:
        """Name of the frame's E2E CRC signal, ``<Frame>_CRC``."""
        return f"{self.value}_CRC"

    @property
    def is_control(self) -> bool:
        """Whether the frame carries an E2E counter and CRC."""
        return self in CONTROL_FRAMES


CONTROL_FRAMES: tuple[Frame, ...] = (Frame.ACTUATOR_CMD, Frame.SENSOR_DATA, Frame.VEHICLE_SPEED,
                                     Frame.RUN_CONTROL, Frame.LASER_HEIGHT)
"""Frames protected by an alive counter and a CRC."""

LOOP_FRAMES: tuple[Frame, ...] = (Frame.SENSOR_DATA, Frame.ACTUATOR_CMD)
"""The two frames exchanged every loop cycle, in the order they are sent."""




def parse_database(text: str, *, strict: bool = True, source: str = "<string>") -> Database:
    """Parse a DBC text; with ``strict``, also check the project's contract.

    Parameters
    ----------
    text : str
        DBC text.
    strict : bool
        Let cantools reject overlapping or oversize signals and run :func:`validate`.
    source : str
        Where the text comes from, for error messages.

    Raises
    ------
    DbcLoadError
        If cantools cannot parse the text.
    DbcContentError
        If ``strict`` and the database breaks the contract.
    """
    try:
        db = cantools.database.load_string(text, database_format="dbc", strict=strict)
    except CantoolsError as exc:
        raise DbcLoadError(f"expected a valid DBC in {source}, got cantools error: {exc}") from exc
    if not isinstance(db, Database):
        raise DbcLoadError(f"expected a CAN database in {source}, got {type(db).__name__}")
    if strict:
        validate(db, source=source)
    return db


def load_database(*, strict: bool = True) -> Database:
    """Load the packaged DBC (a fresh, independent :class:`Database` on every call).

    Parameters
    ----------
    strict : bool
        See :func:`parse_database`.
    """
    return parse_database(dbc_text(), strict=strict, source=f"can_dbc/{DBC_RESOURCE}")


def message(db: Database, frame: Frame) -> Message:
    """Return the message of ``frame``.

    Raises
    ------
    DbcContentError
        If the database has no such frame.
    """
    try:
        return db.get_message_by_name(frame.value)
    except KeyError:
        names = sorted(m.name for m in db.messages)
        raise DbcContentError(f"expected a frame {frame.value!r}, got only {names}") from None


def _int_attribute(msg: Message, name: str) -> int | None:
    if msg.dbc is None or name not in msg.dbc.attributes:
        return None
    value = msg.dbc.attributes[name].value
    if not isinstance(value, int):
        raise DbcContentError(
            f"expected an integer {name} on frame {msg.name!r}, got {value!r}"
        )
    return value


def cycle_time_us(msg: Message) -> int | None:
    """Cycle time of a message in microseconds, or ``None`` for an event-driven one.

    ``GenMsgCycleTimeUs`` wins; a message without it falls back to ``GenMsgCycleTime`` (ms).
    A value of 0 means "not periodic".
    """
    micro = _int_attribute(msg, CYCLE_TIME_US_ATTRIBUTE)
    if micro:
        return micro
    if msg.cycle_time:
        return int(msg.cycle_time) * 1000
    return None


def e2e_data_id(msg: Message) -> int | None:
    """The E2E data ID of a control frame (``E2EDataId`` attribute), ``None`` if not set."""
    return _int_attribute(msg, E2E_DATA_ID_ATTRIBUTE)


def database_version(db: Database, *, source: str = "the database") -> str:
    """The version of a parsed DBC: :func:`can_dbc.version.resolve_version` of its
    ``VERSION`` line and its ``DbcVersion`` network attribute."""
    attribute = db.dbc.attributes.get(VERSION_ATTRIBUTE) if db.dbc is not None else None
    value = None if attribute is None else str(attribute.value)
    return resolve_version(db.version, value, source=source)


def _bus_problems(db: Database) -> list[str]:
    attribute = db.dbc.attributes.get(BAUDRATE_ATTRIBUTE) if db.dbc is not None else None
    value = None if attribute is None else attribute.value
    if isinstance(value, int) and 0 < value <= MAX_CLASSICAL_BPS:
        return []
    return [f"expected a {BAUDRATE_ATTRIBUTE} network attribute of 1..{MAX_CLASSICAL_BPS} "
            f"bit/s (the classical CAN bus the DBC is for), got {value!r}"]


def _e2e_problems(msg: Message, frame: Frame, layout: E2eLayout) -> list[str]:
    problems: list[str] = []
    expected = (
        (frame.crc_signal, layout.crc_start_bit, layout.crc_length, 2**layout.crc_length - 1),
        (frame.counter_signal, layout.counter_start_bit, layout.counter_length, layout.counter_max),
    )
    names = {sig.name for sig in msg.signals}
    for name, start, length, maximum in expected:
        if name not in names:
            problems.append(f"{msg.name}: expected an E2E signal {name!r}, got none")
            continue
        sig: Signal = msg.get_signal_by_name(name)
        got = (sig.start, sig.length, sig.byte_order, sig.is_signed, sig.scale, sig.offset,
               sig.minimum, sig.maximum)
        want = (start, length, "little_endian", False, 1, 0, 0, maximum)
        if got != want:
            problems.append(
                f"{msg.name}.{name}: expected (start, length, byte order, signed, factor, "
                f"offset, min, max) = {want}, got {got}"
            )
    if e2e_data_id(msg) is None:
        problems.append(f"{msg.name}: expected an {E2E_DATA_ID_ATTRIBUTE} attribute, got none")
    return problems


def _timing_problems(msg: Message) -> list[str]:
    problems: list[str] = []
    send_type = msg.send_type
    micro = _int_attribute(msg, CYCLE_TIME_US_ATTRIBUTE) or None
    milli = _int_attribute(msg, CYCLE_TIME_MS_ATTRIBUTE) or None
    if send_type not in (SEND_TYPE_CYCLIC, SEND_TYPE_SPONTANEOUS):
        problems.append(
            f"{msg.name}: expected {SEND_TYPE_ATTRIBUTE} {SEND_TYPE_CYCLIC!r} or "
            f"{SEND_TYPE_SPONTANEOUS!r}, got {send_type!r}"
        )
    if send_type == SEND_TYPE_CYCLIC and micro is None:
        problems.append(f"{msg.name}: expected a cyclic frame to have {CYCLE_TIME_US_ATTRIBUTE} "
                        f"> 0, got {micro!r}")
    if send_type == SEND_TYPE_SPONTANEOUS and (micro is not None or milli is not None):
        problems.append(f"{msg.name}: expected no cycle time on a spontaneous frame, got "
                        f"{CYCLE_TIME_US_ATTRIBUTE}={micro!r}, {CYCLE_TIME_MS_ATTRIBUTE}={milli!r}")
    if micro is not None and milli is not None and milli * 1000 != micro:
        problems.append(f"{msg.name}: expected {CYCLE_TIME_MS_ATTRIBUTE} * 1000 == "
                        f"{CYCLE_TIME_US_ATTRIBUTE}, got {milli} ms and {micro} us")
    return problems


def _frame_problems(msg: Message) -> list[str]:
    problems: list[str] = []
    if msg.is_extended_frame or msg.frame_id > MAX_STANDARD_ID:
        problems.append(f"{msg.name}: expected an 11-bit standard ID, got 0x{msg.frame_id:X} "
                        f"(extended={msg.is_extended_frame})")
    if msg.is_fd or msg.length > MAX_CLASSICAL_DLC:
        problems.append(f"{msg.name}: expected a classical CAN frame of at most "
                        f"{MAX_CLASSICAL_DLC} bytes, got {msg.length} bytes (fd={msg.is_fd})")
    nodes = {node.value for node in Node}
    if len(msg.senders) != 1 or msg.senders[0] not in nodes:
        problems.append(f"{msg.name}: expected one sender among {sorted(nodes)}, got "
                        f"{msg.senders}")
    if not msg.receivers or not msg.receivers <= nodes:
        problems.append(f"{msg.name}: expected receivers among {sorted(nodes)}, got "
                        f"{sorted(msg.receivers)}")
    return problems


def validate(db: Database, *, layout: E2eLayout = E2E_PROFILE_1,
             source: str = "the database") -> None:
    """Check the project's contract (see the module docstring); report every problem at once.

    Raises
    ------
    DbcContentError
        Listing each problem with what was expected and what was got.
    """
    problems: list[str] = []
    expected_names = {frame.value for frame in Frame}
    got_names = {msg.name for msg in db.messages}
    if got_names != expected_names:
        problems.append(
            f"expected exactly the frames {sorted(expected_names)}, got {sorted(got_names)} "
            f"(missing {sorted(expected_names - got_names)}, "
            f"unknown {sorted(got_names - expected_names)})"
        )
    for msg in db.messages:
        problems += _frame_problems(msg) + _timing_problems(msg)
    for frame in CONTROL_FRAMES:
        if frame.value in got_names:
            problems += _e2e_problems(db.get_message_by_name(frame.value), frame, layout)
    if {Frame.ACTUATOR_CMD.value, Frame.SENSOR_DATA.value} <= got_names:
        ids = {msg.name: msg.frame_id for msg in db.messages}
        actuator, sensor = ids[Frame.ACTUATOR_CMD.value], ids[Frame.SENSOR_DATA.value]
        others = {name: i for name, i in ids.items() if i <= sensor and name not in
                  (Frame.ACTUATOR_CMD.value, Frame.SENSOR_DATA.value)}
        if not actuator < sensor or others:
            problems.append(
                "expected IDs ordered ActuatorCmd < SensorData < every other frame, got "
                f"ActuatorCmd=0x{actuator:X}, SensorData=0x{sensor:X}, at or below it: "
                f"{ {name: hex(i) for name, i in others.items()} }"
            )
    problems += _bus_problems(db)
    try:
        database_version(db, source=source)
    except (DbcContentError, DbcLoadError) as exc:
        problems.append(str(exc))
    if problems:
        listing = "\n  - ".join(problems)
        raise DbcContentError(f"DBC contract violated ({len(problems)} problems):\n  - {listing}")

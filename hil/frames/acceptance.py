"""The ECU's acceptance of a received frame: one decision for the live node and the replay.

A frame on the bus is taken by the ECU, or refused for one reason, in this order:

1. its flags, which python-can gives with every :class:`can.Message`: an error frame
   (:attr:`Verdict.ERROR_FRAME`), a remote frame (``REMOTE``), a 29-bit identifier where the
   DBC has 11-bit ones only (``IDENTIFIER_KIND``), a CAN FD frame on this classical CAN
   node (``FD``);
2. its identifier: not in the DBC (``UNKNOWN_ID``), or a frame of the DBC this node does not
   receive (``OTHER_NODE``: filtered, as an acceptance filter would, not counted as an
   error);
3. for SensorData, VehicleSpeed and RunControl, their payload:
   :func:`hil.frames.codec.check_loop_frame` (the DLC, then the E2E CRC and counter of
   :mod:`firmware_model.e2e`, on the receiver's own state): ``WRONG_DLC``, ``E2E_CRC``,
   ``E2E_COUNTER``; for RunControl, then its command value (``UNKNOWN_COMMAND`` outside the
   DBC's table). VehicleSpeed is checked only by a scheduled ECU (an unscheduled one ignores
   it, as another node's frame); its rejections count in the same EcuStatus counters as
   SensorData's. LaserHeight likewise only by a laser ECU (:mod:`hil.nodes.ecu_laser`), on
   its own receiver.

Steps 1 and 2 are :meth:`Acceptance.screen`; step 3 is :meth:`Acceptance.sensor_payload`,
:meth:`Acceptance.speed_payload` and :meth:`Acceptance.run_control`, and
:meth:`Acceptance.judge` is the three in a row. The
ECU node (:mod:`hil.nodes.ecu`) screens every frame here; during a run it hands a
SensorData payload to its compiled task (:func:`hil.tasks.ecu_task.sensor_task`), which
starts with the very same ``check_loop_frame`` on the same receiver state, and turns the
task's :class:`~hil.frames.codec.RxCode` into a verdict with :func:`verdict_of_code`. The
replay (:mod:`hil.logs.replay`) runs the ECU node itself, and its fast path
(:mod:`hil.logs.replay_fast`) screens here and checks every SensorData payload with
:func:`check_payloads`, ``check_loop_frame`` compiled over the rows of a log: one
decision, so that the three cannot drift apart.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum

import can
import numpy as np
from cantools.database.can import Database, Message

from can_dbc import Frame, load_database
from can_dbc.database import Node, e2e_data_id, message
from firmware_model.e2e import E2eReceiver
from hil.errors import HilError
from hil.frames.codec import Rejection, RxCode, check_loop_frame
from hil.frames.port import ReceivedFrame
from hil.frames.run_control import RunCommand, decode_raw
from plant_sim.jit import jit


class AcceptanceError(HilError):
    """An acceptance set up inconsistently with its table."""


MAX_LOST_IN_A_ROW = 3
"""SensorData frames that may be lost between two accepted ones (E2E ``OK_SOME_LOST``): the
sensor receiver's ``MaxDeltaCounterInit``, since the check widens it by one at each frame."""

RUN_CONTROL_MAX_DELTA = 14
"""RunControl is event-driven: any counter jump is accepted (the largest the counter has)."""


class Verdict(Enum):
    """What the ECU makes of a received frame: taken, or the one reason it is not."""

    ACCEPTED = "accepted"
    ERROR_FRAME = "error_frame"
    REMOTE = "remote"
    IDENTIFIER_KIND = "identifier_kind"  # 29-bit; the DBC has 11-bit identifiers only
    FD = "fd"  # a CAN FD frame; the ECU is a classical CAN node
    UNKNOWN_ID = "unknown_id"
    OTHER_NODE = "other_node"  # a frame of the DBC this node does not receive
    WRONG_DLC = "wrong_dlc"
    E2E_CRC = "e2e_crc"
    E2E_COUNTER = "e2e_counter"  # repeated, out of sequence, not yet in sync, or 15
    UNKNOWN_COMMAND = "unknown_command"  # a RunControl command outside the DBC's table

    @property
    def is_rejection(self) -> bool:
        """Refused for a fault of the frame (not taken, and not merely another node's)."""
        return self not in (Verdict.ACCEPTED, Verdict.OTHER_NODE)

    @property
    def counted_as(self) -> Rejection | None:
        """The EcuStatus rejection counter a refused SensorData or unknown frame increments
        (``None``: not counted there, e.g. an error frame, or RunControl's own)."""
        return _COUNTED_AS.get(self)


_COUNTED_AS = {Verdict.IDENTIFIER_KIND: Rejection.UNKNOWN_ID,
               Verdict.UNKNOWN_ID: Rejection.UNKNOWN_ID, Verdict.WRONG_DLC: Rejection.BAD_DLC,
               Verdict.E2E_CRC: Rejection.BAD_CRC, Verdict.E2E_COUNTER: Rejection.WRONG_SEQUENCE}

_VERDICT_OF_CODE = {RxCode.OK: Verdict.ACCEPTED, RxCode.OK_SOME_LOST: Verdict.ACCEPTED,
                    RxCode.BAD_DLC: Verdict.WRONG_DLC, RxCode.BAD_CRC: Verdict.E2E_CRC,
                    RxCode.WRONG_SEQUENCE: Verdict.E2E_COUNTER}
VERDICTS: tuple[Verdict, ...] = tuple(Verdict)
"""Every verdict, in a fixed order: ``VERDICTS.index(v)`` is its small-integer code in the
replay's arrays."""


_BY_CODE = tuple(_VERDICT_OF_CODE[RxCode(c)] for c in range(len(RxCode)))  # RxCode: 0..n-1


def verdict_of_code(code: int) -> Verdict:
    """The verdict of an :class:`~hil.frames.codec.RxCode` of ``check_loop_frame`` (by
    index: it runs once per received sensor frame)."""
    return _BY_CODE[code]


@dataclass(frozen=True)
class ReceiveTable:
    """What the ECU receives and sends, from the DBC (:func:`receive_table`)."""

    sensor_id: int
    sensor_dlc: int
    sensor_data_id: int
    run_control_id: int
    run_control_dlc: int
    run_control_data_id: int
    speed_id: int
    speed_dlc: int
    speed_data_id: int
    laser_id: int
    laser_dlc: int
    laser_data_id: int
    known_ids: frozenset[int]  # every identifier of the DBC
    own_ids: frozenset[int]  # the frames the ECU sends
    run_control: Message = field(compare=False, hash=False, repr=False)  # its decoder


def receive_table(db: Database | None = None) -> ReceiveTable:
    """The ECU's :class:`ReceiveTable` of ``db`` (default: the project's DBC)."""
    db = db or load_database()
    sensor, ctl = message(db, Frame.SENSOR_DATA), message(db, Frame.RUN_CONTROL)
    speed, laser = message(db, Frame.VEHICLE_SPEED), message(db, Frame.LASER_HEIGHT)
    return ReceiveTable(
        sensor_id=sensor.frame_id, sensor_dlc=sensor.length,
        sensor_data_id=e2e_data_id(sensor) or 0, run_control_id=ctl.frame_id,
        run_control_dlc=ctl.length, run_control_data_id=e2e_data_id(ctl) or 0,
        speed_id=speed.frame_id, speed_dlc=speed.length,
        speed_data_id=e2e_data_id(speed) or 0, laser_id=laser.frame_id, laser_dlc=laser.length,
        laser_data_id=e2e_data_id(laser) or 0,
        known_ids=frozenset(m.frame_id for m in db.messages),
        own_ids=frozenset(m.frame_id for m in db.messages if Node.ECU in m.senders),
        run_control=ctl)


def is_own_frame(msg: can.Message, table: ReceiveTable) -> bool:
    """Whether ``msg`` is one the ECU sends (a classical 11-bit data frame of its own): in a
    log, its output; every other frame of a log is what it receives."""
    return (msg.arbitration_id in table.own_ids and not (
        msg.is_error_frame or msg.is_remote_frame or msg.is_extended_id or msg.is_fd))


@dataclass(frozen=True)
class Judgement:
    """A verdict, and the frame it is about and the command it carried, when known."""

    verdict: Verdict
    frame: Frame | None = None
    command: RunCommand | None = None


@dataclass
class Acceptance:
    """The ECU's receive side: its :class:`ReceiveTable` and its three E2E receivers.

    Parameters
    ----------
    table : ReceiveTable
        Default: the project's DBC.
    sensor_rx : E2eReceiver or None
        The SensorData receiver, whose state the ECU's compiled sensor task checks on (the
        ECU passes its own); default: a new one with ``MaxDeltaCounterInit``
        :data:`MAX_LOST_IN_A_ROW`.

    scheduled : bool
        Whether the ECU runs a speed schedule: only then is VehicleSpeed checked (else it
        is :attr:`Verdict.OTHER_NODE`, ignored).
    laser : bool
        Whether the ECU runs the laser firmware: only then is LaserHeight checked (else it
        is :attr:`Verdict.OTHER_NODE`, ignored).

    Notes
    -----
    :meth:`reset` is the ECU's run reset (START, RESET).
    """

    table: ReceiveTable = field(default_factory=receive_table)
    sensor_rx: E2eReceiver | None = None
    scheduled: bool = False
    laser: bool = False
    control_rx: E2eReceiver = field(init=False)
    speed_rx: E2eReceiver = field(init=False)
    laser_rx: E2eReceiver = field(init=False)

    def __post_init__(self) -> None:
        t = self.table
        if self.sensor_rx is None:
            self.sensor_rx = E2eReceiver(data_id=t.sensor_data_id,
                                         max_delta_counter=MAX_LOST_IN_A_ROW)
        if self.sensor_rx.data_id != t.sensor_data_id:
            raise AcceptanceError(f"expected a SensorData receiver of data ID "
                                  f"0x{t.sensor_data_id:04x}, got 0x{self.sensor_rx.data_id:04x}")
        self.control_rx = E2eReceiver(data_id=t.run_control_data_id,
                                      max_delta_counter=RUN_CONTROL_MAX_DELTA)
        self.speed_rx = E2eReceiver(data_id=t.speed_data_id, max_delta_counter=MAX_LOST_IN_A_ROW)
        self.laser_rx = E2eReceiver(data_id=t.laser_data_id, max_delta_counter=MAX_LOST_IN_A_ROW)

    @property
    def sensor(self) -> E2eReceiver:
        """The SensorData receiver (never ``None`` after construction)."""
        if self.sensor_rx is None:  # for the type checker: __post_init__ set it
            raise AcceptanceError("expected a SensorData receiver, got none")
        return self.sensor_rx

    def screen(self, msg: ReceivedFrame) -> Verdict | Frame:
        """Steps 1 and 2 (flags, identifier): the verdict when they decide it, else the
        frame (SensorData, VehicleSpeed of a scheduled ECU, LaserHeight of a laser ECU, or
        RunControl) whose payload is to be checked."""
        if msg.is_error_frame:
            return Verdict.ERROR_FRAME
        if msg.is_remote_frame:
            return Verdict.REMOTE
        if msg.is_extended_id:
            return Verdict.IDENTIFIER_KIND
        if msg.is_fd:
            return Verdict.FD
        return self.screen_id(msg.arbitration_id)

    def screen_id(self, aid: int) -> Verdict | Frame:
        """Step 2 (identifier) of a classical 11-bit data frame with identifier ``aid``."""
        t = self.table
        if aid == t.sensor_id:
            return Frame.SENSOR_DATA
        if aid == t.run_control_id:
            return Frame.RUN_CONTROL
        if aid == t.speed_id and self.scheduled:
            return Frame.VEHICLE_SPEED
        if aid == t.laser_id and self.laser:
            return Frame.LASER_HEIGHT
        return Verdict.OTHER_NODE if aid in t.known_ids else Verdict.UNKNOWN_ID

    def other_node_ids(self) -> np.ndarray:
        """The identifiers whose classical 11-bit data frames this ECU ignores, whatever
        their payload (:attr:`Verdict.OTHER_NODE`: the DBC's frames it does not take),
        sorted, int64: what a compiled receive loop may count and skip."""
        return np.array(sorted(i for i in self.table.known_ids
                               if self.screen_id(i) is Verdict.OTHER_NODE), dtype=np.int64)

    def sensor_payload(self, data: bytes | bytearray) -> Verdict:
        """Step 3 for SensorData: ``check_loop_frame`` on the sensor receiver."""
        t, rx = self.table, self.sensor
        return verdict_of_code(check_loop_frame(rx.state, t.sensor_data_id,
                                                rx.max_delta_counter, t.sensor_dlc, data))

    def speed_payload(self, data: bytes | bytearray) -> Verdict:
        """Step 3 for VehicleSpeed: ``check_loop_frame`` on the speed receiver."""
        t, rx = self.table, self.speed_rx
        return verdict_of_code(check_loop_frame(rx.state, t.speed_data_id,
                                                rx.max_delta_counter, t.speed_dlc, data))

    def laser_payload(self, data: bytes | bytearray) -> Verdict:
        """Step 3 for LaserHeight: ``check_loop_frame`` on the laser receiver."""
        t, rx = self.table, self.laser_rx
        return verdict_of_code(check_loop_frame(rx.state, t.laser_data_id,
                                                rx.max_delta_counter, t.laser_dlc, data))

    def run_control(self, data: bytes | bytearray) -> Judgement:
        """Step 3 for RunControl: ``check_loop_frame`` on the control receiver, then the
        command value."""
        t = self.table
        verdict = verdict_of_code(check_loop_frame(
            self.control_rx.state, t.run_control_data_id, RUN_CONTROL_MAX_DELTA,
            t.run_control_dlc, data))
        if verdict is not Verdict.ACCEPTED:
            return Judgement(verdict, Frame.RUN_CONTROL)
        try:
            command = RunCommand(decode_raw(t.run_control, data)["RunControl_Command"])
        except ValueError:  # a value outside the table: the frame is refused, not the run
            return Judgement(Verdict.UNKNOWN_COMMAND, Frame.RUN_CONTROL)
        return Judgement(Verdict.ACCEPTED, Frame.RUN_CONTROL, command)

    def judge(self, msg: ReceivedFrame) -> Judgement:
        """The whole decision on ``msg`` (steps 1 to 3); the receivers' states move as the
        ECU's do. It does not reset them on START: that is the ECU's :meth:`reset`."""
        kind = self.screen(msg)
        if isinstance(kind, Verdict):
            return Judgement(kind)
        if kind is Frame.RUN_CONTROL:
            return self.run_control(msg.data)
        if kind is Frame.VEHICLE_SPEED:
            return Judgement(self.speed_payload(msg.data), Frame.VEHICLE_SPEED)
        if kind is Frame.LASER_HEIGHT:
            return Judgement(self.laser_payload(msg.data), Frame.LASER_HEIGHT)
        return Judgement(self.sensor_payload(msg.data), Frame.SENSOR_DATA)

    def reset(self) -> None:
        """The run reset: the sensor, speed and laser receivers forget their counters
        (RunControl's does not, the HIL keeps counting across runs)."""
        self.sensor.reset()
        self.speed_rx.reset()
        self.laser_rx.reset()


@jit
def check_payloads(rx: np.ndarray, data_id: int, max_delta_counter: int, size: int,
                   rows: np.ndarray, codes: np.ndarray) -> None:
    """``check_loop_frame`` of every row of ``rows`` in turn, on the receiver state ``rx``.

    Parameters
    ----------
    rx : numpy.ndarray
        The receiver's state (:attr:`Acceptance.sensor_rx`), updated in place as frame by
        frame.
    data_id, max_delta_counter, size : int
        As :func:`~hil.frames.codec.check_loop_frame` takes them.
    rows : numpy.ndarray
        ``(n, size)`` uint8: the payloads, in the order received.
    codes : numpy.ndarray
        ``(n,)`` int64, written: each payload's :class:`~hil.frames.codec.RxCode`.
    """
    for i in range(rows.shape[0]):
        codes[i] = check_loop_frame(rx, data_id, max_delta_counter, size, rows[i])

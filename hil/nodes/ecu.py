"""The ECU as a CAN node: sensor frames in, the fixed-point firmware, actuator frames out.

It talks only to a :class:`can.BusABC`, so the same code runs on python-can's virtual bus
(in-process tests) and on SocketCAN vcan0 (``porpoise ecu``). Per received frame:

* ``RunControl`` START or RESET: firmware reset, E2E receivers reset, a ``CalibrationId``
  frame sent (calibration hash and DBC version), state RUN; STOP: state INIT, and the
  node returns from :meth:`EcuNode.serve` if asked to stop on STOP;
* ``SensorData`` during a run: one call of the compiled sensor-frame task
  (:func:`hil.tasks.ecu_task.sensor_task`), as firmware would run it. DLC, CRC and counter are
  checked (up to 3 lost frames in a row accepted as ``OK_SOME_LOST``); an invalid frame is
  counted (the receiver's ``rejected``) and reported to the state machine, never a crash.
  A valid frame goes to the state machine (:mod:`firmware_model.supervisor`; the cycles
  lost since the previous one first, from its CRC-protected cycle index), which says
  whether the firmware steps on it, holds the last command or ramps to the safe 0 N; the
  answer is an ``ActuatorCmd`` echoing the frame's cycle index. Outside a run a sensor
  frame is checked and ignored;
* frames of the DBC addressed to other nodes (PlantTruth): ignored, as an acceptance filter
  would; any other identifier: counted as unknown.

Which frames it takes is decided in one place, :mod:`hil.frames.acceptance`, which the
replay uses too: :meth:`EcuNode.receive` screens every frame there (error, remote, 29-bit
and CAN FD frames are refused before their identifier is looked at), and the compiled
sensor task starts with the same payload check (``check_loop_frame``).

Every 100 sensor frames (10 ms of loop time; every 100 ticks of its timer when the ECU's
clock is driven, so that it keeps reporting while no sensor frame comes) an ``EcuStatus``
frame reports the state, the last fault, the fault count and the rejection counters.

A **scheduled** ECU (``schedule``: a :class:`~firmware_model.schedule_cal.ScheduledCalibration`)
also takes the ``VehicleSpeed`` frame: checked as SensorData is (its rejections count in the
same EcuStatus counters, and are not sensor faults), then, during a run, given to the speed
input (:mod:`firmware_model.speed_input`: plausibility, timeout, the held speed), nothing
more: a new held speed's table is filled in slices, one after each answered SensorData frame,
and the firmware steps on it from the frame after the last slice, its state carried over
(:mod:`firmware_model.schedule_fill`, as C ``porpoise_sched_slice``). Its 10 ms
tick is the EcuStatus one: the speed input's tick, EcuStatus, then ``EcuSpeed`` (the held
speed and the input's counters). START and RESET hold the schedule's first grid speed until
the first valid frame. Its CalibrationId carries the schedule's hash. An unscheduled ECU
ignores VehicleSpeed, as another node's frame.

The ECU's own 10 kHz timer is :meth:`EcuNode.timer_tick`: a harness that drives the ECU's
clock (the fault suite) calls it every cycle, and it detects a silent sensor without waiting
for the next frame. In the process runs the plant is the time master (lockstep) and silence
shows in the next frame's cycle index; the wall-clock timer is not armed there, since the
emulated VM runs far below 10 kHz.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any, ClassVar

import can
import numpy as np

from can_dbc import Frame, load_database
from can_dbc.database import DBC_VERSION, message, version_numbers
from firmware_model.calibration import Calibration, FixedCoefficients
from firmware_model.controller import fw_init, fw_reset
from firmware_model.schedule_cal import ScheduledCalibration
from firmware_model.supervisor import EcuState, Supervisor, SupervisorLimits
from hil.errors import HilError
from hil.frames.acceptance import (
    MAX_LOST_IN_A_ROW,
    Acceptance,
    Verdict,
    receive_table,
    verdict_of_code,
)
from hil.frames.codec import (
    ACTUATOR_SIZE,
    SENSOR_SIZE,
    SPEED_SIZE,
    LoopCodec,
    LoopReceiver,
    Rejection,
    check_loop_frame,
    loop_codec,
    unpack_speed,
)
from hil.frames.port import FramePath, FramePort, ReceivedFrame, open_port
from hil.frames.raw_port import CANFD_MTU, RawPort
from hil.frames.run_control import RunCommand
from hil.frames.wire import frame_buffer
from hil.nodes.ecu_schedule import EcuSchedule
from hil.tasks.ecu_report import REPORT_SIZE, RejSlot, rej_counts, report_layout, status_payload
from hil.tasks.ecu_task import EcuSlot, node_state, sensor_task
from hil.tasks.ecu_wire import EcuWireStatus, serve_sensor_frames
from plant_sim.jit import entry_point

STATUS_EVERY = 100
"""Sensor frames between two EcuStatus frames (10 ms at 10 kHz)."""

__all__ = ["MAX_LOST_IN_A_ROW", "EcuNode", "EcuState", "EcuStats", "Reception", "ecu_node",
           "supervisor_limits"]


def supervisor_limits(calibration: Calibration,
                      base: SupervisorLimits | None = None) -> SupervisorLimits:
    """The state machine's limits of an ECU with ``calibration``: ``base`` (default:
    :class:`SupervisorLimits`) with the calibration's force and range limits."""
    return replace(base or SupervisorLimits(), force_max=calibration.u_lim,
                   acc_max=calibration.acc_max, pot_max=calibration.pot_max)


@dataclass(frozen=True)
class Reception:
    """What the ECU made of one received frame."""

    verdict: Verdict
    command: RunCommand | None = None  # the run command it acted on
    answered: bool = False  # an ActuatorCmd was sent for it


_PLAIN = {v: Reception(v) for v in Verdict}  # immutable: built once, not once per frame
_ANSWERED = Reception(Verdict.ACCEPTED, answered=True)


@dataclass
class EcuStats:
    """What the ECU counted."""

    cycles: int = 0  # sensor frames stepped, each answered by one ActuatorCmd
    run_controls: int = 0
    run_control_rejected: int = 0
    frames_received: int = 0
    ignored: int = 0  # error, remote and other nodes' frames; sensor frames outside a run
    speed_frames: int = 0  # valid VehicleSpeed frames given to the speed input in a run
    laser_frames: int = 0  # valid LaserHeight frames taken by a laser ECU in a run
    task_time_s: float = 0.0  # in the compiled sensor-frame task (hil.tasks.ecu_task)
    timed_cycles: int = 0  # the frames task_time_s is of (not those of the wire loop)

    @property
    def commands_sent(self) -> int:
        """ActuatorCmd frames sent: one per stepped cycle."""
        return self.cycles

    def accounted(self, rejected: dict[Rejection, int]) -> int:
        """Received frames with a known fate: answered, rejected (``rejected``: the sensor
        receiver's counts), ignored, or run control; equals ``frames_received``."""
        return (self.cycles + sum(rejected.values()) + self.ignored + self.run_controls
                + self.run_control_rejected + self.speed_frames + self.laser_frames)


@dataclass
class EcuNode:
    """The ECU on a bus (see the module docstring)."""

    bus: can.BusABC
    calibration: Calibration
    codec: LoopCodec = field(default_factory=loop_codec)
    limits: SupervisorLimits = field(default_factory=SupervisorLimits)  # force and range
    # limits are replaced by the calibration's (u_lim, acc_max, pot_max) at construction
    stats: EcuStats = field(default_factory=EcuStats)
    active: bool = False  # a run was started (START or RESET) and not stopped
    frame_path: FramePath = FramePath.AUTO  # raw SocketCAN where the bus allows it
    use_port: FramePort | None = None  # the port to use (default: open_port(bus, frame_path))
    busy_poll: bool = False  # the wire loop polls its socket instead of blocking in a read
    schedule: ScheduledCalibration | None = None  # scheduled on these tables (``calibration``
    # is then its first point: the formats and limits every point shares)
    wire_task: ClassVar[bool] = True  # its sensor task may run in the compiled two-sensor
    # wire loop (a node with a loop of its own, the laser ECU's, builds that one itself)
    takes_laser: ClassVar[bool] = False  # its acceptance checks LaserHeight (the laser ECU)
    report_frames: ClassVar[tuple[Frame, ...]] = (Frame.ECU_STATUS,)  # sent every 10 ms

    def __post_init__(self) -> None:
        # the plausibility and force limits are the calibration's
        self.limits = supervisor_limits(self.calibration, self.limits)
        self.port: FramePort = self.use_port or open_port(self.bus, self.frame_path)
        db = load_database()
        self._status = message(db, Frame.ECU_STATUS)
        self._speed_status = message(db, Frame.ECU_SPEED)
        self._cal_id = message(db, Frame.CALIBRATION_ID)
        self._dbc_version = version_numbers(DBC_VERSION)
        self._fw, self._k = fw_init(self.calibration)
        c = self.codec
        self.sensor_rx = LoopReceiver(frame_id=c.sensor_id, dlc=c.sensor_dlc,
                                      data_id=c.sensor_data_id,
                                      max_delta_counter=MAX_LOST_IN_A_ROW)
        self.acceptance = Acceptance(table=receive_table(db), sensor_rx=self.sensor_rx.e2e,
                                     scheduled=self.schedule is not None,
                                     laser=self.takes_laser)
        self.supervisor = Supervisor(limits=self.limits)
        self._node = node_state()  # indexed by hil.tasks.ecu_task.EcuSlot
        self._silent_ticks = 0
        self._timer_driven = False  # once timer_tick runs, it paces the status frames
        self._ticks = 0
        # the compiled task checks on the acceptance's own receiver state, with its limit
        self._ids = np.array([c.sensor_data_id, self.sensor_rx.e2e.max_delta_counter,
                              c.actuator_data_id], dtype=np.int64)
        self._task_args: tuple[Any, ...] = (
            self.sensor_rx.e2e.state, self.supervisor.st, self.supervisor.lim, self._node,
            self._fw, self._k, self._ids)
        self.scheduled: EcuSchedule | None = None
        if self.schedule is not None:
            if self.calibration != self.schedule.points[0]:
                raise HilError("a scheduled ECU runs on its schedule's first point as its "
                               "calibration (its formats and limits); got another one")
            self.scheduled = EcuSchedule(self.schedule)
            self._use(self.scheduled.coefficients())
            # the speed frame's check, compiled now (on a scratch copy of its receiver)
            rx = self.acceptance.speed_rx
            check_loop_frame(rx.state.copy(), rx.data_id, rx.max_delta_counter, SPEED_SIZE,
                             bytearray(SPEED_SIZE))
        # compiled (or loaded) now, not in the first cycle; called without numba's dispatch,
        # for the payload type python-can hands over
        self._task: Callable[..., int] = entry_point(
            sensor_task, *self._task_args, bytearray(SENSOR_SIZE), bytearray(ACTUATOR_SIZE))
        self._wire_rx = np.zeros(CANFD_MTU, dtype=np.uint8)
        self._wire_tx = frame_buffer(c.actuator_id, ACTUATOR_SIZE)
        # other nodes' frames the wire loop counts and skips (they are ignored, as here)
        self._skip_ids = self.acceptance.other_node_ids()
        self._skipped = np.zeros(1, dtype=np.int64)
        # the report frames (EcuStatus; a laser ECU's EcuLaser), packed by compiled code
        self._report_tx = np.stack([frame_buffer(message(db, f).frame_id, REPORT_SIZE)
                                    for f in self.report_frames])
        self._report_layouts = np.stack([report_layout(f, db) for f in self.report_frames])
        self._rej = np.zeros((len(self.report_frames), len(RejSlot)), dtype=np.int64)
        self._status_out = np.zeros(REPORT_SIZE, dtype=np.uint8)
        self._pack_status: Callable[..., None] = entry_point(  # compiled now, not in a run
            status_payload, self._status_out, self._report_layouts[0], 0, self.supervisor.st,
            np.zeros_like(self._node), self._rej[0])
        # the wire loop, where it applies: compiled now, not in a cycle
        self._raw = self.port if self.wire_task and isinstance(self.port, RawPort) else None
        self._wire: Callable[..., tuple[int, int, int]] | None = (
            None if self._raw is None else entry_point(
                serve_sensor_frames, 0, *self._task_args, c.sensor_id, self._wire_rx,
                self._wire_tx, *self._report_args(), 0, STATUS_EVERY, 0))

    @property
    def identity(self) -> int:
        """The hash the CalibrationId frame carries: the schedule's, or the calibration's."""
        return (self.schedule or self.calibration).hash32

    @property
    def coefficients(self) -> FixedCoefficients:
        """The coefficients the firmware steps on now (a scheduled ECU's: at its held
        speed)."""
        return self._k

    def _use(self, k: FixedCoefficients) -> None:
        """Step the firmware on ``k`` from now on (a scheduled ECU's tables at a new
        speed); its state carries over."""
        self._k = k
        self._task_args = (*self._task_args[:5], k, self._task_args[6])

    @property
    def state(self) -> EcuState:
        """The state reported in EcuStatus (INIT while no run is active)."""
        return self.supervisor.state if self.active else EcuState.INIT

    # -- frames out -------------------------------------------------------------------------
    def _send(self, arbitration_id: int, data: bytes | bytearray) -> None:
        self.port.send(arbitration_id, data)

    def send_calibration_id(self) -> None:
        """The identity frame a log starts with."""
        major, minor, patch = self._dbc_version
        data = self._cal_id.encode({"CalibrationId_CalHash": self.identity,
                                    "CalibrationId_DbcMajor": major,
                                    "CalibrationId_DbcMinor": minor,
                                    "CalibrationId_DbcPatch": patch})
        self._send(self._cal_id.frame_id, data)

    def _sync_rej(self) -> None:
        """The receivers' rejection counters into the report frames' ``rej`` rows."""
        rej_counts(self.sensor_rx.rejected, self._rej[0])

    def send_status(self) -> None:
        """State and rejection counters (12-bit, wrapping), packed as the wire loop packs
        them (:func:`~hil.tasks.ecu_report.status_payload`); a scheduled ECU's EcuSpeed."""
        self._sync_rej()
        out = self._status_out
        self._pack_status(out, self._report_layouts[0], int(self.state), self.supervisor.st,
                          self._node, self._rej[0])
        self._send(self._status.frame_id, out.tobytes())
        if self.scheduled is not None:
            self._send(self._speed_status.frame_id,
                       self.scheduled.status_payload(self._speed_status))

    def _tick_10ms(self) -> None:
        """The 10 ms task: the speed input's tick (scheduled), then the status frames."""
        if self.scheduled is not None:
            self.scheduled.tick()
        self.send_status()

    # -- frames in --------------------------------------------------------------------------
    def reset(self) -> None:
        """Firmware and receivers back to power-on; announce the calibration."""
        fw_reset(self._fw)
        self.acceptance.reset()
        self.supervisor.reset()
        self._node[:] = node_state()
        self._silent_ticks = 0
        if self.scheduled is not None:
            self._use(self.scheduled.reset())
        self.active = True
        self.send_calibration_id()

    def _on_run_control(self, data: bytes | bytearray) -> Reception:
        """Act on a run command; a bad DLC or CRC, a repeated or stale counter, or an unknown
        command value is counted (``stats.run_control_rejected``) and ignored."""
        judged = self.acceptance.run_control(data)
        if judged.command is None:
            self.stats.run_control_rejected += 1
            return _PLAIN[judged.verdict]
        self.stats.run_controls += 1
        if judged.command in (RunCommand.START, RunCommand.RESET):
            self.reset()
        elif judged.command is RunCommand.STOP:
            self.active = False
        return Reception(judged.verdict, judged.command)

    def _refused(self, verdict: Verdict) -> Reception:
        """Count a frame not taken: in its EcuStatus counter, or as ignored."""
        counter = verdict.counted_as
        if counter is None:
            self.stats.ignored += 1  # error, remote, FD frames; other nodes' frames
        else:
            self.sensor_rx.rejected[counter] += 1
        return _PLAIN[verdict]

    def _on_sensor(self, data: bytes | bytearray) -> Reception:
        if not self.active:
            verdict = self.acceptance.sensor_payload(data)
            if verdict is Verdict.ACCEPTED:
                self.stats.ignored += 1  # a valid sensor frame outside a run
                return _PLAIN[verdict]
            return self._refused(verdict)
        if type(data) is not bytearray:  # the entry point's type (python-can's Message.data)
            data = bytearray(data)
        out = bytearray(ACTUATOR_SIZE)
        t0 = time.perf_counter()
        code = self._task(*self._task_args, data, out)  # starts with the acceptance's check
        self.stats.task_time_s += time.perf_counter() - t0
        self.stats.timed_cycles += 1
        verdict = verdict_of_code(code)
        if verdict is not Verdict.ACCEPTED:
            return self._refused(verdict)
        self._send(self.codec.actuator_id, out)
        self.stats.cycles += 1
        self._slices(1)
        if not self._timer_driven and self.stats.cycles % STATUS_EVERY == 0:
            self._tick_10ms()
        return _ANSWERED

    def _on_speed(self, data: bytes | bytearray) -> Reception:
        """A scheduled ECU's VehicleSpeed: checked, then (in a run) the speed input; the
        tables follow a new held speed."""
        verdict = self.acceptance.speed_payload(data)
        if verdict is not Verdict.ACCEPTED:
            return self._refused(verdict)
        if not self.active or self.scheduled is None:
            self.stats.ignored += 1  # a valid speed frame outside a run
            return _PLAIN[verdict]
        self.stats.speed_frames += 1
        self.scheduled.on_frame(unpack_speed(data)[1])
        return _PLAIN[verdict]

    def _slices(self, n: int) -> None:
        """A scheduled ECU's table-fill slices after ``n`` answered frames; the tables
        switched when a fill completed."""
        if self.scheduled is not None and (k := self.scheduled.after_frames(n)) is not None:
            self._use(k)

    def timer_tick(self) -> None:
        """The ECU's 100 us timer (see the module docstring): detects a silent sensor."""
        self._timer_driven = True
        if not self.active:
            return
        self._ticks += 1
        if self._ticks % STATUS_EVERY == 0:  # every 10 ms of the ECU's clock, faults or not
            self._tick_10ms()
        self._silent_ticks = 0 if self._node[EcuSlot.FRAME_SINCE_TICK] else self._silent_ticks + 1
        self._node[EcuSlot.FRAME_SINCE_TICK] = 0
        if self._silent_ticks:
            self.supervisor.silent(self._silent_ticks)

    def receive(self, msg: ReceivedFrame) -> Reception:
        """Process one received frame: its verdict (:mod:`hil.frames.acceptance`), the run
        command it carried and whether it was answered."""
        self.stats.frames_received += 1
        kind = self.acceptance.screen(msg)
        if isinstance(kind, Verdict):
            return self._refused(kind)
        if kind is Frame.RUN_CONTROL:
            return self._on_run_control(msg.data)
        if kind is Frame.VEHICLE_SPEED:
            return self._on_speed(msg.data)
        return self._on_sensor(msg.data)

    def handle(self, msg: ReceivedFrame) -> RunCommand | None:
        """Process one received frame (:meth:`receive`); returns the run command it
        carried, if any."""
        return self.receive(msg).command

    def serve(self, *, timeout_s: float = 30.0, stop_on_stop: bool = True) -> None:
        """Handle frames until STOP (or until no frame came for ``timeout_s``). On a raw
        SocketCAN port, the SensorData frames of a run go through the compiled wire loop
        (:mod:`hil.tasks.ecu_wire`), every other frame through :meth:`handle`."""
        while True:
            if self.active and self._raw is not None and self._wire is not None:
                idle, msg = self._serve_on_wire(self._raw, self._wire, timeout_s)
                if idle:
                    return
            else:
                msg = self.port.recv(timeout_s)
                if msg is None:
                    return
            if msg is None:
                continue
            if self.handle(msg) is RunCommand.STOP and stop_on_stop:
                self.send_status()
                return

    def _serve_on_wire(self, raw: RawPort, wire: Callable[..., tuple[int, int, int]],
                       timeout_s: float) -> tuple[bool, ReceivedFrame | None]:
        """SensorData frames in compiled code until something else needs this node:
        (whether ``timeout_s`` passed without a frame, the frame for :meth:`handle` or
        ``None`` when what was needed is done here: an EcuStatus sent, a refused frame
        counted)."""
        switch = 0 if self.scheduled is None else self.scheduled.frames_to_switch()
        self._sync_rej()
        status, arg, answered = wire(raw.wire(read_timeout_s=timeout_s), *self._wire_args(),
                                     self.codec.sensor_id, self._wire_rx, self._wire_tx,
                                     *self._report_args(timeout_s), self.stats.cycles,
                                     STATUS_EVERY, switch)
        skipped, self._skipped[0] = int(self._skipped[0]), 0
        self.stats.cycles += answered
        self.stats.ignored += skipped  # other nodes' frames, as _refused counts them
        self.stats.frames_received += answered + skipped
        self._slices(answered)
        if status == EcuWireStatus.TIMEOUT:
            return True, None
        if status == EcuWireStatus.OTHER:
            return False, raw.parse(self._wire_rx, arg)
        if status == EcuWireStatus.WRITE_FAILED:
            raise HilError(f"the CAN socket refused an ActuatorCmd after cycle "
                           f"{self.stats.cycles}")
        if status == EcuWireStatus.REFUSED:
            self.stats.frames_received += 1
            self._refused(verdict_of_code(arg))
        elif status == EcuWireStatus.STATUS_DUE:
            self._tick_10ms()
        elif status != EcuWireStatus.SWITCH_DUE:  # SWITCH_DUE: the tables switched (above)
            self._wire_status(EcuWireStatus(status), arg)
        return False, None

    def _report_args(self, timeout_s: float = 0.0) -> tuple[Any, ...]:
        """The wire loop's arguments after its frame buffers: the other nodes' identifiers
        and their count, the report frames' buffers, layouts and counters, whether the
        loop sends them (not for a scheduled ECU, whose 10 ms task is Python's), and how long
        it busy-polls for a frame (``busy_poll``: ``timeout_s``; else 0, a blocking read)."""
        spin_ns = round(timeout_s * 1e9) if self.busy_poll else 0
        return (self._skip_ids, self._skipped, self._report_tx, self._report_layouts,
                self._rej, self.scheduled is None, spin_ns)

    def _wire_args(self) -> tuple[Any, ...]:
        """The state arguments of this node's wire loop, between its socket and its
        sensor identifier: the sensor task's."""
        return self._task_args

    def _wire_status(self, status: EcuWireStatus, arg: int) -> None:
        """A return of a subclass's own wire loop (none here)."""
        raise HilError(f"expected a return of the two-sensor wire loop, got {status.name} "
                       f"({arg})")


def ecu_node(bus: can.BusABC, *, calibration: Calibration,
             schedule: ScheduledCalibration | None = None,
             node: type[EcuNode] | None = None, **kwargs: Any) -> EcuNode:
    """The ECU node (``node``: its class, default :class:`EcuNode`) on ``calibration``, or
    scheduled on ``schedule`` (on its first point: ``calibration`` is then not used)."""
    cls = node or EcuNode
    if schedule is not None:
        return cls(bus=bus, calibration=schedule.points[0], schedule=schedule, **kwargs)
    return cls(bus=bus, calibration=calibration, **kwargs)

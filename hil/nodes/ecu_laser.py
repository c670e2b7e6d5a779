"""The laser ECU node: the ECU of :mod:`hil.nodes.ecu` running the laser firmware, with the
ride-height laser's LaserHeight frame in and its EcuLaser report out.

Built as the scheduled node is (:mod:`hil.nodes.ecu_schedule`): the plain node with a few
additions, everything else (run control, SensorData checks, state machine, EcuStatus) its.

* **LaserHeight** (PLANT to ECU, after the sample's latency, before that sample's
  SensorData): screened by the same acceptance (:mod:`hil.frames.acceptance`, ``laser``
  on) and checked on its own E2E receiver (DLC 5, CRC, counter with up to
  :data:`~hil.frames.acceptance.MAX_LOST_IN_A_ROW` lost frames): a rejection is counted in
  EcuStatus's counters (as VehicleSpeed's are) and in EcuLaser's, and is never a sensor
  fault. In a run an accepted frame becomes the newest reading (its count; valid when its
  Status is VALID; a reading of any other status is counted as invalid).
* **SensorData**: the compiled laser task (:func:`hil.tasks.ecu_laser_task.laser_sensor_task`)
  hands the newest reading to :func:`~firmware_model.laser_fixed.fw_step_laser`, ``fresh``
  when a checked LaserHeight came since the previous accepted SensorData: the lockstep run
  is then bit-identical to the co-simulation, which delivers each reading at its sample.
* **EcuLaser** (every 10 ms, right after EcuStatus): the laser path's trust, its
  degradations, the readings it refused (disagreeing with the estimate or beyond the rate
  bound), its stuck runs, the invalid readings and the LaserHeight check's rejections.

Its CalibrationId carries :attr:`~hil.loop.laser_firmware.LaserFirmware.hash32` (the
calibration and the laser path together). On a raw SocketCAN port, during a run, its
LaserHeight and SensorData frames go through its own compiled wire loop
(:func:`hil.tasks.ecu_laser_wire.serve_laser_frames`: the same checks, the same reading
taken, the same task), every other frame through the node's Python path.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import can
import numpy as np

from can_dbc import Frame, load_database
from can_dbc.database import message
from firmware_model.laser_fixed import LaserFwState, laser_fw_init, refused_count
from firmware_model.laser_float import Refusal
from hil.errors import HilError
from hil.frames.acceptance import Verdict, verdict_of_code
from hil.frames.codec import (
    ACTUATOR_SIZE,
    LASER_SIZE,
    SENSOR_SIZE,
    Rejection,
)
from hil.frames.port import ReceivedFrame
from hil.frames.raw_port import RawPort
from hil.loop.laser_firmware import LaserFirmware
from hil.nodes.ecu import STATUS_EVERY, EcuNode, Reception
from hil.tasks.ecu_laser_task import LaserSlot, laser_sensor_task, laser_slots, take_reading
from hil.tasks.ecu_laser_wire import LaserWireSlot, serve_laser_frames
from hil.tasks.ecu_report import REPORT_SIZE, laser_report_payload, rej_counts
from hil.tasks.ecu_wire import EcuWireStatus
from plant_sim.jit import entry_point


@dataclass
class EcuLaserNode(EcuNode):
    """The laser ECU on a bus (see the module docstring); ``firmware`` is required."""

    firmware: LaserFirmware | None = None
    wire_task: ClassVar[bool] = False  # not the two-sensor wire loop: its own, built here
    takes_laser: ClassVar[bool] = True
    report_frames: ClassVar[tuple[Frame, ...]] = (Frame.ECU_STATUS, Frame.ECU_LASER)

    def __post_init__(self) -> None:
        if self.firmware is None or self.schedule is not None:
            raise HilError("a laser ECU runs its laser firmware, unscheduled; got "
                             f"firmware {self.firmware!r}, schedule {self.schedule!r}")
        if self.calibration != self.firmware.calibration:
            raise HilError("a laser ECU runs on its laser firmware's calibration; got "
                             "another one")
        super().__post_init__()
        self._laser_msg = message(load_database(), Frame.ECU_LASER)
        self._ls = laser_fw_init()
        self._lnode = laser_slots()
        self.laser_rejected: dict[Rejection, int] = dict.fromkeys(Rejection, 0)
        self._task_args = (*self._task_args, self._ls, self.firmware.laser, self._lnode)
        self._task = entry_point(laser_sensor_task, *self._task_args,
                                 bytearray(SENSOR_SIZE), bytearray(ACTUATOR_SIZE))
        # compiled now, not at the run's first reading
        self._take = entry_point(take_reading, self._lnode, bytearray(LASER_SIZE))
        self._laser_out = np.zeros(REPORT_SIZE, dtype=np.uint8)
        self._pack_laser = entry_point(laser_report_payload, self._laser_out,
                                       self._report_layouts[1], self._ls, laser_slots(),
                                       self._rej[1])
        table, lrx = self.acceptance.table, self.acceptance.laser_rx
        self._laser_ids = np.zeros(len(LaserWireSlot), dtype=np.int64)
        self._laser_ids[[LaserWireSlot.LASER_ID, LaserWireSlot.DATA_ID,
                         LaserWireSlot.MAX_DELTA, LaserWireSlot.DLC]] = (
            table.laser_id, table.laser_data_id, lrx.max_delta_counter, table.laser_dlc)
        self._taken = np.zeros(1, dtype=np.int64)  # LaserHeight frames its wire loop took
        if isinstance(self.port, RawPort):  # its own wire loop: compiled now, not in a cycle
            self._raw = self.port
            self._wire = entry_point(serve_laser_frames, 0, *self._wire_args(),
                                     self.codec.sensor_id, self._wire_rx, self._wire_tx,
                                     *self._report_args(), 0, STATUS_EVERY, 0)

    @property
    def identity(self) -> int:
        """The hash the CalibrationId frame carries: the laser firmware's."""
        return self._firmware.hash32

    @property
    def _firmware(self) -> LaserFirmware:
        if self.firmware is None:  # for the type checker: __post_init__ refused it
            raise HilError("expected the laser firmware, got none")
        return self.firmware

    def reset(self) -> None:
        """As the plain ECU's, and the laser path and its counters back to power-on."""
        for arr in self._ls:
            arr[:] = 0  # laser_fw_init is all zeros
        self._lnode[:] = laser_slots()
        self.laser_rejected = dict.fromkeys(Rejection, 0)
        super().reset()

    def receive(self, msg: ReceivedFrame) -> Reception:
        """A LaserHeight frame here; every other frame as the plain ECU takes it."""
        if (msg.arbitration_id == self.acceptance.table.laser_id
                and self.acceptance.screen(msg) is Frame.LASER_HEIGHT):
            self.stats.frames_received += 1
            return self._on_laser(msg.data)
        return super().receive(msg)

    def _on_laser(self, data: bytes | bytearray) -> Reception:
        """Checked on the laser receiver; in a run, the newest reading."""
        verdict = self.acceptance.laser_payload(data)
        if verdict is not Verdict.ACCEPTED:
            return self._laser_refused(verdict)
        if not self.active:
            self.stats.ignored += 1  # a valid laser frame outside a run
            return Reception(verdict)
        self.stats.laser_frames += 1
        self._take(self._lnode, data if type(data) is bytearray else bytearray(data))
        return Reception(verdict)

    def _laser_refused(self, verdict: Verdict) -> Reception:
        """A LaserHeight frame the laser receiver refused: counted in EcuLaser's counters
        and, as every refusal, in EcuStatus's."""
        if (counter := verdict.counted_as) is not None:
            self.laser_rejected[counter] += 1
        return self._refused(verdict)

    # -- the wire loop (a raw SocketCAN port) -------------------------------------------
    def _wire_args(self) -> tuple[Any, ...]:
        """The laser task's state, then the laser receiver's (its state, its parameters,
        the frames taken)."""
        return (*self._task_args, self.acceptance.laser_rx.state, self._laser_ids, self._taken)

    def _serve_on_wire(self, raw: RawPort, wire: Any, timeout_s: float
                       ) -> tuple[bool, ReceivedFrame | None]:
        """As the plain node's; the LaserHeight frames its loop took counted as
        :meth:`_on_laser` counts them."""
        self._taken[0] = 0
        try:
            return super()._serve_on_wire(raw, wire, timeout_s)
        finally:
            taken = int(self._taken[0])
            self.stats.laser_frames += taken
            self.stats.frames_received += taken

    def _wire_status(self, status: EcuWireStatus, arg: int) -> None:
        """``LASER_REFUSED``: the refused LaserHeight frame counted as on python-can's
        path."""
        if status is not EcuWireStatus.LASER_REFUSED:
            super()._wire_status(status, arg)
            return
        self.stats.frames_received += 1
        self._laser_refused(verdict_of_code(arg))

    def send_status(self) -> None:
        """EcuStatus (and EcuSpeed) as the plain ECU's, then EcuLaser."""
        super().send_status()
        self._send(self._laser_msg.frame_id, self.laser_payload())

    def _sync_rej(self) -> None:
        """Both receivers' rejection counters into the report frames' ``rej`` rows."""
        super()._sync_rej()
        rej_counts(self.laser_rejected, self._rej[1])

    def laser_payload(self) -> bytes:
        """The EcuLaser frame's payload now, packed as the wire loop packs it
        (:func:`~hil.tasks.ecu_report.laser_report_payload`)."""
        self._sync_rej()
        out = self._laser_out
        self._pack_laser(out, self._report_layouts[1], self._ls, self._lnode, self._rej[1])
        return out.tobytes()

    def laser_report(self) -> dict[str, Any]:
        """The laser path's state for a run's report (whole counts, not wrapped)."""
        ls, ln = self._ls, self._lnode
        return {"degraded": int(ls.degraded[0]), "degradations": int(ln[LaserSlot.DEGRADATIONS]),
                "refused": refused_count(LaserFwState(*ls)), "stuck": int(ls.diag[Refusal.STUCK]),
                "invalid": int(ln[LaserSlot.INVALID]),
                "since_valid": int(ls.since_valid[0]),
                "rejected": {r.value: n for r, n in self.laser_rejected.items()}}

    @property
    def laser_state(self) -> tuple[np.ndarray, ...]:
        """The laser path's integer state (:class:`~firmware_model.laser_fixed.LaserFwState`)."""
        return tuple(self._ls)


def laser_ecu_node(bus: can.BusABC, *, firmware: LaserFirmware, **kwargs: Any) -> EcuLaserNode:
    """The laser ECU node on ``firmware`` (its calibration is the node's)."""
    return EcuLaserNode(bus=bus, calibration=firmware.calibration, firmware=firmware, **kwargs)

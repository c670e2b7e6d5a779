"""The ECU's SensorData frames on a raw SocketCAN socket, compiled whole.

During a run the ECU node (:class:`hil.nodes.ecu.EcuNode`) hands its socket to
:func:`serve_sensor_frames`, which reads frames and, for each classical SensorData frame,
runs the very task of the node's Python path (:func:`~hil.tasks.ecu_task.sensor_task`, on the
same state arrays) and writes the ActuatorCmd it answers with. Everything else goes back to
the node, which then judges it as on python-can's path (:mod:`hil.frames.acceptance`):

* another node's frame of the DBC (a classical 11-bit data frame whose identifier the
  acceptance ignores whatever its payload,
  :meth:`~hil.frames.acceptance.Acceptance.other_node_ids`, the plant's PlantTruth among
  them): counted in ``skipped`` and skipped here, as the node's Python path counts it as
  ignored;
* any other frame: another identifier, a flag (extended, remote, error) or a CAN FD frame
  (``OTHER``, the frame left in ``rx``);
* a SensorData frame the task refuses (wrong DLC, CRC, counter: ``REFUSED`` with the
  :class:`~hil.frames.codec.RxCode`);
* a LaserHeight frame the laser ECU's loop (:mod:`hil.tasks.ecu_laser_wire`) refuses
  (``LASER_REFUSED`` with the code);
* the cycle an EcuStatus frame is due, for a node whose reports are not sent here
  (``STATUS_DUE``: a scheduled ECU, whose 10 ms task also ticks its speed input in Python;
  an unscheduled one's EcuStatus, and a laser ECU's EcuLaser, are packed and sent by the loop
  itself, :mod:`hil.tasks.ecu_report`, so that a run never leaves compiled code for them:
  in the node's Python the detour took 0.2-0.5 ms on the host, several periods at 10 kHz),
  the frame after which a scheduled
  ECU's table fill completes (``SWITCH_DUE``: the node switches its tables before the next
  frame, :mod:`firmware_model.schedule_fill`), a read timeout (``TIMEOUT``: the
  socket's ``SO_RCVTIMEO``, the node's idle timeout, or the socket shut down) and a failed
  write.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np

from firmware_model.calibration import FixedCoefficients
from firmware_model.controller import FirmwareState
from firmware_model.supervisor import Sup
from hil.frames.codec import ACTUATOR_SIZE, RxCode
from hil.frames.wire import CAN_MTU, DATA_OFFSET, can_id_of, wire_read, wire_write
from hil.frames.wire_clock import wire_spin_read
from hil.tasks.ecu_report import REPORT_SIZE, status_payload
from hil.tasks.ecu_task import sensor_task
from plant_sim.jit import jit, jit_inline


class EcuWireStatus(IntEnum):
    """Why :func:`serve_sensor_frames` returned."""

    TIMEOUT = 0
    OTHER = 1
    REFUSED = 2
    STATUS_DUE = 3
    WRITE_FAILED = 4
    SWITCH_DUE = 5
    LASER_REFUSED = 6  # the laser ECU's loop only


GO_ON = -1
""":func:`send_answer`'s verdict when the loop is to read the next frame."""
WRITE_FAILED_CODE = int(EcuWireStatus.WRITE_FAILED)  # plain ints: one type with GO_ON
STATUS_DUE_CODE = int(EcuWireStatus.STATUS_DUE)
_SWITCH_DUE = int(EcuWireStatus.SWITCH_DUE)


@jit_inline
def read_frame(fd: int, rx: np.ndarray, spin_ns: int) -> int:
    """The next frame into ``rx``: a blocking read (the socket's ``SO_RCVTIMEO``), or, with
    ``spin_ns`` > 0, busy-polled for up to ``spin_ns``
    (:func:`~hil.frames.wire_clock.wire_spin_read`, the node's ``busy_poll``): its size, 0
    (shut down) or -1 (the timeout)."""
    if spin_ns > 0:
        return wire_spin_read(fd, rx, spin_ns)
    return wire_read(fd, rx)


@jit_inline
def skip_other_node(n: int, can_id: int, skip_ids: np.ndarray, skipped: np.ndarray) -> bool:
    """Whether the frame read (``n`` bytes, ``can_id`` with its flags) is another node's
    (a classical frame whose identifier is in ``skip_ids``); if so it is counted in
    ``skipped[0]``."""
    if n != CAN_MTU:
        return False
    for i in range(skip_ids.size):
        if skip_ids[i] == can_id:
            skipped[0] += 1
            return True
    return False


@jit_inline
def send_reports(fd: int, sup: np.ndarray, node: np.ndarray, report_tx: np.ndarray,
                 report_layouts: np.ndarray, rej: np.ndarray) -> bool:
    """EcuStatus (row 0 of ``report_tx``, ``report_layouts`` and ``rej``) written; False if
    the socket refused it. A laser ECU's EcuLaser (row 1) follows from its own loop."""
    status_payload(report_tx[0, DATA_OFFSET:DATA_OFFSET + REPORT_SIZE], report_layouts[0],
                   sup[Sup.STATE], sup, node, rej[0])
    return wire_write(fd, report_tx[0]) >= 0


@jit_inline
def send_answer(fd: int, tx: np.ndarray, answered: int, cycles: int, status_every: int,
                switch_after: int) -> tuple[int, int]:
    """Write the ActuatorCmd in ``tx``, an accepted SensorData frame's answer: (the
    :class:`EcuWireStatus` to return, or :data:`GO_ON`; the frames answered, this one
    included when written). See :func:`serve_sensor_frames` for ``cycles``,
    ``status_every`` and ``switch_after``."""
    if wire_write(fd, tx) < 0:
        return WRITE_FAILED_CODE, answered
    answered += 1
    if (cycles + answered) % status_every == 0:
        return STATUS_DUE_CODE, answered
    if answered == switch_after:
        return _SWITCH_DUE, answered
    return GO_ON, answered


@jit
def serve_sensor_frames(fd: int, rx_state: np.ndarray, sup: np.ndarray, lim: np.ndarray,
                        node: np.ndarray, fw: FirmwareState, k: FixedCoefficients,
                        ids: np.ndarray, sensor_id: int, rx: np.ndarray, tx: np.ndarray,
                        skip_ids: np.ndarray, skipped: np.ndarray, report_tx: np.ndarray,
                        report_layouts: np.ndarray, rej: np.ndarray, reports_here: bool,
                        spin_ns: int, cycles: int, status_every: int, switch_after: int
                        ) -> tuple[int, int, int]:
    """Serve SensorData frames until one of the returns of the module docstring: (an
    :class:`EcuWireStatus`, the frame's size for ``OTHER`` or the code for ``REFUSED``, the
    frames answered). ``cycles`` is the node's count of answered frames so far (for the
    EcuStatus every ``status_every``); ``switch_after`` the frames after which the node's
    tables switch (0: none due; ``STATUS_DUE`` is returned first when both fall on one
    frame, the node's count tells it); ``tx`` is the ActuatorCmd's ``can_frame``, its header
    filled in; ``skip_ids`` and ``skipped`` as :func:`skip_other_node` takes them; with
    ``reports_here`` the EcuStatus due is sent here (:func:`send_reports`: ``report_tx``, one
    ``can_frame`` per row, ``report_layouts`` and ``rej`` as
    :mod:`hil.tasks.ecu_report` takes them) and the loop goes on; the Supervisor's state is
    the node's in a run (the loop runs only then); ``spin_ns`` as :func:`read_frame` takes
    it."""
    answered = 0
    while True:
        n = read_frame(fd, rx, spin_ns)
        if n <= 0:  # 0: the socket was shut down (a CAN socket never reads 0 bytes)
            return EcuWireStatus.TIMEOUT, 0, answered
        can_id = can_id_of(rx)  # a flag makes the can_id differ
        if n != CAN_MTU or can_id != sensor_id:
            if skip_other_node(n, can_id, skip_ids, skipped):
                continue
            return EcuWireStatus.OTHER, n, answered
        length = int(rx[4])
        code = sensor_task(rx_state, sup, lim, node, fw, k, ids,
                           rx[DATA_OFFSET:DATA_OFFSET + length],
                           tx[DATA_OFFSET:DATA_OFFSET + ACTUATOR_SIZE])
        if code > RxCode.OK_SOME_LOST:
            return EcuWireStatus.REFUSED, code, answered
        status, answered = send_answer(fd, tx, answered, cycles, status_every, switch_after)
        if status == STATUS_DUE_CODE and reports_here:
            if not send_reports(fd, sup, node, report_tx, report_layouts, rej):
                return WRITE_FAILED_CODE, 0, answered
            continue
        if status != GO_ON:
            return status, 0, answered

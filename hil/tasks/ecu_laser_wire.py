"""The laser ECU's LaserHeight and SensorData frames on a raw SocketCAN socket, compiled
whole.

The laser ECU node's counterpart of :func:`hil.tasks.ecu_wire.serve_sensor_frames` (its
returns, its answer and its EcuStatus cadence, through the same
:func:`~hil.tasks.ecu_wire.send_answer`), with the two frames of the laser ECU's loop taken
as its python-can path takes them (:class:`hil.nodes.ecu_laser.EcuLaserNode`):

* a classical **LaserHeight** frame: checked on the laser receiver (``laser_rx``: DLC, E2E
  CRC and counter, :func:`~hil.frames.codec.check_loop_frame` with the receiver's own
  accepted counter jump, as :meth:`hil.frames.acceptance.Acceptance.laser_payload` checks
  it); an accepted one becomes the newest reading
  (:func:`~hil.tasks.ecu_laser_task.take_reading`) and is counted in ``taken``, a refused one
  goes back to the node (``LASER_REFUSED`` with the :class:`~hil.frames.codec.RxCode`),
  which counts it in EcuStatus's and EcuLaser's counters;
* a classical **SensorData** frame: the laser ECU's task
  (:func:`~hil.tasks.ecu_laser_task.laser_sensor_task`, on the node's state arrays), which
  hands the newest reading to the laser firmware's public step and answers.

Another node's frame is counted and skipped, everything else goes back to the node as in
the two-sensor loop (``OTHER``: another identifier, a flag, a CAN FD frame); the EcuStatus
due is sent here, then EcuLaser. The loop runs only during a run (the node's ``active``),
so an accepted reading is always one of a run.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np

from firmware_model.calibration import FixedCoefficients
from firmware_model.controller import FirmwareState
from firmware_model.laser_fixed import LaserFixed, LaserFwState
from hil.frames.codec import ACTUATOR_SIZE, RxCode, check_loop_frame
from hil.frames.wire import CAN_MTU, DATA_OFFSET, can_id_of, wire_write
from hil.tasks.ecu_laser_task import laser_sensor_task, take_reading
from hil.tasks.ecu_report import REPORT_SIZE, laser_report_payload
from hil.tasks.ecu_wire import (
    GO_ON,
    STATUS_DUE_CODE,
    WRITE_FAILED_CODE,
    EcuWireStatus,
    read_frame,
    send_answer,
    send_reports,
    skip_other_node,
)
from plant_sim.jit import jit, jit_inline


class LaserWireSlot(IntEnum):
    """The LaserHeight receiver's parameters in :func:`serve_laser_frames`' ``laser_ids``."""

    LASER_ID = 0  # LaserHeight's 11-bit identifier
    DATA_ID = 1  # its E2E data ID
    MAX_DELTA = 2  # the laser receiver's accepted counter jump
    DLC = 3  # its payload length (the DBC's)


@jit_inline
def _laser_frame(laser_rx: np.ndarray, laser_ids: np.ndarray, lnode: np.ndarray,
                 taken: np.ndarray, data: np.ndarray) -> int:
    """A LaserHeight payload checked and, when accepted, taken: its RxCode."""
    code = check_loop_frame(laser_rx, laser_ids[LaserWireSlot.DATA_ID],
                            laser_ids[LaserWireSlot.MAX_DELTA], laser_ids[LaserWireSlot.DLC],
                            data)
    if code <= RxCode.OK_SOME_LOST:
        take_reading(lnode, data)
        taken[0] += 1
    return code


@jit_inline
def send_laser_report(fd: int, ls: LaserFwState, lnode: np.ndarray, report_tx: np.ndarray,
                      report_layouts: np.ndarray, rej: np.ndarray) -> bool:
    """EcuLaser (row 1 of ``report_tx``, ``report_layouts`` and ``rej``) written; False if
    the socket refused it."""
    laser_report_payload(report_tx[1, DATA_OFFSET:DATA_OFFSET + REPORT_SIZE],
                         report_layouts[1], ls, lnode, rej[1])
    return wire_write(fd, report_tx[1]) >= 0


@jit
def serve_laser_frames(fd: int, rx_state: np.ndarray, sup: np.ndarray, lim: np.ndarray,
                       node: np.ndarray, fw: FirmwareState, k: FixedCoefficients,
                       ids: np.ndarray, ls: LaserFwState, lk: LaserFixed, lnode: np.ndarray,
                       laser_rx: np.ndarray, laser_ids: np.ndarray, taken: np.ndarray,
                       sensor_id: int, rx: np.ndarray, tx: np.ndarray, skip_ids: np.ndarray,
                       skipped: np.ndarray, report_tx: np.ndarray, report_layouts: np.ndarray,
                       rej: np.ndarray, reports_here: bool, spin_ns: int, cycles: int,
                       status_every: int, switch_after: int) -> tuple[int, int, int]:
    """Serve LaserHeight and SensorData frames until one of the returns of
    :func:`hil.tasks.ecu_wire.serve_sensor_frames` or ``LASER_REFUSED``: (an
    :class:`~hil.tasks.ecu_wire.EcuWireStatus`, the frame's size for ``OTHER`` or the code
    for ``REFUSED`` and ``LASER_REFUSED``, the frames answered).

    Parameters
    ----------
    fd, rx_state, sup, lim, node, fw, k, ids
        As :func:`~hil.tasks.ecu_wire.serve_sensor_frames` takes them.
    ls, lk, lnode
        The laser path's state and constants and the node's laser slots, as
        :func:`~hil.tasks.ecu_laser_task.laser_sensor_task` takes them.
    laser_rx : numpy.ndarray
        The laser receiver's E2E state (:attr:`hil.frames.acceptance.Acceptance.laser_rx`),
        checked on in place.
    laser_ids : numpy.ndarray
        :class:`LaserWireSlot` values, int64.
    taken : numpy.ndarray
        ``(1,)`` int64: accepted LaserHeight frames, counted up here.
    sensor_id, rx, tx, skip_ids, skipped, report_tx, report_layouts, rej, reports_here, spin_ns
        As :func:`~hil.tasks.ecu_wire.serve_sensor_frames` takes them, with a second row
        for EcuLaser, sent right after EcuStatus.
    cycles, status_every, switch_after
        As :func:`~hil.tasks.ecu_wire.serve_sensor_frames` takes them (a laser ECU is
        unscheduled: ``switch_after`` 0).

    Returns
    -------
    tuple of int
        Status, argument, frames answered.
    """
    answered = 0
    laser_id = laser_ids[LaserWireSlot.LASER_ID]
    while True:
        n = read_frame(fd, rx, spin_ns)
        if n <= 0:  # 0: the socket was shut down (a CAN socket never reads 0 bytes)
            return EcuWireStatus.TIMEOUT, 0, answered
        can_id = can_id_of(rx)  # a flag makes the can_id differ from either identifier
        if n != CAN_MTU or (can_id != sensor_id and can_id != laser_id):
            if skip_other_node(n, can_id, skip_ids, skipped):
                continue
            return EcuWireStatus.OTHER, n, answered
        data = rx[DATA_OFFSET:DATA_OFFSET + int(rx[4])]
        if can_id == laser_id:
            code = _laser_frame(laser_rx, laser_ids, lnode, taken, data)
            if code > RxCode.OK_SOME_LOST:
                return EcuWireStatus.LASER_REFUSED, code, answered
            continue
        code = laser_sensor_task(rx_state, sup, lim, node, fw, k, ids, ls, lk, lnode, data,
                                 tx[DATA_OFFSET:DATA_OFFSET + ACTUATOR_SIZE])
        if code > RxCode.OK_SOME_LOST:
            return EcuWireStatus.REFUSED, code, answered
        status, answered = send_answer(fd, tx, answered, cycles, status_every, switch_after)
        if status == STATUS_DUE_CODE and reports_here:
            if not (send_reports(fd, sup, node, report_tx, report_layouts, rej)
                    and send_laser_report(fd, ls, lnode, report_tx, report_layouts, rej)):
                return WRITE_FAILED_CODE, 0, answered
            continue
        if status != GO_ON:
            return status, 0, answered

"""The ECU's report frames, EcuStatus and EcuLaser, packed by compiled code from the DBC's own
signal layout.

The model ECU sends them every 10 ms (:data:`hil.nodes.ecu.STATUS_EVERY` answered frames)
from Python on python-can's path and from its compiled wire loops
(:mod:`hil.tasks.ecu_wire`, :mod:`hil.tasks.ecu_laser_wire`) on the raw one, without
leaving compiled code in a run: both call :func:`status_payload` and
:func:`laser_report_payload`, so the two paths put the same bytes on the wire. Every signal
of both frames is an unsigned little-endian count (scale 1, offset 0): the layout (start
bit, length of each signal, in the order of :class:`StatusSignal` and
:class:`LaserReportSignal`) is read from the DBC by :func:`report_layout`, which refuses
anything else; the tests compare every packed frame with cantools' encoder.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np
from cantools.database.can import Database

from can_dbc import Frame, load_database
from can_dbc.database import message
from firmware_model.laser_fixed import LaserFwState
from firmware_model.laser_float import Refusal
from firmware_model.node_state import EcuSlot
from firmware_model.supervisor import Sup
from hil.errors import HilError
from hil.frames.codec import Rejection
from hil.tasks.ecu_laser_task import LaserSlot
from plant_sim.jit import jit_inline

REPORT_SIZE = 8
"""EcuStatus and EcuLaser are 8 bytes long."""


class ReportLayoutError(HilError):
    """A report frame of the DBC is not one :func:`pack_counts` can pack."""


class StatusSignal(IntEnum):
    """EcuStatus's signals, in the order of :func:`status_payload`'s values."""

    STATE = 0
    SATURATED = 1
    LAST_FAULT = 2
    FAULT_COUNT = 3
    REJ_BAD_CRC = 4
    REJ_BAD_DLC = 5
    REJ_UNKNOWN_ID = 6
    REJ_WRONG_SEQ = 7


class LaserReportSignal(IntEnum):
    """EcuLaser's signals, in the order of :func:`laser_report_payload`'s values."""

    DEGRADED = 0
    STUCK = 1
    DEGRADATIONS = 2
    REFUSED = 3
    INVALID = 4
    REJ_BAD_CRC = 5
    REJ_BAD_DLC = 6
    REJ_WRONG_SEQ = 7


class RejSlot(IntEnum):
    """A receiver's rejection counters as the report frames carry them (``rej`` arrays)."""

    BAD_CRC = 0
    BAD_DLC = 1
    UNKNOWN_ID = 2  # EcuStatus only
    WRONG_SEQUENCE = 3


_N_STATUS, _N_LASER = len(StatusSignal), len(LaserReportSignal)  # plain ints for numba

_REJ = {RejSlot.BAD_CRC: Rejection.BAD_CRC, RejSlot.BAD_DLC: Rejection.BAD_DLC,
        RejSlot.UNKNOWN_ID: Rejection.UNKNOWN_ID, RejSlot.WRONG_SEQUENCE: Rejection.WRONG_SEQUENCE}


def rej_counts(rejected: dict[Rejection, int], out: np.ndarray) -> None:
    """A receiver's rejection counters (``rejected``, by :class:`~hil.frames.codec.Rejection`)
    into ``out``, a :class:`RejSlot` row (int64)."""
    for slot, why in _REJ.items():
        out[slot] = rejected.get(why, 0)


_NAMES = {
    Frame.ECU_STATUS: ("State", "Saturated", "LastFault", "FaultCount", "RejBadCrc",
                       "RejBadDlc", "RejUnknownId", "RejWrongSeq"),
    Frame.ECU_LASER: ("Degraded", "Stuck", "Degradations", "Refused", "Invalid", "RejBadCrc",
                      "RejBadDlc", "RejWrongSeq"),
}


def report_layout(frame: Frame, db: Database | None = None) -> np.ndarray:
    """``(8, 2)`` int64: start bit and length of each signal of ``frame`` (EcuStatus in
    :class:`StatusSignal` order, EcuLaser in :class:`LaserReportSignal` order).

    Raises
    ------
    ReportLayoutError
        ``frame`` is not a report frame, a signal is missing, or is not an unsigned
        little-endian count (scale 1, offset 0), or the frame is not 8 bytes long.
    """
    if frame not in _NAMES:
        raise ReportLayoutError(f"expected one of {[f.value for f in _NAMES]}, got {frame}")
    msg, names = message(db or load_database(), frame), _NAMES[frame]
    prefix = f"{msg.name}_"
    by_name = {s.name.removeprefix(prefix): s for s in msg.signals}
    if msg.length != REPORT_SIZE or sorted(by_name) != sorted(names):
        raise ReportLayoutError(f"{msg.name}: expected {REPORT_SIZE} bytes with "
                                f"{sorted(names)}, the DBC has {msg.length} bytes with "
                                f"{sorted(by_name)}")
    out = np.zeros((len(names), 2), dtype=np.int64)
    for i, name in enumerate(names):
        s = by_name[name]
        if (s.byte_order != "little_endian" or s.is_float or s.is_signed or s.scale != 1
                or s.offset != 0):
            raise ReportLayoutError(f"{prefix}{name}: expected an unsigned little-endian "
                                    f"count (scale 1, offset 0), got {s.byte_order}, "
                                    f"signed {s.is_signed}, float {s.is_float}, scale "
                                    f"{s.scale}, offset {s.offset}")
        out[i] = (s.start, s.length)
    return out


@jit_inline
def pack_counts(out: np.ndarray, layout: np.ndarray, values: np.ndarray) -> None:
    """Pack the non-negative counts ``values`` (one per row of ``layout``) into the 8-byte
    ``out``.

    Scaling and overflow
    --------------------
    Each count keeps its low ``length`` bits (a counter wraps, as the ECU's counters do in
    the frame: ``% 4096`` for 12 bits); no rounding (scale 1, offset 0). The counts are
    non-negative int64 and the 64-bit frame is built unsigned, so no shift meets a sign.
    """
    frame = np.uint64(0)
    for i in range(layout.shape[0]):
        start, length = layout[i, 0], layout[i, 1]
        mask = (1 << length) - 1
        frame |= np.uint64(values[i] & mask) << np.uint64(start)
    for b in range(REPORT_SIZE):
        out[b] = np.uint8((frame >> np.uint64(8 * b)) & np.uint64(0xFF))


@jit_inline
def status_payload(out: np.ndarray, layout: np.ndarray, state: int, sup: np.ndarray,
                   node: np.ndarray, rej: np.ndarray) -> None:
    """EcuStatus into ``out``: ``state`` (an EcuState), the saturation flag of ``node``
    (:class:`~firmware_model.node_state.EcuSlot`), the last fault and fault count of the
    supervisor's ``sup``, the sensor receiver's counters ``rej`` (:class:`RejSlot`); the
    flag is then cleared (it covers the 10 ms since the previous EcuStatus). Scaling and
    overflow: :func:`pack_counts` (each counter's low bits)."""
    values = np.empty(_N_STATUS, dtype=np.int64)
    values[StatusSignal.STATE] = state
    values[StatusSignal.SATURATED] = node[EcuSlot.SATURATED]
    values[StatusSignal.LAST_FAULT] = sup[Sup.LAST_FAULT]
    values[StatusSignal.FAULT_COUNT] = sup[Sup.FAULT_COUNT]
    values[StatusSignal.REJ_BAD_CRC] = rej[RejSlot.BAD_CRC]
    values[StatusSignal.REJ_BAD_DLC] = rej[RejSlot.BAD_DLC]
    values[StatusSignal.REJ_UNKNOWN_ID] = rej[RejSlot.UNKNOWN_ID]
    values[StatusSignal.REJ_WRONG_SEQ] = rej[RejSlot.WRONG_SEQUENCE]
    node[EcuSlot.SATURATED] = 0
    pack_counts(out, layout, values)


@jit_inline
def laser_report_payload(out: np.ndarray, layout: np.ndarray, ls: LaserFwState,
                         lnode: np.ndarray, rej: np.ndarray) -> None:
    """EcuLaser into ``out``: the laser path's trust and refusals (``ls``), its node slots
    (``lnode``: :class:`~hil.tasks.ecu_laser_task.LaserSlot`), the laser receiver's
    counters ``rej`` (:class:`RejSlot`). Scaling and overflow: :func:`pack_counts`."""
    values = np.empty(_N_LASER, dtype=np.int64)
    values[LaserReportSignal.DEGRADED] = ls.degraded[0]
    values[LaserReportSignal.STUCK] = ls.diag[Refusal.STUCK]
    values[LaserReportSignal.DEGRADATIONS] = lnode[LaserSlot.DEGRADATIONS]
    values[LaserReportSignal.REFUSED] = ls.diag[Refusal.DISAGREED] + ls.diag[Refusal.TOO_FAST]
    values[LaserReportSignal.INVALID] = lnode[LaserSlot.INVALID]
    values[LaserReportSignal.REJ_BAD_CRC] = rej[RejSlot.BAD_CRC]
    values[LaserReportSignal.REJ_BAD_DLC] = rej[RejSlot.BAD_DLC]
    values[LaserReportSignal.REJ_WRONG_SEQ] = rej[RejSlot.WRONG_SEQUENCE]
    pack_counts(out, layout, values)

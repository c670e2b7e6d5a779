"""The compiled EcuStatus and EcuLaser packers (hil/tasks/ecu_report.py) against cantools'
encoder, counters at, below and past every signal's width (they wrap in the frame)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from can_dbc import Frame, load_database
from can_dbc.database import message
from firmware_model.laser_fixed import laser_fw_init
from firmware_model.laser_float import Refusal
from firmware_model.node_state import EcuSlot, node_state
from firmware_model.supervisor import Sup, sup_state
from hil.tasks.ecu_laser_task import LaserSlot, laser_slots
from hil.tasks.ecu_report import (
    LaserReportSignal,
    RejSlot,
    ReportLayoutError,
    StatusSignal,
    laser_report_payload,
    report_layout,
    status_payload,
)

DB = load_database()
STATUS, LASER = message(DB, Frame.ECU_STATUS), message(DB, Frame.ECU_LASER)
STATUS_LAYOUT, LASER_LAYOUT = report_layout(Frame.ECU_STATUS), report_layout(Frame.ECU_LASER)


def _boundary(bits: int) -> st.SearchStrategy[int]:
    """Counts around a signal's width: 0, 1, the top, the wrap, twice the wrap, and any."""
    top = (1 << bits) - 1
    dense = [0, 1, top - 1, top, top + 1, top + 2, 2 * top + 1, 2 * top + 2]
    return st.one_of(st.sampled_from(dense), st.integers(0, 1 << 40))


def _signal_bits(msg, name: str) -> int:
    return msg.get_signal_by_name(f"{msg.name}_{name}").length


@settings(max_examples=400, deadline=None)
@given(state=st.integers(0, 3), saturated=st.integers(0, 1), last_fault=st.integers(0, 7),
       fault_count=_boundary(_signal_bits(STATUS, "FaultCount")),
       rej=st.lists(_boundary(12), min_size=4, max_size=4))
def test_every_ecu_status_is_what_cantools_encodes(state, saturated, last_fault, fault_count,
                                                   rej):
    sup, node = sup_state(), node_state()
    sup[Sup.LAST_FAULT], sup[Sup.FAULT_COUNT] = last_fault, fault_count
    node[EcuSlot.SATURATED] = saturated
    out = np.zeros(8, np.uint8)
    status_payload(out, STATUS_LAYOUT, state, sup, node, np.array(rej, dtype=np.int64))
    ref = STATUS.encode({
        "EcuStatus_State": state, "EcuStatus_Saturated": saturated,
        "EcuStatus_LastFault": last_fault, "EcuStatus_FaultCount": fault_count % 256,
        "EcuStatus_RejBadCrc": rej[RejSlot.BAD_CRC] % 4096,
        "EcuStatus_RejBadDlc": rej[RejSlot.BAD_DLC] % 4096,
        "EcuStatus_RejUnknownId": rej[RejSlot.UNKNOWN_ID] % 4096,
        "EcuStatus_RejWrongSeq": rej[RejSlot.WRONG_SEQUENCE] % 4096}, scaling=False)
    assert bytes(out) == ref
    assert node[EcuSlot.SATURATED] == 0  # the flag covers one report's 10 ms


@settings(max_examples=400, deadline=None)
@given(degraded=st.integers(0, 1), stuck=_boundary(3), degradations=_boundary(12),
       disagreed=_boundary(11), too_fast=_boundary(11), invalid=_boundary(12),
       rej=st.lists(_boundary(8), min_size=4, max_size=4))
def test_every_ecu_laser_is_what_cantools_encodes(degraded, stuck, degradations, disagreed,
                                                  too_fast, invalid, rej):
    ls, lnode = laser_fw_init(), laser_slots()
    ls.degraded[0] = degraded
    ls.diag[Refusal.STUCK], ls.diag[Refusal.DISAGREED] = stuck, disagreed
    ls.diag[Refusal.TOO_FAST] = too_fast
    lnode[LaserSlot.DEGRADATIONS], lnode[LaserSlot.INVALID] = degradations, invalid
    out = np.zeros(8, np.uint8)
    laser_report_payload(out, LASER_LAYOUT, ls, lnode, np.array(rej, dtype=np.int64))
    ref = LASER.encode({
        "EcuLaser_Degraded": degraded, "EcuLaser_Stuck": stuck % 8,
        "EcuLaser_Degradations": degradations % 4096,
        "EcuLaser_Refused": (disagreed + too_fast) % 4096, "EcuLaser_Invalid": invalid % 4096,
        "EcuLaser_RejBadCrc": rej[RejSlot.BAD_CRC] % 256,
        "EcuLaser_RejBadDlc": rej[RejSlot.BAD_DLC] % 256,
        "EcuLaser_RejWrongSeq": rej[RejSlot.WRONG_SEQUENCE] % 256}, scaling=False)
    assert bytes(out) == ref


def test_the_layouts_are_the_dbcs_in_the_enums_order():
    for frame, signals in ((Frame.ECU_STATUS, StatusSignal), (Frame.ECU_LASER,
                                                              LaserReportSignal)):
        msg, layout = message(DB, frame), report_layout(frame)
        assert layout.shape == (len(signals), 2)
        by_start = {s.start: s for s in msg.signals}
        assert sorted(by_start) == sorted(int(x) for x in layout[:, 0])
        for row in layout:
            assert by_start[int(row[0])].length == row[1]


def test_a_frame_that_is_no_report_is_refused_with_what_was_expected():
    with pytest.raises(ReportLayoutError, match="expected one of"):
        report_layout(Frame.SENSOR_DATA)

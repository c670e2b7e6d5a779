"""AUTOSAR E2E Profile 1 on the wire: the CRC and the protection, against independent code.

* the raw polynomial (CRC-8 SAE J1850) against ``crccheck`` and its published check value;
* Profile 1's CRC (start 0x00, no final XOR) against ``crccheck`` with those parameters;
* every protected frame kind of the DBC (its DLC and ``E2EDataId``), every counter and
  hypothesis payloads: protected here and checked by ``autosar-e2e``
  (``e2e.p01.e2e_p01_check``, ``DATAID_BOTH``), and protected by ``autosar-e2e`` and
  checked here; the bytes are the same;
* the PRS's own protocol examples (``AUTOSAR_PRS_E2EProtocol``, "E2E Profile 1 Protocol
  Examples": DataID 0x123, 8 bytes of zeros, counters 0 and 1);
* every protected frame of the golden logs passes ``autosar-e2e``'s check.

The counter rules of ``E2E_P01Check`` are in ``tests/test_e2e_check.py``.
"""

from __future__ import annotations

import gzip
from pathlib import Path

import can
import e2e
import pytest
from crccheck.crc import Crc8Base, Crc8SaeJ1850
from hypothesis import given
from hypothesis import strategies as st

from can_dbc import Frame, load_database
from can_dbc.database import CONTROL_FRAMES, e2e_data_id, message
from firmware_model.e2e import (
    COUNTER_MODULO,
    CRC8_TABLE,
    E2eReceiver,
    E2eStatus,
    crc8_sae_j1850,
    frame_crc,
    frame_crcs,
    protect,
)

DB = load_database()
KINDS = {frame: (message(DB, frame).length, e2e_data_id(message(DB, frame)))
         for frame in CONTROL_FRAMES}
"""Each protected frame kind: (DLC, data ID), from the DBC."""
COUNTERS = range(COUNTER_MODULO)
GOLDEN = sorted((Path(__file__).parent / "files").glob("golden_*.log.gz"))


class Crc8Profile1(Crc8Base):
    """crccheck's CRC-8 engine with Profile 1's net parameters ([PRS_E2E_00070])."""

    _poly = 0x1D
    _initvalue = 0x00
    _xoroutput = 0x00
    _reflect_input = False
    _reflect_output = False


# -- the raw polynomial ------------------------------------------------------------------------
def test_published_check_value():
    # CRC-8/SAE-J1850 catalogue entry: check = 0x4B for "123456789"
    assert crc8_sae_j1850(b"123456789") == 0x4B
    assert Crc8SaeJ1850.calc(b"123456789") == 0x4B


@pytest.mark.parametrize("data", [b"", b"\x00", b"\xff", b"\x00" * 8, b"\xff" * 8,
                                  bytes(range(256))])
def test_boundary_payloads_match_crccheck(data):
    assert crc8_sae_j1850(data) == Crc8SaeJ1850.calc(data)


@given(st.binary(max_size=64))
def test_table_driven_crc_matches_crccheck(data):
    assert crc8_sae_j1850(data) == Crc8SaeJ1850.calc(data)


def test_table_is_the_polynomial():
    assert CRC8_TABLE[1] == 0x1D and CRC8_TABLE[2] == 0x3A
    assert CRC8_TABLE[0x80] == 0x26  # by hand: 0x80 shifted out eight times
    assert len(set(CRC8_TABLE)) == 256  # a CRC table is a permutation


def test_autosar_crc_library_agrees_on_the_raw_polynomial():
    assert e2e.crc.calculate_crc8(b"123456789") == 0x4B == e2e.crc.CRC8_CHECK


# -- Profile 1's CRC ---------------------------------------------------------------------------
@given(data_id=st.integers(0, 0xFFFF), frame=st.binary(min_size=2, max_size=8))
def test_frame_crc_is_profile_1s_crc_over_the_data_id_then_the_payload(data_id, frame):
    expected = Crc8Profile1.calc(bytes([data_id & 0xFF, data_id >> 8]) + frame[1:])
    assert frame_crc(data_id, frame) == expected


def test_profile_1_is_crc8_continued_from_0xff_and_xored_with_0xff():
    """[PRS_E2E_00070]: ``Crc_CalculateCRC8(.., 0xFF, FALSE)`` then ``^ 0xFF``."""
    data = bytes([0x20, 0x10, 0x05, 0x00, 0x34, 0x12, 0x07, 0x00])
    crc = e2e.crc.calculate_crc8(data[:2], start_value=0xFF, first_call=False)
    crc = e2e.crc.calculate_crc8(data[2:], start_value=crc, first_call=False) ^ 0xFF
    assert frame_crc(0x1020, bytes([0]) + data[2:]) == crc


def test_the_old_sae_j1850_start_and_xor_would_not_be_profile_1():
    frame = bytearray(8)
    protect(0x1020, frame, 0)
    old = crc8_sae_j1850(bytes([0x20, 0x10]) + bytes(frame[1:]))
    assert frame[0] != old


# -- the PRS's examples ------------------------------------------------------------------------
@pytest.mark.parametrize(("counter", "expected"), [
    (0, "cc00000000000000"), (1, "9101000000000000")])
def test_the_prs_profile_1_example_dataid_both(counter, expected):
    """DataID 0x123, DataLength 64, CRCOffset 0, CounterOffset 8, DATAID_BOTH."""
    frame = bytearray(8)
    protect(0x123, frame, counter)
    assert frame.hex() == expected


@pytest.mark.parametrize(("mode", "expected"), [
    (e2e.p01.E2E_P01_DATAID_BOTH, ("cc00000000000000", "9101000000000000")),
    (e2e.p01.E2E_P01_DATAID_ALT, ("ce00000000000000", "0201000000000000")),
    (e2e.p01.E2E_P01_DATAID_LOW, ("ce00000000000000", "9301000000000000")),
    (e2e.p01.E2E_P01_DATAID_NIBBLE, ("2a10000000000000", "7711000000000000"))])
def test_the_reference_reproduces_the_prs_examples_in_every_data_id_mode(mode, expected):
    """The independent implementation is itself right, in all four modes."""
    frame = bytearray(8)
    e2e.p01.e2e_p01_protect(frame, 0x123, data_id_mode=mode, increment_counter=False)
    first = frame.hex()
    e2e.p01.e2e_p01_protect(frame, 0x123, data_id_mode=mode, increment_counter=True)
    assert (first, frame.hex()) == expected


# -- ours against autosar-e2e, both ways -------------------------------------------------------
def _ours(frame: Frame, counter: int, payload: bytes) -> bytearray:
    dlc, data_id = KINDS[frame]
    data = bytearray(2) + bytearray(payload[:dlc - 2].ljust(dlc - 2, b"\x00"))
    protect(data_id, data, counter)
    return data


def _theirs(frame: Frame, counter: int, payload: bytes) -> bytearray:
    dlc, data_id = KINDS[frame]
    data = bytearray(2) + bytearray(payload[:dlc - 2].ljust(dlc - 2, b"\x00"))
    data[1] = counter
    e2e.p01.e2e_p01_protect(data, data_id, data_id_mode=e2e.p01.E2E_P01_DATAID_BOTH,
                            increment_counter=False)
    return data


def test_the_dbc_protects_five_frame_kinds_with_distinct_ids():
    assert set(KINDS) == {Frame.ACTUATOR_CMD, Frame.SENSOR_DATA, Frame.VEHICLE_SPEED,
                          Frame.RUN_CONTROL, Frame.LASER_HEIGHT}
    assert len({data_id for _, data_id in KINDS.values()}) == 5


@pytest.mark.parametrize("frame", CONTROL_FRAMES)
@pytest.mark.parametrize("counter", COUNTERS)
def test_every_kind_and_counter_protected_here_passes_autosar_e2e(frame, counter):
    for payload in (b"", b"\xff" * 6, bytes(range(1, 7))):
        data = _ours(frame, counter, payload)
        assert e2e.p01.e2e_p01_check(data, KINDS[frame][1]), (frame, counter, data.hex())
        assert data == _theirs(frame, counter, payload)


@pytest.mark.parametrize("frame", CONTROL_FRAMES)
@given(counter=st.integers(0, 14), payload=st.binary(min_size=6, max_size=6))
def test_hypothesis_payloads_protected_here_pass_autosar_e2e(frame, counter, payload):
    data = _ours(frame, counter, payload)
    assert e2e.p01.e2e_p01_check(data, KINDS[frame][1])


@pytest.mark.parametrize("frame", CONTROL_FRAMES)
@given(counter=st.integers(0, 14), payload=st.binary(min_size=6, max_size=6))
def test_hypothesis_payloads_protected_by_autosar_e2e_pass_here(frame, counter, payload):
    data = _theirs(frame, counter, payload)
    assert frame_crc(KINDS[frame][1], data) == data[0]
    assert E2eReceiver(data_id=KINDS[frame][1]).check(data) is E2eStatus.INITIAL


@pytest.mark.parametrize("frame", CONTROL_FRAMES)
@pytest.mark.parametrize("counter", COUNTERS)
def test_every_counter_protected_by_autosar_e2e_is_accepted_in_sequence(frame, counter):
    """A receiver here takes the reference's frames 0, 1, .. counter in order."""
    rx = E2eReceiver(data_id=KINDS[frame][1])
    got = [rx.check(_theirs(frame, c, b"\x5a" * 6)) for c in range(counter + 1)]
    assert got == [E2eStatus.INITIAL] + [E2eStatus.OK] * counter


@pytest.mark.parametrize("frame", CONTROL_FRAMES)
def test_another_kinds_data_id_fails_both_implementations(frame):
    others = [f for f in CONTROL_FRAMES if f is not frame]
    for counter in COUNTERS:
        data = _ours(frame, counter, b"\x11" * 6)
        for other in others:
            assert not e2e.p01.e2e_p01_check(data, KINDS[other][1])
            assert frame_crc(KINDS[other][1], data) != data[0]


@given(payload=st.binary(min_size=8, max_size=8), bit=st.integers(0, 63))
def test_any_single_bit_flip_fails_both_implementations(payload, bit):
    data = _ours(Frame.SENSOR_DATA, payload[1] % 15, payload[2:])
    data[bit // 8] ^= 1 << (bit % 8)
    theirs = e2e.p01.e2e_p01_check(data, KINDS[Frame.SENSOR_DATA][1])
    assert not theirs
    assert E2eReceiver(data_id=KINDS[Frame.SENSOR_DATA][1]).check(data) in (
        E2eStatus.WRONG_CRC, E2eStatus.INPUT_ERROR)


def test_counter_15_is_refused_by_both():
    data = _ours(Frame.SENSOR_DATA, 0, b"")
    data[1] |= 0x0F
    data[0] = frame_crc(KINDS[Frame.SENSOR_DATA][1], data)  # a valid CRC, counter 15
    assert not e2e.p01.e2e_p01_check(data, KINDS[Frame.SENSOR_DATA][1])
    assert E2eReceiver(data_id=KINDS[Frame.SENSOR_DATA][1]).check(data) is E2eStatus.INPUT_ERROR


@given(rows=st.lists(st.binary(min_size=8, max_size=8), min_size=1, max_size=20))
def test_vectorised_crcs_equal_the_compiled_one(rows):
    import numpy as np

    frames = np.frombuffer(b"".join(rows), dtype=np.uint8).reshape(-1, 8)
    assert frame_crcs(0x1020, frames).tolist() == [frame_crc(0x1020, r) for r in rows]


# -- the golden logs ---------------------------------------------------------------------------
def _logged(path: Path) -> list[can.Message]:
    with gzip.open(path, "rt") as f:
        return list(can.CanutilsLogReader(f))


@pytest.mark.parametrize("path", GOLDEN, ids=lambda p: p.name)
def test_every_protected_frame_of_the_golden_logs_passes_autosar_e2e(path):
    by_id = {message(DB, frame).frame_id: frame for frame in CONTROL_FRAMES}
    checked = dict.fromkeys(CONTROL_FRAMES, 0)
    for msg in _logged(path):
        frame = by_id.get(msg.arbitration_id)
        if frame is None:
            continue
        assert len(msg.data) == KINDS[frame][0]
        assert e2e.p01.e2e_p01_check(bytearray(msg.data), KINDS[frame][1]), (frame, msg)
        checked[frame] += 1
    assert checked[Frame.SENSOR_DATA] > 100 and checked[Frame.ACTUATOR_CMD] > 100
    assert checked[Frame.RUN_CONTROL] >= 1

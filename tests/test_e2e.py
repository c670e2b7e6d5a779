import pytest
from crccheck.crc import Crc8SaeJ1850
from hypothesis import given
from hypothesis import strategies as st

from firmware_model.e2e import (
    CRC8_TABLE,
    E2eReceiver,
    E2eStatus,
    crc8_sae_j1850,
    frame_crc,
    protect,
)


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


@given(data_id=st.integers(0, 0xFFFF), frame=st.binary(min_size=2, max_size=8))
def test_frame_crc_covers_the_data_id_then_the_payload(data_id, frame):
    expected = Crc8SaeJ1850.calc(bytes([data_id & 0xFF, data_id >> 8]) + frame[1:])
    assert frame_crc(data_id, frame) == expected


def test_table_is_the_polynomial():
    assert CRC8_TABLE[1] == 0x1D and CRC8_TABLE[2] == 0x3A
    assert CRC8_TABLE[0x80] == 0x26  # by hand: 0x80 shifted out eight times
    assert len(set(CRC8_TABLE)) == 256  # a CRC table is a permutation


def _frame(counter, payload=b"\x01\x02\x03\x04\x05\x06", data_id=0x1020):
    f = bytearray(b"\x00\x00" + payload)
    protect(data_id, f, counter)
    return f


@pytest.mark.parametrize(
    ("counters", "statuses"),
    [
        ([0, 1, 2], [E2eStatus.OK, E2eStatus.OK, E2eStatus.OK]),
        ([13, 14, 0], [E2eStatus.OK, E2eStatus.OK, E2eStatus.OK]),  # wraps 14 -> 0
        ([3, 3], [E2eStatus.OK, E2eStatus.REPEATED]),
        ([3, 5], [E2eStatus.OK, E2eStatus.WRONG_SEQUENCE]),
        ([3, 2], [E2eStatus.OK, E2eStatus.WRONG_SEQUENCE]),
    ],
)
def test_counter_sequences(counters, statuses):
    rx = E2eReceiver(data_id=0x1020)
    assert [rx.check(_frame(c)) for c in counters] == statuses


def test_some_lost_within_the_allowed_delta():
    rx = E2eReceiver(data_id=0x1020, max_delta_counter=3)
    assert [rx.check(_frame(c)) for c in (0, 2, 5, 9)] == [
        E2eStatus.OK, E2eStatus.OK_SOME_LOST, E2eStatus.OK_SOME_LOST, E2eStatus.WRONG_SEQUENCE]


def test_wrong_crc_wrong_id_counter_15_and_no_data():
    rx = E2eReceiver(data_id=0x1020)
    f = _frame(1)
    f[4] ^= 0x01
    assert rx.check(f) is E2eStatus.WRONG_CRC
    assert rx.check(_frame(1, data_id=0x1010)) is E2eStatus.WRONG_CRC  # another frame's ID
    bad = bytearray(_frame(0))
    bad[1] = 0x0F
    bad[0] = frame_crc(0x1020, bad)
    assert rx.check(bad) is E2eStatus.WRONG_SEQUENCE
    assert rx.check(None) is E2eStatus.NO_NEW_DATA
    assert rx.check(b"\x00") is E2eStatus.WRONG_CRC


@given(st.binary(max_size=64))
def test_any_bytes_give_a_status_never_an_exception(data):
    assert isinstance(E2eReceiver(data_id=0x1010).check(data), E2eStatus)


def test_a_rejected_frame_never_moves_the_reference_counter():
    rx = E2eReceiver(data_id=0x1020, max_delta_counter=4)
    # reversed triples after 0: 3 2 1, 6 5 4: the newest of each is accepted, the rest late
    got = [rx.check(_frame(c)) for c in (0, 3, 2, 1, 6, 5, 4, 7)]
    assert got == [E2eStatus.OK, E2eStatus.OK_SOME_LOST, E2eStatus.WRONG_SEQUENCE,
                   E2eStatus.WRONG_SEQUENCE, E2eStatus.OK_SOME_LOST, E2eStatus.WRONG_SEQUENCE,
                   E2eStatus.WRONG_SEQUENCE, E2eStatus.OK]


def test_an_old_frame_does_not_make_the_next_good_one_wrong():
    rx = E2eReceiver(data_id=0x1020)
    assert [rx.check(_frame(c)) for c in (5, 6, 1, 7)] == [
        E2eStatus.OK, E2eStatus.OK, E2eStatus.WRONG_SEQUENCE, E2eStatus.OK]


def test_a_restarted_sender_resynchronises_after_three_frames_in_order():
    rx = E2eReceiver(data_id=0x1020)
    got = [rx.check(_frame(c)) for c in (10, 11, 0, 1, 2, 3)]
    assert got == [E2eStatus.OK, E2eStatus.OK, E2eStatus.WRONG_SEQUENCE,
                   E2eStatus.WRONG_SEQUENCE, E2eStatus.OK_SOME_LOST, E2eStatus.OK]

import cantools
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from can_dbc import Frame, load_database
from can_dbc.database import e2e_data_id, message
from firmware_model.e2e import E2eStatus
from hil.frames.codec import (
    LASER_SIZE,
    FrameLayoutError,
    FrameLengthError,
    LaserStatus,
    LoopReceiver,
    Rejection,
    _check_layout,
    loop_codec,
    pack_laser,
    unpack_laser,
)

DB = load_database()
CODEC = loop_codec(DB)


@given(counter=st.integers(0, 14), cycle=st.integers(0, 65535),
       acc=st.integers(-20000, 20000), pot=st.integers(0, 7500))
def test_sensor_frame_matches_cantools(counter, cycle, acc, pot):
    data = CODEC.encode_sensor(counter=counter, cycle=cycle, acc=acc, pot=pot)
    raw = message(DB, Frame.SENSOR_DATA).decode(bytes(data), scaling=False)
    assert raw["SensorData_Counter"] == counter and raw["SensorData_CycleIndex"] == cycle
    assert raw["SensorData_AccelZ"] == acc and raw["SensorData_PotPosition"] == pot
    again = message(DB, Frame.SENSOR_DATA).encode(raw, scaling=False)
    assert again == bytes(data)
    s = CODEC.decode_sensor(data)
    assert (s.counter, s.cycle, s.acc_counts, s.pot_counts) == (counter, cycle, acc, pot)


@given(counter=st.integers(0, 14), echo=st.integers(0, 65535), force=st.integers(-20000, 20000))
def test_actuator_frame_matches_cantools(counter, echo, force):
    data = CODEC.encode_actuator(counter=counter, cycle_echo=echo, force=force)
    raw = message(DB, Frame.ACTUATOR_CMD).decode(bytes(data), scaling=False)
    assert raw["ActuatorCmd_Force"] == force and raw["ActuatorCmd_CycleEcho"] == echo
    assert message(DB, Frame.ACTUATOR_CMD).encode(raw, scaling=False) == bytes(data)


def test_a_changed_dbc_layout_is_refused():
    text = DB.as_dbc_string().replace("SensorData_AccelZ : 32|16@1-",
                                      "SensorData_AccelZ : 32|14@1-")
    changed = cantools.database.load_string(text, strict=False)
    with pytest.raises(FrameLayoutError, match="SensorData"):
        _check_layout(changed, Frame.SENSOR_DATA)


def _rx():
    return LoopReceiver(frame_id=CODEC.sensor_id, dlc=CODEC.sensor_dlc,
                        data_id=CODEC.sensor_data_id)


def test_receiver_classifies_and_counts():
    rx = _rx()
    ok = CODEC.encode_sensor(counter=0, cycle=0, acc=2000, pot=3748)
    assert rx.accept(CODEC.sensor_id, ok) is E2eStatus.OK
    assert rx.accept(0x123, ok) is Rejection.UNKNOWN_ID
    assert rx.accept(CODEC.sensor_id, ok[:7]) is Rejection.BAD_DLC
    bad = bytearray(CODEC.encode_sensor(counter=1, cycle=1, acc=2000, pot=3748))
    bad[5] ^= 0x40
    assert rx.accept(CODEC.sensor_id, bad) is Rejection.BAD_CRC
    assert rx.accept(CODEC.sensor_id, ok) is Rejection.WRONG_SEQUENCE  # counter 0 again
    assert rx.rejected == {Rejection.UNKNOWN_ID: 1, Rejection.BAD_DLC: 1, Rejection.BAD_CRC: 1,
                           Rejection.WRONG_SEQUENCE: 1}


@given(frame_id=st.integers(0, 0x7FF), data=st.binary(max_size=8))
def test_receiver_never_raises(frame_id, data):
    status = _rx().accept(frame_id, data)
    assert isinstance(status, E2eStatus | Rejection)


INT16_EDGES = [-32768, -32767, -1, 0, 1, 32766, 32767]


@pytest.mark.parametrize("acc", INT16_EDGES)
@pytest.mark.parametrize("pot", [0, 1, 32767, 32768, 65534, 65535])
def test_sensor_fields_at_their_word_limits_match_cantools(acc, pot):
    data = CODEC.encode_sensor(counter=14, cycle=65535, acc=acc, pot=pot)
    raw = message(DB, Frame.SENSOR_DATA).decode(bytes(data), scaling=False)
    assert (raw["SensorData_AccelZ"], raw["SensorData_PotPosition"]) == (acc, pot)
    s = CODEC.decode_sensor(bytes(data))
    assert (s.acc_counts, s.pot_counts, s.cycle, s.counter) == (acc, pot, 65535, 14)


@pytest.mark.parametrize("force", INT16_EDGES)
def test_actuator_force_at_its_word_limits_matches_cantools(force):
    data = CODEC.encode_actuator(counter=0, cycle_echo=0, force=force)
    raw = message(DB, Frame.ACTUATOR_CMD).decode(bytes(data), scaling=False)
    assert raw["ActuatorCmd_Force"] == force == CODEC.decode_actuator(data).force_counts


@pytest.mark.parametrize(("acc", "pot"), [(-32769, 0), (32768, 0), (0, -1), (0, 65536)])
def test_a_reading_outside_its_signal_is_refused_not_wrapped(acc, pot):
    with pytest.raises(ValueError, match="AccelZ must fit int16"):
        CODEC.encode_sensor(counter=0, cycle=0, acc=acc, pot=pot)


@pytest.mark.parametrize("force", [-32769, 32768, 40000])
def test_a_force_outside_its_signal_is_refused_not_wrapped(force):
    with pytest.raises(ValueError, match="Force must fit int16"):
        CODEC.encode_actuator(counter=0, cycle_echo=0, force=force)


@pytest.mark.parametrize("cycle", [65536, 65537, 2**20 + 5])
def test_the_cycle_index_is_taken_modulo_its_16_bits(cycle):
    data = CODEC.encode_sensor(counter=0, cycle=cycle, acc=0, pot=0)
    assert CODEC.decode_sensor(data).cycle == cycle % 65536


@pytest.mark.parametrize("size", [0, 5, 7, 9])
def test_a_payload_of_another_length_is_refused_with_both_lengths(size):
    with pytest.raises(FrameLengthError, match=f"expected a 8-byte payload, got {size} bytes"):
        CODEC.decode_sensor(bytes(size))
    if size != 6:
        with pytest.raises(FrameLengthError, match=f"expected a 6-byte payload, got {size}"):
            CODEC.decode_actuator(bytearray(size))


# -- LaserHeight -------------------------------------------------------------------------------
LASER = message(DB, Frame.LASER_HEIGHT)
HEIGHT_EDGES = [0, 1, 65534, 65535]


def _laser_fields(data) -> dict[str, int]:
    """cantools' raw decode of a LaserHeight payload, every signal, no value-table names."""
    return LASER.decode(bytes(data), scaling=False, decode_choices=False)


@pytest.mark.parametrize("status", list(LaserStatus))
@pytest.mark.parametrize("height", HEIGHT_EDGES)
@pytest.mark.parametrize("counter", [0, 1, 13, 14])
def test_laser_frame_at_its_limits_matches_cantools(counter, height, status):
    data = CODEC.encode_laser(counter=counter, height=height, status=status)
    assert len(data) == LASER.length == LASER_SIZE
    got = _laser_fields(data)
    assert got == {"LaserHeight_CRC": data[0], "LaserHeight_Counter": counter,
                   "LaserHeight_Height": height, "LaserHeight_Status": int(status)}
    physical = LASER.decode(bytes(data))
    assert physical["LaserHeight_Height"] == height * 1e-05
    assert str(physical["LaserHeight_Status"]) == status.name
    assert LASER.encode(got, scaling=False, strict=True) == bytes(data)  # every bit cantools'
    assert LASER.encode(physical, strict=True) == bytes(data)
    assert CODEC.decode_laser(data) == (counter, height, status)
    assert data[1] >> 4 == 0 and data[4] >> 4 == 0  # reserved high nibbles sent as 0


@pytest.mark.parametrize("status", list(LaserStatus))
@pytest.mark.parametrize("height", HEIGHT_EDGES)
def test_laser_frame_is_profile_1_as_autosar_e2e_computes_it(height, status):
    """autosar-e2e protects the same payload to the same bytes and accepts ours."""
    import e2e

    for counter in range(15):
        ours = CODEC.encode_laser(counter=counter, height=height, status=status)
        assert e2e.p01.e2e_p01_check(ours, CODEC.laser_data_id,
                                     data_id_mode=e2e.p01.E2E_P01_DATAID_BOTH)
        theirs = bytearray(ours)
        theirs[0] = 0
        e2e.p01.e2e_p01_protect(theirs, CODEC.laser_data_id,
                                data_id_mode=e2e.p01.E2E_P01_DATAID_BOTH,
                                increment_counter=False)
        assert theirs == ours, (counter, height, status)
        assert not e2e.p01.e2e_p01_check(ours, CODEC.sensor_data_id)  # its own data ID


@given(counter=st.integers(0, 14), height=st.integers(0, 65535),
       status=st.sampled_from(list(LaserStatus)))
def test_any_laser_reading_round_trips_through_cantools(counter, height, status):
    data = CODEC.encode_laser(counter=counter, height=height, status=status)
    raw = _laser_fields(data)
    assert (raw["LaserHeight_Counter"], raw["LaserHeight_Height"],
            raw["LaserHeight_Status"]) == (counter, height, status)
    back = bytearray(LASER.encode(raw, scaling=False, strict=True))
    assert CODEC.decode_laser(back) == (counter, height, status)


def test_pack_laser_fills_a_raw_uint8_buffer_as_a_bytearray():
    """The compiled wire loops pack into a ``uint8`` view of a frame buffer."""
    buf = np.zeros(LASER_SIZE, dtype=np.uint8)
    pack_laser(buf, CODEC.laser_data_id, 7, 12_345, int(LaserStatus.DROPOUT))
    assert bytes(buf) == bytes(CODEC.encode_laser(counter=7, height=12_345,
                                                  status=LaserStatus.DROPOUT))
    assert unpack_laser(buf) == (7, 12_345, LaserStatus.DROPOUT)


@pytest.mark.parametrize(("height", "status"), [(-1, 0), (65536, 0), (0, -1), (0, 3), (0, 15)])
def test_a_laser_reading_outside_its_signals_is_refused_not_wrapped(height, status):
    with pytest.raises(ValueError, match="Height must fit uint16 and Status be a LaserStatus"):
        CODEC.encode_laser(counter=0, height=height, status=status)
    with pytest.raises(cantools.database.EncodeError):
        LASER.encode({"LaserHeight_CRC": 0, "LaserHeight_Counter": 0,
                      "LaserHeight_Height": height, "LaserHeight_Status": status},
                     scaling=False, strict=True)


@pytest.mark.parametrize("size", [0, 4, 6, 8])
def test_a_laser_payload_of_another_length_is_refused_with_both_lengths(size):
    with pytest.raises(FrameLengthError, match=f"expected a 5-byte payload, got {size} bytes"):
        CODEC.decode_laser(bytes(size))


def test_the_codec_takes_the_laser_frame_from_the_dbc():
    assert (CODEC.laser_id, CODEC.laser_data_id) == (LASER.frame_id, e2e_data_id(LASER))


def test_a_changed_laser_value_table_is_refused():
    text = DB.as_dbc_string().replace('2 "OUT_OF_RANGE"', '2 "OUT_OF_REACH"')
    changed = cantools.database.load_string(text, strict=False)
    with pytest.raises(FrameLayoutError, match="LaserHeight_Status"):
        loop_codec(changed)


def test_a_changed_laser_layout_is_refused():
    text = DB.as_dbc_string().replace("LaserHeight_Status : 32|4@1+",
                                      "LaserHeight_Status : 32|2@1+")
    changed = cantools.database.load_string(text, strict=False)
    with pytest.raises(FrameLayoutError, match="LaserHeight"):
        _check_layout(changed, Frame.LASER_HEIGHT)

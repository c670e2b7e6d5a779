"""The two HIL nodes on python-can's virtual bus, in-process (the vcan0 run is in the VM test)."""

import can
import numpy as np
import pytest

from firmware_model.calibration import shipped_calibration
from hil.frames.codec import Rejection, loop_codec
from hil.frames.run_control import LoopMode, RunCommand, RunController
from hil.loop.simulation import ControllerKind, SimConfig
from hil.nodes.ecu import EcuNode, EcuState
from hil.nodes.session import compare_with_cosim, cosim_reference, run_pair
from plant_sim.atmosphere import Atmosphere
from plant_sim.environment import Environment
from plant_sim.kerbs import parse_kerb
from plant_sim.scenarios import parse_scenario
from plant_sim.wind import Wind, parse_gust

CAL = shipped_calibration()


def _config(**kw):
    base = {"profile": parse_scenario("barcelona-straight"), "duration_s": 0.3, "hold_s": 1.2,
            "controller": ControllerKind.FIXED}
    return SimConfig(**{**base, **kw})


def test_lockstep_run_is_bit_identical_to_the_cosimulation():
    cfg = _config()
    report, ecu = run_pair(cfg, calibration=CAL)
    ref = cosim_reference(cfg, calibration=CAL)
    cmp = compare_with_cosim(report.commands, ref)
    assert cmp.bit_identical and cmp.cycles == cfg.n_steps == 15_000
    assert np.array_equal(report.result.floor_height_m, ref.floor_height_m)
    assert np.any(report.commands != 0)  # the firmware did act (RUN after 1 s of warm-up)
    assert sum(ecu.sensor_rx.rejected.values()) == 0


def test_with_wind_thin_air_and_a_kerb_the_lockstep_run_stays_bit_identical():
    env = Environment(wind=Wind(headwind_mps=-6.0, gust=parse_gust("7:40@0.05")),
                      atmosphere=Atmosphere(altitude_m=2285.0),
                      kerbs=(parse_kerb("sausage40@0.15"),))
    cfg = _config(environment=env)
    report, _ = run_pair(cfg, calibration=CAL)
    ref = cosim_reference(cfg, calibration=CAL)
    assert compare_with_cosim(report.commands, ref).bit_identical
    assert np.array_equal(report.result.tyre_force_n, ref.tyre_force_n)
    calm = cosim_reference(_config(), calibration=CAL)
    assert not np.array_equal(ref.floor_height_m, calm.floor_height_m)  # the inputs did act


def test_a_corrupted_command_breaks_bit_identity_detectably():
    cfg = _config(duration_s=0.1)
    report, _ = run_pair(cfg, calibration=CAL)
    ref = cosim_reference(cfg, calibration=CAL)
    report.commands[12_000] += 1
    cmp = compare_with_cosim(report.commands, ref)
    assert not cmp.bit_identical and cmp.first_mismatch == 12_000 and cmp.mismatches == 1


def test_realtime_mode_reports_rate_and_latency():
    cfg = _config(duration_s=0.1, hold_s=0.2)
    report, _ = run_pair(cfg, calibration=CAL, mode=LoopMode.REALTIME)
    assert report.mode is LoopMode.REALTIME and report.commands.size == cfg.n_steps
    assert report.latencies_s.size > 0 and report.cycles_per_s > 0
    assert report.deadline_misses >= 0


def test_ecu_ignores_and_counts_bad_frames_without_crashing():
    bus_a = can.Bus(interface="virtual", channel="ecu-bad")
    bus_b = can.Bus(interface="virtual", channel="ecu-bad")
    try:
        ecu = EcuNode(bus=bus_a, calibration=CAL)
        RunController(bus_b).send(RunCommand.START)
        ecu.handle(bus_a.recv(1.0))
        assert ecu.active and ecu.state is EcuState.INIT  # warming up
        codec = loop_codec()
        good = codec.encode_sensor(counter=0, cycle=0, acc=2000, pot=3748)
        bad_crc = bytearray(good)
        bad_crc[4] ^= 1
        for arb, data in [(0x7FE, b"\x01"), (codec.sensor_id, good[:5]),
                          (codec.sensor_id, bad_crc), (codec.sensor_id, good),
                          (codec.sensor_id, good), (0x200, bytes(8))]:
            ecu.handle(can.Message(arbitration_id=arb, data=data, is_extended_id=False))
        r = ecu.sensor_rx.rejected
        assert (r[Rejection.UNKNOWN_ID], r[Rejection.BAD_DLC], r[Rejection.BAD_CRC],
                r[Rejection.WRONG_SEQUENCE]) == (1, 1, 1, 1)  # PlantTruth (0x200) is ignored
        assert ecu.stats.commands_sent == 1
    finally:
        bus_a.shutdown()
        bus_b.shutdown()


@pytest.mark.parametrize("garbage", [b"", b"\xff" * 8, bytes(range(8)), b"\x00\x0f" + bytes(6)])
def test_any_payload_on_any_id_is_handled(garbage):
    bus = can.Bus(interface="virtual", channel="ecu-garbage")
    try:
        ecu = EcuNode(bus=bus, calibration=CAL)
        for arb in (0x010, 0x020, 0x040, 0x100, 0x700, 0x7FF):
            ecu.handle(can.Message(arbitration_id=arb, data=garbage, is_extended_id=False))
    finally:
        bus.shutdown()


def test_run_control_with_an_undefined_command_is_counted_not_fatal():
    from can_dbc import Frame, load_database
    from can_dbc.database import e2e_data_id, message
    from firmware_model.e2e import protect

    bus = can.Bus(interface="virtual", channel="ecu-ctl")
    try:
        ecu = EcuNode(bus=bus, calibration=CAL)
        msg = message(load_database(), Frame.RUN_CONTROL)
        data = bytearray(7)
        data[2] = 5  # command 5: no such value in the table
        protect(e2e_data_id(msg) or 0, data, 0)
        assert ecu.handle(can.Message(arbitration_id=msg.frame_id, data=data,
                                      is_extended_id=False)) is None
        assert ecu.stats.run_control_rejected == 1 and ecu.state is EcuState.INIT
        assert sum(ecu.sensor_rx.rejected.values()) == 0
    finally:
        bus.shutdown()


def test_a_fixed_point_run_must_use_the_calibrations_delay():
    from hil.errors import SimulationError
    from hil.loop.simulation import simulate

    with pytest.raises(SimulationError, match="delay of 1 sample"):
        simulate(_config(delay_samples=0), calibration=CAL)

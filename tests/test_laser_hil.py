"""The laser ECU on the bus: LaserHeight in (checked on its own receiver), the laser
firmware stepped on the newest reading, EcuLaser out; lockstep on python-can's virtual bus
bit-identical to the co-simulation with the laser firmware (the laser's own readings, its
dropouts and a kerb included)."""

from __future__ import annotations

import can
import numpy as np
import pytest

from can_dbc import Frame, load_database
from can_dbc.database import message
from firmware_model.e2e import protect
from firmware_model.tuning import SensorSet
from hil.errors import HilError
from hil.frames.acceptance import Verdict
from hil.frames.codec import LASER_SIZE, LaserStatus, Rejection, loop_codec
from hil.frames.null_bus import NullBus
from hil.loop.laser_firmware import build_laser_firmware, laser_firmware
from hil.loop.laser_loop import NOT_DELIVERED
from hil.loop.simulation import ControllerKind, SimConfig
from hil.nodes.ecu import EcuNode
from hil.nodes.ecu_laser import laser_ecu_node
from hil.nodes.session import compare_with_cosim, cosim_reference, run_pair
from plant_sim.environment import Environment
from plant_sim.kerbs import parse_kerb
from plant_sim.laser import LaserSpec
from plant_sim.scenarios import parse_scenario

CODEC = loop_codec()
DB = load_database()
ECU_LASER = message(DB, Frame.ECU_LASER)
ECU_STATUS = message(DB, Frame.ECU_STATUS)
CAL_ID = message(DB, Frame.CALIBRATION_ID)


def _config(**kw) -> SimConfig:
    base = {"profile": parse_scenario("ramp:220:260:0.3"), "duration_s": 0.3, "hold_s": 1.2,
            "controller": ControllerKind.FIXED, "sensor_set": SensorSet.ACC_POT_LASER}
    return SimConfig(**{**base, **kw})


FIRMWARE = laser_firmware(_config())  # the laser design's, whatever the scenario


def _laser(counter: int, height: int, status: int = LaserStatus.VALID) -> can.Message:
    return can.Message(arbitration_id=CODEC.laser_id, is_extended_id=False,
                       data=CODEC.encode_laser(counter=counter, height=height, status=status))


def _sensor(cycle: int) -> can.Message:
    return can.Message(arbitration_id=CODEC.sensor_id, is_extended_id=False,
                       data=CODEC.encode_sensor(counter=cycle, cycle=cycle, acc=2000, pot=3000))


def _laser_ecu():
    bus = NullBus()
    ecu = laser_ecu_node(bus, firmware=FIRMWARE)
    ecu.reset()
    return ecu, bus


def _decoded(bus: NullBus, msg) -> list[dict[str, int]]:
    return [msg.decode(m.data, scaling=False, decode_choices=False) for m in bus.sent
            if m.arbitration_id == msg.frame_id]


def _lockstep(cfg: SimConfig):
    channel = f"laser-{id(cfg)}"
    log = can.Bus(interface="virtual", channel=channel)
    try:
        report, ecu = run_pair(cfg, calibration=FIRMWARE.calibration, laser=FIRMWARE,
                               channel=channel)
        frames = []
        while (m := log.recv(timeout=0.1)) is not None:
            frames.append(m)
    finally:
        log.shutdown()
    return report, ecu, frames, cosim_reference(cfg, calibration=FIRMWARE.calibration)


def test_the_laser_firmware_is_the_cosimulations_and_its_hash_covers_the_laser_path():
    from dataclasses import replace

    assert FIRMWARE.calibration.hash32 != FIRMWARE.hash32
    other = laser_firmware(_config(laser=LaserSpec(latency_samples=20)))
    here = build_laser_firmware(_config())  # both designed on this machine's BLAS
    assert other.calibration.content_hash == here.calibration.content_hash
    assert other.hash32 != FIRMWARE.hash32  # only the laser path differs
    with pytest.raises(HilError, match="expected a run with the laser"):
        laser_firmware(replace(_config(), sensor_set=SensorSet.ACC_POT))


def test_a_laser_lockstep_ramp_is_bit_identical_to_the_cosimulation():
    cfg = _config()
    report, ecu, frames, ref = _lockstep(cfg)
    cmp = compare_with_cosim(report.commands, ref)
    assert cmp.bit_identical and cmp.cycles == cfg.n_steps
    assert np.array_equal(report.result.floor_height_m, ref.floor_height_m)
    # every reading the co-simulation's laser delivered went over the bus, and was taken
    delivered = ref.laser_log[:, 0] != NOT_DELIVERED
    assert np.array_equal(report.result.laser_log, ref.laser_log)
    laser_frames = [m for m in frames if m.arbitration_id == CODEC.laser_id]
    assert len(laser_frames) == ecu.stats.laser_frames == int(delivered.sum()) > 2000
    assert [CODEC.decode_laser(m.data).height_counts for m in laser_frames] == \
        list(ref.laser_log[delivered, 0])
    assert sum(ecu.sensor_rx.rejected.values()) == 0
    # EcuLaser after every EcuStatus: trusted, nothing refused on the ramp's clean laser
    ids = [m.arbitration_id for m in frames if m.arbitration_id in (ECU_STATUS.frame_id,
                                                                     ECU_LASER.frame_id)]
    assert ids == [ECU_STATUS.frame_id, ECU_LASER.frame_id] * (len(ids) // 2)
    assert len(ids) // 2 == cfg.n_steps // 100 + 1  # and STOP's
    cal = [CAL_ID.decode(m.data) for m in frames if m.arbitration_id == CAL_ID.frame_id]
    assert cal[0]["CalibrationId_CalHash"] == FIRMWARE.hash32


def test_with_dropouts_and_a_kerb_the_laser_lockstep_run_stays_bit_identical():
    cfg = _config(laser=LaserSpec(dropout_rate_hz=20.0),
                  environment=Environment(kerbs=(parse_kerb("sausage40@0.15"),)))
    report, ecu, frames, ref = _lockstep(cfg)
    assert compare_with_cosim(report.commands, ref).bit_identical
    statuses = ref.laser_log[ref.laser_log[:, 0] != NOT_DELIVERED, 1]
    invalid = int(np.count_nonzero(statuses != LaserStatus.VALID))
    assert invalid > 0  # the dropouts (and the kerb) did reach the ECU
    r = ecu.laser_report()
    assert r["invalid"] == invalid and r["degradations"] > 0
    last = [ECU_LASER.decode(m.data, decode_choices=False) for m in frames
            if m.arbitration_id == ECU_LASER.frame_id][-1]
    assert last["EcuLaser_Degradations"] == r["degradations"]
    assert last["EcuLaser_Invalid"] == invalid and last["EcuLaser_Refused"] == r["refused"]
    clean = cosim_reference(_config(), calibration=FIRMWARE.calibration)
    assert not np.array_equal(clean.commands, ref.commands)  # the faults did act


def test_a_reading_is_fresh_once_at_the_next_sensor_frame():
    """The newest checked reading goes to the firmware at the next accepted SensorData and
    only then: the same frames without the reading give another laser state."""
    a, _ = _laser_ecu()
    b, _ = _laser_ecu()
    for cycle in range(40):
        a.receive(_laser(cycle % 15, 9000 + cycle % 7))  # a count that moves: not stuck
        a.receive(_sensor(cycle))
        b.receive(_sensor(cycle))
    assert a.laser_report()["since_valid"] == 0
    assert b.laser_report()["since_valid"] == 40
    a.receive(_sensor(40))  # no reading since the previous SensorData: not fresh
    assert a.laser_report()["since_valid"] == 1


@pytest.mark.parametrize(("mangle", "verdict", "rejection"), [
    (lambda d: bytes([d[0] ^ 1]) + bytes(d[1:]), Verdict.E2E_CRC, Rejection.BAD_CRC),
    (lambda d: bytes(d[:4]), Verdict.WRONG_DLC, Rejection.BAD_DLC),
    (lambda d: bytes(d) + b"\0", Verdict.WRONG_DLC, Rejection.BAD_DLC),
])
def test_a_bad_laser_frame_is_counted_in_both_reports_and_is_no_reading(mangle, verdict,
                                                                        rejection):
    ecu, bus = _laser_ecu()
    good = CODEC.encode_laser(counter=0, height=9000, status=LaserStatus.VALID)
    bad = can.Message(arbitration_id=CODEC.laser_id, is_extended_id=False, data=mangle(good))
    assert ecu.receive(bad).verdict is verdict
    assert ecu.laser_rejected[rejection] == 1 and ecu.sensor_rx.rejected[rejection] == 1
    assert ecu.supervisor.fault_count == 0  # not a sensor fault
    for cycle in range(100):
        ecu.receive(_sensor(cycle))
    assert ecu.laser_report()["since_valid"] == 100
    report = _decoded(bus, ECU_LASER)[-1]
    names = {Rejection.BAD_CRC: "RejBadCrc", Rejection.BAD_DLC: "RejBadDlc"}
    assert report[f"EcuLaser_{names[rejection]}"] == 1
    assert ecu.stats.accounted(ecu.sensor_rx.rejected) == ecu.stats.frames_received


def test_a_repeated_laser_counter_is_a_wrong_sequence():
    ecu, _bus = _laser_ecu()
    assert ecu.receive(_laser(0, 9000)).verdict is Verdict.ACCEPTED
    assert ecu.receive(_laser(0, 9000)).verdict is Verdict.E2E_COUNTER
    assert ecu.laser_rejected[Rejection.WRONG_SEQUENCE] == 1


@pytest.mark.parametrize("status", [LaserStatus.DROPOUT, LaserStatus.OUT_OF_RANGE, 3, 15])
def test_a_reading_not_valid_is_fresh_but_invalid_and_counted(status):
    ecu, _ = _laser_ecu()
    data = bytearray(LASER_SIZE)
    data[2], data[3], data[4] = 0x28, 0x23, int(status)
    protect(CODEC.laser_data_id, data, 0)
    assert ecu.receive(can.Message(arbitration_id=CODEC.laser_id, is_extended_id=False,
                                   data=data)).verdict is Verdict.ACCEPTED
    ecu.receive(_sensor(0))
    r = ecu.laser_report()
    assert r["invalid"] == 1 and r["since_valid"] == 1


def test_timeout_degrades_at_its_bound_and_recovery_takes_its_run_of_good_readings():
    """The trust rule of the laser firmware over the bus: degraded once more than
    ``timeout`` samples passed without a good reading, trusted again after ``recover``
    consecutive good ones (valid and moving: not stuck); each degradation counted in
    EcuLaser."""
    lk = FIRMWARE.laser
    ecu, _bus = _laser_ecu()
    cycle = 0
    for _ in range(lk.timeout):
        ecu.receive(_sensor(cycle))
        cycle += 1
    assert ecu.laser_report()["degraded"] == 0  # at the bound: still trusted
    ecu.receive(_sensor(cycle))
    cycle += 1
    assert ecu.laser_report()["degraded"] == 1 and ecu.laser_report()["degradations"] == 1
    for n in range(lk.recover):
        assert ecu.laser_report()["degraded"] == 1, n
        ecu.receive(_laser(n % 15, 9000 + n % 2))
        ecu.receive(_sensor(cycle))
        cycle += 1
    assert ecu.laser_report() | {"rejected": None} == {
        "degraded": 0, "degradations": 1, "refused": ecu.laser_report()["refused"],
        "stuck": 0, "invalid": 0, "since_valid": 0, "rejected": None}


def test_a_valid_laser_frame_outside_a_run_is_ignored_and_a_two_sensor_ecu_ignores_it():
    ecu = laser_ecu_node(NullBus(), firmware=FIRMWARE)  # no START
    assert ecu.receive(_laser(0, 9000)).verdict is Verdict.ACCEPTED
    assert ecu.stats.ignored == 1 and ecu.stats.laser_frames == 0
    plain = EcuNode(bus=NullBus(), calibration=FIRMWARE.calibration)
    plain.reset()
    assert plain.receive(_laser(0, 9000)).verdict is Verdict.OTHER_NODE
    for cycle in range(100):
        plain.receive(_sensor(cycle))
    assert not [m for m in plain.bus.sent if m.arbitration_id == ECU_LASER.frame_id]


def test_a_reset_forgets_the_laser_path():
    ecu, bus = _laser_ecu()
    for cycle in range(FIRMWARE.laser.timeout + 1):
        ecu.receive(_sensor(cycle))
    assert ecu.laser_report()["degraded"] == 1
    ecu.reset()
    assert ecu.laser_report()["degraded"] == 0 and ecu.laser_report()["degradations"] == 0
    assert all(not a.any() for a in ecu.laser_state)
    assert CAL_ID.decode(bus.sent[-1].data)["CalibrationId_CalHash"] == FIRMWARE.hash32


def test_the_laser_firmware_runs_only_in_a_laser_run():
    with pytest.raises(HilError, match="exactly for a laser run"):
        run_pair(_config(sensor_set=SensorSet.ACC_POT), calibration=FIRMWARE.calibration,
                 laser=FIRMWARE)
    from hil.nodes.ecu_laser import EcuLaserNode

    with pytest.raises(HilError, match="its laser firmware's calibration"):
        EcuLaserNode(bus=NullBus(), calibration=laser_firmware(
            _config(ref_raise_m=0.001)).calibration, firmware=FIRMWARE)


@pytest.fixture(scope="module")
def laser_log(tmp_path_factory):
    """A laser lockstep run with dropouts, logged (candump), and its co-simulation."""
    from hil.logger.bus_log import BusLog

    cfg = _config(profile=parse_scenario("const:240"), duration_s=0.2, hold_s=1.05,
                  laser=LaserSpec(dropout_rate_hz=20.0))
    path = tmp_path_factory.mktemp("laser") / "laser.log"
    channel = "laser-log"
    with can.Bus(interface="virtual", channel=channel) as bus:
        log = BusLog(bus=bus, path=path)
        try:
            run_pair(cfg, calibration=FIRMWARE.calibration, laser=FIRMWARE, channel=channel)
        finally:
            log.stop()
    return path, cfg.n_steps


def test_a_laser_log_replays_bit_for_bit_on_the_laser_firmware(laser_log, capsys):
    import json

    from hil.cli import main
    from hil.logs.replay import replay

    laser_log, n = laser_log
    rep = replay(laser_log, calibration=FIRMWARE.calibration, laser=FIRMWARE)
    assert rep.mismatches == 0 and rep.complete and rep.frames_checked == n
    assert rep.calibration_hash32 == f"0x{FIRMWARE.hash32:08x}"
    laser_lines = sum(f" {CODEC.laser_id:03X}#" in ln
                      for ln in laser_log.read_text().splitlines())
    assert rep.verdicts["accepted"] == n + laser_lines + 2  # sensor, laser, START and STOP
    for told in (["--sensors", "acc,pot,laser"], []):  # left out: the log's sensors
        assert main(["replay", str(laser_log), *told, "--json"]) == 0
        assert json.loads(capsys.readouterr().out)["mismatches"] == 0


def test_a_laser_log_is_refused_without_the_laser_firmware_with_a_hint(laser_log, capsys):
    from hil.cli import main
    from hil.logs.replay import ReplayInputError, replay

    laser_log, _ = laser_log
    with pytest.raises(ReplayInputError, match="replay it with --sensors acc,pot,laser"):
        replay(laser_log, calibration=FIRMWARE.calibration)
    with pytest.raises(ReplayInputError, match="firmware model"):
        replay(laser_log, calibration=FIRMWARE.calibration, laser=FIRMWARE, firmware="c")
    for argv in (["--sensors", "acc,pot,laser", "--schedule"],
                 ["--sensors", "acc,pot,laser", "--firmware", "c"], ["--sensors", "acc,pot"]):
        assert main(["replay", str(laser_log), *argv]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "--sensors acc,pot,laser" in err[0]


def test_a_changed_laser_reading_in_the_log_changes_the_answers(laser_log, tmp_path):
    """The replay's firmware takes the logged readings: one LaserHeight re-encoded a few
    millimetres off (CRC and counter kept right) parts the answers from the log."""
    from hil.logs.replay import replay

    laser_log, _ = laser_log
    lines = laser_log.read_text().splitlines()
    laser_lines = [i for i, ln in enumerate(lines) if f" {CODEC.laser_id:03X}#" in ln]
    i = laser_lines[len(laser_lines) // 2]
    head, rest = lines[i].rsplit("#", 1)
    data, _, flags = rest.partition(" ")
    reading = CODEC.decode_laser(bytes.fromhex(data))
    new = CODEC.encode_laser(counter=reading.counter, height=reading.height_counts + 300,
                             status=LaserStatus.VALID)
    lines[i] = f"{head}#{new.hex().upper()}" + (f" {flags}" if flags else "")
    changed = tmp_path / "changed.log"
    changed.write_text("\n".join(lines) + "\n")
    rep = replay(changed, calibration=FIRMWARE.calibration, laser=FIRMWARE)
    assert rep.mismatches > 0 and rep.first_mismatch is not None


def test_porpoise_ecu_and_plant_with_the_laser_on_the_virtual_bus(tmp_path, capsys):
    """The two commands with ``--sensors acc,pot,laser`` (the ECU in a thread: python-can's
    virtual bus is in-process): the plant's check against the co-simulation passes."""
    import json
    import threading
    import time

    from hil.cli import main

    ready, channel = tmp_path / "ready", "cli-laser"
    bus = ["--interface", "virtual", "--channel", channel, "--frame-path", "python-can"]
    ecu = threading.Thread(target=main, daemon=True, args=(
        ["ecu", *bus, "--sensors", "acc,pot,laser", "--timeout", "30",
         "--ready-file", str(ready), "--json"],))
    ecu.start()
    deadline = time.monotonic() + 120
    while not ready.exists() and time.monotonic() < deadline:
        time.sleep(0.1)
    code = main(["plant", *bus, "--scenario", "const:200", "--duration", "0.1", "--hold",
                 "1.05", "--mode", "lockstep", "--sensors", "acc,pot,laser",
                 "--out", str(tmp_path / "plant"), "--json"])
    ecu.join(30)
    out = capsys.readouterr().out.strip().splitlines()
    plant = json.loads(out[-1])
    assert code == 0 and plant["bit_identical_to_cosim"] is True
    assert plant["calibration_hash"] == FIRMWARE.content_hash
    assert json.loads(out[0])["laser"]["invalid"] >= 0  # the ECU's report has its laser


@pytest.mark.parametrize(("argv", "needle"), [
    (["replay", "no-such.log", "--firmware", "c"], "--firmware c"),
    (["ecu", "--interface", "virtual", "--channel", "x", "--calibration", "c.json"],
     "--calibration"),
    (["hil", "--vm", "never", "--mode", "realtime"], "--frame-path python-can"),
    (["plant", "--interface", "socketcan", "--channel", "vcan0", "--scenario", "const:200",
      "--mode", "realtime"], "--frame-path python-can"),
])
def test_what_cannot_run_the_laser_is_one_line_and_exit_2(argv, needle, capsys):
    from hil.cli import main

    assert main([*argv, "--sensors", "acc,pot,laser"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0] and "acc,pot,laser" in err[0]

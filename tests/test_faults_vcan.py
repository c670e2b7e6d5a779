"""The fault layer over a real SocketCAN vcan0 (the kernel's CAN stack, in the session's one
VM boot where this kernel has no CAN): the same harness and verdict as on the virtual bus.

One fault only (its run is ~13 000 cycles, minutes under emulation); the whole suite runs on
vcan0 with ``porpoise faults --interface socketcan`` (docs/faults.md). The step itself is
``faults`` in tests/vcan_session.py: ``porpoise faults --channel vcan0`` as a user runs it.
"""

import json
from pathlib import Path

import pytest
from vcan_session import LASER_FAULTS_C_EXE_ON_VCAN, LASER_FAULTS_ON_VCAN

pytestmark = pytest.mark.vcan


def test_a_fault_over_vcan0_is_judged_as_on_the_virtual_bus(vcan_session):
    vcan_session.report("faults")
    rep = json.loads((vcan_session.out / "faults" / "summary.json").read_text())
    assert (rep["interface"], rep["channel"], rep["survived"]) == ("socketcan", "vcan0", True)
    [fault] = rep["faults"]
    assert fault["name"] == "corrupt-crc:2,duration=40" and fault["reached_state"] == "DEGRADED"
    assert fault["accounted"] and fault["recovered"] and fault["detect_cycles"] == 0
    log = Path(fault["log"])
    assert log.exists() and log.stat().st_size > 10_000


VERDICT = ("survived", "reached_state", "detect_cycles", "recovered", "accounted",
           "passive_cycles", "min_floor_height_mm", "max_force_n", "cycles")


def test_the_c_ecu_executable_survives_the_fault_with_the_model_ecus_verdict(vcan_session):
    # the executable as its own process on vcan0 (hil/faults/external_ecu.py), against the
    # in-process model ECU on python-can's virtual bus here: the same fault, the same verdict
    from vcan_session import VCAN_FAULT

    from firmware_model.calibration import shipped_calibration
    from hil.faults.spec import parse_fault
    from hil.faults.suite import run_suite

    vcan_session.report("faults-c-exe")
    rep = json.loads((vcan_session.out / "faults-c-exe" / "summary.json").read_text())
    assert (rep["interface"], rep["channel"], rep["ecu"]) == ("socketcan", "vcan0", "c-exe")
    [c_exe] = rep["faults"]
    assert c_exe["name"] == VCAN_FAULT and not c_exe["problems"]
    [model] = run_suite([parse_fault(VCAN_FAULT)], calibration=shipped_calibration(),
                        interface="virtual", channel="vcan-fault-model", log_dir=None)
    assert {k: c_exe[k] for k in VERDICT} == {k: getattr(model, k) for k in VERDICT}


@pytest.mark.parametrize("step,ecu,faults", [
    ("faults-laser", "model", LASER_FAULTS_ON_VCAN),
    ("faults-laser-c-exe", "c-exe", LASER_FAULTS_C_EXE_ON_VCAN)])
def test_the_laser_faults_over_vcan0_are_judged_as_on_the_virtual_bus(vcan_session, step, ecu,
                                                                       faults):
    """The laser faults over vcan0 (LaserHeight through the kernel's CAN stack) on the model
    ECU and on the C ECU executable (its own socket, ``--laser``): each verdict and laser
    count that of the same fault on the same ECU on the virtual bus here (the executable on
    a socket pair: it reports EcuLaser every cycle, the model node every 100th)."""
    from firmware_model.calibration import shipped_calibration
    from hil.faults.spec import parse_fault
    from hil.faults.suite import run_suite

    names = list(faults)
    rep = vcan_session.report(step)
    assert (rep["interface"], rep["channel"], rep["ecu"], rep["survived"]) == (
        "socketcan", "vcan0", ecu, True)
    assert [f["name"] for f in rep["faults"]] == names
    models = run_suite([parse_fault(f) for f in names],
                       calibration=shipped_calibration(), interface="virtual",
                       channel=f"vcan-laser-{ecu}", log_dir=None, ecu=ecu)
    assert all(m.laser for m in models)
    for got, model in zip(rep["faults"], models, strict=True):
        assert not got["problems"] and got["laser"]["readings"] > 0
        assert {k: got[k] for k in VERDICT} == {k: getattr(model, k) for k in VERDICT}
        assert model_laser_counts(got) == model_laser_counts(model.as_dict()), got["name"]


LASER_COUNTS = ("degraded_cycles", "refused", "readings", "reports")
"""The laser entry's integer counts, compared exactly. Its ``floor_shift_mm`` (a mean of the
plant's floats) is not: the guest runs the plant compiled for numba's portable target
(hil/vcan/warm.py), the host for its own CPU, and the two rounded the window's mean apart by
up to 3e-6 mm (laser-frame-timeout 2.7e-6, laser-offset-jump 1.0e-6, 2026-12-24); each
run's own verdict judges it."""


def model_laser_counts(fault: dict) -> dict:
    """The integer counts of a fault result's laser entry (:data:`LASER_COUNTS`)."""
    return {k: fault["laser"][k] for k in LASER_COUNTS}

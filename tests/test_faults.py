"""The fault-injection suite on python-can's virtual bus: every fault survived, and the
verdict fails when the reaction does not come."""

import json
from collections import Counter
from dataclasses import replace

import numpy as np
import pytest

from firmware_model.calibration import shipped_calibration
from firmware_model.supervisor import SupervisorLimits
from hil.cli import main
from hil.faults.harness import FaultHarness
from hil.faults.laser import LASER_FAULTS
from hil.faults.spec import CATALOGUE, FaultKind, FaultSpecError, default_spec, parse_fault
from hil.faults.suite import fault_config, judge, run_fault, run_suite
from hil.logs.replay import replay
from hil.nodes.session import cosim_reference

CAL = shipped_calibration()
BUS_AND_ECU = [k for k in FaultKind if k not in LASER_FAULTS]  # the laser's: test_faults_laser


@pytest.mark.parametrize("kind", BUS_AND_ECU)
def test_every_fault_is_survived_with_its_reaction_in_time(kind, tmp_path):
    result = run_fault(default_spec(kind), calibration=CAL, interface="virtual",
                       channel=f"t-{kind.value}", log_dir=tmp_path)
    assert result.survived, result.problems
    e = CATALOGUE[kind]
    assert result.detect_cycles is not None and result.detect_cycles <= e.deadline_cycles
    assert result.max_force_n <= CAL.u_lim and result.accounted and result.recovered
    assert result.reached_state == {"DEGRADED": "DEGRADED", "SAFE": "SAFE",
                                    "PASSIVE": "PASSIVE", "COUNTED": "RUN"}[e.reaction.value]
    log = tmp_path / f"{kind.value}.log.gz"
    assert log.stat().st_size > 1000
    if kind in REPLAYABLE:  # no frame missing: the log replays through the ECU bit for bit
        rep = replay(log, calibration=CAL, allow_partial=kind is FaultKind.UNKNOWN_ID)
        unanswered = e.duration // e.value if kind is FaultKind.CORRUPT_CRC else 0
        assert rep.mismatches == 0 and rep.frames_checked == result.cycles - unanswered
        assert rep.unknown_id_frames == (e.value * e.duration
                                         if kind is FaultKind.UNKNOWN_ID else 0)


REPLAYABLE = {FaultKind.CORRUPT_CRC, FaultKind.SENSOR_STUCK, FaultKind.SENSOR_SATURATED,
              FaultKind.UNKNOWN_ID}


def test_without_a_fault_the_harness_is_the_cosimulation():
    spec = default_spec(FaultKind.DROP)
    cfg = replace(fault_config(spec, calibration=CAL), duration_s=1.2)
    run = FaultHarness(cfg, calibration=CAL, fault=None, channel="t-none").run()
    ref = cosim_reference(cfg, calibration=CAL)
    assert np.array_equal(run.plant.commands, ref.commands.astype(np.int64))
    assert not run.trace.passive.any() and run.logged == run.on_wire


def _judged_with_limits(kind, channel, **limits):
    """The verdict on ``kind``'s default fault, run with the ECU's limits replaced."""
    spec = default_spec(kind)
    harness = FaultHarness(fault_config(spec, calibration=CAL), calibration=CAL, fault=spec,
                           channel=channel)
    harness.limits = SupervisorLimits(**limits)
    return judge(spec, harness.run(), force_limit_n=20000.0, lsb_n=1.0)


def test_a_blind_state_machine_fails_the_verdict():
    """With the stuck window longer than the run, the stuck sensor goes unnoticed."""
    result = _judged_with_limits(FaultKind.SENSOR_STUCK, "t-blind", stuck_cycles=10**9)
    assert not result.survived and result.detect_cycles is None
    assert any("expected SAFE" in p for p in result.problems)


def test_an_over_reaction_fails_the_verdict():
    """A timeout of one cycle turns a 3-frame drop into SAFE: not what drop may cause."""
    result = _judged_with_limits(FaultKind.DROP, "t-over", timeout_cycles=2)
    assert not result.survived and any("over-reaction" in p for p in result.problems)


def test_a_safe_state_that_barely_ramps_fails_the_verdict():
    """A SAFE that creeps (1 N per cycle) instead of ramping to 0 N at the rule's 400 N per
    cycle is not safe: the verdict checks the commands against the shipped rule."""
    result = _judged_with_limits(FaultKind.SENSOR_SATURATED, "t-noramp", safe_ramp_n=1)
    assert not result.survived and any("the ramp from" in p for p in result.problems)


def test_a_recovery_sooner_than_its_rule_fails_the_verdict():
    result = _judged_with_limits(FaultKind.DROP, "t-dwell", recover_cycles=5)
    assert not result.survived
    assert any("left for RUN after" in p and "needs 100" in p for p in result.problems)


def test_a_long_drop_is_a_sensor_timeout():
    spec = parse_fault("drop:4")
    assert spec.expectation.reaction.value == "SAFE"
    result = run_fault(spec, calibration=CAL, interface="virtual", channel="t-drop4",
                       log_dir=None)
    assert result.survived and result.reached_state == "SAFE" and result.detect_cycles == 4


def test_unaccounted_frames_fail_the_verdict():
    spec = default_spec(FaultKind.WRONG_DLC)
    run = FaultHarness(fault_config(spec, calibration=CAL), calibration=CAL, fault=spec,
                       channel="t-acct").run()
    run.logged = Counter({**run.logged, 0x020: run.logged[0x020] - 1})
    result = judge(spec, run, force_limit_n=20000.0, lsb_n=1.0)
    assert not result.accounted and not result.survived


def test_a_crash_is_a_verdict_not_an_exception():
    spec = replace(default_spec(FaultKind.SENSOR_SATURATED), value=40000)  # not an int16
    result = run_suite([spec], calibration=CAL, channel="t-crash")[0]
    assert not result.survived and result.reached_state == "CRASH"
    assert "AccelZ must fit int16" in result.problems[0]


@pytest.mark.parametrize("text,kind,value,start,duration", [
    ("drop", FaultKind.DROP, 3, 12000, 1),
    ("drop:7", FaultKind.DROP, 7, 12000, 1),
    ("delay:2,duration=40", FaultKind.DELAY, 2, 12000, 40),
    ("flood:0x10,start=15000", FaultKind.FLOOD, 16, 15000, 500),
    (" sensor-timeout , duration=9 ", FaultKind.SENSOR_TIMEOUT, 1, 12000, 9),
])
def test_fault_specs_parse(text, kind, value, start, duration):
    spec = parse_fault(text)
    assert (spec.kind, spec.value, spec.start, spec.duration) == (kind, value, start, duration)
    assert parse_fault(spec.name) == spec


@pytest.mark.parametrize("text,message", [
    ("nope", "unknown fault 'nope'"), ("drop:-1", "must be >= 0"), ("drop:x", "integer"),
    ("delay:3,speed=2", "expected start=CYCLE"), ("delay,duration=0", "duration must be"),
    ("delay,duration", "expected start=CYCLE"), ("delay:5", "in 1..4"),
    ("drop:2,duration=9", "takes its length as the value"), ("wrong-dlc:8", "in 0..7"),
    ("reorder:1", "in 2..15"), ("sensor-timeout:3", "takes no value"),
    ("sensor-stuck,duration=199", "duration must be >= 200"),
    ("sensor-saturated,duration=19", "duration must be >= 20"),
])
def test_bad_fault_specs_say_what_was_expected(text, message):
    with pytest.raises(FaultSpecError, match=message):
        parse_fault(text)


def test_cli_json_has_the_documented_keys(tmp_path, capsys):
    rc = main(["faults", "--only", "actuator-timeout", "--only", "drop:2", "--json",
               "--out", str(tmp_path)])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0 and out["force_limit_n"] == 20000.0
    assert [f["name"] for f in out["faults"]] == ["actuator-timeout", "drop:2"]
    for f in out["faults"]:
        assert {"name", "survived", "max_force_n", "reached_state", "detect_cycles"} <= set(f)
    assert (tmp_path / "faults.md").read_text().count("| yes |") == 2


def test_cli_exit_codes(tmp_path, capsys):
    assert main(["faults", "--only", "bogus", "--out", str(tmp_path)]) == 2
    assert "unknown fault" in capsys.readouterr().err


def test_the_docs_table_states_the_catalogue():
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "docs" / "faults.md").read_text()
    rows = {}
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip("|").split("|")]
        if len(cells) == 7 and cells[0].startswith("`"):
            rows[cells[0].strip("`")] = (cells[2], cells[3], cells[6])
    assert set(rows) == {k.value for k in FaultKind}
    for kind, (reaction, deadline, survived) in rows.items():
        e = CATALOGUE[FaultKind(kind)]
        assert (reaction, deadline, survived) == (e.reaction.value,
                                                   f"{e.deadline_cycles} cycles", "yes"), kind


def test_cli_lists_the_catalogue(capsys):
    assert main(["faults", "--list", "--json"]) == 0
    kinds = json.loads(capsys.readouterr().out)["faults"]
    assert [k["name"] for k in kinds] == [k.value for k in FaultKind]
    assert all(k["deadline_cycles"] == CATALOGUE[FaultKind(k["name"])].deadline_cycles
               for k in kinds)


# the verdict's fields that say how the ECU reacted (not the run's own bookkeeping)
REACTION = ("survived", "reached_state", "detect_cycles", "recovered", "accounted",
            "passive_cycles", "max_force_n", "min_floor_height_mm", "cycles", "problems")


@pytest.mark.parametrize("kind", BUS_AND_ECU)
def test_every_fault_gets_the_same_verdict_from_the_c_receive_path(kind):
    """``porpoise faults --ecu c``: the ECU node with the C receive path (through the
    binding) reacts to every fault as the model's does, cycle for cycle."""
    spec = default_spec(kind)
    model = run_fault(spec, calibration=CAL, interface="virtual", channel=f"m-{kind.value}",
                      log_dir=None)
    c = run_fault(spec, calibration=CAL, interface="virtual", channel=f"c-{kind.value}",
                  log_dir=None, ecu="c")
    assert c.survived, c.problems
    got, want = c.as_dict(), model.as_dict()
    assert {k: got[k] for k in REACTION} == {k: want[k] for k in REACTION}


def test_the_cli_runs_the_suite_against_the_c_ecu(tmp_path, capsys):
    assert main(["faults", "--only", "drop:2", "--ecu", "c", "--out", str(tmp_path),
                 "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["ecu"] == "c" and rep["survived"] is True

"""The laser's faults of ``porpoise faults`` on python-can's virtual bus: each reaction at
the cycle the laser path's trust rule gives, and not one cycle sooner (the rule replayed on
the readings on the wire, ``hil/faults/laser_replay.py``); the verdict fails when the
reaction is off by one cycle; the ECU's state DEGRADED while the laser is untrusted; the
laser faults refused where there is no laser."""

import json
from dataclasses import replace

import numpy as np
import pytest

from firmware_model.calibration import shipped_calibration
from firmware_model.supervisor import EcuState, SupervisorLimits
from firmware_model.tuning import LaserTuning
from hil.cli import main
from hil.faults.harness import FaultHarness
from hil.faults.laser import LASER_FAULTS
from hil.faults.laser_replay import replay_trust
from hil.faults.laser_verdict import expected_ecu_state
from hil.faults.spec import (
    CATALOGUE,
    LASER_STUCK_DEADLINE,
    OFFSET_DEGRADES_COUNTS,
    OFFSET_TRUSTED_COUNTS,
    FaultKind,
    FaultSpecError,
    default_spec,
    parse_fault,
)
from hil.faults.suite import fault_config, judge
from hil.frames.codec import LaserStatus
from plant_sim.laser import LaserSpec

CAL = shipped_calibration()
TUNING, LASER = LaserTuning(), LaserSpec()
PERIOD = LASER.period_samples(1e-4)
TIMEOUT = TUNING.timeout_readings * PERIOD  # samples without a valid reading: 30
_RUNS: dict[str, tuple] = {}


def _run(text):
    """The harness run of fault ``text`` and its verdict (each run once per session)."""
    if text not in _RUNS:
        spec = parse_fault(text)
        run = FaultHarness(fault_config(spec, calibration=CAL), calibration=CAL, fault=spec,
                           channel=f"tl-{text}").run()
        _RUNS[text] = spec, run, judge(spec, run, force_limit_n=20000.0, lsb_n=1.0)
    return _RUNS[text]


def _valid_readings(run):
    return [k for k, _, st in run.trace.laser.readings if st == LaserStatus.VALID]


@pytest.mark.parametrize("kind", sorted(LASER_FAULTS))
def test_every_laser_fault_is_survived_with_its_reaction(kind):
    spec, run, result = _run(kind.value)
    assert result.survived, result.problems
    assert result.reached_state == CATALOGUE[kind].reaction.value
    assert result.recovered and result.accounted and result.max_force_n <= CAL.u_lim
    assert result.detect_cycles is not None
    assert result.detect_cycles <= spec.expectation.deadline_cycles
    # the ECU is DEGRADED while the laser is untrusted, and only then
    assert set(np.unique(run.trace.ecu_state[spec.start:])) == {EcuState.RUN, EcuState.DEGRADED}
    deg = run.trace.laser.degraded[spec.start:].astype(bool)
    assert (run.trace.ecu_state[spec.start:][deg] == EcuState.DEGRADED).all()


@pytest.mark.parametrize("text", ["laser-dropout", "laser-frame-timeout"])
def test_silenced_the_laser_degrades_timeout_plus_one_samples_after_its_last_reading(text):
    spec, run, result = _run(text)
    last = max(k for k in _valid_readings(run) if k < spec.start)
    deg = run.trace.laser.degraded
    k_d = last + TIMEOUT + 1
    assert deg[k_d - 1] == 0 and deg[k_d:spec.end].all()  # sharp, and held
    assert result.detect_cycles == k_d - spec.start <= TIMEOUT
    # trusted again at the recover-th valid reading the ECU took after the fault
    after = [k for k in _valid_readings(run) if k >= spec.end]
    rejected = run.trace.laser.report_counter("EcuLaser_RejWrongSeq", spec.start)
    k_r = after[rejected + TUNING.recover_readings - 1]
    assert deg[k_r - 1] == 1 and not deg[k_r:].any()
    assert (rejected > 0) == (text == "laser-frame-timeout")
    # the ECU back in RUN at the recover_cycles-th good sample after the laser's trust
    state, r = run.trace.ecu_state, SupervisorLimits().recover_cycles
    assert state[k_r + r - 2] == EcuState.DEGRADED and state[k_r + r - 1] == EcuState.RUN


def test_a_stuck_laser_degrades_at_its_stuck_th_equal_reading_plus_the_timeout():
    spec, run, result = _run("laser-stuck")
    window = [k for k, _, _ in run.trace.laser.readings if k >= spec.start]
    counts = {k: c for k, c, _ in run.trace.laser.readings}
    assert len({counts[k] for k in window[:TUNING.stuck_readings]}) == 1
    last_good = window[TUNING.stuck_readings - 2]  # the stuck-th equal one is refused
    deg = run.trace.laser.degraded
    assert deg[last_good + TIMEOUT] == 0 and deg[last_good + TIMEOUT + 1] == 1
    assert result.detect_cycles == last_good + TIMEOUT + 1 - spec.start <= LASER_STUCK_DEADLINE
    assert run.trace.laser.reports[-1][1]["EcuLaser_Stuck"] == 1


def test_an_offset_above_the_bound_refuses_every_reading_and_degrades():
    """The refused readings are not good ones: the laser degrades ``timeout + 1`` samples
    after the last good reading and stays degraded for the window (flaw 1 of issue 24)."""
    spec, run, result = _run("laser-offset-jump")
    inside = [k for k, _, _ in run.trace.laser.readings if spec.start <= k < spec.end]
    ref = run.trace.laser.refused
    assert ref[inside[0] - 1] == ref[spec.start - 1] and ref[inside[0]] == ref[spec.start - 1] + 1
    assert ref[spec.end - 1] - ref[spec.start - 1] == len(inside) == result.laser["refused"]
    last = max(k for k in _valid_readings(run) if k < spec.start)
    deg = run.trace.laser.degraded
    assert deg[last + TIMEOUT] == 0 and deg[last + TIMEOUT + 1:spec.end].all()
    assert result.laser["floor_shift_mm"] > 3.0  # the degraded raise, not the offset


def test_an_offset_the_rate_bound_takes_is_not_caught():
    """At most 112 counts (1.12 mm) the rate bound takes the step: trusted, nothing refused,
    the integral holds the floor off by the offset."""
    _, run, result = _run(f"laser-offset-jump:{OFFSET_TRUSTED_COUNTS}")
    assert result.reached_state == "LASER-TRUSTED" and result.survived
    assert run.trace.laser.refused[-1] == 0


def test_an_offset_below_the_disagree_bound_is_caught_then_taken():
    """The finding: between 677 and 1349 counts the rate bound refuses the step and the
    laser degrades within the timeout, but the bound grows with the time since the last
    good reading (0.7 mm per period); once past the offset the readings are good again,
    the laser trusted, and the floor held by the offset: the verdict fails."""
    spec, run, result = _run(f"laser-offset-jump:{OFFSET_DEGRADES_COUNTS}")
    assert result.detect_cycles is not None and result.detect_cycles <= TIMEOUT
    assert not result.survived
    assert any("trusted again inside the window" in p for p in result.problems)
    assert result.laser["floor_shift_mm"] < -3.0
    replay = replay_trust(run.trace.laser)
    assert replay.too_fast[-1] > 0 and replay.trusted_again(spec.start) < spec.end


def test_the_ecu_state_the_verdict_expects_is_exact_to_the_cycle():
    spec, run, _ = _run("laser-dropout")
    replay = replay_trust(run.trace.laser)
    want = expected_ecu_state(replay, spec.start,
                              recover_cycles=SupervisorLimits().recover_cycles)
    assert want.tolist() == run.trace.ecu_state[spec.start:].tolist()
    shifted = np.roll(want, 1)
    assert shifted.tolist() != run.trace.ecu_state[spec.start:].tolist()


def test_a_degradation_one_cycle_late_fails_the_verdict():
    spec, run, _ = _run("laser-dropout")
    last = max(k for k in _valid_readings(run) if k < spec.start)
    late = replace(run.trace.laser, degraded=run.trace.laser.degraded.copy())
    late.degraded[last + TIMEOUT + 1] = 0
    result = judge(spec, replace(run, trace=replace(run.trace, laser=late)),
                   force_limit_n=20000.0, lsb_n=1.0)
    assert not result.survived
    assert any(f"has the laser degraded at cycle {last + TIMEOUT + 1}" in p
               for p in result.problems)


def test_an_ecu_that_stays_in_run_fails_the_verdict():
    spec, run, _ = _run("laser-stuck")
    state = run.trace.ecu_state.copy()
    state[state == EcuState.DEGRADED] = EcuState.RUN
    result = judge(spec, replace(run, trace=replace(run.trace, ecu_state=state)),
                   force_limit_n=20000.0, lsb_n=1.0)
    assert not result.survived
    assert any("the ECU's state at cycle" in p for p in result.problems)


@pytest.mark.parametrize("text,message", [
    ("laser-dropout,duration=30", "duration must be > 30"),
    ("laser-offset-jump:1500", "the texture decides"),
    ("laser-offset-jump:1650", "the texture decides"),
    ("laser-offset-jump:113", "the rate bound refuses"),
    ("laser-offset-jump:676", "the rate bound refuses"),
    ("laser-stuck:3", "takes no value"),
    ("laser-noise-burst:19", "in 20..100"),
])
def test_bad_laser_fault_specs_say_what_was_expected(text, message):
    with pytest.raises(FaultSpecError, match=message):
        parse_fault(text)


def test_offset_jumps_either_side_of_the_ambiguous_bands():
    reaction = {v: parse_fault(f"laser-offset-jump:{v}").expectation.reaction.value
                for v in (1, 112, 677, 1349, 1651)}
    assert reaction == {1: "LASER-TRUSTED", 112: "LASER-TRUSTED", 677: "LASER-DEGRADED",
                        1349: "LASER-DEGRADED", 1651: "LASER-DEGRADED"}
    assert parse_fault("laser-dropout,duration=31").duration == 31
    assert parse_fault("laser-noise-burst:20").expectation.reaction.value == "LASER-DEGRADED"


def test_cli_json_lists_the_laser_faults(tmp_path, capsys):
    rc = main(["faults", "--only", "laser-offset-jump", "--only", "laser-frame-timeout",
               "--json", "--out", str(tmp_path)])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0 and out["survived"] is True
    assert [f["name"] for f in out["faults"]] == ["laser-offset-jump", "laser-frame-timeout"]
    assert [f["expected"] for f in out["faults"]] == ["LASER-DEGRADED", "LASER-DEGRADED"]
    assert all(f["laser"]["readings"] > 0 for f in out["faults"])


def test_the_default_spec_of_every_laser_kind_parses_back():
    for kind in LASER_FAULTS:
        assert parse_fault(default_spec(kind).name) == default_spec(kind)
    assert {k for k in FaultKind if k.value.startswith("laser-")} == LASER_FAULTS

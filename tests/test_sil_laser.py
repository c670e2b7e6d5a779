"""``porpoise sil``'s laser kind: its trials reach each limit of the laser table exactly
where they say (on the model: the timeout, the recovery, the disagree bound, the stuck run,
the rate bound, and a refused reading counted as a missing one), the C step matches them,
the table's refusal cases hold, and the cached tables are the designed ones."""

from __future__ import annotations

import pytest
from design_tolerance import calibration_disagreements, laser_disagreements

from firmware_harness.sil_laser import compare_trial, laser_tables, model_results
from firmware_harness.sil_laser_refusals import laser_refusal_comparison
from firmware_harness.sil_laser_trials import (
    DEGRADED,
    DISAGREED,
    STUCK,
    TOO_FAST,
    Variant,
    rate_bound,
)
from firmware_model.laser_fixed import LASER_FRAC_BITS
from tests.laser_tables import laser_tables as designed_tables

CAL, LK = laser_tables()
RESULTS = {r[0].name: r for r in model_results(CAL, LK)}


def _degraded_ever(name):
    return bool(RESULTS[name][2][:, DEGRADED].any())


def test_the_cached_tables_are_the_laser_design_s():
    """The tables are the shipped file's; the design run here agrees with them to what
    another BLAS kernel moves (tests/design_tolerance.py)."""
    _, cal, _, lk = designed_tables()
    assert calibration_disagreements(CAL, cal) == []
    assert laser_disagreements(LK, lk) == []


@pytest.mark.parametrize("source", ["from_laser", "on_estimate"])
@pytest.mark.parametrize("how", ["none", "invalid"])
def test_the_timeout_trials_degrade_past_the_timeout_only(source, how):
    got = [_degraded_ever(f"laser_timeout_{how}_{n}_{source}")
           for n in (LK.timeout - 1, LK.timeout, LK.timeout + 1)]
    assert got == [False, False, True]


@pytest.mark.parametrize("source", ["from_laser", "on_estimate"])
def test_the_recover_trials_trust_again_at_the_recovery_count(source):
    # degraded for the first run of readings unless it reached the count
    first = [RESULTS[f"laser_recover_{n}_{source}"][2][n * LK.period - 1, DEGRADED]
             for n in (LK.recover - 1, LK.recover, LK.recover + 1)]
    assert first == [1, 0, 0]


@pytest.mark.parametrize("sign", ["+", "-"])
def test_the_disagree_trials_refuse_past_the_bound_only(sign):
    refused = [int(RESULTS[f"laser_disagree_trusted_{sign}{b}"][2][0, DISAGREED])
               for b in (LK.disagree - 1, LK.disagree, LK.disagree + 1)]
    assert refused == [0, 0, 1]


@pytest.mark.parametrize("state", ["trusted", "degraded"])
def test_the_stuck_trials_refuse_the_stuck_th_equal_count_only(state):
    silence = LK.timeout // LK.period
    runs = (LK.stuck - 1, LK.stuck, LK.stuck + silence - 2, LK.stuck + silence - 1)
    stuck = [int(RESULTS[f"laser_stuck_{state}_{n}"][2][-1, STUCK]) for n in runs]
    assert stuck == [0, 1, 1, 1]
    if state == "trusted":  # degraded only once the refusals outlast the timeout
        assert [_degraded_ever(f"laser_stuck_trusted_{n}") for n in runs] == [
            False, False, False, True]


def test_a_run_of_equal_counts_starts_at_its_first_reading_after_reset():
    rows = RESULTS["laser_stuck_from_reset"][2]
    first_valid = 2 * LK.period
    at = first_valid + (LK.stuck - 1) * LK.period  # the stuck-th equal reading
    assert rows[at - 1, STUCK] == 0 and rows[at, STUCK] == 1


@pytest.mark.parametrize("whole", [False, True])
@pytest.mark.parametrize("sign", ["+", "-"])
def test_the_rate_trials_refuse_past_the_bound_only(whole, sign):
    table = Variant(LK.latency, LK.period, LK.from_laser, whole).table(LK)
    most = rate_bound(table, LK.period) >> LASER_FRAC_BITS
    if whole:  # the bound on a whole count: the largest step taken sits on it
        assert most << LASER_FRAC_BITS == rate_bound(table, LK.period)
    name = f"laser_rate_{'whole' if whole else 'table'}_{sign}"
    refused = [int(RESULTS[f"{name}{d}"][2][0, TOO_FAST]) for d in (most - 1, most, most + 1)]
    assert refused == [0, 0, 1]


def test_readings_refused_by_the_rate_bound_degrade_as_a_silence_does():
    """The accepted-and-valid rule: valid readings, every one refused, degrade the laser
    ``timeout + 1`` samples after the start (nothing good came)."""
    rows = RESULTS["laser_rate_every_reading_too_fast"][2]
    assert rows[LK.timeout - 1, DEGRADED] == 0 and rows[LK.timeout, DEGRADED] == 1
    assert rows[-1, TOO_FAST] > LK.recover


def test_the_c_step_matches_every_trial():
    bad = {name: c.mismatches for name, r in RESULTS.items()
           if (c := compare_trial(CAL, LK, r)).mismatches}
    assert not bad


def test_every_laser_refusal_case_holds():
    c = laser_refusal_comparison(CAL, LK)
    assert c.mismatches == 0, c.detail["mismatched"]
    assert c.detail["refused"] > 0 and c.detail["with_model"] == 3

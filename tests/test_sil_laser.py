"""``porpoise sil``'s laser kind: its trials reach each limit of the laser table exactly
where they say (on the model), the C step matches them, the table's refusal cases hold, and
the cached tables are the designed ones."""

from __future__ import annotations

import numpy as np
import pytest

from firmware.sil_laser import compare_trial, laser_tables, model_results
from firmware.sil_laser_refusals import laser_refusal_comparison
from firmware.sil_laser_trials import DEGRADED, DISAGREED
from tests.laser_tables import laser_tables as designed_tables

CAL, LK = laser_tables()
RESULTS = {r[0].name: r for r in model_results(CAL, LK)}


def _degraded_ever(name):
    return bool(RESULTS[name][2][:, DEGRADED].any())


def test_the_cached_tables_are_the_laser_design_s():
    _, cal, _, lk = designed_tables()
    assert CAL.content_hash == cal.content_hash
    for field, value in lk._asdict().items():
        assert np.array_equal(np.asarray(getattr(LK, field)), np.asarray(value)), field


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


def test_the_c_step_matches_every_trial():
    bad = {name: c.mismatches for name, r in RESULTS.items()
           if (c := compare_trial(CAL, LK, r)).mismatches}
    assert not bad


def test_every_laser_refusal_case_holds():
    c = laser_refusal_comparison(CAL, LK)
    assert c.mismatches == 0, c.detail["mismatched"]
    assert c.detail["refused"] > 0 and c.detail["with_model"] == 3

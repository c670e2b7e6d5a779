"""``porpoise campaign --model half`` (:mod:`hil.half.campaign`): the half car's float loop
with its lasers on perturbed cars."""

from __future__ import annotations

import json

import pytest

from firmware_model.tuning import SensorSet
from hil.half.campaign import HalfCampaignSpec, campaign_report, laser_errors, run_half_campaign

SCEN = ("ramp:240:300:0.4",)


def test_a_campaign_repeats_with_its_seed_and_draws_each_axles_laser_apart():
    spec = HalfCampaignSpec(samples=3, scenarios=SCEN, hold_s=0.2)
    a, b = run_half_campaign(spec), run_half_campaign(spec)
    assert a["records"] == b["records"]
    other = run_half_campaign(HalfCampaignSpec(samples=3, scenarios=SCEN, hold_s=0.2, seed=1))
    assert other["records"][0]["draws"] != a["records"][0]["draws"]
    front, rear = laser_errors(spec, 0)
    assert front != rear and set(front) == {"offset_m", "scale_error", "noise_factor"}
    assert all(abs(front["offset_m"]) <= 1e-3 and 0.5 <= front["noise_factor"] <= 1.5
               for front, _ in (laser_errors(spec, i) for i in range(50)))
    assert a["sensors"] == "acc,pot,laser" and a["samples"] == 3


def test_the_summary_counts_what_its_records_say():
    spec = HalfCampaignSpec(samples=4, scenarios=SCEN)
    records = [{"stalled": s, "margin_to_stall_mm": m, "plank_impacts": p}
               for s, m, p in ((False, 3.0, 0), (True, -1.5, 2), (False, 0.5, 0),
                               (False, 2.0, 1))]
    rep = campaign_report(spec, records, wall_s=1.0)
    assert rep["stalled"] == 1 and rep["stall_share"] == 0.25
    assert rep["worst_margin_mm"] == -1.5 and rep["plank_impacts"] == 3
    lo, hi = rep["stall_share_95"]
    assert 0 < lo < 0.25 < hi < 1


def test_porpoise_campaign_model_half(tmp_path, capsys):
    from hil.cli import main

    out = tmp_path / "c"
    assert main(["campaign", "--model", "half", "--samples", "2", "--scenario", SCEN[0],
                 "--hold", "0.2", "--sensors", "acc,pot", "--out", str(out), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["sensors"] == SensorSet.ACC_POT.value and rep["samples"] == 2
    assert "records" not in rep
    assert len(json.loads((out / "half-campaign.json").read_text())["records"]) == 2


@pytest.mark.parametrize("extra", [["--vary", "k_s=5"], ["--workers", "2"],
                                   ["--laser-fail-at", "0.1"], ["--ref-raise", "0.001"]])
def test_the_quarter_cars_campaign_options_are_refused_with_the_half_car(extra, capsys):
    from hil.cli import main

    assert main(["campaign", "--model", "half", "--samples", "1", *extra]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "the quarter car's campaign only" in err[0]

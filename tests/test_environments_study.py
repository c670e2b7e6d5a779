"""``porpoise environments`` (hil/study/environments.py): every case in every condition, rows
that say what the physics says, the kerb lap, and the command line."""

from __future__ import annotations

import json
import math

import pytest

from hil.study.environments import (
    CASES,
    CONDITIONS,
    KERB_LAP,
    effect_markdown,
    kerb_specs,
    markdown,
    matrix_markdown,
    scheduling_effect,
    study,
)


@pytest.fixture(scope="module")
def rows():
    return study(quick=True)


def test_the_full_study_covers_every_lap_straight_and_manoeuvre_in_every_condition():
    names = {c.name for c in CASES}
    assert {f"{t}-{k}" for t in ("baku", "barcelona", "jeddah", "melbourne")
            for k in ("lap", "straight")} <= names
    assert {"max-accel x1", "max-accel x2", "max-accel x3", "max-accel x3, +4 mm"} <= names
    assert len(CONDITIONS) == 6 and KERB_LAP.scenario == "barcelona-lap"
    assert kerb_specs(78.75) == ("sausage40@11.8", "flat25@25.2", "sausage40@39.4",
                                 "flat25@55.1", "sausage40@69.3")


def test_the_quick_study_has_a_row_per_case_condition_and_firmware_and_the_kerb_run(rows):
    assert len(rows) == 2 * (2 * len(CONDITIONS) + 1)
    assert rows[-1]["condition"] == "sea level, calm, kerbs"
    assert [r["firmware"] for r in rows[:2]] == ["fixed", "scheduled"]
    for r in rows:
        assert r["min_floor_height_mm"] > 0 and r["max_force_kn"] >= 0
        assert 0 <= r["rms_accel_g"] <= r["peak_accel_g"]


def _by(rows, scenario, firmware="fixed"):
    return {r["condition"]: r for r in rows
            if r["scenario"] == scenario and r["firmware"] == firmware}


def test_the_schedule_changes_the_runs_and_its_effect_is_the_difference(rows):
    effect = scheduling_effect(rows)
    assert len(effect) == len(rows) // 2
    fixed, sched = _by(rows, "max-accel x1"), _by(rows, "max-accel x1", "scheduled")
    e = next(e for e in effect if e["scenario"] == "max-accel x1"
             and e["condition"] == "sea level, calm")
    calm = "sea level, calm"
    assert e["d_peak_accel_g"] == sched[calm]["peak_accel_g"] - fixed[calm]["peak_accel_g"]
    assert any(abs(e["d_min_floor_height_mm"]) > 0.01 for e in effect)
    lines = effect_markdown(effect).splitlines()
    assert len(lines) == 2 + len(effect) and lines[0].startswith("| scenario | condition |")


def test_less_downforce_lets_the_car_ride_higher_and_the_actuator_pulls_it_down_harder(rows):
    """Below the reference's speed the springs hold the car above the reference height and
    the actuator pulls it down: the less downforce (tailwind, thin air), the more force."""
    s = _by(rows, "barcelona-straight")
    calm, head, tail = (s[f"sea level, {w}"] for w in ("calm", "10 m/s headwind",
                                                       "10 m/s tailwind"))
    thin = s["2285 m, calm"]
    assert head["min_floor_height_mm"] < calm["min_floor_height_mm"] < tail["min_floor_height_mm"]
    assert head["max_force_kn"] < calm["max_force_kn"] < tail["max_force_kn"]
    assert thin["min_floor_height_mm"] > calm["min_floor_height_mm"]
    assert thin["max_force_kn"] > calm["max_force_kn"]


def test_kerbs_shake_the_car(rows):
    s = _by(rows, "barcelona-straight")
    assert s["sea level, calm, kerbs"]["peak_accel_g"] > s["sea level, calm"]["peak_accel_g"]


def test_the_table_has_a_line_per_row(rows):
    table = markdown(rows).splitlines()
    assert len(table) == 2 + len(rows) and table[0].startswith("| scenario | condition |")


def test_the_command_prints_the_rows_as_json(capsys):
    from hil.cli import main

    assert main(["environments", "--quick", "--json"]) == 0
    out, err = capsys.readouterr()
    rep = json.loads(out)
    assert len(rep["rows"]) == 2 * (2 * len(CONDITIONS) + 1)
    assert [r["startup"] for r in rep["startup"]] == ["study", "ecu", "ecu", "ecu", "ecu"]
    assert rep["startup"][2]["controller"] == "fixed, scheduled"
    # the soft starts are softer than the shipped firmware's, the stronger the more
    peaks = [r["peak_accel_g"] for r in rep["startup"]]
    assert peaks[0] > peaks[1] == peaks[2] > peaks[3] > peaks[4]
    assert len(rep["scheduling_effect"]) == 2 * len(CONDITIONS) + 1
    assert "26/26" in err and "start-up at 0 km/h" in err  # progress on stderr


def test_the_matrix_marks_stalls_and_leaves_runs_not_made_empty():
    rows = [{"scenario": "a", "condition": "calm", "min_floor_height_mm": 21.04,
             "peak_accel_g": 0.01, "stalled": False},
            {"scenario": "a", "condition": "wind", "min_floor_height_mm": 12.94,
             "peak_accel_g": 2.61, "stalled": True},
            {"scenario": "b", "condition": "kerbs", "min_floor_height_mm": 18.8,
             "peak_accel_g": 3.7, "stalled": False}]
    assert matrix_markdown(rows).splitlines() == [
        "| scenario | calm | wind | kerbs |", "|---|---|---|---|",
        "| a | 21.0 | **stall** 12.9 (2.6 g) |  |", "| b |  |  | 18.8 |"]


def _cells(line):
    """A matrix line's scenario and its six conditions' cells as (stalled, mm) pairs."""
    parts = [p.strip() for p in line.strip().strip("|").split("|")]
    return parts[0], [("stall" in c, float(c.replace("**stall**", "").split()[0]))
                      if c else (False, math.nan) for c in parts[1:7]]


def test_the_readme_shows_what_the_study_computes_for_the_quick_scenarios(rows):
    """The README's matrix is this module's output (for the runs this test can afford), to
    its printed 0.1 mm: a calibration designed on another machine may differ in its last
    bits."""
    from pathlib import Path

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text().splitlines()
    lines = matrix_markdown(rows).splitlines()
    head = lines[0].rsplit(" |", 2)[0]  # the scenario and six conditions, in order
    start = next(i for i, ln in enumerate(readme) if ln.startswith(head))
    end = readme.index("", start)
    table = dict(_cells(ln) for ln in readme[start + 2:end])
    for line in lines[2:6]:  # barcelona-straight and max-accel x1, fixed and scheduled
        name, computed = _cells(line)
        shown = table[name]
        assert [s for s, _ in shown] == [s for s, _ in computed], name
        assert all(abs(a - b) <= 0.1 + 1e-9 for (_, a), (_, b) in zip(shown, computed,
                                                                       strict=True)), name

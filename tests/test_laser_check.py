"""`porpoise check --sensors acc,pot,laser`: the periodic error system's l1 gains, the
computed fixed-against-float bound (a real bound: a firmware off by more than a rounding
fails it), the report and the exit codes."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_model.design import design
from firmware_model.laser_error_bound import entry_peaks, lifted_l1
from firmware_model.laser_error_system import LaserErrorSystem
from hil.checks.laser_fixed_float import (
    STEADY_LABEL,
    STEADY_SCENARIO,
    comparison_config,
    laser_fixed_vs_float,
    laser_reference,
    laser_row,
)
from hil.checks.laser_runs import laser_runs, laser_tables_of
from hil.cli import main
from hil.loop.simulation import ControllerKind, simulate

LASER_LSB_COUNTS = 1 << 12
"""One laser count in the firmware's F format."""


def _brute(system: LaserErrorSystem, samples: int) -> np.ndarray:
    """Per output phase, the sum of |impulse response| by direct simulation, over every
    injection time within ``samples`` before a late output time of each phase."""
    n_ph = system.period
    out = np.zeros((n_ph, system.c.shape[0], system.inject.shape[2]))
    for p in range(n_ph):
        t_out = samples - (samples % n_ph) + p
        for t_in in range(t_out):
            e = system.inject[t_in % n_ph]
            for t in range(t_in + 1, t_out):
                e = system.m[t % n_ph] @ e
            out[p] += np.abs(system.c @ e)
    return out


@st.composite
def periodic_systems(draw: st.DrawFn) -> LaserErrorSystem:
    period, n, k = draw(st.integers(1, 3)), draw(st.integers(1, 3)), draw(st.integers(1, 2))
    entries = st.floats(-1.0, 1.0, allow_nan=False)
    ms = np.array(draw(st.lists(entries, min_size=period * n * n,
                                max_size=period * n * n))).reshape(period, n, n)
    ms *= 0.6 / max(1.0, max(np.abs(np.linalg.eigvals(m)).max() for m in ms) * n)
    bs = np.array(draw(st.lists(entries, min_size=period * n * k,
                                max_size=period * n * k))).reshape(period, n, k)
    c = np.array(draw(st.lists(entries, min_size=n, max_size=n))).reshape(1, n)
    return LaserErrorSystem(m=ms, inject=bs, c=c, latency=0, period=period)


@settings(max_examples=25, deadline=None)
@given(periodic_systems())
def test_the_lifted_l1_is_the_sum_of_the_periodic_impulse_responses(system):
    """Contracting by 0.6 a sample at most, 60 samples leave below 1e-13 of the sum."""
    np.testing.assert_allclose(lifted_l1(system), _brute(system, 60), rtol=1e-9, atol=1e-12)


@settings(max_examples=15, deadline=None)
@given(periodic_systems(), st.integers(0, 2))
def test_the_entry_peak_is_the_largest_response(system, phase):
    phase %= system.period
    v = system.inject[0]
    peak = entry_peaks(system, v, phase=phase)
    e, best = v.copy(), np.abs(system.c @ v)
    for t in range(phase, phase + 60):
        e = system.m[t % system.period] @ e
        best = np.maximum(best, np.abs(system.c @ e))
    np.testing.assert_allclose(peak, best, rtol=1e-12, atol=1e-15)


CTRL = design()
SHORT = ("const:250:2",)


def test_the_runs_are_simulates_bit_for_bit():
    config = comparison_config("const:250:2", noise=1.0, duration_s=None)
    f, _, x = laser_runs(config, laser_tables_of(config, CTRL))
    for run, kind in ((f, ControllerKind.FLOAT), (x, ControllerKind.FIXED)):
        ref = simulate(dataclasses.replace(config, controller=kind), controller=CTRL)
        assert np.array_equal(run.result.floor_height_m, ref.floor_height_m)
        assert np.array_equal(run.result.commands, ref.commands)


@pytest.fixture(scope="module")
def shipped():
    return laser_fixed_vs_float(CTRL, scenarios=SHORT, steady=False)


def test_the_shipped_laser_firmware_is_within_its_computed_bound(shipped):
    row = shipped["scenarios"][0]
    assert shipped["passed"], shipped["checks"]
    assert row["covered"] and row["readings_used"] > 0
    assert 0 < row["rounding"]["height_deviation_m"] <= row["rounding"]["height_bound_m"]
    assert 0 < row["rounding"]["force_deviation_n"] <= row["rounding"]["force_bound_n"]


@pytest.mark.parametrize("counts", [3, -3])
def test_a_firmware_off_by_more_than_a_rounding_fails_the_bound(shipped, counts):
    """The firmware's laser reference moved by a few laser counts (a constant error, each
    rounding is half an LSB of its format): the floor is held that many counts away from the
    float reference's, beyond the rounding's bound (about 6 counts of height), and the check
    fails; the bound is the shipped one's."""
    shift = counts * 2 * round(shipped["rounding_bound_m"] / 1e-5) * LASER_LSB_COUNTS
    rep = laser_fixed_vs_float(CTRL, scenarios=SHORT, steady=False,
                               firmware=lambda lk: lk._replace(cr=lk.cr + shift))
    row = rep["scenarios"][0]
    assert row["rounding"]["height_bound_m"] == pytest.approx(
        shipped["scenarios"][0]["rounding"]["height_bound_m"])
    assert row["rounding"]["height_deviation_m"] > row["rounding"]["height_bound_m"]
    assert not rep["checks"]["rounding_height"] and not rep["passed"]


def test_check_laser_no_sim_json_and_text(capsys):
    """The delayed correction's radius is the delay-free form's (laser_design.py) but for
    the two-sensor tables' quantisation (the error system runs on the calibration's)."""
    assert main(["check", "--sensors", "acc,pot,laser", "--no-sim", "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    d = rep["discretisation"]
    assert rep["sensors"] == "acc,pot,laser" and rep["passed"]
    assert d["correction_radius_delayed"] < 1 and d["closed_loop_radius_quantised"] < 1
    assert d["correction_radius_delayed"] == pytest.approx(d["correction_radius_delay_free"],
                                                           rel=1e-6)
    assert rep["overflow"]["proved"] and rep["overflow"]["headroom_bits"] >= 1
    assert "fixed_vs_float" not in rep
    assert main(["check", "--sensors", "acc,pot,laser", "--no-sim"]) == 0
    text = capsys.readouterr().out
    assert "laser correction over one period with its delay" in text
    assert "overflow: proved" in text and text.rstrip().endswith("passed: True")


@pytest.mark.parametrize("extra", [["--method", "tustin"], ["--schedule", "150,250"],
                                   ["--plot", "x.png"]])
def test_check_laser_refuses_what_it_does_not_take(capsys, extra):
    assert main(["check", "--sensors", "acc,pot,laser", "--no-sim", *extra]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "acc,pot,laser" in err[0]


def test_check_laser_exits_1_when_a_check_fails(capsys, monkeypatch):
    import hil.checks.laser_checks as checks

    real = checks.laser_overflow
    monkeypatch.setattr(checks, "laser_overflow",
                        lambda tables: {**real(tables), "proved": False})
    assert main(["check", "--sensors", "acc,pot,laser", "--no-sim"]) == 1
    assert "NOT PROVED" in capsys.readouterr().out


def test_porpoise_check_with_its_runs_exits_0_on_what_ships(capsys):
    """``porpoise check`` as ``make check`` runs it (the shipped laser design, every run of
    the comparison, the steady one among them): every part passes."""
    assert main(["check", "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    f = rep["fixed_vs_float"]
    assert rep["sensors"] == "acc,pot,laser" and rep["passed"] and all(f["checks"].values())
    assert [r["scenario"] for r in f["scenarios"]][-1] == STEADY_LABEL


def test_the_steady_run_keeps_the_texture_a_laser_without_it_is_stuck():
    """Without the track's texture a laser over a steady floor repeats its count: the stuck
    detector refuses the readings, each loop at its own, and the run is not covered (before
    the steady run kept the texture, ``porpoise check`` exited 1 on this)."""
    ref = laser_reference(CTRL, comparison_config(SHORT[0], noise=1.0, duration_s=None))
    bare = comparison_config(STEADY_SCENARIO, noise=0.0, duration_s=2.0)
    assert bare.laser.texture_rms_m == 0.0
    row = laser_row("bare", bare, ref)
    assert not row["covered"]
    kept = comparison_config(STEADY_SCENARIO, noise=0.0, duration_s=2.0, texture=1.0)
    assert kept.laser.noise_scale == 0.0 and kept.sensors.noise_scale == 0.0
    row = laser_row("kept", kept, ref)
    assert row["covered"]
    assert row["rounding"]["height_deviation_m"] <= row["rounding"]["height_bound_m"]

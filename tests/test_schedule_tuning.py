"""A schedule whose tuning changes with speed (``eps1_scales``: a soft start), and the
stability check of the speed updates the ECU makes (firmware_model/schedule_dwell.py)."""

from __future__ import annotations

import numpy as np
import pytest

from firmware_model.errors import DesignError
from firmware_model.schedule import check_scales, design_schedule, parse_scales
from firmware_model.schedule_artefact import shipped_schedule
from firmware_model.schedule_cal import build_schedule_calibration
from firmware_model.schedule_checks import quantised_dwell, quantised_sweep
from firmware_model.schedule_dwell import DWELL_SAMPLES
from hil.cli import main
from hil.errors import SimulationError
from hil.loop.simulation import ControllerKind, SimConfig
from plant_sim.scenarios import parse_scenario

GRID = (50.0, 100.0, 200.0, 300.0)


@pytest.mark.parametrize(("scales", "needle"), [
    ((1.0, 1.0), "one eps1 scale per grid speed"), ((0.0, 1, 1, 1), "above 0"),
    ((float("nan"), 1, 1, 1), "above 0"), ((-2.0, 1, 1, 1), "above 0")])
def test_bad_scales_are_refused_with_what_was_expected(scales, needle):
    with pytest.raises(DesignError, match=needle):
        check_scales(scales, 4)


def test_no_scales_is_one_everywhere_and_a_scale_of_one_changes_nothing():
    assert check_scales((), 3) == (1.0, 1.0, 1.0)
    plain = build_schedule_calibration(design_schedule((100.0, 200.0, 300.0)))
    ones = build_schedule_calibration(design_schedule((100.0, 200.0, 300.0),
                                                      eps1_scales=(1, 1, 1)))
    # (not compared with the shipped artefact's hash: the last bits of a design differ with
    # the machine's linear algebra; tests/test_schedule_artefact.py holds it to a tolerance)
    assert plain.content_hash == ones.content_hash


def test_a_larger_eps1_softens_that_point_only():
    soft = design_schedule(GRID, eps1_scales=(4, 1, 1, 1))
    plain = design_schedule(GRID)
    # the height error weighs less: the integral gain on it drops
    assert abs(soft.designs[0].K_I) < abs(plain.designs[0].K_I)
    assert not np.allclose(soft.designs[0].K_S, plain.designs[0].K_S)
    for a, b in zip(soft.designs[1:], plain.designs[1:], strict=True):
        assert np.array_equal(a.K_S, b.K_S) and a.K_I == b.K_I


def test_parse_scales_says_what_it_expects():
    assert parse_scales("4, 1,1 ,1") == (4.0, 1.0, 1.0, 1.0)
    with pytest.raises(DesignError, match="factors separated by commas"):
        parse_scales("4;1")


def test_a_run_refuses_scales_that_do_not_match_its_grid():
    with pytest.raises(SimulationError, match="one eps1 scale per schedule speed"):
        SimConfig(profile=parse_scenario("const:250"), controller=ControllerKind.FIXED,
                  schedule_kmh=GRID, schedule_eps1_scale=(2.0,))


def test_the_update_check_holds_the_shipped_schedule_and_is_tight_at_a_fixed_speed():
    sched = shipped_schedule()
    from firmware_model.schedule import design_schedule as ds

    floats = ds(sched.speeds_kmh)
    dwell = quantised_dwell(floats, sched)
    rho = max(quantised_sweep(floats, sched).spectral_radii)
    assert dwell.stable and len(dwell.gains) == 3
    # staying at one speed, the gain is that loop's own decay: the bound cannot beat it
    assert dwell.bound >= rho ** DWELL_SAMPLES - 1e-9
    assert dwell.gains[0] == pytest.approx(rho ** DWELL_SAMPLES, rel=1e-3)


@pytest.mark.parametrize(("scale", "certified"), [(1.2, True), (4.0, False)])
def test_the_update_check_certifies_a_mild_soft_start_and_not_a_strong_one(scale, certified):
    floats = design_schedule(GRID, eps1_scales=(scale, 1, 1, 1))
    sched = build_schedule_calibration(floats)
    assert quantised_sweep(floats, sched).stable  # frozen: stable at every speed either way
    assert quantised_dwell(floats, sched).stable is certified


def test_the_command_takes_the_scales_and_refuses_a_wrong_count(capsys):
    assert main(["sim", "--scenario", "const:0:2", "--hold", "0", "--controller", "fixed",
                 "--schedule", "50,100", "--schedule-eps1-scale", "4"]) == 2
    assert "one eps1 scale per schedule speed" in capsys.readouterr().err

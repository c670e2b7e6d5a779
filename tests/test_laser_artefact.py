"""The laser firmware as a shipped file (hil/loop/laser_artefact.py): what every process on
every machine runs for the default laser run, and only for it."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from design_tolerance import calibration_disagreements, laser_disagreements

from firmware_model.calibration import CalibrationError
from hil.config.laser_config import default_laser_config
from hil.loop.laser_artefact import artefact_json, recipe
from hil.loop.laser_firmware import build_laser_firmware, laser_firmware
from hil.loop.laser_firmware import load_laser as load_artefact
from hil.loop.laser_firmware import shipped_laser as shipped_artefact

DEFAULT = default_laser_config()


def test_the_shipped_file_is_what_the_laser_design_produces_here():
    """Fails when the design changed (beyond what another BLAS kernel moves:
    tests/design_tolerance.py): regenerate with ``porpoise calibrate --sensors
    acc,pot,laser --out firmware_model/data/laser_firmware.json`` (and ``--header``)."""
    made_for, shipped = shipped_artefact()
    assert made_for == recipe(DEFAULT)
    built = build_laser_firmware(DEFAULT)  # this machine's BLAS: its last digits may differ
    assert calibration_disagreements(shipped.calibration, built.calibration) == []
    assert laser_disagreements(shipped.laser, built.laser) == []


def test_the_default_run_runs_the_file_and_its_integers_round_trip(tmp_path):
    _, shipped = shipped_artefact()
    assert laser_firmware(DEFAULT) is shipped
    path = tmp_path / "l.json"
    path.write_text(artefact_json(shipped, made_for=recipe(DEFAULT)))
    made_for, back = load_artefact(path)
    assert made_for == recipe(DEFAULT) and back.content_hash == shipped.content_hash
    for name, value in shipped.laser._asdict().items():
        got = getattr(back.laser, name)
        assert type(got) is type(value), name
        if isinstance(value, np.ndarray):
            assert got.dtype == value.dtype and np.array_equal(got, value), name
        else:
            assert got == value, name


def test_a_cars_laser_errors_keep_the_file_and_another_design_builds_its_own():
    _, shipped = shipped_artefact()
    car = dataclasses.replace(DEFAULT, laser=dataclasses.replace(
        DEFAULT.laser, offset_m=8e-4, scale_error=0.009, noise_scale=1.4, texture_scale=0.6,
        fail_at_s=1.0, dropout_rate_hz=2.0))
    assert laser_firmware(car) is shipped
    for other in (dataclasses.replace(DEFAULT, ref_raise_m=0.001),
                  dataclasses.replace(DEFAULT, laser=dataclasses.replace(
                      DEFAULT.laser, latency_samples=20)),
                  dataclasses.replace(DEFAULT, laser_tuning=dataclasses.replace(
                      DEFAULT.laser_tuning, disagree_m=0.01))):
        assert recipe(other) != recipe(DEFAULT)
        assert laser_firmware(other).content_hash != shipped.content_hash


def test_an_edited_or_foreign_file_is_refused(tmp_path):
    _, shipped = shipped_artefact()
    data = json.loads(artefact_json(shipped, made_for=recipe(DEFAULT)))
    data["laser"]["disagree"] += 1
    path = tmp_path / "edited.json"
    path.write_text(json.dumps(data))
    with pytest.raises(CalibrationError, match="content hash mismatch"):
        load_artefact(path)
    data["schema"] = "something-else"
    path.write_text(json.dumps(data))
    with pytest.raises(CalibrationError, match="expected schema"):
        load_artefact(path)
    del data["recipe"]
    data["schema"] = "porpoise-laser-artefact-1"
    path.write_text(json.dumps(data))
    with pytest.raises(CalibrationError, match="expected the field 'recipe'"):
        load_artefact(path)


def test_the_co_simulation_runs_the_shipped_file(monkeypatch):
    """The firmware run of the default recipe builds nothing: it runs the file (a build
    here would raise); another recipe builds its own."""
    import hil.loop.laser_firmware as lf
    import hil.loop.simulation as sim
    from hil.loop.simulation import simulate

    def no_build(*_args, **_kwargs):
        raise AssertionError("built the laser firmware instead of running the shipped file")

    monkeypatch.setattr(lf, "build_laser_firmware", no_build)
    monkeypatch.setattr(sim, "build_calibration", no_build)  # simulate's own build
    short = dataclasses.replace(DEFAULT, duration_s=0.05, hold_s=0.05)
    run = simulate(short)
    assert run.commands.size > 0 and np.isfinite(run.floor_height_m).all()
    with pytest.raises(AssertionError, match="instead of running the shipped file"):
        simulate(dataclasses.replace(short, ref_raise_m=0.001))

"""The shipped speed schedule (firmware_model/data/schedule.json, porpoise_schedule.h):
what the design produces, its integrity checks and its C header.

Regenerate when the design changes on purpose: ``porpoise calibrate --schedule 100,200,300
--out firmware_model/data/schedule.json --header firmware_model/data/porpoise_schedule.h``.
"""

from __future__ import annotations

import json
from importlib.resources import files

import pytest
from design_tolerance import CALIBRATION_COEFFICIENTS, disagreements

from firmware_model.calibration import CalibrationError
from firmware_model.schedule import design_schedule
from firmware_model.schedule_artefact import (
    SHIPPED_GRID_KMH,
    c_schedule_header,
    load_schedule,
    schedule_json,
    shipped_schedule,
)
from firmware_model.schedule_cal import SCHEDULED_FIELDS, build_schedule_calibration
from hil.cli import main

DATA = files("firmware_model") / "data"


@pytest.fixture(scope="module")
def fresh():
    return build_schedule_calibration(design_schedule(SHIPPED_GRID_KMH))


def test_the_shipped_schedule_is_what_the_design_produces(fresh):
    """Every point as the shipped calibration is held to (tests/design_tolerance.py's REL_TOL: the
    observer's Riccati solution differs in its last digits between BLAS kernels)."""
    shipped = shipped_schedule()
    assert shipped.speeds == fresh.speeds
    fixed = [*SCHEDULED_FIELDS, "eta_max"]
    for s, f in zip(shipped.points, fresh.points, strict=True):
        assert {k: v for k, v in vars(s).items() if k not in fixed} == \
            {k: v for k, v in vars(f).items() if k not in fixed}
        assert disagreements(s, f, CALIBRATION_COEFFICIENTS) == [], \
            "design changed: regenerate (module docstring)"
    assert (DATA / "schedule.json").read_text() == schedule_json(shipped)
    assert (DATA / "porpoise_schedule.h").read_text() == c_schedule_header(shipped)


def test_a_schedule_file_round_trips(tmp_path, fresh):
    path = tmp_path / "s.json"
    path.write_text(schedule_json(fresh))
    assert load_schedule(path) == fresh


def _tampered(tmp_path, edit):
    data = json.loads(schedule_json(shipped_schedule()))
    edit(data)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    return path


@pytest.mark.parametrize(("edit", "needle"), [
    (lambda d: d["points"][1].__setitem__("u0", d["points"][1]["u0"] + 1), "hash mismatch"),
    (lambda d: d.__setitem__("schema", "porpoise-schedule/0"), "expected schema"),
    (lambda d: d.__setitem__("speed_lsb_kmh", 0.1), "0.01 km/h counts"),
    (lambda d: d.pop("speeds"), "'speeds'"),
    (lambda d: d["points"][0].__setitem__("schema", "x"), "point 0"),
    (lambda d: d["points"][2].pop("ki"), "point 2: fields do not match"),
    (lambda d: d.__setitem__("speeds", [10000, 10000, 30000]), "increase strictly"),
])
def test_a_damaged_schedule_file_is_refused_with_the_reason(tmp_path, edit, needle):
    with pytest.raises(CalibrationError, match=needle):
        load_schedule(_tampered(tmp_path, edit))


def test_an_unreadable_schedule_file_is_refused(tmp_path):
    with pytest.raises(CalibrationError, match="cannot read schedule"):
        load_schedule(tmp_path / "missing.json")
    (tmp_path / "x.json").write_text("[1, 2]")
    with pytest.raises(CalibrationError, match="expected schema"):
        load_schedule(tmp_path / "x.json")


def test_the_header_holds_the_grid_identity_and_every_point(fresh):
    h = c_schedule_header(fresh)
    assert f"#define PORPOISE_SCHED_HASH32 0x{fresh.hash32:08x}u" in h
    assert "{10000u, 20000u, 30000u}" in h and h.count("/* crc32 */") == 3
    for c in fresh.c_points():
        assert f"{c['crc32']}u /* crc32 */" in h


def test_calibrate_writes_a_schedule(tmp_path, capsys):
    out, header = tmp_path / "s.json", tmp_path / "s.h"
    assert main(["calibrate", "--schedule", "150,300", "--out", str(out), "--header",
                 str(header), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    sched = load_schedule(out)
    assert rep["grid_counts"] == [15000, 30000] == list(sched.speeds)
    assert header.read_text() == c_schedule_header(sched)

"""The README's reproduction table must match what the code measures today."""

from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"


def _table_rows():
    rows = {}
    for line in README.read_text().splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) >= 5 and cells[3] in ("yes", "no"):
            rows[cells[0]] = cells
    return rows


def test_readme_opens_with_the_two_commands():
    head = README.read_text()[:400]
    assert "make hil" in head and "make test" in head


def test_every_check_is_in_the_readme_with_its_measured_value(study_checks):
    rows = _table_rows()
    for name, check in study_checks.items():
        assert name in rows, f"README lacks the row {name!r}: rerun `porpoise reproduce`"
        measured = rows[name][2]
        verdict = rows[name][3]
        assert verdict == ("yes" if check.reproduced else "no"), name
        if isinstance(check.measured, float):
            value = float(measured.split()[0])
            assert value == pytest.approx(check.measured, rel=0.01, abs=1e-3), (
                f"{name}: README says {measured}, the code measures {check.measured}")
        else:
            assert measured.startswith(str(check.measured)), name


def test_the_readme_bus_load_figures_are_the_busload_reports():
    """The figures of "The CAN bus, plainly" are `porpoise busload`'s, rounded."""
    import re

    from can_dbc import busload_report, load_database

    report = busload_report(load_database())
    buses = report["buses"]
    text = " ".join(README.read_text().split())
    for name, where in (("CAN 500k", "of a 500 kbit/s"), ("CAN 1M", "of a 1 Mbit/s"),
                        ("CAN FD 1M/5M", "of CAN FD 1M/5M"), ("CAN FD 1M/8M", "of CAN FD 1M/8M")):
        assert f"{buses[name]['total_load_pct']:.0f} % {where}" in text, name
    # the loop pair's share: its time once per loop cycle, in %
    pair = 100 * buses["CAN FD 1M/8M"]["loop_time_us"] * report["loop_rate_hz"] / 1e6
    assert f"alone on the bus ({pair:.0f} %)" in text
    fastest = re.search(r"about ([\d.]+) kHz fits 1 Mbit/s", text)
    assert fastest is not None
    assert float(fastest[1]) == round(buses["CAN 1M"]["max_loop_rate_hz_at_design_limit"] / 1e3,
                                      1)


PRICE_RECORDS = Path(__file__).resolve().parent / "files" / "price.json.gz"


def _price_stored():
    import gzip
    import json

    with gzip.open(PRICE_RECORDS, "rt") as f:
        return json.load(f)


def test_the_readme_price_table_is_computed_from_the_stored_records():
    """The table of "The price of each answer" is :func:`hil.study.price.row_figures` of the
    records `porpoise price` stored, every row and cell."""
    from hil.study.price import DEFAULT_SAMPLES, ROWS, markdown, row_figures

    stored = _price_stored()
    assert stored["samples"] == DEFAULT_SAMPLES
    rows = [row_figures(row, stored["records"][row.name]) for row in ROWS]
    assert all(r["ran"] == DEFAULT_SAMPLES for r in rows)
    table = markdown({"rows": rows}).splitlines()
    lines = README.read_text().splitlines()
    start = lines.index(table[0])
    assert lines[start:start + len(table)] == table


# a stored figure and its rerun agree to half the README's last printed digit (a
# calibration or design made on another machine may differ in its last bits)
_PRINTED = {"margin_to_stall_m": 5e-6, "accel_amplitude_g": 5e-4, "accel_rms_g": 5e-5,
            "floor_cl_mean": 5e-5, "floor_cl_given_up": 5e-5}


@pytest.mark.parametrize("row_index", [0, 2, 5])
def test_the_stored_price_records_are_what_the_code_computes(row_index):
    """Samples 0-2 (one per scenario) of the study's design, its +4 mm raise and the failed
    laser, rerun."""
    from hil.campaign.runner import sample_spec
    from hil.campaign.worker import run_sample
    from hil.study.price import ROWS, SCENARIOS, row_spec

    row = ROWS[row_index]
    stored = _price_stored()["records"][row.name]
    spec = row_spec(row)
    for i in range(len(SCENARIOS)):
        got = run_sample(sample_spec(spec, i)).as_dict()
        assert got["error"] is None and got["stalled"] == stored[i]["stalled"], (row.name, i)
        for key, tol in _PRINTED.items():
            assert abs(got[key] - stored[i][key]) <= tol, (row.name, i, key)

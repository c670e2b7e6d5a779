"""``porpoise report``: the quick report, run once into a temporary folder, then read."""

import copy
import fcntl
import json
import os
import re
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from markupsafe import escape

from hil.cli import main
from hil.progress import ProgressBar
from hil.study.report import QUICK_SCENARIOS
from hil.study.report_figures import porpoising_window
from hil.study.report_html import all_checks, render_index
from hil.study.reproduce import ROBUSTNESS, SWEEP, X3_FLOOR_CL_CHECK, robustness_check_name
from plant_sim.params import PlantParams

ROOT = Path(__file__).resolve().parents[1]
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
OUTCOMES = {"fine", "stall", "tyre lift-off", "stall + tyre lift-off"}


@pytest.fixture(scope="session")
def run(tmp_path_factory):
    """``porpoise report --quick --json`` in a subprocess: (folder, its exit code and output).

    It runs once per test session: the xdist workers share it through a lock file in their
    common temporary folder (pytest-xdist's documented recipe).
    """
    shared = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        shared = shared.parent
    out, record = shared / "porpoise-report", shared / "porpoise-report.json"
    with (shared / "porpoise-report.lock").open("w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not record.exists():
            proc = subprocess.run(
                [sys.executable, "-m", "hil", "report", "--quick", "--out", str(out), "--json"],
                capture_output=True, text=True, timeout=900, cwd=ROOT, check=False)
            record.write_text(json.dumps({"returncode": proc.returncode, "stdout": proc.stdout,
                                          "stderr": proc.stderr}))
    proc = SimpleNamespace(**json.loads(record.read_text()))
    assert proc.returncode == 0, proc.stderr[-2000:]
    return out, proc


@pytest.fixture(scope="session")
def summary(run):
    return json.loads(run[1].stdout)


@pytest.fixture(scope="session")
def page(summary):
    return Path(summary["index"]).read_text(encoding="utf-8")


def test_stdout_is_one_json_object_and_the_bars_go_to_stderr(run, summary):
    _, proc = run
    assert proc.stdout.count("\n") == 1 and proc.stdout.lstrip().startswith("{")
    for stage in ("scenarios", "robustness", "sweep", "offline checks", "wind, altitude, kerbs"):
        done = [ln for ln in proc.stderr.splitlines() if ln.startswith(stage) and "done" in ln]
        assert done and "[" + "#" * ProgressBar.width + "]" in done[-1], stage


def test_summary_has_the_documented_keys(run, summary):
    out, _ = run
    for key in ("out_dir", "index", "report_json", "quick", "wall_time_s", "figures",
                "scenarios", "robustness", "sweep", "offline_checks", "reproduced", "checks",
                "not_reproduced", "all_reproduced", "environments", "startup"):
        assert key in summary, key
    assert Path(summary["index"]) == out / "index.html"
    assert summary["quick"] is True
    assert json.loads((out / "report.json").read_text()) == summary
    assert summary["checks"] == len(all_checks(summary))
    assert summary["reproduced"] == sum(c["reproduced"] for c in all_checks(summary))
    assert summary["all_reproduced"] == (not summary["not_reproduced"])


def _png_size(path):
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC, path
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big"), len(data)


def test_the_further_work_section_has_a_row_per_run(summary, page):
    from hil.study.environments import study_size

    rows = summary["environments"]
    assert len(rows) == study_size(quick=True) and rows[-1]["condition"].endswith("kerbs")
    section = page[page.index('<h2 id="environments">'):]
    startup = summary["startup"]
    assert [r["startup"] for r in startup] == ["study", "ecu", "ecu", "ecu", "ecu"]
    assert {r["firmware"] for r in rows} == {"fixed", "scheduled"}
    # each table's header and a row per run; the schedule's effect: a row per pair
    assert section.count("<tr>") == len(rows) + 1 + len(rows) // 2 + 1 + len(startup) + 1
    assert all(f"<td>{r['condition']}</td>" in section for r in rows)
    assert all(f"<td>{r['peak_accel_g']:.3f}</td>" in section for r in startup)


def test_index_shows_every_listed_png_and_only_those(run, summary, page):
    out, _ = run
    listed = [f["file"] for f in summary["figures"]]
    assert len(listed) == len(set(listed)) == 2 * len(QUICK_SCENARIOS) + 4
    shown = set(re.findall(r'<img src="([^"]+)"', page))
    assert shown == set(listed)
    for name in listed:
        width, height, size = _png_size(out / name)
        assert width >= 800 and height >= 600 and size > 30_000, name


def test_each_scenario_has_its_comparison_and_its_zoom(summary):
    assert [s["name"] for s in summary["scenarios"]] == list(QUICK_SCENARIOS)
    sections = {f["file"]: f["section"] for f in summary["figures"]}
    for s in summary["scenarios"]:
        assert s["figures"] == [f"scenario-{s['name']}.png", f"scenario-{s['name']}-zoom.png"]
        assert all(sections[f] == "scenarios" for f in s["figures"])
        assert s["open_loop"]["porpoising_frequency_hz"] is not None
        assert len(s["checks"]) == 3


def test_robustness_tests_have_study_and_measured_values(summary):
    rows = {r["name"]: r for r in summary["robustness"]}
    expected = [robustness_check_name(label) for label, *_ in ROBUSTNESS] + [X3_FLOOR_CL_CHECK]
    assert sorted(rows) == sorted(expected)
    z_stall = PlantParams().aero.z_stall_m
    for label, *_, study, _should_stall in ROBUSTNESS:
        r = rows[robustness_check_name(label)]
        assert r["study"] == study and isinstance(r["reproduced"], bool)
        assert r["measured"] == pytest.approx(r["min_floor_height_m"] * 1e3, abs=1e-3)
        assert r["margin_to_stall_m"] == pytest.approx(r["min_floor_height_m"] - z_stall)


def test_sweep_has_a_verdict_for_every_weight_and_factor(summary):
    rows = summary["sweep"]
    assert [(r["parameter"], r["factor"], r["study"]) for r in rows] == [tuple(s) for s in SWEEP]
    for r in rows:
        assert r["measured"] in OUTCOMES
        assert r["reproduced"] == (r["study"] in r["measured"])
        assert ("stall" in r["measured"]) == r["stalled"]
        assert ("tyre lift-off" in r["measured"]) == r["tyre_lift_off"]


def test_report_verdicts_are_those_of_porpoise_reproduce(summary, study_checks):
    for row in summary["robustness"] + summary["sweep"]:
        check = study_checks[row["name"]]
        assert (row["measured"], row["reproduced"]) == (check.measured, check.reproduced)


def test_offline_checks_cover_the_four_kinds(summary):
    off = summary["offline_checks"]
    assert {r["check"] for r in off["rows"]} == {"discretisation", "quantisation", "overflow",
                                                 "margins", "fixed vs float"}
    assert all(isinstance(r["passed"], bool) and r["measured"] for r in off["rows"])
    assert off["passed"] == all(r["passed"] for r in off["rows"])
    assert {f["file"] for f in summary["figures"] if f["section"] == "offline"} == {
        "controller-bode.png", "fixed-vs-float.png"}


def _first_cells(check):
    """How the page's row of ``check`` begins (the sweep table names weight and factor)."""
    if "parameter" in check:
        return f"<tr><td>{check['parameter']}</td><td>x{check['factor']:g}</td>"
    return f"<tr><td>{escape(check['name'])}</td>"


def test_the_page_shows_every_verdict_with_its_measured_value(summary, page):
    for c in all_checks(summary):
        row = re.search(re.escape(_first_cells(c)) + r".*?</tr>", page)
        assert row, c["name"]
        assert escape(f"{c['measured']} {c['unit']}".strip()) in row.group(0)
        verdict = '"yes">reproduced' if c["reproduced"] else '"no">not reproduced'
        assert verdict in row.group(0), c["name"]


def test_a_figure_not_reproduced_is_said_so_with_its_measured_value(summary):
    failed = summary["not_reproduced"] or not summary["offline_checks"]["passed"]
    assert ("Not reproduced:" in render_index(summary)) == bool(failed)
    bad = copy.deepcopy(summary)
    row = bad["robustness"][1]
    row.update(reproduced=False, measured=17.25)
    page = render_index(bad)
    assert "Not reproduced:" in page
    said = f"{row['name']}: study {row['study']}, measured 17.25 mm"
    assert escape(said) in page


def test_text_is_escaped(summary):
    bad = copy.deepcopy(summary)
    bad["scenarios"][0]["description"] = "<script>alert(1)</script>"
    page = render_index(bad)
    assert "<script>" not in page and "&lt;script&gt;" in page


def test_names_and_notes_with_markup_or_ampersands_are_escaped(summary):
    bad = copy.deepcopy(summary)
    sc = bad["scenarios"][0]
    sc["name"] = "R&D <b>lap</b>"
    sc["checks"][0].update(note='a "quoted" <script>x()</script> & more', reproduced=False)
    bad["figures"][0]["caption"] = 'caption "with" <i>markup</i>'
    page = render_index(bad)
    assert "<script>" not in page and "<b>lap" not in page and "<i>" not in page
    assert "R&amp;D &lt;b&gt;lap&lt;/b&gt;" in page
    assert "&lt;script&gt;x()&lt;/script&gt; &amp; more" in page
    assert 'alt="caption &#34;with&#34; &lt;i&gt;markup&lt;/i&gt;"' in page
    assert "&amp;amp;" not in page  # escaped once, not twice


def test_the_template_ships_as_package_data():
    from importlib.resources import files

    assert (files("hil.study") / "templates" / "index.html").is_file()
    pyproject = (ROOT / "pyproject.toml").read_text()
    assert '"hil.study" = ["templates/*.html"]' in pyproject


@pytest.mark.parametrize("below", ["", "sub/dir"])
def test_an_out_that_is_a_file_is_one_line_and_exit_2(capsys, tmp_path, below):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    target = blocker / below if below else blocker
    code = main(["report", "--quick", "--out", str(target), "--json"])
    out, err = capsys.readouterr()
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err
    assert "folder" in lines[0] and str(blocker) in lines[0]


def _fake_run(t_end, pre_roll, stall_spans, lowest_at=None):
    t = np.arange(0.0, t_end, 1e-3)
    stalled = np.zeros(t.size, dtype=bool)
    for a, b in stall_spans:
        stalled[(t >= a) & (t < b)] = True
    floor = np.full(t.size, 0.02)
    if lowest_at is not None:
        floor[np.searchsorted(t, lowest_at)] = 0.01
    return SimpleNamespace(t_s=t, stalled=stalled, floor_height_m=floor,
                           config=SimpleNamespace(pre_roll_s=pre_roll))


def test_the_zoom_starts_before_the_first_burst_that_begins_in_the_trace():
    # porpoising from the run-up into the trace (every 0.2 s up to 4 s), then a new burst at 7 s
    spans = [(t0, t0 + 0.05) for t0 in np.arange(1.0, 4.0, 0.2)] + [(7.0, 7.05), (7.2, 7.25)]
    assert porpoising_window(_fake_run(12.0, 2.0, spans)) == pytest.approx((6.7, 8.7))
    # only the continuing porpoising: its first onset in the trace
    spans = [(t0, t0 + 0.05) for t0 in np.arange(1.0, 4.0, 0.2)]
    start, _ = porpoising_window(_fake_run(12.0, 2.1, spans))
    assert start == pytest.approx(2.2 - 0.3, abs=1e-3)
    # no stall at all: centred on the lowest floor height in the trace
    assert porpoising_window(_fake_run(12.0, 2.0, [], lowest_at=6.0)) == pytest.approx((5.0, 7.0))

import json
import subprocess
import sys

import pytest

from hil.cli import main


def _run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_design_json_has_the_documented_keys(capsys):
    code, out, _ = _run(capsys, "design", "--json")
    assert code == 0
    rep = json.loads(out)
    for key in ("eig_A", "eig_closed_loop", "eig_observer", "K_S", "K_I", "K_O", "reachable",
                "observable", "x_star", "u_star"):
        assert key in rep
    assert len(rep["eig_closed_loop"]) == 5


def test_sim_json_is_one_object_with_the_metrics(capsys, tmp_path):
    png = tmp_path / "run.png"
    code, out, _err = _run(capsys, "sim", "--scenario", "const:250", "--duration", "0.5",
                          "--hold", "0.5", "--json", "--compare", "--plot", str(png))
    assert code == 0
    rep = json.loads(out)
    for key in ("min_floor_height_m", "stalled", "time_stalled_s", "accel_amplitude_g",
                "porpoising_frequency_hz", "final_floor_height_m", "max_force_n",
                "tyre_lift_off"):
        assert key in rep
    assert rep["closed_loop"] is True and rep["other_loop"]["closed_loop"] is False
    assert png.stat().st_size > 10_000


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["sim", "--scenario", "nowhere-lap"], "nowhere-lap"),
        (["sim", "--scenario", "const:250", "--duration", "-1"], "duration"),
        (["sim", "--scenario", "const:250", "--duration", "0"], "duration"),
        (["sim", "--scenario", "const:250", "--noise-scale", "-2"], "noise_scale"),
        (["sim", "--scenario", "const:250", "--accel-scale", "2"], "accel"),
        (["sim", "--scenario", "max-accel", "--accel-scale", "0"], "accel"),
        (["design", "--alpha", "-1"], "alpha"),
        (["sim", "--scenario", "file:/nonexistent/trace.csv"], "trace.csv"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(capsys, argv, needle):
    code, out, err = _run(capsys, *argv)
    assert code == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err
    assert needle in lines[0]


@pytest.mark.parametrize(
    ("content", "needle"),
    [
        ("time_s,speed\n0,100\n1,110\n", "speed_kmh"),
        ("time_s,speed_kmh\n0,100\n1,nan\n", "line 3"),
        ("time_s,speed_kmh\n0,100\n2,110\n1,120\n", "line 4"),
        ("time_s,speed_kmh\n0,100\n1,abc\n", "line 3"),
        ("", "empty"),
    ],
)
def test_malformed_telemetry_is_reported_with_its_line(capsys, tmp_path, content, needle):
    path = tmp_path / "trace.csv"
    path.write_text(content)
    code, out, err = _run(capsys, "sim", "--scenario", f"file:{path}")
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1
    assert needle in err.lower() or needle in err


def test_argparse_errors_are_one_line_too():
    p = subprocess.run([sys.executable, "-m", "hil", "sim"], capture_output=True, text=True)
    assert p.returncode == 2
    assert len(p.stderr.strip().splitlines()) == 1 and "--scenario" in p.stderr


def test_scenarios_lists_the_telemetry_tracks(capsys):
    code, out, _ = _run(capsys, "scenarios", "--json")
    names = " ".join(s["name"] for s in json.loads(out)["scenarios"])
    assert code == 0
    for track in ("baku", "barcelona", "jeddah", "melbourne"):
        assert f"{track}-lap" in names and f"{track}-straight" in names


def test_cosim_writes_a_run_folder(capsys, tmp_path):
    code, out, _ = _run(capsys, "cosim", "--scenario", "const:200", "--duration", "0.3",
                        "--hold", "0.2", "--out", str(tmp_path), "--json")
    assert code == 0
    rep = json.loads(out)
    latest = tmp_path / "latest"
    assert latest.is_symlink()
    summary = json.loads((latest / "summary.json").read_text())
    assert summary["scenario"] == "const:200" and "in-process" in summary["mode"]
    assert (latest / "plot.png").exists()
    assert rep["cycles"] == 5000


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["ecu", "--interface", "bogus", "--channel", "x"], "bogus"),
        (["sim", "--scenario", "const:250", "--seed", "-1"], "seed"),
        (["plant", "--scenario", "const:250", "--interface", "virtual", "--channel", "p",
          "--delay", "0"], "one sample of actuation delay"),
        (["hil", "--interface", "virtual", "--channel", "p"], "shared between processes"),
    ],
)
def test_bus_and_option_errors_are_one_line(capsys, argv, needle):
    code, _, err = _run(capsys, *argv)
    assert code == 2 and len(err.strip().splitlines()) == 1 and needle in err

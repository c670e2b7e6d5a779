"""The ECU process starts without scipy (``hil/not_imported.py``'s ``NOT_IMPORTED``): it never
imports it, and both its receive paths answer as they do with scipy importable."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import can
import pytest
from ecu_paths import digest, python_can_ecu

ROOT = Path(__file__).resolve().parents[1]
TESTS = ROOT / "tests"
GOLDEN = TESTS / "files" / "golden_barcelona.log.gz"
FIRST_FRAMES = 4000  # frames of the log for the ECU: its START and the first sensor frames


def _imported(argv: list[str], tmp_path: Path) -> set[str]:
    """The modules ``python -m hil ARGV`` holds at its exit, after checking it ran."""
    out = tmp_path / "modules.json"
    code = ("import atexit, json, runpy, sys\n"
            f"def dump(): open({str(out)!r}, 'w').write(json.dumps("
            "[n for n, m in sys.modules.items() if m is not None]))\n"
            "atexit.register(dump)\n"
            f"sys.argv = ['hil', *{argv!r}]\n"
            "runpy.run_module('hil', run_name='__main__', alter_sys=True)\n")
    p = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                       timeout=300, check=False)
    assert p.returncode == 0, p.stderr[-2000:]
    return set(json.loads(out.read_text()))


def test_the_ecu_process_never_imports_scipy_nor_asammdf(tmp_path):
    mods = _imported(["ecu", "--impl", "model", "--sensors", "acc,pot", "--interface",
                      "virtual", "--channel",
                      "ecu-start", "--timeout", "0.1", "--json"], tmp_path)
    assert "numba" in mods and "can" in mods  # what it does import is seen
    assert not {m for m in mods if m.split(".")[0] in ("scipy", "asammdf")}


def test_the_laser_ecu_process_never_imports_scipy_either(tmp_path):
    """``porpoise ecu`` (the laser ECU: the shipped design, ``--sensors`` left out or given)
    reads the shipped laser firmware and designs nothing: with scipy blocked it starts (it
    exited on the missing module over vcan0 when it designed its firmware at start)."""
    for sensors in ([], ["--sensors", "acc,pot,laser"], ["--sensors=acc,pot,laser"]):
        mods = _imported(["ecu", *sensors, "--interface", "virtual", "--channel",
                          "ecu-laser-start", "--timeout", "0.1", "--json"], tmp_path)
        assert "firmware_model.laser_fixed" in mods  # the laser firmware it runs
        assert not {m for m in mods if m.split(".")[0] in ("scipy", "asammdf")}


def test_other_commands_still_import_scipy(tmp_path):
    """The entries are the node command's alone: a design needs scipy."""
    assert "scipy.linalg" in _imported(["design", "--json"], tmp_path)


def test_without_scipy_both_ecu_paths_answer_the_golden_log_as_with_it(tmp_path):
    log = tmp_path / "first.log"
    with can.LogReader(GOLDEN) as reader, can.Logger(log) as writer:
        for k, m in enumerate(reader):
            if k == FIRST_FRAMES:
                break
            writer.on_message_received(m)
    code = (f"import sys; sys.modules['scipy'] = None; sys.path.insert(0, {str(TESTS)!r}); "
            f"import ecu_paths; ecu_paths.main({str(log)!r})")
    p = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                       timeout=600, check=False)
    assert p.returncode == 0, p.stderr[-2000:]
    got = json.loads(p.stdout.strip().splitlines()[-1])
    frames = [m for m in can.LogReader(log) if m.arbitration_id in (0x020, 0x040)]
    _, ref = python_can_ecu(frames)  # here, scipy importable
    assert got["scipy_imported"] is False
    assert got["answers"] == len(ref) > 1000
    assert got["python_can"] == got["wire"] == digest(ref)


@pytest.mark.parametrize(("argv", "blocked"), [
    (["hil"], ("asammdf",)),
    (["hil", "--ecu-impl", "c", "--log", "run.log"], ("asammdf",)),
    (["hil", "--log", "run.mf4"], ()),
    (["hil", "--log=RUN.MF4"], ()),  # python-can's reader takes the suffix in any case
    (["plant", "--scenario", "const:250"], ("asammdf",)),
    (["design"], ()),
    ([], ()),
])
def test_the_hil_runner_goes_without_asammdf_unless_its_log_is_an_mf4(argv, blocked):
    """``import can`` imports asammdf and pandas (30 s in the VM, 5 s without): the runner
    needs it only to write an ``.mf4`` log."""
    from hil.not_imported import not_imported

    assert not_imported(argv) == blocked


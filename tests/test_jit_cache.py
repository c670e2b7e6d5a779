"""The numba cache folder's key: every source compiled code can depend on, nothing else."""

from pathlib import Path

from plant_sim import jit

ROOT = Path(__file__).resolve().parents[1]


def test_the_key_covers_the_compiled_modules_and_their_imports():
    names = {str(p.relative_to(ROOT)) for p in jit.compiled_sources(ROOT)}
    # compiled code, and what it inlines or freezes (the firmware step's coefficients)
    assert {"firmware_model/controller.py", "firmware_model/fixed.py", "hil/cosim_kernel.py",
            "hil/plant_step.py", "plant_sim/dynamics.py", "firmware_model/calibration.py",
            "plant_sim/jit.py"} <= names
    # the command line, the fault suite and the reports can change without a recompile
    assert not names & {"hil/cli.py", "hil/commands.py", "hil/fault_suite.py", "hil/ecu.py"}


def test_an_edit_to_a_compiled_module_changes_the_folder(tmp_path, monkeypatch):
    for pkg in jit._PACKAGES:
        (tmp_path / pkg).mkdir()
    (tmp_path / "plant_sim" / "jit.py").write_text("x = 1\n")
    step = tmp_path / "hil" / "step.py"
    step.write_text("from plant_sim.jit import jit\n\n@jit\ndef f(x):\n    return x\n")
    (tmp_path / "hil" / "cli.py").write_text("import hil.step\n")
    monkeypatch.setattr(jit, "__file__", str(tmp_path / "plant_sim" / "jit.py"))
    before = jit._source_digest()
    (tmp_path / "hil" / "cli.py").write_text("import hil.step  # edited\n")
    assert jit._source_digest() == before
    step.write_text(step.read_text() + "\n# edited\n")
    assert jit._source_digest() != before

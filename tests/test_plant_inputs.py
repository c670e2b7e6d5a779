"""The plant inputs ``porpoise hil`` computes on the host for the VM's plant
(``hil/config/plant_inputs.py``): the same run with them as without, a plant that then never
imports scipy, the key that ties them to one run, and the refusals."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hil.cli import build_parser, main
from hil.config.plant_inputs import (
    PlantInputsError,
    inputs_key,
    inputs_path,
    read_plant_start,
    write_plant_start,
)
from hil.config.run_config import hil_config
from hil.config.sensor_choice import settle_sensors
from hil.loop.simulation import plant_start
from hil.run.hil_run import _forwarded, host_plant_inputs
from hil.run.node_start import plant_args

ROOT = Path(__file__).resolve().parents[1]
SHORT = ["--scenario", "ramp:150:180:0.03", "--hold", "0.02", "--duration", "0.03"]
"""A short run of ``make hil``'s kind of scenario (a ramp: a telemetry lap's scenario resamples
its lap, with scipy, when the configuration is built)."""


def _parse(argv: list[str]):
    """``argv`` parsed as :func:`hil.cli.main` parses it (``--sensors`` settled)."""
    args = build_parser().parse_args(argv)
    settle_sensors(args)
    return args


def _config(argv: list[str]):
    return hil_config(_parse(argv))


def _plant_config_in_vm(host_argv: list[str], tmp_path: Path):
    """The plant's configuration as the VM builds it from the host's ``porpoise hil``: the
    options forwarded into the guest, then the guest runner's plant command line."""
    guest = _parse(_forwarded(_parse(["hil", *host_argv])))
    return _config(["plant", *plant_args(guest, tmp_path)])


@pytest.mark.parametrize("extra", [
    [], ["--scenario", "barcelona-lap"], ["--scenario", "max-accel:x0.9"],
    ["--wind", "5"], ["--kerb", "flat25@4.5"], ["--sensors", "acc,pot"],
    ["--schedule", "--sensors", "acc,pot"], ["--seed", "7", "--noise-scale", "2"],
    ["--hold", "1", "--duration", "2", "--altitude", "1200"],
])
def test_the_host_and_the_vms_plant_agree_on_the_runs_key(extra, tmp_path):
    host = _config(["hil", *extra])
    assert inputs_key(_plant_config_in_vm(extra, tmp_path)) == inputs_key(host)


def test_another_run_has_another_key():
    keys = {inputs_key(_config(["hil", *extra])) for extra in (
        [], ["--wind", "5"], ["--seed", "1"], ["--scenario", "barcelona-lap"],
        ["--hold", "2.9"])}
    assert len(keys) == 5


def test_the_file_holds_the_inputs_exactly(tmp_path):
    config = _config(["hil", "--scenario", "barcelona-lap", "--hold", "0.5"])
    start = plant_start(config)
    got = read_plant_start(write_plant_start(inputs_path(tmp_path, config), start, config),
                           config)
    for name in ("v_half", "r_half", "x0"):
        assert np.array_equal(getattr(got, name), getattr(start, name)), name
    assert got.v_used_mps == start.v_used_mps


def test_the_host_writes_them_into_the_output_folder(tmp_path):
    args = _parse(["hil", *SHORT, "--out", str(tmp_path)])
    path = host_plant_inputs(args)
    assert path.parent == tmp_path.resolve() and path.is_file()
    assert read_plant_start(path, hil_config(args)).v_half.size == 2 * hil_config(args).n_steps + 1


def test_inputs_of_another_run_are_refused(tmp_path):
    mine, other = _config(["hil", *SHORT]), _config(["hil", *SHORT, "--wind", "3"])
    path = write_plant_start(tmp_path / "in.npz", plant_start(other), other)
    with pytest.raises(PlantInputsError, match="another run"):
        read_plant_start(path, mine)


@pytest.mark.parametrize("content", [None, b"", b"not a zip", b"PK\x03\x04 cut"])
def test_a_missing_or_broken_file_is_one_line_and_exit_2(content, tmp_path, capsys):
    path = tmp_path / "in.npz"
    if content is not None:
        path.write_bytes(content)
    rc = main(["plant", *SHORT, "--interface", "virtual", "--channel", "inputs-refused",
               "--plant-inputs", str(path), "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1
    assert "expected the plant inputs" in err and str(path) in err


def test_a_file_without_one_of_the_arrays_is_refused(tmp_path):
    config = _config(["hil", *SHORT])
    path = tmp_path / "in.npz"
    np.savez(path, key=np.array(inputs_key(config)), v_half=np.zeros(2))
    with pytest.raises(PlantInputsError, match="r_half"):
        read_plant_start(path, config)


PLANT_WITHOUT_SCIPY = """
import json, sys
sys.modules["scipy"] = None  # as if not installed: any import of it fails
from hil.cli import build_parser
from hil.config.plant_inputs import read_plant_start
from hil.config.run_config import hil_config
from hil.config.sensor_choice import settle_sensors
from hil.nodes.session import run_pair
from hil.loop.laser_firmware import laser_firmware
args = build_parser().parse_args(["plant", *json.loads(sys.argv[1])])
config = hil_config(args)
firmware = laser_firmware(config)
report, _ = run_pair(config, calibration=firmware.calibration, laser=firmware,
                     start=read_plant_start(__import__("pathlib").Path(sys.argv[2]), config))
print(json.dumps({"commands": report.commands.tolist(),
                  "floor": report.result.floor_height_m.tolist(),
                  "scipy": sorted(m for m in sys.modules if m.startswith("scipy")
                                  and sys.modules[m] is not None)}))
"""


def test_a_plant_given_its_inputs_imports_no_scipy_and_runs_as_without_them(tmp_path):
    """The laser run of ``make hil``, short: the plant and the ECU in one process with scipy
    blocked, on the host's inputs, answer command for command as the run that computes its
    inputs itself."""
    from hil.loop.laser_firmware import laser_firmware
    from hil.nodes.session import run_pair

    config = _config(["plant", *SHORT])
    path = write_plant_start(tmp_path / "in.npz", plant_start(config), config)
    p = subprocess.run([sys.executable, "-c", PLANT_WITHOUT_SCIPY, json.dumps(SHORT),
                        str(path)], cwd=ROOT, capture_output=True, text=True, timeout=600,
                       check=False)
    assert p.returncode == 0, p.stderr[-2000:]
    got = json.loads(p.stdout.strip().splitlines()[-1])
    firmware = laser_firmware(config)
    report, _ = run_pair(config, calibration=firmware.calibration, laser=firmware)
    assert got["scipy"] == []
    assert got["commands"] == report.commands.tolist()
    assert got["floor"] == report.result.floor_height_m.tolist()  # the plant's own traces
    assert len(set(got["floor"])) > 100  # ... which move
    assert len(got["commands"]) == config.n_steps > 400


PLANT_PROCESS = """
import atexit, json, runpy, sys
out = sys.argv[1]
def dump():
    open(out, "w").write(json.dumps(
        [n for n, m in sys.modules.items() if m is not None]))
atexit.register(dump)
argv = json.loads(sys.argv[2])
sys.argv = ["hil", *argv]
runpy.run_module("hil", run_name="__main__", alter_sys=True)
"""


def _plant_and_ecu(tmp_path: Path, name: str, run: list[str],
                   extra: list[str]) -> tuple[dict, set[str]]:
    """``python -m hil plant`` (its modules dumped at exit) and ``python -m hil ecu`` as two
    processes on a socket pair, the plant's argv as ``porpoise hil`` forks it (``--loop-only``);
    the plant's loop summary and the modules it held."""
    import socket

    from hil.run.finish import read_summary

    out, mods = tmp_path / name, tmp_path / f"{name}-modules.json"
    a, b = socket.socketpair(socket.AF_UNIX, socket.SOCK_DGRAM)
    with a, b:
        ecu = subprocess.Popen([sys.executable, "-m", "hil", "ecu", "--interface", "fd",
                                "--channel", str(b.fileno()), "--timeout", "120", "--json",
                                "--sensors", "acc,pot"], pass_fds=[b.fileno()], cwd=ROOT,
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        plant_argv = ["plant", "--interface", "fd", "--channel", str(a.fileno()),
                      "--sensors", "acc,pot", *run, "--out", str(out), "--loop-only",
                      "--json", "--timeout", "120", *extra]
        p = subprocess.run([sys.executable, "-c", PLANT_PROCESS, str(mods),
                            json.dumps(plant_argv)], pass_fds=[a.fileno()], cwd=ROOT,
                           capture_output=True, text=True, timeout=600, check=False)
        ecu.wait(timeout=120)
    assert p.returncode == 0, p.stderr[-2000:]
    assert ecu.returncode == 0, ecu.stderr.read()[-2000:] if ecu.stderr else ""
    return read_summary(out), set(json.loads(mods.read_text()))


HEAVY_SCIPY = ("scipy.linalg", "scipy.optimize", "scipy.interpolate", "scipy.sparse")
"""What costs seconds in the VM (``import numba`` imports scipy's package itself, for a
version check: cheap, and not blocked)."""


@pytest.mark.parametrize(("run", "needs"), [
    (SHORT, ()),  # make hil's kind of scenario: nothing of scipy's
    (["--scenario", "barcelona-straight", "--hold", "0.02", "--duration", "0.03"],
     ("scipy.interpolate",)),  # a lap's curve is resampled when its configuration is built
])
def test_the_plant_process_as_the_vm_runs_it(tmp_path, run, needs):
    """``porpoise plant --plant-inputs`` as the guest's runner forks it, against ``porpoise
    ecu``, two processes: the same loop as the plant that computes its own inputs; numba's
    cache load imports no scipy.linalg (blocked around the node's build), and only a
    scenario that needs scipy imports it."""
    config = _config(["plant", "--sensors", "acc,pot", *run])
    path = write_plant_start(inputs_path(tmp_path, config), plant_start(config), config)
    given, mods = _plant_and_ecu(tmp_path, "given", run, ["--plant-inputs", str(path)])
    own, own_mods = _plant_and_ecu(tmp_path, "own", run, [])
    if needs:
        assert set(needs) <= mods
    else:  # neither the equilibrium's scipy.optimize nor numba's scipy.linalg
        assert not [m for m in HEAVY_SCIPY if m in mods]
        assert "scipy.optimize" in own_mods  # the plant that solves its equilibrium
    assert given["cycles"] == own["cycles"] == config.n_steps
    assert given["metrics"] == own["metrics"] and given["plant_actuator"] == own["plant_actuator"]
    assert np.array_equal(np.load(tmp_path / "given" / "traces.npz")["commands"],
                          np.load(tmp_path / "own" / "traces.npz")["commands"])

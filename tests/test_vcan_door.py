"""The one door to vcan0 (hil/vcan/door.py): the decision, and every command that takes it.

No VM boots here: the VM runner is replaced by a recorder, and the host is a temporary
folder (its ``sys/`` and ``lib/modules``) with a PATH of stubs or of nothing. The real VM
route is taken by the session fixture of the ``vcan`` tests (tests/conftest.py).
"""

from __future__ import annotations

import json
import os
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from hil.vcan import door as vcan
from hil.vcan import vm_run
from hil.vcan.door import Door, HostProbe, NoKernelCanError, Route, VmPolicy, choose

TOOLS_FOUND = {"modprobe": "/sbin/modprobe", "ip": "/sbin/ip"}


@pytest.fixture(autouse=True)
def vm_tools_ready(monkeypatch):
    """The VM route's tools count as ready: no test here installs anything (the decision of
    what the VM lacks is tests/test_vcan_vm_needs.py's)."""
    asked: list[str] = []
    monkeypatch.setattr(vcan, "ensure_vm_tools", lambda **kw: asked.append("ensure"))
    return asked

NO_TOOLS: dict[str, str | None] = {"modprobe": None, "ip": None}


def probe(*, exists=False, up=False, kernel=True, root=True, tools=None) -> HostProbe:
    return HostProbe(channel="vcan0", is_root=root, exists=exists, is_up=up,
                     kernel_has_vcan=kernel, tools=TOOLS_FOUND if tools is None else tools)


@pytest.mark.parametrize(("p", "route"), [
    (probe(exists=True, up=True), Route.HOST_UP),
    (probe(exists=True, up=False, root=False, tools=NO_TOOLS), Route.HOST_UP),
    (probe(), Route.HOST_CREATE),
    (probe(kernel=False), Route.VM),
    (probe(root=False), Route.VM),
    (probe(tools=NO_TOOLS), Route.VM),
    (probe(tools={"modprobe": None, "ip": "/sbin/ip"}), Route.VM),
    (probe(tools={"modprobe": "/sbin/modprobe", "ip": None}), Route.VM),
])
def test_the_route_follows_what_the_host_offers(p, route):
    assert choose(p, policy=VmPolicy.AUTO).route is route


def test_vm_always_takes_the_vm_even_where_vcan0_is_up():
    assert choose(probe(exists=True, up=True), policy=VmPolicy.ALWAYS).route is Route.VM


@pytest.mark.parametrize(("p", "needle"), [
    (probe(kernel=False), "has no vcan module"),
    (probe(root=False), "sudo modprobe vcan && sudo ip link add dev vcan0 type vcan"),
    (probe(tools=NO_TOOLS), "modprobe, ip is not installed"),
])
def test_vm_never_names_why_and_what_to_run(p, needle):
    with pytest.raises(NoKernelCanError, match="no vcan0") as err:
        choose(p, policy=VmPolicy.NEVER)
    assert needle in str(err.value)


def _host(tmp_path: Path, *, kernel_module: bool, vcan0: bool = False) -> Path:
    """A fake file system root: the kernel's module tree, and vcan0 if asked."""
    root = tmp_path / "host"
    can = root / "lib" / "modules" / os.uname().release / "kernel" / "drivers" / "net" / "can"
    can.mkdir(parents=True)
    if kernel_module:
        (can / "vcan.ko.xz").write_bytes(b"")
    (root / "sys" / "class" / "net").mkdir(parents=True)
    if vcan0:
        (root / "sys" / "class" / "net" / "vcan0").mkdir()
        (root / "sys" / "class" / "net" / "vcan0" / "flags").write_text("0x1\n")
    return root


def _stub(folder: Path, name: str, *, exit_code: int, message: str) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / name
    path.write_text(f"#!/bin/sh\necho '{message}' >&2\nexit {exit_code}\n")
    path.chmod(path.stat().st_mode | stat.S_IXUSR)
    return path


def test_probe_reads_sysfs_and_the_module_tree(tmp_path, monkeypatch):
    monkeypatch.setattr(vcan, "SBIN_DIRS", ())
    up = HostProbe.read("vcan0", sys_root=_host(tmp_path / "a", kernel_module=False, vcan0=True),
                        path=str(tmp_path / "empty"))
    assert (up.exists, up.is_up, up.kernel_has_vcan) == (True, True, False)
    assert up.missing_tools() == ["modprobe", "ip"]
    bare = HostProbe.read("vcan0", sys_root=_host(tmp_path / "b", kernel_module=True),
                          path=str(tmp_path / "empty"))
    assert (bare.exists, bare.kernel_has_vcan) == (False, True)


def test_tools_in_sbin_are_found_on_a_users_path(tmp_path, monkeypatch):
    """Debian's PATH for a user lacks /usr/sbin and /sbin, where modprobe and ip live."""
    sbin = tmp_path / "sbin"
    ip = _stub(sbin, "ip", exit_code=0, message="")
    user_path = tmp_path / "bin"
    user_path.mkdir()
    monkeypatch.setattr(vcan, "SBIN_DIRS", (str(sbin),))
    assert vcan.find_tool("ip", path=str(user_path)) == str(ip)
    assert vcan.find_tool("modprobe", path=str(user_path)) is None


def test_a_creation_that_fails_falls_through_to_the_vm(tmp_path, monkeypatch, vm_tools_ready):
    stubs = tmp_path / "stubs"
    _stub(stubs, "modprobe", exit_code=1, message="modprobe: FATAL: Module vcan not found")
    _stub(stubs, "ip", exit_code=2, message='Error: Unknown device type.')
    monkeypatch.setattr(vcan, "SBIN_DIRS", ())
    p = HostProbe.read("vcan0", sys_root=_host(tmp_path, kernel_module=True), path=str(stubs))
    p = HostProbe(**{**vars(p), "is_root": True})
    said: list[str] = []
    door = vcan.open_door("vcan0", policy=VmPolicy.AUTO, progress=said.append, probe=p)
    assert door.route is Route.VM and "Module vcan not found" in door.reason
    assert said and "throwaway VM" in said[-1]
    assert vm_tools_ready == ["ensure"]  # the VM route is made ready by the door itself
    with pytest.raises(NoKernelCanError, match="Module vcan not found"):
        vcan.open_door("vcan0", policy=VmPolicy.NEVER, progress=said.append, probe=p)


# ----------------------------------------------------------------- every command, no tools
class VmRecorder:
    """Stands in for the VM: records each command it was asked to run."""

    def __init__(self) -> None:
        self.commands: list[list[str]] = []

    def __call__(self, command, *, rwdirs, env, timeout_s, cwd=None, capture=False):
        self.commands.append(list(command))
        return subprocess.CompletedProcess(list(command), 0, stdout="", stderr="")


@pytest.fixture
def bare_host(tmp_path, monkeypatch):
    """A host with no vcan0, no vcan module, and a PATH with none of the tools."""
    empty = tmp_path / "bin"
    empty.mkdir()
    monkeypatch.setenv("PATH", str(empty))
    monkeypatch.setattr(vcan, "SBIN_DIRS", ())
    monkeypatch.setattr(vcan, "SYS_ROOT", _host(tmp_path, kernel_module=False))
    recorder = VmRecorder()
    monkeypatch.setattr(vm_run, "run_in_vm", recorder)
    return recorder


def _porpoise(argv: list[str]) -> int:
    from hil.cli import main

    return main(argv)


class FakeGuest(VmRecorder):
    """The VM of ``porpoise hil --finish caller``: leaves the run folder its loop leaves
    (the real nodes' loop, on python-can's virtual bus, for the forwarded options)."""

    def __call__(self, command, **kw):
        from firmware_model.calibration import shipped_calibration
        from hil.cli import build_parser
        from hil.config.laser_config import laser_firmware_from
        from hil.config.run_config import hil_config
        from hil.config.run_dir import new_run_dir, point_latest
        from hil.nodes.session import run_pair
        from hil.run.finish import save_loop

        done = super().__call__(command, **kw)
        args = build_parser().parse_args(command[3:])
        assert args.finish == "caller" and args.vm == "never"
        config = hil_config(args)  # the forwarded firmware: the laser design's by default
        report, _ = run_pair(config, calibration=shipped_calibration(),
                             laser=laser_firmware_from(args, config))
        run_dir = new_run_dir(Path(args.out), args.scenario)
        save_loop(run_dir, report=report, summary={
            "mode": "lockstep", "phases_s": {"start": 0.0, "loop": report.wall_s,
                                             "after": 0.0, "boot": 0.0},
            # the run's log as the guest names it; no capture kept (nothing to write here)
            "log": str(run_dir / "can.log"), "channel": "vcan0", "log_frames": 0})
        point_latest(Path(args.out), run_dir)
        return done


def test_porpoise_hil_takes_the_vm_and_finishes_on_the_host(bare_host, tmp_path, monkeypatch,
                                                             capsys):
    guest = FakeGuest()
    monkeypatch.setattr(vm_run, "run_in_vm", guest)
    out = tmp_path / "o"
    assert _porpoise(["hil", "--scenario", "barcelona-straight", "--hold", "1.1",
                      "--duration", "0.02", "--out", str(out), "--json"]) == 0
    [cmd] = guest.commands
    assert cmd[:4] == [sys.executable, "-m", "hil", "hil"] and "--json" not in cmd
    assert cmd[cmd.index("--scenario") + 1] == "barcelona-straight"
    assert cmd[cmd.index("--sensors") + 1] == "acc,pot,laser"  # the shipped design, settled
    summary = json.loads(capsys.readouterr().out)  # one JSON object: the host's
    assert summary["bit_identical_to_cosim"] is True
    phases = summary["phases_s"]
    assert set(phases) == {"boot", "start", "loop", "after", "total"}
    assert phases["boot"] >= 0 and phases["after"] > 0  # the host's finishing
    assert phases["total"] == pytest.approx(sum(v for k, v in phases.items() if k != "total"),
                                            abs=0.5)
    assert (out / "latest" / "plot.png").exists()


def test_porpoise_faults_on_vcan0_takes_the_vm(bare_host, tmp_path):
    out = tmp_path / "faults"
    assert _porpoise(["faults", "--channel", "vcan0", "--only", "drop",
                      "--out", str(out)]) == 0
    [cmd] = bare_host.commands
    assert cmd[3:8] == ["faults", "--interface", "socketcan", "--channel", "vcan0"]
    assert cmd[cmd.index("--only") + 1] == "drop" and cmd[-2:] == ["--out", str(out)]


def test_porpoise_play_on_socketcan_takes_the_vm(bare_host):
    log = Path(__file__).parent / "files" / "golden_barcelona.log.gz"
    assert _porpoise(["play", str(log), "--interface", "socketcan"]) == 0
    [cmd] = bare_host.commands
    assert cmd[3] == "play" and cmd[4] == str(log.resolve())
    assert cmd[cmd.index("--vm") + 1] == "never"


def test_the_benchs_vcan_segments_take_the_vm(bare_host):
    from hil.bench.bus.vcan import bench_hil_vs_pingpong

    res = bench_hil_vs_pingpong(progress=lambda _: None)
    [cmd] = bare_host.commands
    assert cmd[1:4] == ["-m", "hil.bench.bus.vcan", "--guest"]
    assert res["ratio"] is None and "not measured" in res["reason"]  # the recorder ran nothing


def test_the_vm_command_runs_the_shipped_script_without_deciding_again(tmp_path):
    from hil.vcan.vm_probe import VmProbe

    vm = VmProbe(is_root=False, machine="x86_64", present=frozenset(), cache=tmp_path / "c",
                 kernel=tmp_path / "c" / "vmlinuz-6", has_apt=True)
    cmd = vm_run.vm_command(Path("/pkg/vcan-vm.sh"), ["true"], vm=vm, rwdirs=[tmp_path],
                            env={"A": "1"}, timeout_s=60, cwd=tmp_path)
    assert cmd[:2] == ["bash", "/pkg/vcan-vm.sh"]
    assert cmd[cmd.index("--kernel") + 1] == str(vm.kernel)  # the door found it, not the script
    assert cmd[cmd.index("--cache") + 1] == str(vm.cache)
    assert cmd[-2:] == ["--", "true"] and f"--rwdir={tmp_path}" not in cmd


def test_the_vm_script_ships_in_the_package():
    from importlib.resources import files

    script = files("hil.vcan") / vcan.VM_SCRIPT_NAME
    assert script.is_file() and script.read_text().startswith("#!/usr/bin/env bash")
    r = subprocess.run(["bash", "-n", str(script)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_a_door_says_where_it_runs():
    assert Door(Route.HOST_CREATE, "x", "vcan0").on_host
    assert not Door(Route.VM, "x", "vcan0").on_host

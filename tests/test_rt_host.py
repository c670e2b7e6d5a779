"""The real-time host options (hil/config/rt_host.py): applied where permitted, refused with one
line and exit 2 where not, before anything starts; ``porpoise hil`` forwards them.

The refusals are the kernel's own: the node runs in a child without ``CAP_SYS_NICE`` and
``CAP_IPC_LOCK`` (util-linux's ``setpriv`` drops them from the bounding set, so an ``execve``
as root no longer gets them) and with ``RLIMIT_RTPRIO`` 0 and ``RLIMIT_MEMLOCK`` 64 KiB, the
limits an unprivileged user has by default; a CPU outside the affinity set is one past the
largest this process may use.
"""

from __future__ import annotations

import json
import os
import resource
import shutil
import subprocess
import sys

import pytest

from hil.cli import build_parser
from hil.config.rt_host import HostOptions

SETPRIV = shutil.which("setpriv")
DROP = ["--bounding-set", "-sys_nice,-ipc_lock", "--inh-caps", "-sys_nice,-ipc_lock"]
MEMLOCK_LIMIT = 64 << 10  # bytes: far below a Python process with numpy


def _unprivileged_limits() -> None:
    resource.setrlimit(resource.RLIMIT_RTPRIO, (0, 0))
    resource.setrlimit(resource.RLIMIT_MEMLOCK, (MEMLOCK_LIMIT, MEMLOCK_LIMIT))


def _porpoise(argv: list[str], *, unprivileged: bool = False) -> subprocess.CompletedProcess[str]:
    cmd = [sys.executable, "-m", "hil", *argv]
    if unprivileged:
        cmd = [str(SETPRIV), *DROP, *cmd]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300, check=False,
                          preexec_fn=_unprivileged_limits if unprivileged else None)


def _refused(r: subprocess.CompletedProcess[str], *words: str) -> None:
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert r.stdout == ""  # nothing ran: no report
    for w in words:
        assert w in lines[0]


needs_setpriv = pytest.mark.skipif(SETPRIV is None, reason="util-linux's setpriv is not here")

OUTSIDE_CPU = max(os.sched_getaffinity(0)) + 1


@needs_setpriv
@pytest.mark.parametrize("node", [["ecu"], ["plant", "--scenario", "const:250"]])
def test_sched_fifo_without_the_right_is_refused_by_the_kernel(node):
    _refused(_porpoise([*node, "--sched-fifo", "10"], unprivileged=True),
             "--sched-fifo 10", "CAP_SYS_NICE", "EPERM")


@needs_setpriv
@pytest.mark.parametrize("node", [["ecu"], ["plant", "--scenario", "const:250"]])
def test_mlockall_beyond_the_memlock_limit_is_refused_by_the_kernel(node):
    _refused(_porpoise([*node, "--mlockall"], unprivileged=True), "--mlockall", "ENOMEM")


@pytest.mark.parametrize("node", [["ecu"], ["plant", "--scenario", "const:250"]])
def test_a_cpu_outside_the_affinity_set_is_refused(node):
    _refused(_porpoise([*node, "--cpu", str(OUTSIDE_CPU)]), "--cpu",
             f"got {OUTSIDE_CPU}", str(sorted(os.sched_getaffinity(0))))


@pytest.mark.parametrize("prio", [0, 100, -1])
def test_a_priority_outside_the_kernels_range_is_refused(prio):
    lo, hi = (os.sched_get_priority_min(os.SCHED_FIFO), os.sched_get_priority_max(os.SCHED_FIFO))
    _refused(_porpoise(["ecu", "--sched-fifo", str(prio)]), f"{lo}..{hi}", f"got {prio}")


def test_a_negative_cpu_is_a_usage_error():
    _refused(_porpoise(["ecu", "--cpu", "-1"]), "expected a CPU number of 0 or more")


def test_the_c_ecu_refuses_a_memory_lock_it_could_not_keep():
    _refused(_porpoise(["ecu", "--impl", "c", "--mlockall"]), "--mlockall", "execve")


_PROBE = """
import json, os
from hil.config.rt_host import HostOptions, apply_host_options
applied = apply_host_options(HostOptions(sched_fifo=1, cpu={cpu}, mlockall=True))
locked = [l for l in open("/proc/self/status") if l.startswith("VmLck")][0].split()[1]
print(json.dumps({{"applied": applied, "policy": os.sched_getscheduler(0),
                  "prio": os.sched_getparam(0).sched_priority,
                  "cpus": sorted(os.sched_getaffinity(0)), "locked_kb": int(locked)}}))
"""


def _may_real_time() -> bool:
    r = subprocess.run([sys.executable, "-c", "import os; os.sched_setscheduler(0, "
                        "os.SCHED_FIFO, os.sched_param(1))"], capture_output=True, check=False)
    return r.returncode == 0


@pytest.mark.skipif(not _may_real_time(), reason="this process may not use SCHED_FIFO")
def test_where_permitted_the_options_are_in_force():
    cpu = min(os.sched_getaffinity(0))
    r = subprocess.run([sys.executable, "-c", _PROBE.format(cpu=cpu)], capture_output=True,
                       text=True, timeout=120, check=True)
    got = json.loads(r.stdout)
    assert got["applied"] == {"sched_fifo": 1, "cpu": cpu, "mlockall": True}
    assert got["policy"] == os.SCHED_FIFO and got["prio"] == 1
    assert got["cpus"] == [cpu]
    assert got["locked_kb"] > 0


def test_porpoise_hil_forwards_them_each_node_its_own_cpu(tmp_path):
    from hil.run.hil_run import _forwarded
    from hil.run.node_start import node_argv as _node_cmd

    args = build_parser().parse_args(["hil", "--sched-fifo", "40", "--plant-cpu", "0",
                                      "--ecu-cpu", "1", "--mlockall"])
    plant, ecu = _node_cmd(args, "plant", []), _node_cmd(args, "ecu", [])
    assert HostOptions(sched_fifo=40, cpu=0, mlockall=True).argv() == plant[-5:]
    assert HostOptions(sched_fifo=40, cpu=1, mlockall=True).argv() == ecu[-5:]
    inner = build_parser().parse_args(_forwarded(args))  # the run inside the VM
    assert (inner.sched_fifo, inner.plant_cpu, inner.ecu_cpu, inner.mlockall) == (40, 0, 1, True)
    none = build_parser().parse_args(["hil"])
    assert not {"--sched-fifo", "--cpu", "--mlockall"} & set(_node_cmd(none, "ecu", []))
    assert not {"--sched-fifo", "--plant-cpu", "--mlockall"} & set(_forwarded(none))


def test_porpoise_hil_forwards_the_pace_to_the_plant_and_the_busy_poll_to_the_ecu(tmp_path):
    from hil.run.hil_run import _forwarded
    from hil.run.node_start import node_commands

    parser = build_parser()
    traces = {"ecu": tmp_path / "e", "plant": tmp_path / "p"}
    for given, pace, busy in ((["hil"], "sleep", False),
                              (["hil", "--pace", "spin", "--ecu-busy-poll"], "spin", True)):
        args = parser.parse_args(given)
        inner = parser.parse_args(_forwarded(args))  # the run inside the VM
        assert (inner.pace, inner.ecu_busy_poll) == (pace, busy)
        cmds = node_commands(inner, tmp_path, traces)
        plant, ecu = parser.parse_args(cmds.plant), parser.parse_args(cmds.ecu)
        assert plant.pace == pace
        assert ecu.busy_poll is busy
    with pytest.raises(SystemExit):
        parser.parse_args(["hil", "--pace", "nap"])

"""The runner's forked processes (hil/run/node_fork.py): a child runs a command line as its
program would, with its output, its exit code and its errors, and is stopped like one."""

from __future__ import annotations

import functools
import os
import signal
import subprocess
import sys
import threading
import time
import traceback

import pytest

from hil.run.node_fork import (
    EXIT_CRASHED,
    PRELOADS,
    ForkError,
    Output,
    can_fork,
    fork_main,
    preload,
)

pytestmark = pytest.mark.skipif(not hasattr(__import__("os"), "fork"), reason="no fork here")


def single_threaded(test):
    """Run ``test`` in a child forked from this test process: the child has one thread
    whatever an earlier test of the same process left running (distributed's offload thread
    outlives an in-process Dask cluster), as the runner has when it forks its nodes. The
    child's failure, with its traceback, fails the test."""
    @functools.wraps(test)
    def run(*args, **kwargs):
        r, w = os.pipe()
        pid = os.fork()
        if pid == 0:  # the child: run the test, say how it went, never return to pytest
            os.close(r)
            code, text = 0, b""
            try:
                test(*args, **kwargs)
            except BaseException:
                code, text = 1, traceback.format_exc().encode()
            os.write(w, text)
            os._exit(code)
        os.close(w)
        with os.fdopen(r, "rb") as pipe:
            text = pipe.read().decode()
        _, status = os.waitpid(pid, 0)
        assert os.waitstatus_to_exitcode(status) == 0, text
    return run


def _prints(argv):
    print("out:" + ",".join(argv))
    return int(argv[0])


def _exits(argv):
    sys.exit(int(argv[0]))


def _raises(argv):
    raise RuntimeError("boom")


def _sleeps(argv):
    time.sleep(60)
    return 0


@pytest.mark.parametrize("code", [0, 1, 2, 3, 124, 255])
@single_threaded
def test_a_child_returns_its_exit_code_and_its_piped_output(code):
    child = fork_main(_prints, [str(code), "b"], output=Output.PIPE)
    assert child.stdout is not None
    assert child.stdout.read() == f"out:{code},b\n"
    assert child.wait(timeout=10) == code == child.returncode


@pytest.mark.parametrize("code", [0, 2, 7])
@single_threaded
def test_sys_exit_in_a_child_is_its_exit_code(code):
    assert fork_main(_exits, [str(code)], output=Output.DEVNULL).wait(timeout=10) == code


@single_threaded
def test_an_exception_in_a_child_exits_1_with_its_traceback(capfd):
    assert fork_main(_raises, [], output=Output.DEVNULL).wait(timeout=10) == EXIT_CRASHED
    assert "RuntimeError: boom" in capfd.readouterr().err


@single_threaded
def test_a_child_is_terminated_and_killed_as_a_program_is():
    child = fork_main(_sleeps, [], output=Output.DEVNULL)
    assert child.poll() is None
    with pytest.raises(subprocess.TimeoutExpired):
        child.wait(timeout=0.1)
    child.terminate()
    assert child.wait(timeout=10) == -signal.SIGTERM
    other = fork_main(_sleeps, [], output=Output.DEVNULL)
    other.kill()
    assert other.wait(timeout=10) == -signal.SIGKILL
    other.kill()  # exited already: nothing to signal, no error


@single_threaded
def test_a_bad_command_line_gives_the_programs_own_error_and_exit_2(capfd):
    from hil.cli import main

    bad = ["ecu", "--interface", "socketcan", "--channel", "vcan0", "--impl", "c",
           "--calibration", "missing-file.json"]
    forked = fork_main(main, bad, output=Output.PIPE).wait(timeout=60)
    forked_err = capfd.readouterr().err
    program = subprocess.run([sys.executable, "-m", "hil", *bad], capture_output=True,
                             text=True, check=False)
    assert forked == program.returncode == 2
    assert forked_err.strip().splitlines()[-1] == program.stderr.strip().splitlines()[-1]


@single_threaded
def test_no_fork_while_another_thread_runs():
    stop = threading.Event()
    t = threading.Thread(target=stop.wait)
    t.start()
    try:
        assert not can_fork()
        with pytest.raises(ForkError, match="single-threaded"):
            fork_main(_prints, ["0"])
    finally:
        stop.set()
        t.join()


def test_every_preload_imports():
    for process in PRELOADS:
        preload(process)
    assert {"hil.run.ecu_process", "hil.run.plant_process", "hil.loop.simulation"} <= set(
        sys.modules)


def test_the_forked_ecu_goes_without_scipy_as_its_program_does():
    """The runner imports the ECU's modules without scipy, and the forked ECU cannot import
    it (numba's cache load would, for nothing: hil/not_imported.py)."""
    code = (
        "import sys\n"
        "from hil.not_imported import blocked\n"
        "from hil.run.node_fork import Output, fork_main, preload\n"
        "with blocked(['ecu']):\n"
        "    preload('ecu')\n"
        "assert 'scipy' not in sys.modules, 'the ECU preload imported scipy'\n"
        "def main(argv):\n"
        "    try:\n"
        "        import scipy  # noqa: F401\n"
        "    except ImportError:\n"
        "        return 0\n"
        "    return 3\n"
        "rc = fork_main(main, ['ecu'], output=Output.DEVNULL).wait(timeout=60)\n"
        "preload('plant')  # the plant's modules import no scipy either (its inputs come\n"
        "assert 'scipy' not in sys.modules  # from the host: hil/config/plant_inputs.py)\n"
        "import scipy  # the ECU's block is lifted: the runner may import it\n"
        "sys.exit(rc)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       check=False, timeout=120)
    assert r.returncode == 0, r.stderr


@pytest.mark.parametrize("forks", [True, False])
def test_the_logger_is_waited_for_before_the_plant_the_first_node_to_send(monkeypatch, forks):
    """The ECU sends nothing before the plant's START: the runner waits for its logger only
    before it starts the plant, so the logger's start-up overlaps the preloads."""
    from hil.run import node_start
    from hil.run.start_trace import StartTrace

    events: list[str] = []

    class Child:
        stdout = None

    monkeypatch.setattr(node_start, "can_fork", lambda: forks)
    monkeypatch.setattr(node_start, "preload", lambda name: events.append(f"preload {name}"))
    monkeypatch.setattr(node_start, "fork_main", lambda entry, argv, output: (
        events.append(f"fork {argv[0]}"), Child())[1])
    monkeypatch.setattr(node_start.subprocess, "Popen", lambda cmd, **kw: (
        events.append(f"spawn {cmd[3]}"), Child())[1])
    cmds = node_start.NodeCommands(ecu=["ecu"], plant=["plant"], ecu_impl="model")
    procs: list = []
    node_start.start_nodes(cmds, runner=StartTrace(path=None), started={}, procs=procs,
                           entry=lambda argv: 0, before_nodes=lambda: events.append("logger"))
    want = (["preload ecu", "fork ecu", "preload plant", "logger", "fork plant"] if forks
            else ["logger", "spawn ecu", "spawn plant"])
    assert events == want and len(procs) == 2


def test_a_process_knows_when_its_interpreter_started():
    """``phases_s.start`` counts from the runner's interpreter start, its imports included."""
    import time

    from hil.run.start_trace import process_started_at

    t0 = time.time()
    code = ("import time; time.sleep(0.5); from hil.run.start_trace import process_started_at; "
            "print(time.time() - process_started_at())")
    age = float(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                               check=True, timeout=60).stdout)
    assert 0.5 <= age <= time.time() - t0 + 0.02  # one clock tick of /proc's resolution
    assert time.time() - process_started_at() > 0.0

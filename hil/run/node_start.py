"""The ECU and plant processes of ``porpoise hil``: their command lines, and how they start.

Forked from the runner where it may fork (:mod:`hil.run.node_fork`): the runner imports the
ECU's modules and forks the ECU, which then loads its compiled code and opens its socket
while the runner imports the plant's modules (the simulator, scipy) and forks the plant;
the runner's imports are shared, not repeated. Elsewhere (a runner with a thread: python-can's
in-process logger) both start as programs at once, ``python -m hil ecu`` and ``python -m hil
plant``. Either way the plant repeats START every second until the ECU, once listening,
answers, and each process runs the same command line, with the same checks and errors.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from hil.not_imported import NUMBA_BLAS_PROBE, blocked, blocked_modules, not_imported
from hil.run.node_fork import NodeProcess, Output, can_fork, fork_main, preload
from hil.run.start_trace import Stage, StartTrace


@dataclass(frozen=True)
class NodeCommands:
    """The two nodes' ``porpoise`` command lines (without the interpreter)."""

    ecu: list[str]
    plant: list[str]
    ecu_impl: str


def node_argv(args: argparse.Namespace, node: str, extra: list[str]) -> list[str]:
    """``porpoise NODE`` with the bus and this node's real-time host options, then ``extra``."""
    from hil.cli.options import bus_argv
    from hil.config.rt_host import host_options

    host = host_options(args, cpu=f"{node}_cpu").argv()  # each node refuses what it cannot
    return [node, *bus_argv(args), *host, *extra]


def plant_args(args: argparse.Namespace, run_dir: Path) -> list[str]:
    """The ``porpoise plant`` options: every run option of ``porpoise hil``, whole, the
    firmware the ECU is to announce and the plant inputs the host computed, if any."""
    from hil.cli.options import firmware_argv, run_option_argv

    given = getattr(args, "plant_inputs", None)
    inputs = ["--plant-inputs", given] if given else []
    return [*run_option_argv(args), "--mode", args.mode, "--time-scale", str(args.time_scale),
            "--pace", args.pace, "--out", str(run_dir), "--json", "--loop-only",
            *firmware_argv(args), *inputs]


def node_commands(args: argparse.Namespace, run_dir: Path,
                  traces: dict[str, Path]) -> NodeCommands:
    """The ECU's and the plant's command lines of this ``porpoise hil`` run."""
    from hil.cli.options import firmware_argv

    busy = ["--busy-poll"] if getattr(args, "ecu_busy_poll", False) else []
    ecu = node_argv(args, "ecu", ["--json", "--timeout", str(args.timeout), "--impl",
                                  args.ecu_impl, "--start-trace", str(traces["ecu"]),
                                  *firmware_argv(args), *busy])
    plant = node_argv(args, "plant", [*plant_args(args, run_dir), "--start-trace",
                                      str(traces["plant"]), "--timeout", str(args.timeout)])
    return NodeCommands(ecu=ecu, plant=plant, ecu_impl=args.ecu_impl)


def start_nodes(cmds: NodeCommands, *, runner: StartTrace, started: dict[str, float],
                procs: list[NodeProcess], entry: Callable[[Sequence[str]], int],
                before_nodes: Callable[[], None] = lambda: None,
                ) -> tuple[NodeProcess, NodeProcess]:
    """Start the ECU (its standard output piped here) and the plant; each is appended to
    ``procs`` as soon as it runs, its start time put into ``started``, and the runner's
    preloads marked in ``runner``. ``entry``: the command line's entry point
    (``hil.cli.main``) a forked node runs its argv through; ``before_nodes``: called before
    the plant starts, the first node to send a frame (the logger's wait until it listens,
    which the preloads overlap)."""
    if not can_fork():
        before_nodes()
        runner.mark(Stage.READY)
        return _spawn(cmds, started=started, procs=procs)

    with blocked(cmds.ecu):  # as `python -m hil ecu` imports them: no scipy
        preload("c_ecu" if cmds.ecu_impl == "c" else "ecu")
    runner.mark(Stage.PRELOAD_ECU)
    started["ecu"] = time.time()
    ecu = fork_main(entry, cmds.ecu, output=Output.PIPE)
    procs.append(ecu)
    with blocked_modules((*not_imported(cmds.plant), *NUMBA_BLAS_PROBE)):  # no plant module
        preload("plant")  # needs scipy to import (numba's version check would import it)
    runner.mark(Stage.PRELOAD_PLANT)
    before_nodes()  # the ECU sends nothing before the plant's START: the plant's fork waits
    runner.mark(Stage.READY)
    started["plant"] = time.time()
    plant = fork_main(entry, cmds.plant, output=Output.DEVNULL)
    procs.append(plant)
    return ecu, plant


def _spawn(cmds: NodeCommands, *, started: dict[str, float],
           procs: list[NodeProcess]) -> tuple[NodeProcess, NodeProcess]:
    """Both as programs, at once (their imports overlap)."""
    program = [sys.executable, "-m", "hil"]
    started["ecu"] = time.time()
    ecu = subprocess.Popen([*program, *cmds.ecu], stdout=subprocess.PIPE, text=True)
    procs.append(ecu)
    started["plant"] = time.time()
    plant = subprocess.Popen([*program, *cmds.plant], stdout=subprocess.DEVNULL, text=True)
    procs.append(plant)
    return ecu, plant

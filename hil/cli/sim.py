"""``porpoise sim``: one run (closed loop by default) and its metrics, optionally plotted."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from hil.cli.options import add_run_options, add_schedule_grid, add_tuning
from hil.cli.output import add_json, emit, metrics_text
from hil.config.half_options import add_model

if TYPE_CHECKING:
    from hil.cli.options import Subparsers
    from hil.loop.simulation import SimConfig


def add_subparser(subparsers: Subparsers) -> None:
    """Add ``sim`` and its options."""
    p = subparsers.add_parser("sim", help="simulate a scenario (closed loop by default)")
    add_run_options(p)
    _allow_c_firmware(p)
    add_schedule_grid(p, help_text=(
        "run the controller (float, fixed or c) on a speed schedule designed at "
        "these speeds (porpoise design --schedule); the firmware on its "
        "fixed-point tables, the float one on the float realisations"))
    p.add_argument("--open-loop", action="store_true", help="passive suspension")
    p.add_argument("--compare", action="store_true",
                   help="also run the other loop and plot both")
    p.add_argument("--plot", help="write a PNG of the run(s)")
    add_json(p)
    add_tuning(p)
    add_model(p)
    p.set_defaults(func=_run)


def _allow_c_firmware(p: argparse.ArgumentParser) -> None:
    """``--controller c`` for this command only: the C firmware (firmware/) in the compiled
    loop. The run options are forwarded to every process of ``porpoise hil``, which runs
    the model, so the shared option keeps its two choices."""
    action = next(a for a in p._actions if a.dest == "controller")
    action.choices = (*(action.choices or ()), "c")
    action.help = "float reference, the fixed-point firmware, or the same firmware in C"


def _config(args: argparse.Namespace, *, closed_loop: bool) -> SimConfig:
    from dataclasses import replace

    from hil.config.run_config import sim_config

    config = sim_config(args, closed_loop=closed_loop)
    if not args.schedule:
        return config
    return replace(config, schedule_kmh=args.schedule,
                   schedule_eps1_scale=args.schedule_eps1_scale)


def _loop_name(closed: bool) -> str:
    return "closed loop" if closed else "open loop"


def _run_half(args: argparse.Namespace) -> int:
    """The half-car, open loop or with its float MIMO design; its firmware is refused."""
    import time

    from hil.config.half_options import ModelOptionError, half_car, half_run_report, half_run_text
    from hil.half.simulation import simulate_half

    closed = not args.open_loop
    firmware = closed and args.controller != "float"
    refused = [flag for flag, on in (
        (f"--controller {args.controller} (its fixed-point firmware is still to come: "
         "--controller float, or --open-loop)", firmware),
        ("--compare", args.compare), ("--schedule", args.schedule is not None)) if on]
    if refused:
        raise ModelOptionError(f"--model half runs open loop or its float design only for "
                               f"now, got {', '.join(refused)}")
    t0 = time.perf_counter()
    r = simulate_half(_config(args, closed_loop=closed), half_car(args))
    report = half_run_report(r, wall_s=time.perf_counter() - t0)
    if args.plot:
        from hil.half.plots import plot_half_run

        report["plot"] = str(plot_half_run(r, Path(args.plot)))
    emit(report, as_json=args.json, text=half_run_text(report))
    return 0


def _run(args: argparse.Namespace) -> int:
    from hil.config.half_options import is_half
    from hil.run.sim_report import run_report, timed_simulate

    if is_half(args):
        return _run_half(args)
    closed = not args.open_loop
    r, wall = timed_simulate(_config(args, closed_loop=closed))
    report = run_report(r, wall_s=wall)
    runs = [(_loop_name(closed), r)]
    if args.compare:
        other, other_wall = timed_simulate(_config(args, closed_loop=not closed))
        report["other_loop"] = run_report(other, wall_s=other_wall)
        runs.append((_loop_name(not closed), other))
    if args.plot:
        from hil.plots import plot_runs

        where = r.config.environment.label()
        title = r.config.profile.description + (f" ({where})" if where else "")
        report["plot"] = str(plot_runs(runs, Path(args.plot), title=title))
    emit(report, as_json=args.json, text=metrics_text(report))
    return 0

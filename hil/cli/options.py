"""The option groups several ``porpoise`` subcommands share, each declared once.

* :func:`add_tuning`: the design tuning (``design``, ``sim``, ``cosim``, ``plant``);
* :func:`add_bus`: the python-can interface and channel (``ecu``, ``plant``, ``hil``);
* :func:`add_run_options`: what one run is (``sim``, ``cosim``, ``plant``, ``hil``), and
  :func:`run_option_argv`, which turns a parsed namespace back into the argv of every run
  option: ``porpoise hil`` forwards its run options whole to ``porpoise plant`` and into
  the VM with it, so an option added to the group is forwarded with no other edit.

What the options make (a ``SimConfig``, the design inputs, the calibration) is
:mod:`hil.config.run_config`. This module imports nothing heavy: ``porpoise ecu`` parses it.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, TypeAlias

from firmware_model.tuning import V_STAR_MPS, LqiTuning, ObserverTuning, SensorSet
from hil.config.defaults import DEFAULT_DURATION_S, DEFAULT_HOLD_S, DEFAULT_SCENARIO
from hil.config.pacing import Pace
from hil.config.sensor_choice import FROM_LOG, sensors_of
from hil.errors import HilError

if TYPE_CHECKING:
    Subparsers: TypeAlias = argparse._SubParsersAction[argparse.ArgumentParser]

RUN_GROUP_TITLE = "run options (forwarded whole by `porpoise hil` to `porpoise plant`)"

SCENARIO_HELP = ("e.g. const:250, ramp:200:320:8, max-accel, baku-lap, baku-straight, "
                 "file:PATH (see `porpoise scenarios`)")


class RunOptionError(HilError):
    """A run option cannot be written back as command-line arguments."""


@dataclass(frozen=True)
class RunDefaults:
    """A subcommand's own defaults of the run options that have one.

    Parameters
    ----------
    scenario : str or None
        ``None``: ``--scenario`` is required.
    duration_s : float or None
        ``None``: the scenario's own length.
    hold_s : float or None
        ``None``: :class:`~hil.loop.simulation.SimConfig`'s own (the study's 3 s).
    """

    scenario: str | None = None
    duration_s: float | None = None
    hold_s: float | None = None


HIL_RUN = RunDefaults(scenario=DEFAULT_SCENARIO, duration_s=DEFAULT_DURATION_S,
                      hold_s=DEFAULT_HOLD_S)
"""The run of ``make hil`` (:mod:`hil.config.defaults`): the defaults of ``hil`` and ``cosim``."""


def add_tuning(parser: argparse.ArgumentParser) -> None:
    """The design tuning options (defaults: the study's section 3.2.4)."""
    t, o = LqiTuning(), ObserverTuning()
    g = parser.add_argument_group("design tuning (defaults: the study's section 3.2.4)")
    g.add_argument("--v-star", type=float, default=V_STAR_MPS, help="linearisation speed [m/s]")
    g.add_argument("--eps1-max", type=float, default=t.eps1_max_m, help="ride height [m]")
    g.add_argument("--eps3-max", type=float, default=t.eps3_max_g, help="sprung accel. [g]")
    g.add_argument("--eps4-max", type=float, default=t.eps4_max_g, help="unsprung accel. [g]")
    g.add_argument("--u-max", type=float, default=t.u_max_n, help="force weight [N]")
    g.add_argument("--alpha", type=float, default=t.alpha, help="controller shift [1/s]")
    g.add_argument("--sigma-acc", type=float, default=o.sigma_acc_g, help="observer [g]")
    g.add_argument("--sigma-pot", type=float, default=o.sigma_pot_m, help="observer [m]")
    g.add_argument("--w-max", type=float, default=o.w_max_mps, help="observer [m/s]")
    g.add_argument("--alpha-d", type=float, default=o.alpha_d, help="observer shift [1/s]")


FRAME_PATHS = ("auto", "python-can")
"""The values of ``--frame-path`` (:class:`hil.frames.port.FramePath`, not imported here: the
node processes import this module before python-can)."""


def add_bus(parser: argparse.ArgumentParser) -> None:
    """``--interface`` and ``--channel`` of a python-can bus (default socketcan vcan0)."""
    parser.add_argument("--interface", default="socketcan", help="python-can interface")
    parser.add_argument("--channel", default="vcan0", help="python-can channel")
    parser.add_argument("--frame-path", choices=FRAME_PATHS, default=FRAME_PATHS[0],
                        help="the nodes' frames: auto (raw SocketCAN socket on a socketcan "
                        "bus, python-can's messages on any other) or python-can (always)")


def add_start_trace(parser: argparse.ArgumentParser) -> None:
    """The hidden ``--start-trace FILE`` of a node: its start-up's stages, as JSON, for
    ``porpoise hil`` (:mod:`hil.run.start_trace`)."""
    parser.add_argument("--start-trace", help=argparse.SUPPRESS)


def bus_argv(args: argparse.Namespace) -> list[str]:
    """The :func:`add_bus` options of ``args`` as a node's command line takes them."""
    return ["--interface", args.interface, "--channel", args.channel,
            "--frame-path", args.frame_path]


def add_mode(parser: argparse.ArgumentParser) -> None:
    """``--mode`` and the realtime mode's ``--time-scale``."""
    parser.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep")
    parser.add_argument("--time-scale", type=_positive, default=1.0, metavar="F",
                        help="realtime: simulated time runs at F times wall time (1: 10 kHz; "
                        "0.05 where 10 kHz cannot be held, as in the VM)")
    parser.add_argument("--pace", choices=[p.value for p in Pace], default=Pace.SLEEP.value,
                        help="realtime: the plant sleeps to 0.1 ms before each cycle's start "
                        "and spins the rest (sleep), or never sleeps (spin: one CPU kept "
                        "busy; where sleeps wake up late, beside an ECU that busy-polls)")


def _spec(parse: Callable[[str], object], text: str) -> str:
    """``text`` checked by ``parse`` here (a clear usage error), kept as text so that it is
    forwarded whole to the other processes."""
    from plant_sim.errors import ParameterError

    try:
        parse(text)
    except ParameterError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text.strip()


def _gust(text: str) -> str:
    """``--gust`` (:func:`plant_sim.wind.parse_gust`)."""
    from plant_sim.wind import parse_gust

    return _spec(parse_gust, text)


def _kerb(text: str) -> str:
    """``--kerb`` (:func:`plant_sim.kerbs.parse_kerb`)."""
    from plant_sim.kerbs import parse_kerb

    return _spec(parse_kerb, text)


def speed_grid(text: str) -> tuple[float, ...]:
    """``--schedule KMH,KMH,...`` (:func:`firmware_model.schedule.parse_speeds`)."""
    from firmware_model.errors import DesignError
    from firmware_model.schedule import parse_speeds

    try:
        return parse_speeds(text)
    except DesignError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _eps1_scales(text: str) -> tuple[float, ...]:
    """``--schedule-eps1-scale F,F,...`` (:func:`firmware_model.schedule.parse_scales`)."""
    from firmware_model.errors import DesignError
    from firmware_model.schedule import parse_scales

    try:
        return parse_scales(text)
    except DesignError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_schedule_grid(parser: argparse.ArgumentParser, *, help_text: str) -> None:
    """``--schedule KMH,KMH,...`` (a schedule designed at these speeds) and its per-point
    tuning ``--schedule-eps1-scale F,F,...``."""
    parser.add_argument("--schedule", type=speed_grid, default=None, metavar="KMH,KMH,...",
                        help=help_text)
    parser.add_argument("--schedule-eps1-scale", type=_eps1_scales, default=(),
                        metavar="F,F,...",
                        help="with --schedule: each grid point's factor on the height "
                        "tolerance eps1_max (one per speed; larger is softer, e.g. 4,1,1,1 "
                        "for a soft start on 50,100,200,300); default 1 everywhere")


def _positive(text: str) -> float:
    value = float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"expected a number above 0, got {text}")
    return value


def add_calibration(parser: argparse.ArgumentParser, *,
                    help_text: str = "calibration JSON (default: the shipped one)") -> None:
    """``--calibration FILE`` (read by :func:`hil.config.run_config.calibration_from`)."""
    parser.add_argument("--calibration", help=help_text)


SHIPPED_SCHEDULE = "shipped"
"""``--schedule`` without a file: the shipped schedule artefact."""


def add_schedule(parser: argparse.ArgumentParser) -> None:
    """``--schedule [FILE]`` (read by :func:`hil.config.run_config.schedule_from`)."""
    parser.add_argument("--schedule", nargs="?", const=SHIPPED_SCHEDULE, default=None,
                        metavar="FILE",
                        help="run the speed-scheduled firmware: the schedule artefact FILE "
                        "(porpoise calibrate --schedule), or the shipped one without FILE; "
                        "the plant then sends VehicleSpeed every 10 ms")


def firmware_argv(args: argparse.Namespace) -> list[str]:
    """The ``--calibration`` and ``--schedule`` of ``args`` as a node's command line takes
    them (what the ECU runs and the plant expects it to announce)."""
    out: list[str] = []
    for name in ("calibration", "schedule"):
        if (value := getattr(args, name, None)) is not None:
            out += [f"--{name}", str(value)]
    if hasattr(args, "sensors"):  # settled: the node runs the same firmware
        out += ["--sensors", sensors_of(args).value]
    return out


def add_run_options(parser: argparse.ArgumentParser, *,
                    defaults: RunDefaults | None = None) -> argparse._ArgumentGroup:
    """The run options, as one argument group; returns the group.

    Parameters
    ----------
    parser
        The subcommand's parser.
    defaults
        The subcommand's defaults of scenario, duration and hold (default: none, the
        scenario required).
    """
    group = parser.add_argument_group(RUN_GROUP_TITLE)
    _declare_run_options(group, defaults or RunDefaults())
    return group


def _declare_run_options(g: argparse._ArgumentGroup, d: RunDefaults) -> None:
    """Every run option: an option added here is parsed and forwarded everywhere."""
    if d.scenario is None:
        g.add_argument("--scenario", required=True, help=SCENARIO_HELP)
    else:
        g.add_argument("--scenario", default=d.scenario,
                       help=f"{SCENARIO_HELP}; default {d.scenario}")
    g.add_argument("--duration", type=float, default=d.duration_s,
                   help="trace length after the hold [s]; default "
                   + ("the scenario's own" if d.duration_s is None else f"{d.duration_s}"))
    g.add_argument("--accel-scale", type=float, default=1.0, help="max-accel only: 1, 2, 3")
    g.add_argument("--ref-raise", type=float, default=0.0, help="reference raise [m]")
    g.add_argument("--noise-scale", type=float, default=1.0, help="sensor noise multiplier")
    g.add_argument("--seed", type=int, default=0, help="noise seed")
    g.add_argument("--hold", type=float, default=d.hold_s,
                   help="hold at start speed [s]; default "
                   + ("the study's" if d.hold_s is None else f"{d.hold_s}"))
    g.add_argument("--delay", type=int, default=1, choices=(0, 1),
                   help="actuation delay [samples]")
    g.add_argument("--accel-bandwidth", type=float, default=None,
                   help="accelerometer bandwidth [Hz] (datasheet: 60); default unlimited")
    g.add_argument("--controller", choices=("float", "fixed"), default="float",
                   help="float reference or the fixed-point firmware")
    g.add_argument("--startup", choices=("ecu", "study"), default="ecu",
                   help="ecu: warm-up + bumpless; study: observer at the true state")
    add_sensors(g)
    _declare_environment(g)


def add_executor(g: argparse._ActionsContainer) -> None:
    """``--executor``: what runs a campaign's samples (``campaign``, ``check --robust``)."""
    g.add_argument("--executor", default="local", metavar="local|dask:ADDRESS|ray:ADDRESS",
                   help="what runs the samples: this machine's processes (default), a Dask "
                   "scheduler or a Ray cluster; dask:local and ray:local start one of "
                   "--workers workers here (pip install 'porpoise-workbench[distributed]')")


def add_sensors(g: argparse._ActionsContainer, *, from_log: bool = False) -> None:
    """``--sensors``: the laser design (the shipped one) or the study's two sensors; left
    out, :func:`hil.config.sensor_choice.settle_sensors` decides (``from_log``: as the
    command's log says)."""
    default = ("the log's: acc,pot,laser when it has LaserHeight frames" if from_log else
               "acc,pot,laser, or acc,pot with an option of the study's firmware alone "
               "(--calibration, --schedule, ...)")
    g.add_argument("--sensors", choices=[s.value for s in SensorSet], default=None,
                   help="acc,pot,laser: the laser design with the ride-height laser, the "
                   "shipped one (docs/laser.md); acc,pot: the study's design; default "
                   + default)
    if from_log:
        g.set_defaults(**{FROM_LOG: True})


def _declare_environment(g: argparse._ArgumentGroup) -> None:
    """Wind, air and kerbs (docs/environment.md); the defaults are the study's."""
    g.add_argument("--wind", type=float, default=0.0, metavar="M_PER_S",
                   help="constant headwind [m/s], negative for a tailwind; default calm")
    g.add_argument("--gust", type=_gust, default=None, metavar="A:L@T",
                   help="1-cosine gust: amplitude A m/s over L m of the path, entered T s "
                   "after the trace's start (e.g. 8:60@1.5)")
    g.add_argument("--altitude", type=float, default=0.0, metavar="M",
                   help="altitude above sea level [m] (ISA air density); default 0")
    g.add_argument("--temperature", type=float, default=None, metavar="C",
                   help="ambient temperature [degC]; default the ISA one at the altitude")
    g.add_argument("--kerb", type=_kerb, action="append", default=None, metavar="PROFILE@T",
                   help="a kerb (flat25, sausage40) at T s or, as PROFILE@Dm, D m after the "
                   "trace's start; repeat for more")


def run_option_actions() -> list[argparse.Action]:
    """The argparse actions of the run-option group, declared on a scratch parser."""
    scratch = argparse.ArgumentParser(add_help=False)
    return list(add_run_options(scratch)._group_actions)


def run_option_argv(args: argparse.Namespace) -> list[str]:
    """The command-line arguments that give every run option of ``args`` its value.

    Derived from the run-option group itself: parsing the result with any subcommand
    that takes the group gives the same values. An option whose value is ``None`` is
    left out (the receiver's default applies: the scenario's own duration, the study's
    hold, an unlimited accelerometer bandwidth).

    Raises
    ------
    RunOptionError
        ``args`` lacks a run option, or an option's kind cannot be written back.
    """
    argv: list[str] = []
    for action in run_option_actions():
        if not hasattr(args, action.dest):
            raise RunOptionError(f"expected the run option {action.dest!r} in the parsed "
                                 f"arguments, got only {sorted(vars(args))}")
        argv += _option_argv(action, getattr(args, action.dest))
    return argv


def _option_argv(action: argparse.Action, value: Any) -> list[str]:
    flag = action.option_strings[0]
    if value is None:
        return []
    if action.nargs == 0:  # store_true, store_false, store_const
        return [flag] if value == action.const else []
    if action.nargs is not None:
        raise RunOptionError(f"run option {flag}: expected one value per occurrence "
                             f"(nargs None), got nargs={action.nargs!r}")
    values = value if isinstance(value, list) else [value]  # action="append"
    return [item for v in values for item in (flag, str(v))]

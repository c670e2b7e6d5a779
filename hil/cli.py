"""The ``porpoise`` command line (also ``python -m hil``).

Every report prints a human summary, or with ``--json`` exactly one JSON object on stdout.
Bad input ends with one line on stderr and exit code 2, never a traceback.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import NoReturn

import can

from firmware_model.design import LqiTuning, ObserverTuning
from firmware_model.errors import FirmwareError
from hil import commands
from hil.errors import HilError
from plant_sim.errors import PlantSimError

EXIT_USAGE = 2


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line on stderr."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _add_tuning(p: argparse.ArgumentParser) -> None:
    t, o = LqiTuning(), ObserverTuning()
    g = p.add_argument_group("design tuning (defaults: the study's section 3.2.4)")
    g.add_argument("--v-star", type=float, default=70.0, help="linearisation speed [m/s]")
    g.add_argument("--eps1-max", type=float, default=t.eps1_max_m, help="ride height [m]")
    g.add_argument("--eps3-max", type=float, default=t.eps3_max_g, help="sprung accel. [g]")
    g.add_argument("--eps4-max", type=float, default=t.eps4_max_g, help="unsprung accel. [g]")
    g.add_argument("--u-max", type=float, default=t.u_max_n, help="force weight [N]")
    g.add_argument("--alpha", type=float, default=t.alpha, help="controller shift [1/s]")
    g.add_argument("--sigma-acc", type=float, default=o.sigma_acc_g, help="observer [g]")
    g.add_argument("--sigma-pot", type=float, default=o.sigma_pot_m, help="observer [m]")
    g.add_argument("--w-max", type=float, default=o.w_max_mps, help="observer [m/s]")
    g.add_argument("--alpha-d", type=float, default=o.alpha_d, help="observer shift [1/s]")


def _add_run_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", required=True, help="e.g. const:250, ramp:200:320:8, "
                   "max-accel, baku-lap, baku-straight, file:PATH (see `porpoise scenarios`)")
    p.add_argument("--duration", type=float, help="trace length after the hold [s]")
    p.add_argument("--accel-scale", type=float, default=1.0, help="max-accel only: 1, 2, 3")
    p.add_argument("--ref-raise", type=float, default=0.0, help="reference raise [m]")
    p.add_argument("--noise-scale", type=float, default=1.0, help="sensor noise multiplier")
    p.add_argument("--seed", type=int, default=0, help="noise seed")
    p.add_argument("--hold", type=float, default=3.0, help="hold at start speed [s]")
    p.add_argument("--delay", type=int, default=1, choices=(0, 1),
                   help="actuation delay [samples]")
    p.add_argument("--accel-bandwidth", type=float, default=None,
                   help="accelerometer bandwidth [Hz] (datasheet: 60); default unlimited")
    p.add_argument("--controller", choices=("float", "fixed"), default="float",
                   help="float reference or the fixed-point firmware")
    p.add_argument("--startup", choices=("ecu", "study"), default="ecu",
                   help="ecu: warm-up + bumpless; study: observer at the true state")


def _add_bus(p: argparse.ArgumentParser) -> None:
    p.add_argument("--interface", default="socketcan", help="python-can interface")
    p.add_argument("--channel", default="vcan0", help="python-can channel")


def build_parser() -> argparse.ArgumentParser:
    """The whole ``porpoise`` parser."""
    parser = _Parser(prog="porpoise", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("design", help="linearisation, LQI and observer design")
    _add_tuning(p)
    p.add_argument("--json", action="store_true")

    p = sub.add_parser("sim", help="simulate a scenario (closed loop by default)")
    _add_run_options(p)
    p.add_argument("--open-loop", action="store_true", help="passive suspension")
    p.add_argument("--compare", action="store_true",
                   help="also run the other loop and plot both")
    p.add_argument("--plot", help="write a PNG of the run(s)")
    p.add_argument("--json", action="store_true")
    _add_tuning(p)

    p = sub.add_parser("cosim", help="closed loop beside open loop, written to out/hil/<run>/")
    _add_run_options(p)
    p.add_argument("--out", default="out/hil", help="output folder")
    p.add_argument("--json", action="store_true")
    _add_tuning(p)

    p = sub.add_parser("ecu", help="run the ECU node (fixed-point firmware) on a CAN bus")
    _add_bus(p)
    p.add_argument("--calibration", help="calibration JSON (default: the shipped one)")
    p.add_argument("--timeout", type=float, default=60.0,
                   help="stop after this long without a frame [s]")
    p.add_argument("--ready-file", help="write this file once listening (for the runner)")
    p.add_argument("--json", action="store_true")

    p = sub.add_parser("plant", help="run the plant node (owns simulated time) on a CAN bus")
    _add_bus(p)
    _add_run_options(p)
    p.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep")
    p.add_argument("--calibration", help="calibration the ECU must announce (default: shipped)")
    p.add_argument("--out", default="out/hil/plant", help="output folder")
    p.add_argument("--run-id", type=int, default=1)
    p.add_argument("--timeout", type=float, default=30.0, help="handshake timeout [s]")
    p.add_argument("--reply-timeout", type=float, default=2.0, help="lockstep reply [s]")
    p.add_argument("--json", action="store_true")
    _add_tuning(p)

    p = sub.add_parser("hil", help="the main job: vcan0, logger, ECU and plant processes")
    _add_bus(p)
    p.add_argument("--scenario", default="ramp:220:320:2.2",
                   help="default: across the porpoising onset (see the Makefile)")
    p.add_argument("--duration", type=float, default=2.2)
    p.add_argument("--hold", type=float, default=0.6)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep")
    p.add_argument("--calibration", help="calibration JSON (default: the shipped one)")
    p.add_argument("--log", help="CAN log file name in the run folder (.log .asc .blf ...)")
    p.add_argument("--out", default="out/hil")
    p.add_argument("--vm", choices=("auto", "always", "never"), default="auto",
                   help="use a virtual machine when the kernel has no CAN")
    p.add_argument("--timeout", type=float, default=1800.0, help="whole run [s]")
    p.add_argument("--json", action="store_true")

    p = sub.add_parser("replay", help="rerun the firmware on a CAN log and diff every command")
    p.add_argument("log", help="a log python-can reads (.log .asc .blf .trc .csv .mf4)")
    p.add_argument("--calibration", help="calibration JSON (default: the shipped one)")
    p.add_argument("--allow-partial", action="store_true",
                   help="check what is usable and report the gaps instead of exit 2")
    p.add_argument("--json", action="store_true")

    p = sub.add_parser("play", help="play a log's plant frames onto a bus at their timing "
                       "against a live ECU; check every command (exit 0 match, 1 not, 2 input)")
    p.add_argument("log", help="a log python-can reads (.log .asc .blf .trc .csv .mf4)")
    p.add_argument("--interface", choices=("virtual", "socketcan"), default="socketcan")
    p.add_argument("--channel", help="default: vcan0 (socketcan), a fresh one (virtual)")
    p.add_argument("--player", choices=("python-can", "canplayer"), default="python-can")
    p.add_argument("--speed", type=float, default=1.0,
                   help="timing scale: 0.1 plays ten times slower (default 1: as logged)")
    p.add_argument("--calibration", help="calibration JSON (default: the shipped one)")
    p.add_argument("--json", action="store_true")

    p = sub.add_parser("faults", help="the fault-injection suite: every bus, sensor and ECU "
                       "fault, its reaction and deadline (exit 0 only if all survived)")
    p.add_argument("--only", action="append", metavar="FAULT",
                   help="run this fault only, KIND[:VALUE][,start=C][,duration=C]; repeatable "
                   "(docs/faults.md)")
    p.add_argument("--list", action="store_true",
                   help="list the fault kinds, their defaults and expected reactions; run none")
    p.add_argument("--interface", choices=("virtual", "socketcan"),
                   help="default: socketcan when --channel is given, else virtual (in-process)")
    p.add_argument("--channel", help="default: vcan0 (socketcan), a fresh one (virtual)")
    p.add_argument("--vm", choices=("auto", "always", "never"), default="auto",
                   help="socketcan: use a virtual machine when the kernel has no CAN")
    p.add_argument("--calibration", help="calibration JSON (default: the shipped one)")
    p.add_argument("--out", default="out/faults", help="summary, table and logs folder")
    p.add_argument("--timeout", type=float, default=3600.0, help="VM run [s]")
    p.add_argument("--json", action="store_true")

    p = sub.add_parser("scenarios", help="list the named speed scenarios")
    p.add_argument("--json", action="store_true")

    p = sub.add_parser("onset", help="open-loop porpoising onset speed sweep")
    p.add_argument("--plot", help="write a PNG of amplitude against speed")
    p.add_argument("--json", action="store_true")

    p = sub.add_parser("reproduce", help="the study's headline figures, recomputed")
    p.add_argument("--quick", action="store_true", help="coarser onset sweep")
    p.add_argument("--json", action="store_true")

    p = sub.add_parser("report", help="the study's chapter 3 reproduced: index.html with "
                       "PNG figures and computed verdicts (docs/report.md)")
    p.add_argument("--quick", action="store_true",
                   help="two straights instead of every lap and straight (under a minute)")
    p.add_argument("--out", default="out/report", help="report folder (default out/report)")
    p.add_argument("--json", action="store_true")

    p = sub.add_parser("check", help="offline firmware checks: discretisation, quantisation, "
                       "overflow, fixed vs float (exit 0 only if all pass)")
    p.add_argument("--method", choices=("zoh", "tustin"), default="zoh")
    p.add_argument("--no-sim", action="store_true", help="skip the closed-loop comparison")
    p.add_argument("--plot", help="write Bode plots of the controller, continuous vs discrete")
    p.add_argument("--json", action="store_true")

    p = sub.add_parser("calibrate", help="build the firmware calibration artefact")
    p.add_argument("--method", choices=("zoh", "tustin"), default="zoh")
    p.add_argument("--out", help="write the JSON here (default: print a summary)")
    p.add_argument("--header", help="also write a C header here")
    p.add_argument("--json", action="store_true")

    p = sub.add_parser("campaign", help="Monte Carlo robustness: the nominal firmware on "
                       "perturbed plants, resumable (docs/campaign.md)")
    p.add_argument("--samples", type=int, default=200, help="samples 0..N-1 (default 200)")
    p.add_argument("--vary", action="append", metavar="NAME=PCT[,...]",
                   help="parameters and their +/- percent, e.g. k_s=10,k_t=10 (default: "
                   "masses, k_s, c_s, k_t, floor and wing coefficients)")
    p.add_argument("--scenario", action="append", help="repeatable, used in turn "
                   "(default ramp:220:320:2.2)")
    p.add_argument("--duration", type=float, help="trace length after the hold [s]")
    p.add_argument("--hold", type=float, default=0.6, help="hold at start speed [s]")
    p.add_argument("--noise-scale", type=float, default=1.0, help="sensor noise multiplier")
    p.add_argument("--seed", type=int, default=0, help="campaign seed")
    p.add_argument("--workers", type=int, help="processes (default: all cores; 1: in-process)")
    p.add_argument("--out", default="out/campaign", help="output folder")
    p.add_argument("--force", action="store_true", help="discard results of another spec")
    p.add_argument("--retry-failed", action="store_true", help="rerun failed samples")
    p.add_argument("--no-plots", action="store_true")
    p.add_argument("--json", action="store_true")

    p = sub.add_parser("busload", help="CAN bus load of the DBC, worst-case bit stuffing")
    p.add_argument("--json", action="store_true")

    p = sub.add_parser("bench", help="speed benchmarks, written to BENCHMARKS.md")
    p.add_argument("--quick", action="store_true",
                   help="shorter references, no VM (hil_vs_pingpong not measured): ~15 s")
    p.add_argument("--out", default="BENCHMARKS.md",
                   help="the Markdown file to write (default: BENCHMARKS.md here)")
    p.add_argument("--json", action="store_true")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the process exit code."""
    args = build_parser().parse_args(argv)
    try:
        return commands.run(args)
    except (PlantSimError, FirmwareError, HilError, can.CanError) as exc:
        sys.stderr.write(f"porpoise {args.command}: error: {exc}\n")
        return EXIT_USAGE
    except OSError as exc:
        sys.stderr.write(f"porpoise {args.command}: error: {exc.strerror or exc}: "
                         f"{exc.filename or ''}\n")
        return EXIT_USAGE
    except KeyboardInterrupt:
        sys.stderr.write(f"porpoise {args.command}: interrupted\n")
        return 130

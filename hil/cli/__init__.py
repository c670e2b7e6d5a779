"""The ``porpoise`` command line (also ``python -m hil``).

Every report prints a human summary, or with ``--json`` exactly one JSON object on stdout.
Bad input ends with one line on stderr and exit code 2, never a traceback.

One module per subcommand (:mod:`hil.cli.design`, :mod:`hil.cli.sim`, ...), each with
``add_subparser(subparsers)``, which adds its parser and sets ``func`` to its handler.
Handlers import what they run (the simulator, numba, scipy, matplotlib) when they run, so
that ``porpoise hil`` and ``porpoise ecu`` start in seconds, also inside the emulated VM.
Shared: :mod:`hil.cli.options` (tuning, bus and run options), :mod:`hil.cli.output`
(JSON or text on stdout, progress on stderr).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import NoReturn

from firmware_model.errors import FirmwareError
from hil.cli import (
    bench,
    busload,
    calibrate,
    campaign,
    check,
    cosim,
    design,
    ecu,
    environments,
    faults,
    log,
    onset,
    pil,
    plant,
    play,
    price,
    replay,
    report,
    reproduce,
    scenarios,
    sil,
    sim,
    vcan,
)
from hil.cli import hil as hil_command
from hil.config.half_options import refuse_unbuilt_half
from hil.config.sensor_choice import settle_sensors
from hil.errors import HilError
from hil.not_imported import block_for
from plant_sim.errors import PlantSimError

DESCRIPTION = ("The porpoise workbench (also `python -m hil`). Every report prints a human "
               "summary, or with --json exactly one JSON object on stdout. Bad input ends "
               "with one line on stderr and exit code 2, never a traceback.")

EXIT_USAGE = 2
EXIT_INTERRUPTED = 130
"""128 + SIGINT, as a shell reports a command stopped by Ctrl-C."""

SUBCOMMANDS = (design, sim, cosim, ecu, plant, hil_command, replay, play, log, faults,
               scenarios, onset, reproduce, report, environments, check, sil, pil, calibrate,
               campaign, price, busload, bench, vcan)
"""In the order ``porpoise --help`` lists them."""


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line on stderr."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The whole ``porpoise`` parser."""
    parser = _Parser(prog="porpoise", description=DESCRIPTION)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for module in SUBCOMMANDS:
        module.add_subparser(sub)
    # the command line's own entry point, for a command that runs others in forked children
    # (``porpoise hil``'s ECU and plant): handed down, not imported back (no import cycle)
    parser.set_defaults(entry=main)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the process exit code. Run as the ``porpoise`` program
    (``argv`` None), it first blocks what its subcommand never imports
    (:mod:`hil.not_imported`), as ``python -m hil`` does."""
    if argv is None:
        block_for(sys.argv[1:])
    args = build_parser().parse_args(argv)
    try:
        settle_sensors(args)
        refuse_unbuilt_half(args)
        return int(args.func(args))
    except (PlantSimError, FirmwareError, HilError) as exc:
        sys.stderr.write(f"porpoise {args.command}: error: {exc}\n")
        return EXIT_USAGE
    except OSError as exc:
        sys.stderr.write(f"porpoise {args.command}: error: {exc.strerror or exc}: "
                         f"{exc.filename or ''}\n")
        return EXIT_USAGE
    except KeyboardInterrupt:
        sys.stderr.write(f"porpoise {args.command}: interrupted\n")
        return EXIT_INTERRUPTED
    except Exception as exc:
        if not _is_lazily_imported_error(exc):
            raise
        sys.stderr.write(f"porpoise {args.command}: error: {exc}\n")
        return EXIT_USAGE


LAZY_ERRORS = (("can", "CanError"), ("can_dbc.errors", "DbcError"))
"""Errors of packages the commands import when they run, not here (``import can`` costs
seconds in the VM; ``can_dbc`` imports cantools): matched by module, if it was imported."""


def _is_lazily_imported_error(exc: Exception) -> bool:
    for module, name in LAZY_ERRORS:
        found = sys.modules.get(module)
        if found is not None and isinstance(exc, getattr(found, name)):
            return True
    return False

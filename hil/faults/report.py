"""``porpoise faults`` and ``make hil INJECT=...``: the fault suite on a bus, with its report.

In-process on python-can's virtual bus by default; ``--channel vcan0`` (SocketCAN)
on the kernel's CAN stack, inside the throwaway VM when this kernel has no CAN (as
``porpoise hil`` does). Writes ``summary.json``, ``faults.md`` (the docs' table, measured)
and one candump log per fault into ``--out``.
"""

from __future__ import annotations

import argparse
import json
import uuid
from collections.abc import Callable
from pathlib import Path
from typing import Any

from firmware_model.discretise import ActuatorSpec
from hil.faults.external_ecu import EXTERNAL_ECU, ExternalEcuError, check_external
from hil.faults.spec import CATALOGUE, FaultKind, FaultSpec, parse_fault
from hil.faults.suite import FaultResult, run_suite


def markdown_table(results: list[FaultResult]) -> str:
    """Fault, expected reaction, deadline, measured: the table of docs/faults.md."""
    rows = ["| fault | what it does | expected reaction | deadline | measured | max force | "
            "survived |", "|---|---|---|---|---|---|---|"]
    for r in results:
        what = CATALOGUE[FaultKind(r.name.split(":")[0].split(",")[0])].summary
        measured = "not reached" if r.detect_cycles is None else f"{r.detect_cycles} cycles"
        rows.append(f"| `{r.name}` | {what} | {r.expected} | {r.deadline_cycles} cycles | "
                    f"{measured} ({r.reached_state}) | {r.max_force_n:.0f} N | "
                    f"{'yes' if r.survived else 'NO: ' + '; '.join(r.problems)} |")
    return "\n".join(rows) + "\n"


def catalogue() -> tuple[dict[str, Any], str]:
    """The fault kinds as JSON and as a table (``porpoise faults --list``)."""
    kinds = [{"name": k.value, "what": e.summary, "value": e.value, "value_means": e.value_means,
              "duration_cycles": e.duration, "reaction": e.reaction.value,
              "deadline_cycles": e.deadline_cycles} for k, e in CATALOGUE.items()]
    rows = ["| fault | what it does | default value | default window | reaction | deadline |",
            "|---|---|---|---|---|---|"]
    rows += [f"| `{k['name']}` | {k['what']} | {k['value']} ({k['value_means']}) | "
             f"{k['duration_cycles']} cycles | {k['reaction']} | {k['deadline_cycles']} cycles |"
             for k in kinds]
    return {"faults": kinds}, "\n".join(rows) + "\n"


def _vm_argv(args: argparse.Namespace) -> list[str]:
    """The ``porpoise faults`` options to repeat inside the VM."""
    forwarded = ["faults", "--interface", "socketcan", "--channel", args.channel,
                 "--ecu", args.ecu]
    for spec in args.only or []:
        forwarded += ["--only", spec]
    if args.calibration:
        forwarded += ["--calibration", args.calibration]
    if args.json:
        forwarded.append("--json")
    return forwarded


def _check_external(specs: list[FaultSpec] | None, *, interface: str,
                    progress: Callable[[str], None]) -> None:
    """``--ecu c-exe``: refuse what the executable cannot run, before anything starts;
    build it here (a VM finds it in the build cache)."""
    from hil.run.c_ecu_process import c_ecu_executable

    if specs is None:
        raise ExternalEcuError(f"--ecu {EXTERNAL_ECU} runs the faults given with --only "
                               "(the whole suite needs the in-process ECU: --ecu c)")
    for spec in specs:
        check_external(spec, interface=interface)
    progress(f"C ECU: {c_ecu_executable()}")


def run_faults(args: argparse.Namespace, progress: Callable[[str], None]
               ) -> tuple[dict[str, Any], str] | int:
    """The suite (or the ``--only`` faults): the JSON report and the markdown table; an
    ``int`` is the exit code of a run done in the VM."""
    from hil.config.run_config import calibration_from
    from hil.vcan.door import VmPolicy, open_door
    from hil.vcan.vm_run import rerun_in_vm

    if args.list:
        return catalogue()
    specs = [parse_fault(s) for s in args.only] if args.only else None  # bad input first
    if args.interface is None:
        args.interface = "socketcan" if args.channel else "virtual"
    if args.ecu == EXTERNAL_ECU and specs is None:  # the whole suite: refused as it was
        _check_external(specs, interface=args.interface, progress=progress)
    if args.ecu == EXTERNAL_ECU:
        _check_external(specs, interface=args.interface, progress=progress)
    channel = args.channel or ("vcan0" if args.interface == "socketcan"
                               else f"porpoise-faults-{uuid.uuid4().hex[:8]}")
    if args.interface == "socketcan":
        args.channel = channel
        door = open_door(channel, policy=VmPolicy(args.vm), progress=progress)
        if not door.on_host:
            return rerun_in_vm(_vm_argv(args), out=Path(args.out), timeout_s=args.timeout,
                               progress=progress, what="the fault suite")
    cal = calibration_from(args)
    out = Path(args.out)
    results = run_suite(specs, calibration=cal, interface=args.interface, channel=channel,
                        log_dir=out / "logs", ecu=args.ecu, progress=progress)
    report = {"force_limit_n": cal.u_lim * ActuatorSpec().lsb_n, "interface": args.interface,
              "ecu": args.ecu,
              "channel": channel, "survived": all(r.survived for r in results),
              "faults": [r.as_dict() for r in results]}
    table = markdown_table(results)
    (out / "summary.json").write_text(json.dumps(report, indent=2, default=str))
    (out / "faults.md").write_text(table)
    progress(f"wrote {out}/summary.json, {out}/faults.md and {out}/logs/")
    return report, table

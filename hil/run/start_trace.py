"""Where a HIL run's start-up goes: named stages, each measured in its own process.

Every process of ``porpoise hil`` (the runner, the logger, the ECU, the plant) marks the end
of each of its start-up stages (:class:`Stage`) with the wall clock and its own CPU time;
a node writes its marks to the file of its hidden ``--start-trace`` option at the end of its
start-up, and the runner gathers them into ``summary.json``'s ``start_up_s``
(:func:`stage_seconds`): per process, the seconds of each stage from the previous mark (the
first from the moment the runner started that process) and the CPU seconds it used.
Standard library only: the logger imports it.
"""

from __future__ import annotations

import enum
import json
import os
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from hil.errors import HilError


class StartTraceError(HilError):
    """A start-up trace file is not what a node writes."""


class Stage(enum.Enum):
    """The end of one start-up stage of a HIL process."""

    IMPORTS = "imports"  # the interpreter's start (or the fork) and the modules it imports
    DOOR = "door"  # the runner: vcan0 found (or brought up) by the one door
    PRELOAD_ECU = "preload_ecu"  # the runner: the ECU's modules, DBC and calibration
    PRELOAD_PLANT = "preload_plant"  # the runner: the plant's modules (the simulator)
    CONFIG = "config"  # the plant: the scenario's configuration (speed trace, environment)
    FIRMWARE = "firmware"  # the calibration or schedule read, the DBC parsed
    SOCKET = "socket"  # the bus opened, its receive buffer set
    COMPILED = "compiled_code"  # numba's compiled code loaded from its cache
    HANDSHAKE = "handshake"  # the plant: START sent until the ECU announced its calibration
    LOOP = "to_loop"  # the plant: the run's arrays and entry points, to the first cycle
    READY = "ready"  # the logger: its socket bound


@dataclass(frozen=True)
class Mark:
    """One stage's end: wall clock (epoch seconds) and the process's CPU seconds then."""

    stage: Stage
    at: float
    cpu_s: float


@dataclass
class StartTrace:
    """A process's marks, in order; written to ``path`` (if any) by :meth:`write`."""

    path: Path | None
    marks: list[Mark] = field(default_factory=list)

    def mark(self, stage: Stage, *, at: float | None = None) -> None:
        """``stage`` ends now, or at the epoch second ``at`` (a moment past: its CPU is then
        the mark's before, the CPU spent since being unknown)."""
        if at is None:
            self.marks.append(Mark(stage=stage, at=time.time(), cpu_s=time.process_time()))
            return
        cpu = self.marks[-1].cpu_s if self.marks else 0.0
        self.marks.append(Mark(stage=stage, at=at, cpu_s=cpu))

    def write(self) -> None:
        """The marks as JSON in ``path`` (nothing without a path)."""
        if self.path is None:
            return
        rows = [{**asdict(m), "stage": m.stage.value} for m in self.marks]
        self.path.write_text(json.dumps(rows))


def process_started_at() -> float:
    """The epoch second this process started (its interpreter's start, before any import):
    Linux's ``/proc/self/stat`` start time since boot, to the clock tick; where ``/proc``
    cannot tell, now."""
    try:
        fields = Path("/proc/self/stat").read_text().rsplit(")", 1)[1].split()
        since_boot = int(fields[19]) / os.sysconf("SC_CLK_TCK")  # field 22 of stat(5)
        uptime = float(Path("/proc/uptime").read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return time.time()
    return time.time() - (uptime - since_boot)


def trace_of(args: object) -> StartTrace:
    """The trace of a node's ``--start-trace`` option (a trace without a file if none)."""
    value = getattr(args, "start_trace", None)
    return StartTrace(path=Path(value) if value else None)


def read_marks(path: Path) -> list[Mark]:
    """The marks a process wrote to ``path`` (and the file removed).

    Raises
    ------
    StartTraceError
        The file is not a list of marks.
    """
    try:
        rows = json.loads(path.read_text())
        marks = [Mark(stage=Stage(r["stage"]), at=float(r["at"]), cpu_s=float(r["cpu_s"]))
                 for r in rows]
    except (ValueError, KeyError, TypeError) as exc:
        raise StartTraceError(f"expected a list of start-up marks in {path}, got "
                              f"{path.read_text()[:200]!r}") from exc
    path.unlink()
    return marks


def stage_seconds(marks: list[Mark], *, started_at: float) -> dict[str, Any]:
    """Seconds per stage, each from the mark before it (the first from ``started_at``, when
    the process was started), the CPU seconds of the process over them (``cpu_s``) and
    the whole (``total``)."""
    out: dict[str, Any] = {}
    before = started_at
    for m in marks:
        out[m.stage.value] = round(m.at - before, 3)
        before = m.at
    out["total"] = round(before - started_at, 3)
    out["cpu_s"] = round(marks[-1].cpu_s, 3) if marks else 0.0
    return out


def gather(traces: dict[str, Path], started_at: dict[str, float]) -> dict[str, Any]:
    """``summary.json``'s ``start_up_s``: :func:`stage_seconds` of every process whose trace
    file (``traces``, by process) was written, from when it was started (``started_at``)."""
    return {name: stage_seconds(read_marks(path), started_at=started_at[name])
            for name, path in traces.items() if path.is_file()}

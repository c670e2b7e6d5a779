"""``porpoise log retime LOG --out NEW``: a lockstep log in simulated time.

A lockstep HIL run logs wall-clock time: how fast the two nodes ping-ponged, not the
100 us loop the run simulates. This module gives every frame of such a log the time of its
loop cycle ``k`` instead. The frames are taken in the order of their logged times (the
log's own order where it is chronological; candump in the emulated VM wrote about 1 line in
1 600 after a later frame, e.g. an answer before the SensorData it echoes), then:

* a SensorData frame opens cycle ``k``, its 16-bit ``SensorData_CycleIndex`` unwrapped
  (each index is taken as the nearest successor of the previous one: a step of 1 to 32 767
  modulo 65 536 moves on, frames lost on the way leave their cycles empty; a repeated index
  is a duplicate within the same cycle; a step back is an error);
* an ActuatorCmd takes the cycle it echoes, which must be the newest SensorData's (the
  lockstep answer) or a later one (its SensorData lost by the logger: the answer then
  opens that cycle, 1 us after its start); an echo of an earlier cycle is a realtime
  ECU's lag, and an error;
* every other frame (PlantTruth, EcuStatus, RunControl, CalibrationId, a frame of
  another database) takes the cycle of the newest SensorData before it.

A frame's time is ``t0 + k * period + rank * FRAME_STEP_US``: the SensorData at the cycle's
start (rank 0), the frames after it in their logged order 1 us apart (the answer usually
+1 us, PlantTruth +2 us), at most ``period - 1`` of them before the next SensorData. The
frames before the first SensorData (START, CalibrationId) take the cycles before it, one
each, in order. ``t0`` is the time of cycle 0: the first SensorData's logged time, in whole
microseconds, minus its cycle times the period. The period is the DBC's
``GenMsgCycleTimeUs`` of SensorData. The times increase strictly in the order of the
frames, so the result retimes to itself.

Channel, identifier, data, flags and direction of every frame are kept; python-can reads
the log (:class:`can.LogReader`) and writes the new one with the writer of its extension
(:class:`can.Logger`), which may differ from the input's.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from enum import Enum
from itertools import pairwise
from pathlib import Path
from typing import Any

import can
from can.io.blf import BLFParseError
from cantools.database.can import Database

from can_dbc import Frame, load_database
from can_dbc.database import cycle_time_us, message
from hil.errors import HilError
from hil.frames.codec import loop_codec
from hil.frames.run_control import LoopMode, RunCommand, decode_raw
from hil.logs.replay import require_log_support

FRAME_STEP_US = 1
"""Time between two consecutive frames of one cycle in the retimed log [us]."""

CYCLE_INDEX_MODULUS = 1 << 16
"""SensorData_CycleIndex and ActuatorCmd_CycleEcho are 16 bit."""

SIM_TIME_SUFFIX = "-sim"
"""``can.log`` in simulated time is ``can-sim.log``."""

US_PER_S = 1_000_000


class RetimeError(HilError):
    """A log cannot be put in simulated time."""


class NoSensorDataError(RetimeError):
    """The log holds no SensorData frame, so it has no cycles."""


class NotLockstepError(RetimeError):
    """The log's commands do not answer the newest sample: a realtime run."""


class CycleOrderError(RetimeError):
    """The log's cycles go back, or too many frames crowd one cycle."""


class Role(Enum):
    """What a frame is to the timeline."""

    SENSOR = "opens its cycle"
    ANSWER = "answers the newest cycle"
    FOLLOWER = "follows the newest SensorData"


@dataclass(frozen=True)
class Tag:
    """A frame's role and, for SensorData and ActuatorCmd, its 16-bit cycle index."""

    role: Role
    index: int = 0


@dataclass(frozen=True)
class Slot:
    """Where a frame goes: its unwrapped cycle and its rank within the cycle."""

    cycle: int
    rank: int

    def time_us(self, period_us: int) -> int:
        """Time after cycle 0 [us]."""
        return self.cycle * period_us + self.rank * FRAME_STEP_US


def signed_step(index: int, previous: int) -> int:
    """The step from ``previous`` to ``index`` (16-bit indices), in -32 768..32 767."""
    half = CYCLE_INDEX_MODULUS // 2
    return (index - previous + half) % CYCLE_INDEX_MODULUS - half


def place(tags: Sequence[Tag], *, period_us: int) -> list[Slot]:
    """The slot of every frame (see the module docstring).

    Raises
    ------
    NoSensorDataError
        No tag is a SensorData.
    NotLockstepError
        An ActuatorCmd before the first SensorData, or one that echoes an earlier cycle
        than the newest SensorData's.
    CycleOrderError
        A SensorData index that steps back, or more than ``period_us - 1`` frames after
        one SensorData before the next.
    """
    first = next((i for i, t in enumerate(tags) if t.role is Role.SENSOR), None)
    if first is None:
        raise NoSensorDataError("expected SensorData frames (the loop's cycles), got none")
    if any(t.role is Role.ANSWER for t in tags[:first]):
        i = next(i for i, t in enumerate(tags[:first]) if t.role is Role.ANSWER)
        raise NotLockstepError(f"frame {i}: expected the first ActuatorCmd after the first "
                               "SensorData (a lockstep log), got one before it")
    cycle = tags[first].index
    slots = [Slot(cycle - first + i, 0) for i in range(first)]
    slots.append(Slot(cycle, 0))
    rank, max_rank = 0, (period_us - 1) // FRAME_STEP_US
    for i in range(first + 1, len(tags)):
        tag = tags[i]
        newest = cycle % CYCLE_INDEX_MODULUS
        step = 0 if tag.role is Role.FOLLOWER else signed_step(tag.index, newest)
        if step < 0 and tag.role is Role.ANSWER:
            raise NotLockstepError(
                f"frame {i}: expected an ActuatorCmd echoing the newest SensorData cycle "
                f"{newest} or a later one (a lockstep log), got echo {tag.index}: a realtime "
                "run's log has no simulated time")
        if step:  # a SensorData, or an answer whose SensorData the log lost: a later cycle
            _check_step(i, tag.index, newest, step=step, rank=rank, max_rank=max_rank)
            cycle, rank = cycle + step, int(tag.role is Role.ANSWER)
        else:
            rank += 1
        slots.append(Slot(cycle, rank))
    return slots


def _check_step(i: int, index: int, newest: int, *, step: int, rank: int,
                max_rank: int) -> None:
    if step < 0:
        raise CycleOrderError(
            f"frame {i}: expected SensorData cycle indices that move on (1 to 32767 after "
            f"the previous modulo 65536) or repeat, got {index} after {newest}: reordered "
            "frames, or several runs in one log")
    if rank > max_rank:
        raise CycleOrderError(
            f"frame {i}: expected at most {max_rank} frames between two SensorData frames "
            f"(one cycle), got {rank} after cycle {newest}")


def sensor_period_us(db: Database) -> int:
    """SensorData's cycle time in the DBC [us] (``GenMsgCycleTimeUs``)."""
    period = cycle_time_us(message(db, Frame.SENSOR_DATA))
    if not period:
        raise RetimeError("expected a cycle time on SensorData in the DBC "
                          f"(GenMsgCycleTimeUs), got {period!r}")
    return period


def tag_frames(frames: Sequence[can.Message], db: Database) -> list[Tag]:
    """Each frame's :class:`Tag` (by identifier and length, as the DBC gives them).

    Raises
    ------
    NotLockstepError
        A RunControl START for the realtime mode.
    """
    codec = loop_codec(db)
    run_ctl = message(db, Frame.RUN_CONTROL)
    tags = []
    for i, m in enumerate(frames):
        ident, size = (None if m.is_extended_id or m.is_error_frame or m.is_remote_frame
                       else m.arbitration_id), len(m.data)
        if ident == codec.sensor_id and size == codec.sensor_dlc:
            tags.append(Tag(Role.SENSOR, codec.decode_sensor(m.data).cycle))
        elif ident == codec.actuator_id and size == codec.actuator_dlc:
            tags.append(Tag(Role.ANSWER, codec.decode_actuator(m.data).cycle_echo))
        else:
            if ident == run_ctl.frame_id and size == run_ctl.length:
                _refuse_realtime(i, decode_raw(run_ctl, m.data))
            tags.append(Tag(Role.FOLLOWER))
    return tags


def _refuse_realtime(i: int, fields: Mapping[str, int]) -> None:
    if (fields["RunControl_Command"] == RunCommand.START
            and fields["RunControl_Mode"] == LoopMode.REALTIME):
        raise NotLockstepError(f"frame {i}: expected a lockstep run, got a RunControl START "
                               "of mode REALTIME: a realtime run's log has no simulated time")


@dataclass(frozen=True)
class RetimeReport:
    """What ``porpoise log retime --json`` prints."""

    log: str
    out: str
    frames: int
    cycles: int  # last cycle - first cycle + 1
    first_cycle: int  # unwrapped: the first SensorData's index
    last_cycle: int
    period_us: int
    span_before_s: float  # last frame's time - first frame's, as logged
    span_after_s: float  # the same in simulated time
    lines_out_of_time: int  # frames logged after a later one (taken in time order)

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        return asdict(self)


def read_frames(path: Path) -> list[can.Message]:
    """Every frame of a log python-can reads."""
    if not path.is_file():
        raise RetimeError(f"{path}: expected a log file, found none")
    require_log_support(path)
    frames: list[can.Message] = []
    try:
        with can.LogReader(str(path)) as reader:
            frames.extend(reader)
    except (ValueError, OSError, EOFError, BLFParseError) as exc:
        raise RetimeError(f"{path}: expected a log python-can reads, got an error after "
                          f"frame {len(frames)}: {exc}") from exc
    return frames


@dataclass(frozen=True)
class Timeline:
    """A log in simulated time (:func:`retimed`)."""

    frames: list[can.Message]  # copies, with their simulated timestamps
    slots: list[Slot]
    sensor_cycles: list[int]  # the unwrapped cycle of every SensorData, in order
    period_us: int


def in_time_order(frames: Sequence[can.Message]) -> list[can.Message]:
    """``frames`` by their logged time (a stable sort: the log's order where times tie)."""
    return sorted(frames, key=lambda m: m.timestamp)


def lines_out_of_time(frames: Sequence[can.Message]) -> int:
    """How many frames were logged after a later one."""
    return sum(b.timestamp < a.timestamp for a, b in pairwise(frames))


def retimed(frames: Sequence[can.Message], *, db: Database) -> Timeline:
    """Copies of ``frames``, already in time order (:func:`in_time_order`), with their
    simulated times (see the module docstring)."""
    period = sensor_period_us(db)
    tags = tag_frames(frames, db)
    slots = place(tags, period_us=period)
    sensors = [i for i, t in enumerate(tags) if t.role is Role.SENSOR]
    t0_us = round(frames[sensors[0]].timestamp * US_PER_S) - slots[sensors[0]].time_us(period)
    out = []
    for m, slot in zip(frames, slots, strict=True):
        c = copy.copy(m)
        c.timestamp = (t0_us + slot.time_us(period)) / US_PER_S
        out.append(c)
    return Timeline(frames=out, slots=slots, sensor_cycles=[slots[i].cycle for i in sensors],
                    period_us=period)


def retime(log: Path, *, out: Path, db: Database | None = None) -> RetimeReport:
    """Write ``log`` in simulated time to ``out`` (see the module docstring).

    Parameters
    ----------
    log, out : Path
        A lockstep log python-can reads; the new log, in the format of its extension.
    db : Database, optional
        The DBC (default: the packaged one), for the identifiers and SensorData's period.

    Raises
    ------
    RetimeError
        An unreadable log, ``out`` the same file as ``log``, no SensorData, a realtime log,
        cycles out of order (:class:`NoSensorDataError`, :class:`NotLockstepError`,
        :class:`CycleOrderError`).
    """
    db = db or load_database()
    if out.resolve() == log.resolve():
        raise RetimeError(f"{out}: expected a new file for the retimed log, got the input")
    require_log_support(out)
    logged = read_frames(log)
    frames = in_time_order(logged)
    timeline = retimed(frames, db=db)
    _write(timeline.frames, out)
    first, last = timeline.sensor_cycles[0], timeline.sensor_cycles[-1]
    return RetimeReport(
        log=str(log), out=str(out), frames=len(frames), cycles=last - first + 1,
        first_cycle=first, last_cycle=last, period_us=timeline.period_us,
        span_before_s=frames[-1].timestamp - frames[0].timestamp,
        span_after_s=timeline.frames[-1].timestamp - timeline.frames[0].timestamp,
        lines_out_of_time=lines_out_of_time(logged))


def _write(frames: Sequence[can.Message], out: Path) -> None:
    try:
        writer = can.Logger(str(out))
    except ValueError as exc:
        raise RetimeError(f"{out}: expected an extension python-can writes (.log .asc .blf "
                          f".trc .csv .mf4, optionally .gz), got {exc}") from exc
    with writer:
        for m in frames:
            writer.on_message_received(m)


def sim_time_path(log: Path) -> Path:
    """``can.log`` -> ``can-sim.log``; ``run.log.gz`` -> ``run-sim.log.gz``."""
    ext = log.suffix
    if ext == ".gz":
        ext = Path(log.stem).suffix + ext
    stem = log.name[:len(log.name) - len(ext)]
    return log.with_name(f"{stem}{SIM_TIME_SUFFIX}{ext}")


def sim_time_log(out: Path, summary: Mapping[str, Any], *,
                 progress: Callable[[str], None]) -> dict[str, str | None]:
    """For :func:`hil.run.finish.finish_run`: the run's log in simulated time beside it.

    Returns ``{"log_sim_time": path}`` for the summary, or ``{}`` when the summary names no
    log (the plant process's own). The log is the file the summary names, or the file of
    that name in the run folder ``out`` (where the loop ran in the VM, its paths differ).
    A log that is not lockstep after all (an answer that came after the plant gave up on
    it and moved on: the run then also has a missing command) has no simulated time:
    ``{"log_sim_time": None, "log_sim_time_error": why}``, and the run's other checks are
    still made and reported.
    """
    if "log" not in summary:
        return {}
    log = Path(summary["log"])
    if not log.is_file():
        log = out / log.name
    progress(f"the CAN log in simulated time: {sim_time_path(log).name}")
    try:
        return {"log_sim_time": retime(log, out=sim_time_path(log)).out}
    except RetimeError as exc:
        progress(f"no log in simulated time: {exc}")
        return {"log_sim_time": None, "log_sim_time_error": str(exc)}

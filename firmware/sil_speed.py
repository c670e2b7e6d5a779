"""``porpoise sil``'s comparisons of the speed input at its limits (:mod:`firmware.sil`).

The driver's VehicleSpeed records run a whole scheduled ECU on one swept run
(:mod:`firmware.sil_sched_model`), so the speed input's limits run through the library
(ctypes): :class:`firmware.speed_binding.CSpeed` (``porpoise_speed.c`` alone)
against :mod:`firmware_model.speed_input`, and the scheduled ECU's VehicleSpeed entry point
and 10 ms task (:class:`firmware.speed_binding.CScheduledEcu`, the compiled-in schedule)
against the model's receiver (:func:`hil.frames.codec.check_loop_frame` on a receiver of
its own), speed input, table fill (:mod:`firmware_model.schedule_fill`) and running table
(:meth:`ScheduledCalibration.table_at` at the fill's running speed: these paths fill no
table, which only the slices after accepted SensorData frames do). Every limit is
driven at ``limit - 1``, ``limit`` and ``limit + 1``
(:func:`firmware.sil_boundaries.around`), each read from its constant: the plausible
maximum :data:`SPEED_MAX_COUNTS`, the step :data:`SPEED_STEP_MAX_COUNTS` per tick since the
last valid frame, the timeout :data:`SPEED_TIMEOUT_TICKS` and the tick count's saturation
:data:`TICKS_MAX`.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field

from can_dbc import Frame, load_database
from can_dbc.database import e2e_data_id, message
from firmware.binding import struct_fields
from firmware.sil import Comparison
from firmware.sil_boundaries import around
from firmware.speed_binding import CScheduledEcu, CSpeed
from firmware_model.cal_layout import flat_fields
from firmware_model.e2e import protect, rx_state
from firmware_model.schedule_artefact import shipped_schedule
from firmware_model.schedule_fill import FillSlot, fill_reset, fill_state
from firmware_model.speed_input import (
    SPEED_MAX_COUNTS,
    SPEED_STEP_MAX_COUNTS,
    SPEED_TIMEOUT_TICKS,
    TICKS_MAX,
    SpeedSlot,
    SpeedVerdict,
    speed_frame,
    speed_reset,
    speed_state,
    speed_tick,
)
from hil.frames.codec import check_loop_frame, loop_codec
from hil.nodes.ecu import MAX_LOST_IN_A_ROW, supervisor_limits

MIDDLE = SPEED_MAX_COUNTS // 2
"""Where the step trials start: a step limit and one count more either way stays within
0..SPEED_MAX_COUNTS for every tick count they use."""

Op = tuple[str, int]
"""One call: ``("reset", counts)``, ``("frame", counts)`` or ``("tick", 0)``."""


def input_script() -> list[Op]:
    """The speed input's calls: the maximum before and after the first valid frame; the
    step limit after 0 .. :data:`SPEED_TIMEOUT_TICKS` + 1 ticks, either way; the timeout;
    the tick count's saturation, and frames while stale."""
    first = shipped_schedule().speeds[0]
    ops: list[Op] = []
    for v in around(SPEED_MAX_COUNTS):
        ops += [("reset", first), ("frame", v), ("frame", v)]
    for ticks in range(SPEED_TIMEOUT_TICKS + 2):
        limit = SPEED_STEP_MAX_COUNTS * (ticks + 1)
        for sign in (1, -1):
            for step in around(limit):
                ops += [("reset", first), ("frame", MIDDLE), *[("tick", 0)] * ticks,
                        ("frame", MIDDLE + sign * step)]
    for ticks in (*around(SPEED_TIMEOUT_TICKS), SPEED_TIMEOUT_TICKS + 2, *around(TICKS_MAX)):
        ops += [("reset", first), ("frame", MIDDLE), *[("tick", 0)] * ticks,
                ("frame", SPEED_MAX_COUNTS + 1), ("frame", MIDDLE + 1), ("tick", 0)]
    return ops


def compare_speed_input() -> Comparison:
    """:func:`input_script` through ``porpoise_speed.c`` and the model: every verdict and
    the whole state after every call."""
    ops = input_script()
    c = CSpeed(ops[0][1])
    model = speed_state(ops[0][1])
    bad = []
    for i, (op, v) in enumerate(ops):
        got = want = 0
        if op == "reset":
            c.reset(v)
            speed_reset(model, v)
        elif op == "frame":
            got, want = c.frame(v), int(speed_frame(model, v))
        else:
            c.tick()
            speed_tick(model)
        if got != want or c.state().tolist() != model.tolist():
            bad.append(i)
    return Comparison("speed", "input", len(ops), len(bad), bad[0] if bad else None,
                      {"implausible_seen": sum(1 for op, v in ops if op == "frame"
                                               and v > SPEED_MAX_COUNTS)})


@dataclass
class _SpeedSender:
    """VehicleSpeed payloads as the plant sends them, faults on request."""

    data_id: int
    counter: int = 0
    payloads: list[tuple[bytes, bool]] = field(default_factory=list)

    def send(self, counts: int, *, crc_xor: int = 0, dlc: int | None = None,
             in_run: bool = True) -> None:
        data = bytearray(4)
        data[2:4] = int(counts).to_bytes(2, "little")
        protect(self.data_id, data, self.counter)
        data[0] ^= crc_xor
        self.counter = (self.counter + 1) % 15
        self.payloads.append((bytes(data[:dlc] if dlc is not None else data), in_run))


def ecu_script(data_id: int) -> Iterator[tuple[str, bytes, bool]]:
    """The scheduled ECU's speed events: frames across the plausible maximum and the step
    limit, outside a run, with a bad CRC or DLC, counter jumps, and the timeout in 10 ms
    ticks; ``("reset" | "tick" | "frame", payload, in_run)``."""
    first = shipped_schedule().speeds[0]
    tx = _SpeedSender(data_id)
    for v in (*around(SPEED_MAX_COUNTS), first + SPEED_STEP_MAX_COUNTS + 1):
        tx.send(v)
    tx.send(first + SPEED_STEP_MAX_COUNTS, in_run=False)
    tx.send(first + SPEED_STEP_MAX_COUNTS, crc_xor=1)
    tx.send(first + SPEED_STEP_MAX_COUNTS, dlc=3)
    for step in around(SPEED_STEP_MAX_COUNTS):
        tx.send(first + step)
    tx.counter = (tx.counter + MAX_LOST_IN_A_ROW + 1) % 15  # one frame lost too many
    tx.send(first)
    yield ("reset", b"", True)
    for data, in_run in tx.payloads:
        yield ("frame", data, in_run)
    for _ in range(SPEED_TIMEOUT_TICKS + 2):
        yield ("tick", b"", True)
    yield ("reset", b"", True)


def compare_scheduled_ecu() -> Comparison:
    """:func:`ecu_script` through ``porpoise_ecu_on_speed_frame`` and
    ``porpoise_ecu_on_status_tick`` against the model: every receive code, the speed
    input's state, the table fill's state and every field of the table the controller runs
    on (the running table's: neither path computes a table, so the held speed reaches it
    only through SensorData frames' slices, which the driver's scheduled records compare)."""
    sched = shipped_schedule()
    db = load_database()
    data_id = e2e_data_id(message(db, Frame.VEHICLE_SPEED))
    size = message(db, Frame.VEHICLE_SPEED).length
    codec = loop_codec()
    c = CScheduledEcu(supervisor_limits(sched.points[0]), sensor_data_id=codec.sensor_data_id,
                      actuator_data_id=codec.actuator_data_id,
                      max_delta_counter=MAX_LOST_IN_A_ROW)
    speed, rx = speed_state(sched.speeds[0]), rx_state()
    fill = fill_state(sched.speeds[0])
    bad, n = [], 0
    for i, (op, data, in_run) in enumerate(ecu_script(int(data_id or 0))):
        got = want = 0
        if op == "reset":
            c.reset()
            speed_reset(speed, sched.speeds[0])
            fill_reset(fill, sched.speeds[0])
            rx[:] = rx_state()
        elif op == "tick":
            c.status_tick()
            speed_tick(speed)
        else:
            got = c.on_speed_frame(data, in_run=in_run)
            want = check_loop_frame(rx, int(data_id or 0), MAX_LOST_IN_A_ROW, size, data)
            if want <= 1 and in_run:
                speed_frame(speed, int.from_bytes(data[2:4], "little"))
        table = flat_fields(sched.table_at(int(fill[FillSlot.ACTIVE])).c_values(
            hash32=sched.hash32))
        if (got != want or c.speed().tolist() != speed.tolist()
                or c.fill().tolist() != fill.tolist() or struct_fields(c.table()) != table):
            bad.append(i)
        n = i + 1
    return Comparison("speed", "scheduled ECU", n, len(bad), bad[0] if bad else None,
                      {"held_at_end": int(speed[SpeedSlot.HELD]),
                       "verdicts": [v.name for v in SpeedVerdict]})


def speed_comparisons() -> list[Comparison]:
    """Both comparisons of this module."""
    return [compare_speed_input(), compare_scheduled_ecu()]


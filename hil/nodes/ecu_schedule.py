"""A scheduled ECU's speed side: its tables, its speed input, its EcuSpeed frame.

:class:`EcuSchedule` is what :class:`hil.nodes.ecu.EcuNode` holds when it runs a speed
schedule: the schedule's integer tables, the speed input's state
(:mod:`firmware_model.speed_input`) and the table fill's
(:mod:`firmware_model.schedule_fill`): a valid VehicleSpeed frame only moves the held speed;
after each answered SensorData frame the node runs a slice (:meth:`EcuSchedule.after_frames`),
and the slice that completes a fill hands it the coefficients at the fill's speed
(:func:`~firmware_model.schedule_cal.coefficients_at`), which it steps on from the next
frame. It ticks it every 10 ms and sends what :meth:`EcuSchedule.status_payload` encodes.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from cantools.database.can import Message

from firmware_model.calibration import FixedCoefficients
from firmware_model.schedule_cal import ScheduledCalibration, ScheduleTables, coefficients_at
from firmware_model.schedule_fill import (
    FillSlot,
    fill_reset,
    fill_slices,
    fill_state,
    slices_to_switch,
)
from firmware_model.speed_input import (
    SpeedSlot,
    SpeedVerdict,
    speed_frame,
    speed_reset,
    speed_state,
    speed_tick,
)
from hil.frames.codec import SPEED_SIZE, unpack_speed

COUNTER_WIRE_MODULO = 4096
"""The EcuSpeed frame carries the counters' low 12 bits."""


@dataclass
class EcuSchedule:
    """The tables and speed input of a scheduled ECU (see the module docstring)."""

    schedule: ScheduledCalibration
    speed: np.ndarray = field(init=False)  # the speed input's state, indexed by SpeedSlot
    fill: np.ndarray = field(init=False)  # the table fill's state, indexed by FillSlot
    tables: ScheduleTables = field(init=False)
    base: FixedCoefficients = field(init=False)

    def __post_init__(self) -> None:
        self.speed = speed_state(self.first_speed)
        self.fill = fill_state(self.first_speed)
        self.tables = self.schedule.tables()
        self.base = self.schedule.points[0].coefficients()
        self._first = coefficients_at(self.tables, self.first_speed, self.base)
        self._warm_up()

    def _warm_up(self) -> None:
        """Compile (or load) the speed path now, not at the run's first VehicleSpeed: in the
        emulated VM a first compile there outlasted the plant's reply timeout."""
        scratch = speed_state(self.first_speed)
        speed_frame(scratch, self.first_speed)
        speed_tick(scratch)
        fill = fill_state(self.first_speed)
        fill_slices(fill, self.first_speed, 1)
        slices_to_switch(fill, self.first_speed)
        unpack_speed(bytearray(SPEED_SIZE))

    @property
    def first_speed(self) -> int:
        """The speed held before a run's first valid VehicleSpeed [counts]: the first
        grid speed."""
        return self.schedule.speeds[0]

    @property
    def held(self) -> int:
        """The speed the speed input holds [counts] (the next fill's)."""
        return int(self.speed[SpeedSlot.HELD])

    @property
    def running(self) -> int:
        """The speed of the table the controller runs [counts]."""
        return int(self.fill[FillSlot.ACTIVE])

    def coefficients(self) -> FixedCoefficients:
        """The coefficients the firmware runs: the table at :attr:`running`."""
        return coefficients_at(self.tables, self.running, self.base)

    def reset(self) -> FixedCoefficients:
        """A run's START or RESET: the first grid speed held, its table running (the first
        point's, kept from the start), no fill."""
        speed_reset(self.speed, self.first_speed)
        fill_reset(self.fill, self.first_speed)
        return self._first

    def on_frame(self, counts: int) -> SpeedVerdict:
        """A valid VehicleSpeed in a run: the speed input's verdict (the table follows in
        the next frames' slices)."""
        return SpeedVerdict(speed_frame(self.speed, counts))

    def after_frames(self, n: int = 1) -> FixedCoefficients | None:
        """``n`` answered SensorData frames' slices: the new coefficients when one completed
        a fill, else ``None``."""
        if fill_slices(self.fill, self.held, n):
            return self.coefficients()
        return None

    def frames_to_switch(self) -> int:
        """Answered frames until the next switch of tables at the held speed (0: none
        due)."""
        return int(slices_to_switch(self.fill, self.held))

    def tick(self) -> None:
        """The 10 ms tick (timeout detection)."""
        speed_tick(self.speed)

    def status_payload(self, msg: Message) -> bytes:
        """The EcuSpeed frame ``msg``'s payload: held speed, stale flag, counters (their low
        12 bits)."""
        r = self.report()
        return msg.encode({
            "EcuSpeed_Held": r["held"], "EcuSpeed_Stale": r["stale"],
            "EcuSpeed_Timeouts": r["timeouts"] % COUNTER_WIRE_MODULO,
            "EcuSpeed_Implausible": r["implausible"] % COUNTER_WIRE_MODULO,
        }, scaling=False)

    def report(self) -> dict[str, int]:
        """The speed input's state for a run's report."""
        sp = self.speed
        return {"held": int(sp[SpeedSlot.HELD]), "stale": int(sp[SpeedSlot.STALE]),
                "timeouts": int(sp[SpeedSlot.TIMEOUTS]),
                "implausible": int(sp[SpeedSlot.IMPLAUSIBLE])}

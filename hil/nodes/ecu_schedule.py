"""A scheduled ECU's speed side: its tables, its speed input, its EcuSpeed frame.

:class:`EcuSchedule` is what :class:`hil.nodes.ecu.EcuNode` holds when it runs a speed
schedule: the schedule's integer tables, the speed input's state
(:mod:`firmware_model.speed_input`) and the coefficients at the held speed
(:func:`~firmware_model.schedule_cal.coefficients_at`). The node asks it for the
coefficients after a reset and after each valid VehicleSpeed frame, ticks it every 10 ms and
sends what :meth:`EcuSchedule.status_payload` encodes.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from cantools.database.can import Message

from firmware_model.calibration import FixedCoefficients
from firmware_model.schedule_cal import ScheduledCalibration, ScheduleTables, coefficients_at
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
    tables: ScheduleTables = field(init=False)
    base: FixedCoefficients = field(init=False)

    def __post_init__(self) -> None:
        self.speed = speed_state(self.first_speed)
        self.tables = self.schedule.tables()
        self.base = self.schedule.points[0].coefficients()
        self._warm_up()

    def _warm_up(self) -> None:
        """Compile (or load) the speed path now, not at the run's first VehicleSpeed: in the
        emulated VM a first compile there outlasted the plant's reply timeout."""
        scratch = speed_state(self.first_speed)
        speed_frame(scratch, self.first_speed)
        speed_tick(scratch)
        unpack_speed(bytearray(SPEED_SIZE))

    @property
    def first_speed(self) -> int:
        """The speed held before a run's first valid VehicleSpeed [counts]: the first
        grid speed."""
        return self.schedule.speeds[0]

    @property
    def held(self) -> int:
        """The speed the tables are at [counts]."""
        return int(self.speed[SpeedSlot.HELD])

    def coefficients(self) -> FixedCoefficients:
        """The firmware's coefficients at the held speed."""
        return coefficients_at(self.tables, self.held, self.base)

    def reset(self) -> FixedCoefficients:
        """A run's START or RESET: the first grid speed held, its coefficients."""
        speed_reset(self.speed, self.first_speed)
        return self.coefficients()

    def on_frame(self, counts: int) -> FixedCoefficients | None:
        """A valid VehicleSpeed in a run: the new coefficients when the held speed changed,
        else ``None`` (the same speed, or refused as implausible)."""
        if speed_frame(self.speed, counts) == SpeedVerdict.CHANGED:
            return self.coefficients()
        return None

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

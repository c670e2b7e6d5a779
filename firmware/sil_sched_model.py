"""The model of a scheduled ECU's receive path, for the SIL and PIL comparisons.

:class:`ModelScheduledEcu` is :class:`~firmware.sil_model.ModelEcu` scheduled on a
:class:`~firmware_model.schedule_cal.ScheduledCalibration`, as :class:`hil.nodes.ecu.EcuNode`
runs one: a VehicleSpeed receiver of its own (DLC and E2E, refusals counted with the
SensorData ones), the speed input (:mod:`firmware_model.speed_input`), and the table fill
(:mod:`firmware_model.schedule_fill`): one slice after each accepted SensorData frame, the
firmware stepping on ``coefficients_at`` at the fill's running speed. The C counterpart is
:class:`firmware.speed_binding.CScheduledEcu` (and the driver's scheduled ECU).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from can_dbc import Frame, load_database
from can_dbc.database import e2e_data_id, message
from firmware.sil_model import ModelEcu
from firmware_model.e2e import rx_state
from firmware_model.fixed import count_up
from firmware_model.schedule_cal import ScheduledCalibration, coefficients_at
from firmware_model.schedule_fill import FillSlot, fill_reset, fill_slice, fill_state
from firmware_model.speed_input import SpeedSlot, speed_frame, speed_reset, speed_state, speed_tick
from hil.frames.acceptance import MAX_LOST_IN_A_ROW
from hil.frames.codec import RxCode, check_loop_frame

_SPEED = message(load_database(), Frame.VEHICLE_SPEED)
SPEED_DATA_ID, SPEED_DLC = e2e_data_id(_SPEED), _SPEED.length


@dataclass
class ModelScheduledEcu(ModelEcu):
    """See the module docstring."""

    sched: ScheduledCalibration | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.sched is None:
            raise ValueError("a scheduled model ECU needs its schedule, got None")
        self.tables = self.sched.tables()
        self.base = self.sched.points[0].coefficients()
        self.speed = speed_state(self.sched.speeds[0])
        self.fill = fill_state(self.sched.speeds[0])
        self.speed_rx = rx_state()
        self._use()

    def _use(self) -> None:
        self.k = coefficients_at(self.tables, int(self.fill[FillSlot.ACTIVE]), self.base)
        self._args = (*self._args[:5], self.k, self._args[6])

    @property
    def held(self) -> int:
        """The speed the speed input holds [counts]."""
        return int(self.speed[SpeedSlot.HELD])

    def reset(self) -> None:
        """As a scheduled :meth:`hil.nodes.ecu.EcuNode.reset`."""
        super().reset()
        assert self.sched is not None
        speed_reset(self.speed, self.sched.speeds[0])
        fill_reset(self.fill, self.sched.speeds[0])
        self.speed_rx[:] = rx_state()
        self._use()

    def on_sensor_frame(self, data: bytes) -> tuple[int, bytes]:
        """One SensorData payload, then (accepted) one slice of the table fill."""
        code, out = super().on_sensor_frame(data)
        if code <= RxCode.OK_SOME_LOST and fill_slice(self.fill, self.held):
            self._use()
        return code, out

    def on_speed_frame(self, data: bytes, *, in_run: bool) -> int:
        """One VehicleSpeed payload: its RxCode (a refusal counted); in a run a valid one
        goes to the speed input."""
        code = int(check_loop_frame(self.speed_rx, SPEED_DATA_ID, MAX_LOST_IN_A_ROW, SPEED_DLC,
                                    bytearray(data)))
        if code > RxCode.OK_SOME_LOST:
            i = code - RxCode.BAD_DLC
            self.rejected[i] = count_up(self.rejected[i])
        elif in_run:
            speed_frame(self.speed, int.from_bytes(data[2:4], "little"))
        return code

    def status_tick(self) -> None:
        """The 10 ms task: the speed input's tick."""
        speed_tick(self.speed)

    def fill_values(self) -> np.ndarray:
        """The fill's state (:class:`~firmware_model.schedule_fill.FillSlot` order)."""
        return self.fill.copy()

"""The C speed schedule from Python (ctypes): ``porpoise_sched_check`` and
``porpoise_sched_at`` on a :class:`~firmware_model.schedule_cal.ScheduledCalibration`.

:class:`CSchedule` holds the grid and every point's ``porpoise_cal_t`` (filled from
:meth:`~firmware_model.schedule_cal.ScheduledCalibration.c_points`) and one working table,
:attr:`CSchedule.table`, that :meth:`CSchedule.at` rewrites: a
:class:`~firmware.binding.CController` made on that table runs on whatever speed it was
last set to, as the ECU's controller does.
"""

from __future__ import annotations

import ctypes
from typing import Any

from numba.core import types as nb_types

from firmware.binding import CalStruct, _refused, cal_struct_of, library
from firmware_model.schedule_cal import ScheduledCalibration


class SchedStruct(ctypes.Structure):
    """``porpoise_sched_t``."""

    _fields_ = [("n", ctypes.c_uint32), ("speed", ctypes.POINTER(ctypes.c_uint16)),
                ("point", ctypes.POINTER(CalStruct))]


class CSchedule:
    """A schedule as the C firmware holds it, checked by ``porpoise_sched_check``.

    ``points`` (field values per point) and ``speeds`` default to ``sched``'s; tests pass
    tampered ones.

    Raises
    ------
    firmware.binding.CalibrationRefusedError
        If ``porpoise_sched_check`` refuses the schedule.
    """

    def __init__(self, sched: ScheduledCalibration | None = None, *,
                 speeds: list[int] | None = None,
                 points: list[dict[str, Any]] | None = None) -> None:
        self.lib = library()
        speeds = speeds if speeds is not None else list(sched.speeds) if sched else []
        points = points if points is not None else sched.c_points() if sched else []
        self.speeds = (ctypes.c_uint16 * len(speeds))(*speeds)
        self.points = (CalStruct * len(points))(*(cal_struct_of(p) for p in points))
        self.struct = SchedStruct(len(points), self.speeds, self.points)
        status = self.lib.porpoise_sched_check(ctypes.byref(self.struct))
        if status != 0:
            raise _refused("porpoise_sched_check", status)
        self.table = CalStruct()
        self.at(speeds[0])

    def at(self, speed: int) -> CalStruct:
        """``porpoise_sched_at``: the table at ``speed`` [counts] into :attr:`table`."""
        self.lib.porpoise_sched_at(ctypes.byref(self.struct), speed, ctypes.byref(self.table))
        return self.table

    @property
    def address(self) -> int:
        """The ``porpoise_sched_t``'s address (``porpoise_sched_at``'s first argument)."""
        return ctypes.addressof(self.struct)

    @property
    def table_address(self) -> int:
        """The working table's address (its last argument)."""
        return ctypes.addressof(self.table)


class CSchedAtFunction(nb_types.WrapperAddressProtocol):
    """``porpoise_sched_at`` as a first-class function for compiled numba loops:
    ``void(schedule address, uint16 speed, table address)`` (:mod:`hil.loop.c_loop`)."""

    def __init__(self) -> None:
        self.lib = library()

    def __call__(self, sched: int, speed: int, table: int) -> None:
        """The same call from Python (the pure-Python path, ``NUMBA_DISABLE_JIT=1``)."""
        self.lib.porpoise_sched_at(int(sched), int(speed), int(table))

    def __wrapper_address__(self) -> int:
        return int(ctypes.cast(self.lib.porpoise_sched_at, ctypes.c_void_p).value or 0)

    def signature(self) -> Any:
        return nb_types.void(nb_types.uint64, nb_types.uint16, nb_types.uint64)

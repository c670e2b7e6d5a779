"""The C speed input and the scheduled C ECU from Python (ctypes).

:class:`CSpeed` is a ``porpoise_speed_t`` (``firmware/include/porpoise_speed.h``, the C
port of :mod:`firmware_model.speed_input`): its functions on a struct mirrored field for
field (:class:`SpeedStruct`, its size checked against the library's), its state read and
written in the model's :class:`~firmware_model.speed_input.SpeedSlot` layout, so that C and
model states compare as int64 arrays.

:class:`CScheduledEcu` is a :class:`~firmware.binding.CEcu` made by
``porpoise_ecu_init_scheduled`` on a speed schedule (by default the compiled-in one,
``porpoise_schedule``): its VehicleSpeed entry point (``porpoise_ecu_on_speed_frame``), its
10 ms task (``porpoise_ecu_on_status_tick``), and its speed input and working table read
back through ``porpoise_sil_ecu_speed``, its table fill through ``porpoise_sil_ecu_fill``.
"""

from __future__ import annotations

import ctypes
import functools
from typing import Any

import numpy as np

from firmware import CFirmwareError
from firmware.binding import (
    CalStruct,
    CEcu,
    StateImportError,
    _EcuConfig,
    _Limits,
    _ptr,
    _refused,
    library,
    limits_array,
)
from firmware.schedule_binding import CSchedule, SchedStruct
from firmware_model.e2e import DEFAULT_MAX_NO_NEW_OR_REPEATED_DATA, DEFAULT_SYNC_COUNTER_INIT
from firmware_model.schedule_fill import FillSlot
from firmware_model.speed_input import SpeedSlot
from firmware_model.supervisor import SupervisorLimits


class SpeedStruct(ctypes.Structure):
    """``porpoise_speed_t``, in :class:`~firmware_model.speed_input.SpeedSlot` order."""

    _fields_ = [("held", ctypes.c_uint16), ("ticks", ctypes.c_uint8),
                ("valid_seen", ctypes.c_uint8), ("stale", ctypes.c_uint8),
                ("timeouts", ctypes.c_uint32), ("implausible", ctypes.c_uint32)]


_SLOTS = {SpeedSlot.HELD: "held", SpeedSlot.TICKS: "ticks", SpeedSlot.VALID_SEEN: "valid_seen",
          SpeedSlot.STALE: "stale", SpeedSlot.TIMEOUTS: "timeouts",
          SpeedSlot.IMPLAUSIBLE: "implausible"}
_BITS = {"held": 16, "ticks": 8, "valid_seen": 8, "stale": 8, "timeouts": 32,
         "implausible": 32}
_VP = ctypes.c_void_p


@functools.cache
def speed_library() -> ctypes.CDLL:
    """The SIL library with the speed functions declared and ``porpoise_speed_t``'s size
    checked against :class:`SpeedStruct`.

    Raises
    ------
    CFirmwareError
        If the two sizes differ.
    """
    lib = library()
    sigs: dict[str, tuple[Any, list[Any]]] = {
        "porpoise_speed_reset": (None, [_VP, ctypes.c_uint16]),
        "porpoise_speed_frame": (ctypes.c_int, [_VP, ctypes.c_uint16]),
        "porpoise_speed_tick": (None, [_VP]),
        "porpoise_ecu_init_scheduled": (ctypes.c_int, [_VP, _VP, _VP, _VP]),
        "porpoise_ecu_on_speed_frame": (ctypes.c_int, [_VP, ctypes.c_char_p, ctypes.c_uint32,
                                                       ctypes.c_int32]),
        "porpoise_ecu_on_status_tick": (None, [_VP]),
        "porpoise_sil_ecu_speed": (None, [_VP, _VP, _VP]),
        "porpoise_sil_ecu_fill": (None, [_VP, _VP]),
    }
    for name, (restype, argtypes) in sigs.items():
        fn = getattr(lib, name)
        fn.restype, fn.argtypes = restype, argtypes
    if lib.porpoise_sil_sizeof(3) != ctypes.sizeof(SpeedStruct):
        raise CFirmwareError(f"porpoise_speed_t is {lib.porpoise_sil_sizeof(3)} bytes in C, "
                             f"{ctypes.sizeof(SpeedStruct)} in the ctypes mirror")
    return lib


def speed_values(s: SpeedStruct) -> np.ndarray:
    """A ``porpoise_speed_t`` as int64 in :class:`~firmware_model.speed_input.SpeedSlot`
    order (the model's state array)."""
    return np.array([getattr(s, _SLOTS[slot]) for slot in SpeedSlot], np.int64)


class CSpeed:
    """A ``porpoise_speed_t`` and its three functions (see the module docstring)."""

    def __init__(self, initial_counts: int) -> None:
        self.lib = speed_library()
        self.struct = SpeedStruct()
        self.reset(initial_counts)

    def reset(self, initial_counts: int) -> None:
        """``porpoise_speed_reset``; ``initial_counts`` must fit uint16."""
        self.lib.porpoise_speed_reset(ctypes.byref(self.struct), initial_counts)

    def frame(self, counts: int) -> int:
        """``porpoise_speed_frame``: a :class:`~firmware_model.speed_input.SpeedVerdict`
        value; ``counts`` must fit uint16."""
        return int(self.lib.porpoise_speed_frame(ctypes.byref(self.struct), counts))

    def tick(self) -> None:
        """``porpoise_speed_tick``."""
        self.lib.porpoise_speed_tick(ctypes.byref(self.struct))

    def state(self) -> np.ndarray:
        """The state as the model's int64 array."""
        return speed_values(self.struct)

    def set_state(self, values: np.ndarray) -> None:
        """The reverse of :meth:`state`.

        Raises
        ------
        StateImportError
            If a value does not fit its C field.
        """
        v = [int(x) for x in np.asarray(values, np.int64).ravel()]
        names = [_SLOTS[slot] for slot in SpeedSlot]
        if len(v) != len(names) or any(not 0 <= x < 1 << _BITS[n] for x, n in zip(v, names,
                                                                               strict=True)):
            raise StateImportError(f"expected {len(names)} values fitting porpoise_speed_t, "
                                   f"got {v}")
        for x, n in zip(v, names, strict=True):
            setattr(self.struct, n, x)


def compiled_schedule() -> SchedStruct:
    """The compiled-in schedule (``porpoise_schedule``, the shipped one)."""
    return SchedStruct.in_dll(library(), "porpoise_schedule")


class CScheduledEcu(CEcu):
    """``porpoise_ecu_t`` made by ``porpoise_ecu_init_scheduled`` on ``schedule`` (a
    :class:`~firmware.schedule_binding.CSchedule`, or the compiled-in one by default).

    Raises
    ------
    firmware.binding.CalibrationRefusedError
        If the init refuses the schedule (``porpoise_sched_check``) or the limits.
    """

    def __init__(self, limits: SupervisorLimits | np.ndarray, *, sensor_data_id: int,
                 actuator_data_id: int, max_delta_counter: int,
                 schedule: CSchedule | None = None,
                 max_no_new_or_repeated_data: int = DEFAULT_MAX_NO_NEW_OR_REPEATED_DATA,
                 sync_counter_init: int = DEFAULT_SYNC_COUNTER_INIT) -> None:
        self.lib = speed_library()
        self.schedule = schedule  # kept alive: the C ECU points into it
        self.sched: SchedStruct = schedule.struct if schedule is not None else \
            compiled_schedule()
        self.cal = CalStruct()  # unused: the ECU runs its own working table
        self.limits = _Limits()
        self.lib.porpoise_sil_limits(ctypes.byref(self.limits), _ptr(limits_array(limits)))
        self.config = _EcuConfig(sensor_data_id, actuator_data_id, max_delta_counter,
                                 max_no_new_or_repeated_data, sync_counter_init)
        self.buf = ctypes.create_string_buffer(self.lib.porpoise_sil_sizeof(2))
        status = self.lib.porpoise_ecu_init_scheduled(
            self.buf, ctypes.byref(self.sched), ctypes.byref(self.limits),
            ctypes.byref(self.config))
        if status != 0:
            raise _refused("porpoise_ecu_init_scheduled", status)

    def on_speed_frame(self, data: bytes | bytearray, *, in_run: bool) -> int:
        """One VehicleSpeed payload (``porpoise_ecu_on_speed_frame``): its RxCode."""
        return int(self.lib.porpoise_ecu_on_speed_frame(self.buf, bytes(data), len(data),
                                                        1 if in_run else 0))

    def status_tick(self) -> None:
        """The 10 ms task (``porpoise_ecu_on_status_tick``)."""
        self.lib.porpoise_ecu_on_status_tick(self.buf)

    def speed(self) -> np.ndarray:
        """The speed input's state in the model's layout."""
        s, t = SpeedStruct(), CalStruct()
        self.lib.porpoise_sil_ecu_speed(self.buf, ctypes.byref(s), ctypes.byref(t))
        return speed_values(s)

    def fill(self) -> np.ndarray:
        """The table fill's state in the model's layout
        (:class:`~firmware_model.schedule_fill.FillSlot` order)."""
        out = np.zeros(len(FillSlot), np.int64)
        self.lib.porpoise_sil_ecu_fill(self.buf, out.ctypes.data)
        return out

    def table(self) -> CalStruct:
        """A copy of the table the controller runs on (the schedule's at the held speed)."""
        s, t = SpeedStruct(), CalStruct()
        self.lib.porpoise_sil_ecu_speed(self.buf, ctypes.byref(s), ctypes.byref(t))
        return t

"""The scheduled ECU's speed input: which vehicle speed its tables are interpolated at.

The ECU receives the ground speed in a ``VehicleSpeed`` frame every 10 ms (counts of
:data:`firmware_model.schedule_cal.SPEED_LSB_KMH`, E2E protected; the frame's CRC and counter
are checked first, as for every control frame, and a refused frame never reaches this
module). Its 10 ms task (the ECU's ``EcuStatus`` tick) runs :func:`speed_tick`. The rules:

* **plausible**: a speed above :data:`SPEED_MAX_COUNTS` (400 km/h), or one that differs
  from the held speed by more than :data:`SPEED_STEP_MAX_COUNTS` per 10 ms elapsed since the
  last valid frame (counted in ticks: a frame after a gap may have moved further), is
  refused and counted (``IMPLAUSIBLE``); the held speed stays;
* **timeout**: no valid frame for more than :data:`SPEED_TIMEOUT_TICKS` ticks (30 ms): the
  input is ``STALE`` and the entry counted (``TIMEOUTS``) once per episode; the next valid
  frame makes it fresh again;
* **fallback**: in both cases the firmware keeps the tables of the last valid speed (the
  tables stay continuous: no jump to a nominal design in the middle of a corner); before the
  first valid frame of a run the held speed is the schedule's first grid speed.

The state is one integer array indexed by :class:`SpeedSlot` (as ECU code would hold it: C
``porpoise_speed_t``); the functions are compiled and called by the ECU node
(:mod:`hil.nodes.ecu`) and mirrored bit for bit by ``firmware/src/porpoise_speed.c``.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np

from plant_sim.jit import jit

SPEED_MAX_COUNTS = 40_000
"""The highest plausible speed [counts]: 400 km/h (an F1 car's top speed is about 360)."""

SPEED_STEP_MAX_COUNTS = 400
"""The largest plausible change of the speed per 10 ms [counts]: 4 km/h, 111 m/s2 (11 g).
An F1 car brakes at 5 to 6 g; the shipped laps' resampled traces step by at most 269 counts
(7.6 g, Baku) and the longitudinal model's max-acceleration x3 by 194 (5.5 g)."""

SPEED_TIMEOUT_TICKS = 3
"""Ticks (10 ms) without a valid frame the input tolerates before it is stale (30 ms)."""

TICKS_MAX = 255
"""``SpeedSlot.TICKS`` saturates here (C ``uint8_t``)."""

COUNT_MODULO = 1 << 32
"""The counters wrap here (C ``uint32_t``; the EcuSpeed frame carries their low 12 bits)."""


class SpeedSlot(IntEnum):
    """Slots of the speed input's state array (:func:`speed_state`)."""

    HELD = 0  # the speed the tables are at [counts]
    TICKS = 1  # 10 ms ticks since the last valid frame (saturating at TICKS_MAX)
    VALID_SEEN = 2  # 1: a valid frame came since the reset
    STALE = 3  # 1: no valid frame for more than SPEED_TIMEOUT_TICKS ticks
    TIMEOUTS = 4  # entries into STALE since the reset
    IMPLAUSIBLE = 5  # frames refused as implausible since the reset


class SpeedVerdict(IntEnum):
    """:func:`speed_frame`'s result."""

    SAME = 0  # valid, the held speed unchanged
    CHANGED = 1  # valid, a new held speed: the tables are to be interpolated anew
    IMPLAUSIBLE = 2  # refused; the held speed stays


def speed_state(initial_counts: int) -> np.ndarray:
    """The state after a reset: holding ``initial_counts`` (the schedule's first grid
    speed), no frame seen, fresh, counters zero."""
    st = np.zeros(len(SpeedSlot), dtype=np.int64)
    speed_reset(st, initial_counts)
    return st


@jit
def speed_reset(st: np.ndarray, initial_counts: int) -> None:
    """Back to :func:`speed_state` in place (a run's START or RESET)."""
    st[:] = 0
    st[SpeedSlot.HELD] = initial_counts


@jit
def speed_frame(st: np.ndarray, counts: int) -> int:
    """A ``VehicleSpeed`` frame that passed its E2E check, carrying ``counts``.

    Returns
    -------
    int
        A :class:`SpeedVerdict` value.

    Scaling and overflow
    --------------------
    ``counts`` is the frame's uint16; the step limit is ``SPEED_STEP_MAX_COUNTS * (TICKS +
    1)`` with ``TICKS`` at most 255: at most 102 400, and the difference of two uint16 at
    most 65 535 in magnitude, so int32 holds both (C computes them in ``int32_t``).
    """
    step = counts - st[SpeedSlot.HELD]
    limit = SPEED_STEP_MAX_COUNTS * (st[SpeedSlot.TICKS] + 1)
    if counts > SPEED_MAX_COUNTS or (st[SpeedSlot.VALID_SEEN] == 1 and abs(step) > limit):
        st[SpeedSlot.IMPLAUSIBLE] = (st[SpeedSlot.IMPLAUSIBLE] + 1) % COUNT_MODULO
        return SpeedVerdict.IMPLAUSIBLE
    st[SpeedSlot.HELD] = counts
    st[SpeedSlot.TICKS] = 0
    st[SpeedSlot.VALID_SEEN] = 1
    st[SpeedSlot.STALE] = 0
    return SpeedVerdict.CHANGED if step != 0 else SpeedVerdict.SAME


@jit
def speed_tick(st: np.ndarray) -> None:
    """The 10 ms tick: one more tick since the last valid frame; ``STALE`` (counted once)
    when more than :data:`SPEED_TIMEOUT_TICKS` have passed.

    Scaling and overflow
    --------------------
    ``TICKS`` saturates at :data:`TICKS_MAX` (uint8); the counters wrap at 2^32 (uint32).
    """
    if st[SpeedSlot.TICKS] < TICKS_MAX:
        st[SpeedSlot.TICKS] += 1
    if st[SpeedSlot.TICKS] > SPEED_TIMEOUT_TICKS and st[SpeedSlot.STALE] == 0:
        st[SpeedSlot.STALE] = 1
        st[SpeedSlot.TIMEOUTS] = (st[SpeedSlot.TIMEOUTS] + 1) % COUNT_MODULO

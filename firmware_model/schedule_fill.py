"""When a scheduled ECU's controller switches to a new held speed's table.

The table at a speed (:func:`firmware_model.schedule_cal.coefficients_at`) costs about 5 000
instructions on the target (5 045 measured at most, 30 % of a 100 us period at 168 MHz), too
much for any one 100 us path. So the firmware never computes it in one call: it keeps two
tables, the one the controller runs and a second one it fills in :data:`FILL_SLICES` slices,
one after each accepted SensorData frame's answer (C ``porpoise_sched_slice``), and switches
the controller to the second when the last slice is done; the running table is untouched
until then. The rule, bit for bit in C (``firmware/src/porpoise_sched.c``):

* a slice with no fill in progress and the held speed not the running table's starts a fill
  at the held speed (and does its first part); a fill in progress does its next part;
* the :data:`FILL_SLICES`-th slice of a fill completes it: from the next frame on the
  controller runs the table at the fill's speed, its state carried over;
* a fill runs at the speed it started at; a speed held meanwhile starts the next fill;
* a reset drops a fill in progress and runs the first grid point's table (the table at the
  first grid speed exactly), as the speed input holds that speed again.

So a new held speed reaches the controller :data:`FILL_SLICES` accepted frames after the
first frame that sees it: with the speed held from the frame of sample ``k``, samples
``k .. k + FILL_SLICES - 1`` still step on the old table. :func:`table_speeds` applies the
rule to a run's held speed per sample (every sample one accepted frame), for the
co-simulation, which has no frames; the ECU node (:mod:`hil.nodes.ecu_schedule`) applies it
frame by frame.

The state is one integer array indexed by :class:`FillSlot` (C ``porpoise_sched_fill_t``,
whose two tables and interval the model does not need: the table that completes a fill is
``coefficients_at`` at :attr:`FillSlot.ACTIVE`).
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np

from plant_sim.jit import jit

FILL_SLICES = 5
"""Slices of one table fill (C ``PORPOISE_SCHED_SLICES``): one per part of the table's
CRC-32 (the fields up to ``ce``, ``a``'s top two rows, its bottom two, ``b``, ``u0`` to
``bias``), each part's scheduled fields interpolated and then its CRC."""


class FillSlot(IntEnum):
    """Slots of the fill's state array (:func:`fill_state`)."""

    ACTIVE = 0  # the speed of the table the controller runs [counts]
    TARGET = 1  # the speed being filled [counts]
    DONE = 2  # slices of the fill done; 0: no fill in progress


FILL_STATE_LEN = len(FillSlot)


def fill_state(first_counts: int) -> np.ndarray:
    """The state after a reset: the table at ``first_counts`` (the first grid speed)
    running, no fill."""
    return fill_state_jit(first_counts)


@jit
def fill_reset(st: np.ndarray, first_counts: int) -> None:
    """Back to :func:`fill_state` in place (a run's START or RESET)."""
    st[FillSlot.ACTIVE] = first_counts
    st[FillSlot.TARGET] = first_counts
    st[FillSlot.DONE] = 0


@jit
def fill_slice(st: np.ndarray, held: int) -> bool:
    """One slice (see the module docstring), after an accepted frame's answer, with the
    speed input holding ``held`` [counts]: whether it completed a fill (the controller runs
    the table at ``st[FillSlot.ACTIVE]`` from the next frame on).

    Scaling and overflow
    --------------------
    Speeds are uint16 counts, copied; ``DONE`` counts 0 to :data:`FILL_SLICES`.
    """
    if st[FillSlot.DONE] == 0:
        if held == st[FillSlot.ACTIVE]:
            return False
        st[FillSlot.TARGET] = held
    st[FillSlot.DONE] += 1
    if st[FillSlot.DONE] < FILL_SLICES:
        return False
    st[FillSlot.ACTIVE] = st[FillSlot.TARGET]
    st[FillSlot.DONE] = 0
    return True


@jit
def fill_slices(st: np.ndarray, held: int, n: int) -> bool:
    """``n`` slices at one held speed (the frames a compiled loop answered in a row):
    whether one of them completed a fill (at most one does: the speed does not change)."""
    switched = False
    for _ in range(n):
        switched = fill_slice(st, held) or switched
    return switched


@jit
def slices_to_switch(st: np.ndarray, held: int) -> int:
    """Accepted frames until the controller switches tables if ``held`` stays: the slices
    the fill in progress (or the one ``held`` starts) still needs; 0 when none is due."""
    if st[FillSlot.DONE] == 0:
        return 0 if held == st[FillSlot.ACTIVE] else FILL_SLICES
    return FILL_SLICES - st[FillSlot.DONE]


@jit
def table_speeds(held: np.ndarray, first_counts: int) -> np.ndarray:
    """The speed of the table each sample steps on, for a run whose speed input holds
    ``held[k]`` at sample ``k`` and where every sample is one accepted frame, from a reset
    (the first grid speed ``first_counts``): the rule of the module docstring."""
    st = fill_state_jit(first_counts)
    out = np.empty_like(held)
    for k in range(held.size):
        out[k] = st[FillSlot.ACTIVE]
        fill_slice(st, held[k])
    return out


@jit
def fill_state_jit(first_counts: int) -> np.ndarray:
    """:func:`fill_state`, compiled (for :func:`table_speeds`)."""
    st = np.zeros(FILL_STATE_LEN, dtype=np.int64)
    fill_reset(st, first_counts)
    return st

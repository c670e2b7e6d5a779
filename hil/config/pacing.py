"""How the plant's realtime loop waits for each cycle's start (``--pace``).

* :attr:`Pace.SLEEP` (the default): it sleeps to :data:`SPIN_S` before the cycle's start
  and spins the rest; where the start is nearer than that and :data:`SLEEP_MIN_S`, it only
  spins. Its CPU idles between cycles; a sleep that wakes up late (a loaded or emulated
  machine) starts the cycle late.
* :attr:`Pace.SPIN`: it never sleeps, it spins on ``CLOCK_MONOTONIC`` from one cycle to the
  next: one CPU kept busy, and no wake-up to wait for. Beside an ECU that busy-polls
  (``porpoise ecu --busy-poll``, ``porpoise hil --ecu-busy-poll``) neither process sleeps:
  what is left of a late cycle is the machine keeping a running process off its CPU
  (:mod:`hil.bench.bus.stall_probe` measures that).

Both are the same loop (:func:`hil.tasks.plant_realtime.pace` and the node's Python
``_pace``) with another spin: :meth:`Pace.spin_s`.
"""

from __future__ import annotations

import enum

SPIN_S = 1e-4
""":attr:`Pace.SLEEP`: the sleep ends this long before a cycle's start, the rest is spun."""
SLEEP_MIN_S = 1e-4
"""No sleep shorter than this: the loop sleeps only when the cycle's start is further off
than its spin and this."""


class Pace(enum.Enum):
    """The plant's wait for a cycle's start (see the module docstring)."""

    SLEEP = "sleep"
    SPIN = "spin"

    def spin_s(self, period_s: float) -> float:
        """The spin before each cycle's start of a run of ``period_s`` periods [s]: a whole
        period for :attr:`SPIN` (the loop then never sleeps)."""
        return period_s if self is Pace.SPIN else SPIN_S

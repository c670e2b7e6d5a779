"""The ride-height laser's latency: a reading measured at ECU sample ``k`` arrives at
``k + latency_samples``.

A :class:`LaserDelay` is a fixed ring of ``latency_samples + 1`` slots (no allocation in
the loop). Call :func:`laser_delay_step` once at **every** ECU sample, in order, with
what the sensor produced at that sample (``fresh = 1`` and its count and status at a
measurement sample, ``fresh = 0`` between them); it returns what the sensor delivers at
that sample: the triple pushed ``latency_samples`` calls earlier. Before the first
delivery (the first ``latency_samples`` calls) it returns ``fresh = 0``. With a latency of
0 the reading is delivered at the sample it is measured.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from plant_sim.errors import ParameterError
from plant_sim.jit import jit


class LaserDelay(NamedTuple):
    """Mutable delay state (arrays updated in place)."""

    fresh: np.ndarray  # (latency + 1,) int64: 1 where the slot holds a new reading
    reading: np.ndarray  # (latency + 1,) int64: the count
    status: np.ndarray  # (latency + 1,) int64, a plant_sim.laser.LaserStatus
    tick: np.ndarray  # (1,) int64: calls so far


def laser_delay_init(latency_samples: int) -> LaserDelay:
    """An empty delay of ``latency_samples`` ECU samples.

    Raises
    ------
    ParameterError
        ``latency_samples`` is not an integer >= 0.
    """
    if isinstance(latency_samples, bool) or not isinstance(latency_samples, int | np.integer) \
            or latency_samples < 0:
        raise ParameterError(f"laser delay: expected latency_samples an integer >= 0, got "
                             f"{latency_samples!r}")
    size = int(latency_samples) + 1
    return LaserDelay(np.zeros(size, np.int64), np.zeros(size, np.int64),
                      np.zeros(size, np.int64), np.zeros(1, np.int64))


@jit
def laser_delay_step(d: LaserDelay, fresh: int, count: int, status: int
                     ) -> tuple[int, int, int]:
    """Push this sample's ``(fresh, count, status)``; return the one delivered now.

    The slot written at call ``t`` is ``t mod (L + 1)``; the slot read is
    ``(t + 1) mod (L + 1)``, written at call ``t - L`` (or, for ``L = 0``, the slot just
    written).
    """
    size = d.fresh.shape[0]
    t = d.tick[0]
    w = t % size
    d.fresh[w] = fresh
    d.reading[w] = count
    d.status[w] = status
    r = (t + 1) % size
    d.tick[0] = t + 1
    return d.fresh[r], d.reading[r], d.status[r]

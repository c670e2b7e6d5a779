"""The float reference of the speed schedule, in the compiled loop.

The float controller's counterpart of :func:`firmware_model.schedule_cal.coefficients_at`:
:func:`controller_at` interpolates the float realisations of a
:class:`~firmware_model.schedule.Schedule` (:data:`firmware_model.schedule.INTERPOLATED`)
linearly in speed, held at the grid's ends, as :func:`firmware_model.schedule.interpolate`
does, but compiled and on the same held speed count the firmware receives, so that the
scheduled firmware can be compared with its float reference closed loop against closed loop
(``porpoise check --schedule``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from firmware_model.discretise import DiscreteController
from plant_sim.jit import jit

if TYPE_CHECKING:
    from firmware_model.schedule import Schedule

MPS_PER_COUNT = 0.01 / 3.6
"""m/s per speed count (:data:`firmware_model.schedule_cal.SPEED_LSB_KMH` = 0.01 km/h)."""


class FloatScheduleTables(NamedTuple):
    """The float realisations' speed-dependent fields, stacked (first axis: the grid)."""

    speed_mps: np.ndarray
    phi: np.ndarray
    g_in: np.ndarray
    bias: np.ndarray
    k_s: np.ndarray
    k_i: np.ndarray
    u_star: np.ndarray
    ts_ce: np.ndarray


def float_tables(schedule: Schedule) -> FloatScheduleTables:
    """The tables of ``schedule``'s realisations."""
    cs = schedule.controllers

    def stack(name: str) -> np.ndarray:
        return np.ascontiguousarray([np.asarray(getattr(c, name), float) for c in cs])

    return FloatScheduleTables(np.asarray(schedule.speeds_mps, float), stack("phi"),
                               stack("g_in"), stack("bias"), stack("k_s"), stack("k_i"),
                               stack("u_star"), stack("ts_ce"))


@jit
def controller_at(t: FloatScheduleTables, v_counts: int, k: DiscreteController
                  ) -> DiscreteController:
    """The float realisation at the held speed ``v_counts``: ``k`` (any point's: its limits
    and timing) with every speed-dependent field linear between the two grid points around
    it, held at the ends."""
    v = v_counts * MPS_PER_COUNT
    s = t.speed_mps
    n = s.shape[0]
    i, w = 0, 0.0
    if v >= s[n - 1]:
        i, w = n - 2, 1.0
    elif v > s[0]:
        while s[i + 1] <= v:
            i += 1
        w = (v - s[i]) / (s[i + 1] - s[i])
    return DiscreteController(
        (1.0 - w) * t.phi[i] + w * t.phi[i + 1], (1.0 - w) * t.g_in[i] + w * t.g_in[i + 1],
        (1.0 - w) * t.bias[i] + w * t.bias[i + 1], (1.0 - w) * t.k_s[i] + w * t.k_s[i + 1],
        (1.0 - w) * t.k_i[i] + w * t.k_i[i + 1], (1.0 - w) * t.u_star[i] + w * t.u_star[i + 1],
        (1.0 - w) * t.ts_ce[i] + w * t.ts_ce[i + 1], k.eta_bias, k.force_limit, k.acc_max,
        k.pot_max, k.warmup, k.delay, k.ts, k.bumpless)

"""Stability of the scheduled loop under the speed updates the ECU actually makes.

The arbitrary-switching bound of :class:`firmware_model.schedule.SweepResult` assumes
nothing about how the speed moves, and is met by the shipped schedule, whose points differ
only in their equilibrium. A schedule whose *tuning* changes with speed (a soft start:
``eps1_scales``) changes its loop's eigenvectors along the grid, and one common basis then
no longer shows a contraction. The ECU, though, does not switch arbitrarily: its held speed
changes only when a VehicleSpeed frame comes, at most once per :data:`DWELL_SAMPLES`
samples (10 ms), and the speed input refuses a step above
:data:`firmware_model.speed_input.SPEED_STEP_MAX_COUNTS` per period elapsed
(:mod:`firmware_model.speed_input`).

:func:`dwell_check` bounds that case. At speeds ``v_i`` every :data:`SPACING_KMH` across
the grid, with ``T_i`` the loop's eigenvectors, a held speed that dwells at
``v_i`` for ``N >= n * DWELL_SAMPLES`` samples and then moves to ``v_j`` maps the state
in the norm ``|T_i^-1 x|`` to one in ``|T_j^-1 x|`` with gain at most
``g_ij = ||T_j^-1 M_i^N T_i||`` (a dwell longer than the minimum only multiplies by powers
of ``M_i``, whose gain in its own eigenbasis is its spectral radius, below 1). If every
``g_ij`` with ``|v_j - v_i|`` within the plausible step of ``n`` periods is below 1, the
norm shrinks at every update and the loop is stable under every such speed history. The
norm is independent of the eigenvectors' order and phases, so the pairs need no matching;
it does depend on their lengths, which are taken in one scaled norm for every speed,
``|D^-1 t| = 1``, with ``D`` the diagonal balancing of the loop at the middle of the grid
(:func:`scipy.linalg.matrix_balance`): the states' units differ by many decades, and unit
columns in the raw units give a bound several times weaker.

It is checked for ``n`` = 1 to :data:`firmware_model.speed_input.SPEED_TIMEOUT_TICKS`
(consecutive frames, and one to the timeout's worth lost between two); a jump after a
longer outage (the input is stale then) is not covered. Like the sweep, it is a
floating-point statement over the sampled speeds, the plant linear at each.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from firmware_model.discretise import DiscreteController
from firmware_model.schedule import KMH, Schedule, loop_matrices
from firmware_model.speed_input import SPEED_STEP_MAX_COUNTS, SPEED_TIMEOUT_TICKS

DWELL_SAMPLES = 100
"""Samples between two VehicleSpeed frames: the shortest dwell of a held speed."""
SPACING_KMH = 1.0
"""Spacing of the speeds the bound is taken at [km/h]."""
STEP_KMH_PER_PERIOD = SPEED_STEP_MAX_COUNTS * 0.01
"""The largest plausible speed step per VehicleSpeed period [km/h]."""


@dataclass(frozen=True)
class DwellResult:
    """:func:`dwell_check`'s answer: per number of periods ``n`` between two accepted
    frames, the largest gain ``g_ij`` and the pair of speeds [km/h] where it is."""

    gains: tuple[float, ...]  # index n - 1
    worst_pairs: tuple[tuple[float, float], ...]
    speeds: int
    basis_condition: float

    @property
    def bound(self) -> float:
        """The largest gain over every ``n``."""
        return max(self.gains)

    @property
    def stable(self) -> bool:
        """Every gain below 1: stable under the ECU's speed updates."""
        return self.bound < 1.0

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        return {"dwell_samples": DWELL_SAMPLES, "step_kmh_per_period": STEP_KMH_PER_PERIOD,
                "spacing_kmh": SPACING_KMH, "speeds": self.speeds,
                "gain_per_periods": [{"periods": n + 1, "gain": g, "at_kmh": list(p)}
                                     for n, (g, p) in enumerate(zip(self.gains,
                                                                    self.worst_pairs,
                                                                    strict=True))],
                "bound": self.bound, "stable": self.stable,
                "basis_condition": self.basis_condition,
                "assumes": "the held speed changes at most every 10 ms, by at most the speed "
                           "input's plausible step per period elapsed (up to the timeout); "
                           "the plant linear at each speed; a floating-point bound over the "
                           "sampled speeds"}


def _bases(loops: list[np.ndarray]) -> tuple[list[np.ndarray], list[np.ndarray], float]:
    from scipy.linalg import matrix_balance

    _, (scale, _) = matrix_balance(loops[len(loops) // 2], permute=False, separate=True)
    bases, inverses, cond = [], [], 0.0
    for m in loops:
        _, t = np.linalg.eig(m)
        t = t / np.linalg.norm(t / scale[:, None], axis=0)
        bases.append(t)
        inverses.append(np.linalg.inv(t))
        cond = max(cond, float(np.linalg.cond(t / scale[:, None])))  # in the scaled norm
    return bases, inverses, cond


def dwell_check(schedule: Schedule, *,
                controller_at: Callable[[float], DiscreteController] | None = None,
                ) -> DwellResult:
    """The bound of the module docstring over the grid's span (``controller_at``: the
    tables at a speed in m/s; default the float realisation interpolated)."""
    lo, hi = schedule.speeds_kmh[0], schedule.speeds_kmh[-1]
    kmh = np.arange(lo, hi + 1e-9, SPACING_KMH)
    loops = loop_matrices(schedule, kmh / KMH, controller_at=controller_at)
    bases, inverses, cond = _bases(loops)
    gains, pairs = [], []
    for n in range(1, SPEED_TIMEOUT_TICKS + 1):
        reach = int(np.floor(n * STEP_KMH_PER_PERIOD / SPACING_KMH + 1e-9))
        worst, where = 0.0, (float(kmh[0]), float(kmh[0]))
        for i, m in enumerate(loops):
            mapped = np.linalg.matrix_power(m, n * DWELL_SAMPLES) @ bases[i]
            for j in range(max(0, i - reach), min(len(loops), i + reach + 1)):
                g = float(np.linalg.norm(inverses[j] @ mapped, 2))
                if g > worst:
                    worst, where = g, (float(kmh[i]), float(kmh[j]))
        gains.append(worst)
        pairs.append(where)
    return DwellResult(gains=tuple(gains), worst_pairs=tuple(pairs), speeds=len(kmh),
                       basis_condition=cond)

"""Figures of merit of a run, as the study judges them.

All metrics cover the trace after the pre-roll (run-up and hold), except ``max_force_n``
and the tyre lift-off, which cover the whole run: the controller's switch-on transient
during the hold is when the actuator works hardest and the tyre is most at risk.

* ``stalled``: the floor reached ``z <= z_stall`` at some sample;
* ``time_stalled_s``: time with the hysteresis flag set (stalled or not yet recovered);
* ``accel_amplitude_g``: peak ``|z_s''|`` of the sprung mass, in g (the FIA guideline is
  0.6 g for repeated accelerations);
* ``porpoising_frequency_hz``: the inverse of the median time between successive stall
  onsets (rising edges of the flag), so that a lap with several porpoising bursts reports
  the frequency inside the bursts; ``None`` with fewer than three onsets (no sustained
  oscillation);
* ``floor_cl_final``: mean floor ``C_L`` over the last second;
* ``floor_cl_mean``: mean floor ``C_L`` over the trace (every sample alike, not weighted by
  the speed: the coefficient the floor delivers, not the force);
* ``floor_cl_given_up``: ``1 - floor_cl_mean / C_L_max``, the share of the floor's
  coefficient given up against its peak ``C_L_max = C_L(z_max)``, the study's reference
  height (a raised reference gives up ``1 - C_L(z_max + raise) / C_L_max`` at rest, and
  the car's motion and any stall the rest). The study's "98.7 % of its possible maximum
  downforce" (x3, +4 mm, section 3.2.6) is ``1 - floor_cl_given_up`` at its steady state.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True)
class SimMetrics:
    """Scalar results of one run (JSON-ready through :meth:`as_dict`)."""

    min_floor_height_m: float
    margin_to_stall_m: float
    stalled: bool
    time_stalled_s: float
    stall_onsets: int
    accel_amplitude_g: float
    accel_rms_g: float
    porpoising_frequency_hz: float | None
    final_floor_height_m: float
    floor_cl_final: float
    floor_cl_mean: float
    floor_cl_given_up: float
    max_force_n: float
    tyre_lift_off: bool
    tyre_lift_off_time_s: float | None
    ground_impacts: int

    def as_dict(self) -> dict[str, Any]:
        """Plain dict of the metrics."""
        return asdict(self)


def true_runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """The maximal runs ``[start, end)`` of True in a boolean ``mask``."""
    edges = np.flatnonzero(np.diff(np.concatenate(([0], mask.astype(np.int8), [0]))))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))


def stall_onsets(stalled: np.ndarray) -> np.ndarray:
    """Indices where the hysteresis flag rises (index 0 if it is set from the start)."""
    rising: np.ndarray = np.flatnonzero(stalled[1:] & ~stalled[:-1]) + 1
    if stalled.size and stalled[0]:
        rising = np.concatenate([[0], rising])
    return rising


def porpoising_frequency(t_s: np.ndarray, stalled: np.ndarray) -> tuple[int, float | None]:
    """Number of stall onsets and their frequency [Hz] (``None`` below three onsets)."""
    rising = stall_onsets(stalled)
    if rising.size < 3:
        return int(rising.size), None
    return int(rising.size), float(1.0 / np.median(np.diff(t_s[rising])))


def compute_metrics(
    *, t_s: np.ndarray, floor_height_m: np.ndarray, sprung_accel_mps2: np.ndarray,
    force_n: np.ndarray, floor_cl: np.ndarray, stalled: np.ndarray, tyre_force_n: np.ndarray,
    hold_s: float, z_stall_m: float, cl_max: float, g: float, ground_impacts: int,
) -> SimMetrics:
    """Compute :class:`SimMetrics` from a run's traces (see the module docstring);
    ``cl_max`` is the plant's peak floor ``C_L``, at ``z_max``."""
    dt = float(t_s[1] - t_s[0]) if t_s.size > 1 else 0.0
    w = t_s >= hold_s - 1e-12
    if not w.any():
        w = np.ones_like(t_s, dtype=bool)
    z, acc, flag = floor_height_m[w], sprung_accel_mps2[w], stalled[w]
    onsets, freq = porpoising_frequency(t_s[w], flag)
    last = t_s[w] >= t_s[w][-1] - 1.0
    lift = np.flatnonzero(tyre_force_n <= 0.0)
    zmin = float(z.min())
    cl_mean = float(floor_cl[w].mean())
    return SimMetrics(
        min_floor_height_m=zmin,
        margin_to_stall_m=zmin - z_stall_m,
        stalled=bool((z <= z_stall_m).any()),
        time_stalled_s=float(flag.sum() * dt),
        stall_onsets=onsets,
        accel_amplitude_g=float(np.abs(acc).max() / g),
        accel_rms_g=float(np.sqrt(np.mean(acc**2)) / g),
        porpoising_frequency_hz=freq,
        final_floor_height_m=float(z[-1]),
        floor_cl_final=float(floor_cl[w][last].mean()),
        floor_cl_mean=cl_mean,
        floor_cl_given_up=1.0 - cl_mean / cl_max,
        max_force_n=float(np.abs(force_n).max()),
        tyre_lift_off=bool(lift.size),
        tyre_lift_off_time_s=float(t_s[lift[0]]) if lift.size else None,
        ground_impacts=ground_impacts,
    )

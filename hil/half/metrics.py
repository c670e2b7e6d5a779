"""Figures of merit of a half-car run: porpoising with pitch.

Over a window of the run (the trace after its pre-roll, or an onset run's settled tail):

* ``porpoising_frequency_hz``: as the quarter car's (:func:`hil.loop.metrics.
  porpoising_frequency`), the inverse median time between stall onsets of the floor's
  effective height, ``None`` below three onsets;
* ``heave_accel_amplitude_g``: peak ``|z_s''|`` in g (the quarter car's amplitude);
* ``heave_amplitude_mm``, ``pitch_amplitude_mrad``: half the peak-to-peak of ``z_s`` and
  ``theta`` over the porpoising (from the first stall onset to the last, so that the
  downforce's slow squat along a straight is not counted as an oscillation), over the whole
  window when the floor does not porpoise;
* ``front_ride_mm`` and ``rear_ride_mm``: the ranges ``[min, max]`` of the floor's height at
  each axle over the window; ``min_floor_height_mm``: the effective height's minimum.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from hil.loop.metrics import porpoising_frequency, stall_onsets
from plant_sim.half_run import Log

MM_PER_M = 1e3
MRAD_PER_RAD = 1e3


@dataclass(frozen=True)
class HalfMetrics:
    """Scalar results of one half-car run (JSON-ready through :meth:`as_dict`)."""

    porpoising: bool
    stall_onsets: int
    porpoising_frequency_hz: float | None
    heave_accel_amplitude_g: float
    heave_amplitude_mm: float
    pitch_amplitude_mrad: float
    front_ride_mm: tuple[float, float]
    rear_ride_mm: tuple[float, float]
    min_floor_height_mm: float
    stalled: bool
    min_plank_height_mm: float
    tyre_lift_off: bool

    def as_dict(self) -> dict[str, Any]:
        """Plain dict of the metrics."""
        return asdict(self)


def _half_range(x: np.ndarray) -> float:
    return 0.5 * float(x.max() - x.min())


def half_metrics(t_s: np.ndarray, log: np.ndarray, *, window: np.ndarray, g: float,
                 z_stall_m: float) -> HalfMetrics:
    """:class:`HalfMetrics` of ``log`` (rows at ``t_s``) over the samples of ``window``."""
    rows = log[window]
    stalled = rows[:, Log.STALLED] > 0.5
    onsets, freq = porpoising_frequency(t_s[window], stalled)
    rising = stall_onsets(stalled)
    burst = slice(int(rising[0]), int(rising[-1]) + 1) if freq is not None else slice(None)
    front, rear = rows[:, Log.FRONT_RIDE] * MM_PER_M, rows[:, Log.REAR_RIDE] * MM_PER_M
    floor = rows[:, Log.FLOOR_HEIGHT]
    return HalfMetrics(
        porpoising=freq is not None, stall_onsets=onsets, porpoising_frequency_hz=freq,
        heave_accel_amplitude_g=float(np.abs(rows[:, Log.HEAVE_ACCEL]).max() / g),
        heave_amplitude_mm=_half_range(rows[burst, Log.HEAVE]) * MM_PER_M,
        pitch_amplitude_mrad=_half_range(rows[burst, Log.PITCH]) * MRAD_PER_RAD,
        front_ride_mm=(float(front.min()), float(front.max())),
        rear_ride_mm=(float(rear.min()), float(rear.max())),
        min_floor_height_mm=float(floor.min()) * MM_PER_M,
        stalled=bool((floor <= z_stall_m).any()),
        min_plank_height_mm=float(rows[:, Log.PLANK_MIN].min()) * MM_PER_M,
        tyre_lift_off=bool((rows[:, Log.FRONT_TYRE] <= 0.0).any()
                           or (rows[:, Log.REAR_TYRE] <= 0.0).any()),
    )

"""Wind: the airspeed the aerodynamics see, from the ground speed the scenario gives.

The aerodynamic loads follow the airspeed, not the ground speed (the study's section 4.2)::

    v_air(t) = v_ground(t) + w + gust(s(t))

with ``w`` a constant headwind (positive against the car; a tailwind is negative) and
``s(t)`` the distance the car has travelled over the ground since the gust's start. The
gust is the discrete "1-cosine" gust of aircraft loads certification (EASA CS-25.341(a),
after MIL-F-8785C): a frozen gust field the car drives through, here along its path::

    gust(s) = A/2 (1 - cos(2 pi s / L))   for 0 <= s <= L, else 0

with amplitude ``A`` [m/s] (positive: a headwind gust) and length ``L`` [m] (CS-25 writes
``L = 2H``, ``H`` the gust gradient distance). The car meets the gust's peak after ``L/2``.

The airspeed is kept at 0 or above: flow from behind (a tailwind stronger than the car's
speed, standing or very slow) is outside the aerodynamic model, whose loads follow ``v^2``
and would otherwise turn a tailwind into downforce. A run with no wind is bit-identical to
one without this module (``v_air`` is ``v_ground`` itself).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from plant_sim.errors import ParameterError

MAX_WIND_MPS = 40.0
"""Largest wind and gust amplitude accepted [m/s] (a storm: 144 km/h)."""

_GUST = re.compile(r"^\s*([^:@\s]+)\s*:\s*([^:@\s]+)\s*@\s*([^:@\s]+)\s*$")


@dataclass(frozen=True)
class Gust:
    """A 1-cosine gust met at ``start_s`` of the trace.

    Parameters
    ----------
    amplitude_mps
        Peak extra headwind [m/s] (negative: a tailwind gust).
    length_m
        Distance over the ground from the gust's start to its end [m].
    start_s
        Time of the trace (after the hold and run-up) at which the car enters it [s].
    """

    amplitude_mps: float
    length_m: float
    start_s: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.amplitude_mps) and abs(self.amplitude_mps) <= MAX_WIND_MPS):
            raise ParameterError(f"gust amplitude must be within +-{MAX_WIND_MPS:g} m/s, got "
                                 f"{self.amplitude_mps!r}")
        if not (math.isfinite(self.length_m) and self.length_m > 0.0):
            raise ParameterError(f"gust length must be > 0 m, got {self.length_m!r}")
        if not (math.isfinite(self.start_s) and self.start_s >= 0.0):
            raise ParameterError(f"gust start must be >= 0 s of the trace, got {self.start_s!r}")

    def speed_mps(self, distance_m: np.ndarray) -> np.ndarray:
        """The gust's extra headwind at ``distance_m`` past its start [m/s]."""
        s = np.asarray(distance_m, dtype=float)
        inside = (s >= 0.0) & (s <= self.length_m)
        shape = 0.5 * (1.0 - np.cos(2.0 * np.pi * s / self.length_m))
        return np.where(inside, self.amplitude_mps * shape, 0.0)


def parse_gust(text: str) -> Gust:
    """A :class:`Gust` from ``AMPLITUDE:LENGTH@T`` (m/s, m, s of the trace), e.g. ``8:60@1.5``.

    Raises
    ------
    ParameterError
        Not of that form, or a value out of range.
    """
    m = _GUST.match(text)
    if m is None:
        raise ParameterError(f"a gust is AMPLITUDE_MPS:LENGTH_M@T_S (e.g. 8:60@1.5), "
                             f"got {text!r}")
    try:
        amplitude, length, start = (float(g) for g in m.groups())
    except ValueError:
        raise ParameterError(f"a gust's three values must be numbers, got {text!r}") from None
    return Gust(amplitude_mps=amplitude, length_m=length, start_s=start)


@dataclass(frozen=True)
class Wind:
    """A constant headwind and an optional gust.

    Parameters
    ----------
    headwind_mps
        Constant wind against the car [m/s]; negative is a tailwind.
    gust
        A 1-cosine gust, or ``None``.
    """

    headwind_mps: float = 0.0
    gust: Gust | None = None

    def __post_init__(self) -> None:
        if not (math.isfinite(self.headwind_mps) and abs(self.headwind_mps) <= MAX_WIND_MPS):
            raise ParameterError(f"wind must be within +-{MAX_WIND_MPS:g} m/s, got "
                                 f"{self.headwind_mps!r}")

    @property
    def calm(self) -> bool:
        """No wind at all: the airspeed is the ground speed."""
        return self.headwind_mps == 0.0 and self.gust is None

    def airspeed(self, ground_mps: np.ndarray, *, dt_s: float, trace_start_s: float) -> np.ndarray:
        """Airspeed at the same uniform samples as ``ground_mps`` [m/s].

        Parameters
        ----------
        ground_mps
            Ground speed at ``t_j = j * dt_s`` from the run's start [m/s].
        dt_s
            Spacing of the samples [s].
        trace_start_s
            Where the trace starts in the run (its run-up and hold before) [s]: a gust's
            ``start_s`` counts from there.
        """
        v = np.asarray(ground_mps, dtype=float)
        if self.calm:
            return v
        air = v + self.headwind_mps
        if self.gust is not None:
            distance = distance_travelled(v, dt_s=dt_s)
            t = np.arange(v.size) * dt_s
            k0 = min(int(np.searchsorted(t, trace_start_s + self.gust.start_s)), v.size - 1)
            air = air + self.gust.speed_mps(distance - distance[k0])  # 0 before k0
        return np.maximum(air, 0.0)

    def describe(self) -> str:
        """One line for reports."""
        parts = [f"{self.headwind_mps:+g} m/s headwind"] if self.headwind_mps else []
        if self.gust is not None:
            g = self.gust
            parts.append(f"1-cosine gust {g.amplitude_mps:+g} m/s over {g.length_m:g} m "
                         f"at {g.start_s:g} s")
        return ", ".join(parts) or "calm"


def distance_travelled(ground_mps: np.ndarray, *, dt_s: float) -> np.ndarray:
    """Distance over the ground from the first sample, trapezoidal [m]."""
    v = np.asarray(ground_mps, dtype=float)
    out = np.zeros(v.size)
    if v.size > 1:
        out[1:] = np.cumsum(0.5 * (v[1:] + v[:-1]) * dt_s)
    return out

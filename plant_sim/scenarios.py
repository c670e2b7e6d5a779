"""Speed scenarios: names, parsing and the :class:`SpeedProfile` the simulator samples.

Scenario names (case-insensitive; the canonical lower-case name is stored in the profile):

``const:KMH`` / ``const:KMH:SECONDS``
    Constant speed, default duration 10 s.
``ramp:FROM:TO:SECONDS``
    Plain linear ramp in km/h over SECONDS, then the profile ends.  The corners are *not*
    smoothed: the acceleration jumps at the start and at the end of the ramp (the speed
    itself is continuous).
``max-accel`` / ``max-accel:xS``
    The study's maximum-acceleration manoeuvre (:mod:`plant_sim.longitudinal`), with the
    acceleration multiplied by ``S`` (or by the ``accel_scale`` argument) at every speed.
``<track>-lap``, ``<track>-straight``, ``<track>-mainstraight``
    Shipped 2022 qualifying telemetry (``plant_sim/data``, see ``PROVENANCE.md``) for
    track in baku, barcelona, jeddah, melbourne; resampled by :mod:`plant_sim.telemetry`
    with FastF1's index-ignoring midpoints dropped.
``file:PATH``
    Any CSV with columns ``time_s,speed_kmh`` (path kept verbatim, case included);
    resampled without dropping midpoints.

Numbers are plain decimals (``250``, ``12.5``, ``1e-3``); speeds must lie in [0, 400] km/h
and durations must be > 0 s.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from plant_sim.errors import ParameterError, ScenarioError
from plant_sim.longitudinal import KMH_PER_MPS, LongitudinalParams, integrate_max_accel
from plant_sim.telemetry import MAX_SPEED_KMH, load_csv, resample, shipped_file

SpeedCurve = Callable[[np.ndarray], np.ndarray]
"""Maps times in ``[0, duration_s]`` (s from the trace start) to speeds in m/s."""

DEFAULT_CONST_DURATION_S = 10.0
_NUMBER = re.compile(r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?")
_TRACKS: dict[str, tuple[str, str]] = {
    "baku": ("Baku", "LEC lap 18"),
    "barcelona": ("Barcelona", "LEC lap 10"),
    "jeddah": ("Jeddah", "PER lap 18"),
    "melbourne": ("Melbourne", "LEC lap 20"),
}
_KINDS: dict[str, tuple[str, str]] = {
    "lap": ("lap", "full flying lap"),
    "straight": ("straight", "top-speed straight"),
    "mainstraight": (
        "mainstraight_stitched",
        "main straight (composite: lap end stitched to lap start)",
    ),
}
_TELEMETRY = re.compile(rf"({'|'.join(_TRACKS)})-({'|'.join(_KINDS)})")


@dataclass(frozen=True)
class SpeedProfile:
    """A vehicle speed trace the simulator can sample at any time.

    Parameters
    ----------
    name
        Canonical scenario name, e.g. ``"const:250"``, ``"baku-straight"``.
    duration_s
        Length of the trace itself (any hold before it is not included).
    description
        One human-readable line.
    curve
        Speed in m/s for times in ``[0, duration_s]``; built once, evaluated many times.
    """

    name: str
    duration_s: float
    description: str
    curve: SpeedCurve = field(repr=False, compare=False, kw_only=True)

    def speed_mps(self, t_s: np.ndarray) -> np.ndarray:
        """Speed at ``t_s`` seconds from the trace start (vectorised).

        Parameters
        ----------
        t_s
            Times, any shape.  Before 0 the first value is held, after ``duration_s``
            the last.

        Returns
        -------
        numpy.ndarray
            Speeds in m/s (>= 0), same shape as ``t_s``.
        """
        t = np.clip(np.asarray(t_s, dtype=float), 0.0, self.duration_s)
        result: np.ndarray = np.maximum(np.asarray(self.curve(t), dtype=float), 0.0)
        return result

    @property
    def start_speed_mps(self) -> float:
        """Speed at the start of the trace, m/s."""
        return float(self.speed_mps(np.zeros(1))[0])


@dataclass(frozen=True)
class _Constant:
    speed_mps: float

    def __call__(self, t_s: np.ndarray) -> np.ndarray:
        return np.full(np.shape(t_s), self.speed_mps)


@dataclass(frozen=True)
class _Ramp:
    from_mps: float
    to_mps: float
    duration_s: float

    def __call__(self, t_s: np.ndarray) -> np.ndarray:
        frac = np.clip(np.asarray(t_s, dtype=float) / self.duration_s, 0.0, 1.0)
        result: np.ndarray = self.from_mps + (self.to_mps - self.from_mps) * frac
        return result


def _fmt(value: float) -> str:
    """Shortest text that parses back to ``value`` (``250.0`` -> ``"250"``)."""
    value = float(value)
    if value.is_integer() and abs(value) < 1e15:
        return str(int(value))
    return repr(value)


def _number(text: str, what: str, scenario: str) -> float:
    if _NUMBER.fullmatch(text.strip()) is None:
        raise ScenarioError(
            f"scenario {scenario!r}: {what} {text!r} is not a number "
            "(expected a plain decimal such as 250, 12.5 or 1e-3)"
        )
    value = float(text)
    if not math.isfinite(value):
        raise ScenarioError(f"scenario {scenario!r}: {what} {text!r} is not a finite number")
    return value


def _speed(text: str, what: str, scenario: str) -> float:
    value = _number(text, what, scenario)
    if not 0.0 <= value <= MAX_SPEED_KMH:
        raise ScenarioError(
            f"scenario {scenario!r}: {what} must be in [0, {MAX_SPEED_KMH:g}] km/h, got {text!r}"
        )
    return value


def _duration(text: str, scenario: str) -> float:
    value = _number(text, "duration", scenario)
    if value <= 0.0:
        raise ScenarioError(f"scenario {scenario!r}: duration must be > 0 s, got {text!r}")
    return value


def _const(args: list[str], scenario: str) -> SpeedProfile:
    if len(args) not in (1, 2):
        raise ScenarioError(f"expected const:KMH or const:KMH:SECONDS, got {scenario!r}")
    kmh = _speed(args[0], "speed", scenario)
    seconds = _duration(args[1], scenario) if len(args) == 2 else DEFAULT_CONST_DURATION_S
    name = f"const:{_fmt(kmh)}"
    if seconds != DEFAULT_CONST_DURATION_S:
        name += f":{_fmt(seconds)}"
    return SpeedProfile(
        name=name,
        duration_s=seconds,
        description=f"constant {_fmt(kmh)} km/h for {_fmt(seconds)} s",
        curve=_Constant(kmh / KMH_PER_MPS),
    )


def _ramp(args: list[str], scenario: str) -> SpeedProfile:
    if len(args) != 3:
        raise ScenarioError(f"expected ramp:FROM:TO:SECONDS, got {scenario!r}")
    v0 = _speed(args[0], "start speed", scenario)
    v1 = _speed(args[1], "end speed", scenario)
    seconds = _duration(args[2], scenario)
    text = f"{_fmt(v0)}:{_fmt(v1)}:{_fmt(seconds)}"
    return SpeedProfile(
        name=f"ramp:{text}",
        duration_s=seconds,
        description=(
            f"linear ramp {_fmt(v0)} -> {_fmt(v1)} km/h over {_fmt(seconds)} s "
            "(corners not smoothed)"
        ),
        curve=_Ramp(v0 / KMH_PER_MPS, v1 / KMH_PER_MPS, seconds),
    )


def _scale_from(args: list[str], accel_scale: float, scenario: str) -> float:
    if len(args) > 1 or (args and not args[0].lower().startswith("x")):
        raise ScenarioError(f"expected max-accel or max-accel:xSCALE, got {scenario!r}")
    scale = _number(args[0][1:], "acceleration scale", scenario) if args else float(accel_scale)
    if args and accel_scale not in (1.0, scale):
        raise ScenarioError(
            f"scenario {scenario!r} gives acceleration scale {_fmt(scale)} but accel_scale="
            f"{accel_scale!r} was also given; give it once"
        )
    if not (math.isfinite(scale) and scale > 0.0):
        raise ScenarioError(
            f"scenario {scenario!r}: acceleration scale must be a finite number > 0, got {scale!r}"
        )
    return scale


def _max_accel(args: list[str], accel_scale: float, scenario: str) -> SpeedProfile:
    scale = _scale_from(args, accel_scale, scenario)
    params = LongitudinalParams()
    try:
        trace = integrate_max_accel(params, scale)
    except ParameterError as exc:
        raise ScenarioError(f"scenario {scenario!r}: {exc}") from exc
    from scipy.interpolate import PchipInterpolator  # here: a node that parses no launch
    # (the ECU, for its firmware's recipe) never imports scipy (hil/not_imported.py)

    suffix = "" if scale == 1.0 else f":x{_fmt(scale)}"
    factor = "" if scale == 1.0 else f", acceleration x{_fmt(scale)}"
    return SpeedProfile(
        name=f"max-accel{suffix}",
        duration_s=float(trace.time_s[-1]),
        description=(
            f"maximum-acceleration launch 0 -> {_fmt(params.top_speed_kmh)} km/h{factor}, "
            f"top speed at {trace.t_top_s:.2f} s"
        ),
        curve=PchipInterpolator(trace.time_s, trace.speed_mps, extrapolate=True),
    )


def _telemetry(track: str, kind: str) -> SpeedProfile:
    suffix, what = _KINDS[kind]
    file_name = f"{track}_2022_q_{suffix}.csv"
    raw = load_csv(shipped_file(file_name), f"plant_sim/data/{file_name}")
    trace = resample(raw, drop_fastf1_midpoints=True)
    place, lap = _TRACKS[track]
    return SpeedProfile(
        name=f"{track}-{kind}",
        duration_s=trace.duration_s,
        description=f"{place} 2022 Q, {lap}, {what}",
        curve=trace,
    )


def _file(path_text: str, scenario: str) -> SpeedProfile:
    if not path_text.strip():
        raise ScenarioError(f"expected file:PATH with a CSV path, got {scenario!r}")
    trace = resample(load_csv(Path(path_text).expanduser(), path_text))
    return SpeedProfile(
        name=f"file:{path_text}",
        duration_s=trace.duration_s,
        description=f"speed trace from {path_text} ({trace.n_used} samples after merging)",
        curve=trace,
    )


def parse_scenario(name: str, *, accel_scale: float = 1.0) -> SpeedProfile:
    """Build the speed profile named ``name``.

    Parameters
    ----------
    name
        Scenario name, see the module docstring and :func:`list_scenarios`.
    accel_scale
        Acceleration factor for ``max-accel`` (> 0); must be 1 for every other scenario.

    Returns
    -------
    SpeedProfile
        Profile with its interpolant built.

    Raises
    ------
    ScenarioError
        Unknown name, bad number, or ``accel_scale`` given for a scenario without one.
    TelemetryError
        A trace file is missing or malformed (a subclass of :class:`ScenarioError`).
    """
    text = name.strip()
    head, sep, rest = text.partition(":")
    kind = head.lower()
    args = rest.split(":") if sep else []
    if kind == "max-accel":
        return _max_accel(args, accel_scale, text)
    telemetry = _TELEMETRY.fullmatch(text.lower())
    if kind not in ("file", "const", "ramp") and telemetry is None:
        patterns = "; ".join(pattern for pattern, _ in list_scenarios())
        raise ScenarioError(f"unknown scenario {name!r}; expected one of: {patterns}")
    if accel_scale != 1.0:
        raise ScenarioError(
            f"accel_scale={accel_scale!r} only applies to max-accel, not to {text!r}"
        )
    if kind == "file":
        return _file(rest, text)
    if kind == "const":
        return _const(args, text)
    if kind == "ramp":
        return _ramp(args, text)
    assert telemetry is not None
    return _telemetry(telemetry.group(1), telemetry.group(2))


def list_scenarios() -> list[tuple[str, str]]:
    """Scenario names and patterns with one-line descriptions (for help and errors).

    Returns
    -------
    list[tuple[str, str]]
        ``(name or pattern, description)`` pairs.
    """
    entries = [
        ("const:KMH[:SECONDS]", "constant speed KMH in [0, 400] km/h, SECONDS > 0 (default 10)"),
        ("ramp:FROM:TO:SECONDS", "linear ramp FROM -> TO km/h over SECONDS, then ends"),
        ("max-accel[:xSCALE]", "maximum-acceleration launch 0 -> 350 km/h, acceleration x SCALE"),
    ]
    for track, (place, lap) in _TRACKS.items():
        for kind, (_, what) in _KINDS.items():
            entries.append((f"{track}-{kind}", f"{place} 2022 Q, {lap}, {what}"))
    entries.append(("file:PATH", "CSV with header columns time_s,speed_kmh"))
    return entries


def sample_with_hold(
    profile: SpeedProfile, *, hold_s: float, dt_s: float, n_steps: int
) -> np.ndarray:
    """Speed at every half step, with the start speed held for ``hold_s`` first.

    Parameters
    ----------
    profile
        The speed profile.
    hold_s
        Seconds (>= 0) during which the profile's start speed is held; the trace then
        follows, shifted by ``hold_s``.
    dt_s
        Simulator step (> 0).
    n_steps
        Number of steps (>= 0).

    Returns
    -------
    numpy.ndarray
        Speeds (m/s) at ``t = j * dt_s / 2`` for ``j = 0 .. 2 * n_steps`` (length
        ``2 * n_steps + 1``); the simulator's RK4 uses samples ``2k, 2k+1, 2k+2`` for step k.

    Raises
    ------
    ParameterError
        If ``hold_s``, ``dt_s`` or ``n_steps`` is out of range.
    """
    if not (math.isfinite(hold_s) and hold_s >= 0.0):
        raise ParameterError(f"hold_s must be a finite number >= 0, got {hold_s!r}")
    if not (math.isfinite(dt_s) and dt_s > 0.0):
        raise ParameterError(f"dt_s must be a finite number > 0, got {dt_s!r}")
    if isinstance(n_steps, bool) or not isinstance(n_steps, int | np.integer) or n_steps < 0:
        raise ParameterError(f"n_steps must be an integer >= 0, got {n_steps!r}")
    t = np.arange(2 * int(n_steps) + 1) * (0.5 * dt_s)
    return profile.speed_mps(t - hold_s)

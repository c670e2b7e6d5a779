"""Speed-trace CSV loading, validation and resampling.

A trace is a CSV file with a header line naming at least the columns ``time_s`` (seconds)
and ``speed_kmh`` (km/h); extra columns are ignored.  :func:`load_csv` checks every row and
raises :class:`~plant_sim.errors.TelemetryError` naming the file and the CSV line for:
a missing or unreadable file, an empty file, a missing column, a short row, a non-numeric or
non-finite cell, a negative speed or one above 400 km/h, a time that goes backwards, and
fewer than two samples.

Resampling (:func:`resample`)
-----------------------------
The shipped FastF1 traces are sampled unevenly (about 7.5 samples/s, gaps up to 1.1 s) and
about half the values are interpolated, with some timestamps only 1-5 ms apart.  The plant
integrates at 10 kHz and must never see a speed step, so the trace is turned into a smooth
curve in these stages:

0. **Drop FastF1 midpoints** (only with ``drop_fastf1_midpoints=True``; the shipped traces
   use it, ``file:PATH`` traces do not).  FastF1 merges the car-data stream (measured speed)
   with the position stream and fills the speed at position timestamps with
   ``pandas.Series.interpolate(method='linear')``, which *ignores the time index*: the value
   is the plain mean of the two neighbouring samples (then cast to int), wherever the
   timestamp lies between them.  A position sample 20 ms after a car sample in heavy braking
   thus carries a value up to 28 km/h off (Baku lap, t = 2.384 s: 265 km/h between 299 and
   231).  A sample is dropped when it equals the mean of its neighbours within 0.5 km/h
   *and* differs by more than 2 km/h from the time-weighted interpolation of the same
   neighbours; samples where the two interpolations agree carry no error and are kept.  The
   Barcelona traces (time-weighted floats) lose no sample.
1. **Merge** samples closer than 5 ms (to the first sample of their group; the 1 us tolerance
   makes the data's "exactly 5 ms" pairs, stored with three decimals, merge consistently)
   into one sample at their mean time and mean speed.  These are the car-data and position
   streams hitting the same instant; keeping both would put steps of up to 12 km/h in 1 ms
   into the trace.
2. **PCHIP** (:class:`scipy.interpolate.PchipInterpolator`, shape preserving: no overshoot
   between samples, monotone where the data are) onto a uniform grid of about 1 kHz that
   spans the trace exactly.
3. **Zero-phase low-pass**: 2nd-order Butterworth, cutoff 2 Hz, run forwards and backwards
   (:func:`scipy.signal.sosfiltfilt`, so the effective response is 4th order, -6 dB at
   2 Hz, with no time shift).  The alternation of measured and interpolated samples and the
   jitter of the ~4 Hz car-data timestamps put a ripple at about 4 Hz into the interpolated
   curve; 2 Hz removes it while keeping the braking transients (an F1 stop from 300 to
   100 km/h lasts 1.5-2 s, i.e. below 1 Hz).  The signal is padded by odd reflection over
   up to 1 s at each end, which keeps the end values and slopes.
4. **Cubic spline** (:class:`scipy.interpolate.CubicSpline`) through the filtered 1 kHz grid
   for evaluation at arbitrary times (C2: no steps in speed or acceleration).

The resulting :class:`ResampledTrace` is built once and evaluated many times; speeds are
clamped at >= 0.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Iterator
from dataclasses import dataclass
from importlib.resources import files
from importlib.resources.abc import Traversable
from pathlib import Path
from typing import IO, TYPE_CHECKING

import numpy as np

from plant_sim.errors import TelemetryError

if TYPE_CHECKING:  # imported where a lap is resampled: a plant given its prepared inputs
    from scipy.interpolate import CubicSpline  # (hil/config/plant_inputs.py) never imports it

TIME_COLUMN = "time_s"
SPEED_COLUMN = "speed_kmh"
MAX_SPEED_KMH = 400.0
MERGE_WINDOW_S = 5e-3
MERGE_TOLERANCE_S = 1e-6
GRID_RATE_HZ = 1000.0
LOWPASS_CUTOFF_HZ = 2.0
LOWPASS_ORDER = 2
PAD_S = 1.0
MIDPOINT_TOLERANCE_KMH = 0.5 + 1e-9
MIDPOINT_MIN_ERROR_KMH = 2.0


@dataclass(frozen=True)
class RawTrace:
    """Validated samples of a speed CSV, as read.

    Parameters
    ----------
    source
        File name used in messages.
    time_s, speed_kmh
        Samples (read-only arrays); time is non-decreasing.
    line_numbers
        CSV line of every sample (the header is the first non-blank line).
    """

    source: str
    time_s: np.ndarray
    speed_kmh: np.ndarray
    line_numbers: tuple[int, ...]


def shipped_file(name: str) -> Traversable:
    """Path-like handle of a CSV shipped in ``plant_sim/data``.

    Parameters
    ----------
    name
        File name, e.g. ``"baku_2022_q_lap.csv"``.

    Returns
    -------
    importlib.resources.abc.Traversable
        Works from a source tree and from an installed package.
    """
    return files("plant_sim") / "data" / name


def _read_text(path: Path | Traversable, source: str) -> str:
    try:
        return path.read_text(encoding="utf-8-sig")
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise TelemetryError(f"{source}: cannot read telemetry file: {reason}") from exc
    except UnicodeDecodeError as exc:
        raise TelemetryError(
            f"{source}: not a UTF-8 text file (byte {exc.start}: {exc.reason}); "
            "expected a CSV with header 'time_s,speed_kmh'"
        ) from exc


def _column_indices(header: list[str], where: str) -> tuple[int, int]:
    names = [cell.strip() for cell in header]
    missing = [c for c in (TIME_COLUMN, SPEED_COLUMN) if c not in names]
    if missing:
        raise TelemetryError(
            f"{where}: header must contain columns "
            f"'{TIME_COLUMN},{SPEED_COLUMN}', missing {', '.join(missing)}; got {names!r}"
        )
    return names.index(TIME_COLUMN), names.index(SPEED_COLUMN)


def _number(cell: str, column: str, where: str) -> float:
    try:
        value = float(cell)
    except ValueError:
        raise TelemetryError(f"{where}: {column} {cell.strip()!r} is not a number") from None
    if not math.isfinite(value):
        raise TelemetryError(f"{where}: {column} {cell.strip()!r} is not a finite number")
    return value


def _rows(handle: IO[str], source: str) -> Iterator[tuple[int, list[str]]]:
    reader = csv.reader(handle)
    try:
        for row in reader:
            if any(cell.strip() for cell in row):
                yield reader.line_num, row
    except csv.Error as exc:
        raise TelemetryError(
            f"{source}, line {reader.line_num + 1}: not a readable CSV text line ({exc})"
        ) from exc


def _parse_row(row: list[str], cols: tuple[int, int], where: str) -> tuple[float, float]:
    if len(row) <= max(cols):
        raise TelemetryError(f"{where}: expected at least {max(cols) + 1} cells, got {len(row)}")
    t = _number(row[cols[0]], TIME_COLUMN, where)
    v = _number(row[cols[1]], SPEED_COLUMN, where)
    if not 0.0 <= v <= MAX_SPEED_KMH:
        raise TelemetryError(
            f"{where}: {SPEED_COLUMN} must be in [0, {MAX_SPEED_KMH:g}] km/h, got {v!r}"
        )
    return t, v


def _read_samples(handle: IO[str], source: str) -> tuple[list[float], list[float], list[int]]:
    rows = _rows(handle, source)
    first = next(rows, None)
    if first is None:
        raise TelemetryError(
            f"{source}: file is empty; expected a header line '{TIME_COLUMN},{SPEED_COLUMN}' "
            "and at least 2 data lines"
        )
    cols = _column_indices(first[1], f"{source}, line {first[0]}")
    times: list[float] = []
    speeds: list[float] = []
    lines: list[int] = []
    for line, row in rows:
        where = f"{source}, line {line}"
        t, v = _parse_row(row, cols, where)
        if times and t < times[-1]:
            raise TelemetryError(
                f"{where}: {TIME_COLUMN} {t!r} is earlier than {times[-1]!r} on line "
                f"{lines[-1]}; time must not decrease"
            )
        times.append(t)
        speeds.append(v)
        lines.append(line)
    return times, speeds, lines


def load_csv(path: Path | Traversable, source: str | None = None) -> RawTrace:
    """Read and validate a ``time_s,speed_kmh`` CSV.

    Parameters
    ----------
    path
        File on disk or shipped resource.
    source
        Name used in error messages (default: ``str(path)``).

    Returns
    -------
    RawTrace
        The validated samples.

    Raises
    ------
    TelemetryError
        On any of the defects listed in the module docstring.
    """
    name = source if source is not None else str(path)
    times, speeds, lines = _read_samples(io.StringIO(_read_text(path, name)), name)
    if len(times) < 2:
        raise TelemetryError(
            f"{name}: expected at least 2 data lines after the header, got {len(times)}"
        )
    t = np.array(times)
    v = np.array(speeds)
    t.flags.writeable = False
    v.flags.writeable = False
    return RawTrace(source=name, time_s=t, speed_kmh=v, line_numbers=tuple(lines))


def merge_close_samples(
    time_s: np.ndarray, speed_kmh: np.ndarray, window_s: float = MERGE_WINDOW_S
) -> tuple[np.ndarray, np.ndarray]:
    """Merge samples closer than ``window_s`` into one (mean time, mean speed).

    A group starts at a sample and takes every following sample within ``window_s``
    (plus a 1 us rounding tolerance) of that first sample.

    Parameters
    ----------
    time_s, speed_kmh
        Samples with non-decreasing time.
    window_s
        Merge window.

    Returns
    -------
    tuple[numpy.ndarray, numpy.ndarray]
        Strictly increasing times and their speeds.
    """
    group = np.zeros(time_s.size, dtype=int)
    start = time_s[0]
    for i in range(1, time_s.size):
        if time_s[i] - start > window_s + MERGE_TOLERANCE_S:
            group[i] = group[i - 1] + 1
            start = time_s[i]
        else:
            group[i] = group[i - 1]
    counts = np.bincount(group)
    return np.bincount(group, time_s) / counts, np.bincount(group, speed_kmh) / counts


def flag_fastf1_midpoints(time_s: np.ndarray, speed_kmh: np.ndarray) -> np.ndarray:
    """Flag samples that are FastF1's index-ignoring midpoints (stage 0 of the module doc).

    Parameters
    ----------
    time_s, speed_kmh
        Samples with non-decreasing time.

    Returns
    -------
    numpy.ndarray
        Boolean mask, True where the sample equals the plain mean of its two neighbours
        within 0.5 km/h and is more than 2 km/h away from their time-weighted interpolation.
        The first and last samples are never flagged.
    """
    flags = np.zeros(time_s.size, dtype=bool)
    if time_s.size < 3:
        return flags
    left, mid, right = speed_kmh[:-2], speed_kmh[1:-1], speed_kmh[2:]
    span = time_s[2:] - time_s[:-2]
    valid = span > 0.0
    weight = np.where(valid, (time_s[1:-1] - time_s[:-2]) / np.where(valid, span, 1.0), 0.5)
    timed = left + weight * (right - left)
    is_mean = np.abs(mid - 0.5 * (left + right)) <= MIDPOINT_TOLERANCE_KMH
    flags[1:-1] = valid & is_mean & (np.abs(mid - timed) > MIDPOINT_MIN_ERROR_KMH)
    return flags


@dataclass(frozen=True)
class ResampledTrace:
    """Smooth speed curve built from a trace (see the module docstring).

    Parameters
    ----------
    source
        File name.
    duration_s
        Time from the first to the last merged sample.
    t0_s
        Time of the first merged sample in the file's clock (the curve starts at 0).
    spline
        Cubic spline through the filtered 1 kHz grid, km/h against seconds from ``t0_s``.
    n_dropped
        Samples dropped as FastF1 midpoints (stage 0).
    n_used
        Samples left after dropping and merging.
    """

    source: str
    duration_s: float
    t0_s: float
    spline: CubicSpline
    n_dropped: int
    n_used: int

    def __call__(self, t_s: np.ndarray) -> np.ndarray:
        """Speed in m/s at ``t_s`` seconds from the start, for ``0 <= t_s <= duration_s``."""
        kmh = np.asarray(self.spline(t_s), dtype=float)
        result: np.ndarray = np.maximum(kmh, 0.0) / 3.6
        return result


def _lowpass(grid_kmh: np.ndarray, rate_hz: float) -> np.ndarray:
    if rate_hz <= 2.0 * LOWPASS_CUTOFF_HZ or grid_kmh.size < 2:
        return grid_kmh
    from scipy.signal import butter, sosfiltfilt  # 0.5 s to import: only telemetry laps

    sos = butter(LOWPASS_ORDER, LOWPASS_CUTOFF_HZ, btype="low", fs=rate_hz, output="sos")
    padlen = min(grid_kmh.size - 1, round(PAD_S * rate_hz))
    filtered: np.ndarray = sosfiltfilt(sos, grid_kmh, padtype="odd", padlen=padlen)
    return filtered


def resample(raw: RawTrace, *, drop_fastf1_midpoints: bool = False) -> ResampledTrace:
    """Merge, PCHIP-interpolate, low-pass filter and spline a validated trace.

    Parameters
    ----------
    raw
        Output of :func:`load_csv`.
    drop_fastf1_midpoints
        Drop FastF1's index-ignoring midpoints first (stage 0 of the module docstring).

    Returns
    -------
    ResampledTrace
        Callable curve, time measured from the first merged sample.

    Raises
    ------
    TelemetryError
        If fewer than 2 samples remain after merging (the trace spans less than 5 ms).
    """
    keep = ~flag_fastf1_midpoints(raw.time_s, raw.speed_kmh) if drop_fastf1_midpoints else None
    t_in = raw.time_s if keep is None else raw.time_s[keep]
    v_in = raw.speed_kmh if keep is None else raw.speed_kmh[keep]
    t, v = merge_close_samples(t_in, v_in)
    if t.size < 2:
        raise TelemetryError(
            f"{raw.source}: all {raw.time_s.size} samples (lines {raw.line_numbers[0]}-"
            f"{raw.line_numbers[-1]}) lie within {MERGE_WINDOW_S * 1e3:g} ms of each other; "
            "expected a trace spanning at least 2 distinct times"
        )
    from scipy.interpolate import CubicSpline, PchipInterpolator

    t0, duration = float(t[0]), float(t[-1] - t[0])
    n = max(math.ceil(duration * GRID_RATE_HZ) + 1, 4)
    grid = np.linspace(0.0, duration, n)
    shaped = PchipInterpolator(t - t0, v)(grid)
    smooth = _lowpass(shaped, (n - 1) / duration)
    return ResampledTrace(
        source=raw.source,
        duration_s=duration,
        t0_s=t0,
        spline=CubicSpline(grid, smooth),
        n_dropped=raw.time_s.size - t_in.size,
        n_used=t.size,
    )


def load_resampled(
    path: Path | Traversable, source: str | None = None, *, drop_fastf1_midpoints: bool = False
) -> ResampledTrace:
    """Shorthand for ``resample(load_csv(path, source), drop_fastf1_midpoints=...)``.

    Parameters
    ----------
    path
        File on disk or shipped resource.
    source
        Name used in error messages.
    drop_fastf1_midpoints
        See :func:`resample`.

    Returns
    -------
    ResampledTrace
        The smooth curve.
    """
    return resample(load_csv(path, source), drop_fastf1_midpoints=drop_fastf1_midpoints)

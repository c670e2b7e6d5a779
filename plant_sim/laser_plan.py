"""What the ride-height laser will see in a run, drawn before the run: a :class:`LaserPlan`.

Over the ECU samples ``t_k = k * dt`` of a run the plan says which samples take a
measurement (every :meth:`plant_sim.laser.LaserSpec.period_samples`, from ``k = 0``), the
unit normals of the sensor noise and of the surface texture at every sample, the ground
height under the spot, and which samples drop out. The compiled loop then only indexes it.

Random dropouts (spray, dirt on the window): at every ECU sample a dropout starts with
probability ``1 - exp(-rate * dt)`` (Poisson starts of ``dropout_rate_hz``), and lasts
``ceil(L / dt)`` samples with ``L`` exponential of mean ``dropout_mean_s``; dropouts that
overlap merge. Its long-run fraction of dropped samples is :func:`dropout_fraction`.

Kerbs: the spot is taken on the wheel's path at the wheel's station (a quarter car has one
station), so the ground under it is the kerb's height ``road_m``
(:func:`plant_sim.kerbs.road_height`) and a kerb shortens the reading by its height. On a
kerb's flank the spot drops out where the ground's slope along the path, ``|dr/ds|``
(backward difference over one ECU sample, ``ds = v dt``), exceeds ``tan(tilt_limit_deg)``:
the class's manuals say a tilt beyond 5 degrees disturbs a reading on a highly reflecting
surface, and a kerb is painted. With the default 5 degrees the 25 mm flat kerb (steepest
8.9 degrees) drops out on the steep middles of its ramps and reads on its top, and the
40 mm sausage kerb (steepest 17.4 degrees) drops out on both flanks.

A failed laser (:attr:`plant_sim.laser.LaserSpec.fail_at_s`): from the sample nearest to
``trace_start_s + fail_at_s`` (the trace's time, as kerbs and gusts count it) to the run's
end every sample drops out. The random streams are drawn all the same, so the samples before
the failure are those of the same laser without it.

Streams: the plan draws from ``SeedSequence(seed, spawn_key=(LASER_STREAM,))`` (the half
car's rear laser from ``REAR_LASER_STREAM``'s) and three
children of it (noise, texture, dropouts), so it never touches the accelerometer and
potentiometer stream (``default_rng(seed)``) and each of its own streams stays the same
when another one's parameters change.
"""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass

import numpy as np

from plant_sim.errors import ParameterError
from plant_sim.laser import LaserSpec

LASER_STREAM = zlib.crc32(b"plant_sim.laser")
"""Spawn key of the laser's random streams (a name's checksum: no other stream uses it)."""
REAR_LASER_STREAM = zlib.crc32(b"plant_sim.laser.rear")
"""Spawn key of the half car's rear laser (its front one draws from :data:`LASER_STREAM`)."""

_FRACTION_TERMS = 1e-17
"""Where the product of :func:`dropout_fraction` stops: a factor closer to 1 than this."""


@dataclass(frozen=True)
class LaserPlan:
    """The laser's inputs at every ECU sample of a run (arrays of ``n_samples``)."""

    measure: np.ndarray
    """bool: a measurement is taken at this sample."""
    unit_noise: np.ndarray
    """Unit normals of the sensor noise."""
    unit_texture: np.ndarray
    """Unit normals of the surface texture."""
    ground_m: np.ndarray
    """Ground height under the spot above the track [m] (the kerb's height)."""
    dropped: np.ndarray
    """bool: the sample is a dropout (random, or a kerb's flank)."""
    kerb_edge: np.ndarray
    """bool: the sample drops out because of a kerb's slope (a part of ``dropped``)."""
    failed: np.ndarray
    """bool: the laser has failed at this sample (a part of ``dropped``)."""


def dropout_fraction(spec: LaserSpec, *, dt_s: float) -> float:
    """Long-run probability that an ECU sample is a random dropout.

    A sample is covered when some earlier start ``d`` samples back lasts more than ``d``
    samples, so with start probability ``p`` and ``P(length > d) = exp(-d dt / mean)``::

        1 - prod_{d >= 0} (1 - p exp(-d dt / mean))

    (close to ``1 - exp(-rate * mean)`` when ``dt`` is short against the mean).
    """
    p = _start_probability(spec, dt_s=dt_s)
    decay = math.exp(-dt_s / spec.dropout_mean_s)
    log_free, term = 0.0, p
    while term > _FRACTION_TERMS:
        log_free += math.log1p(-term)
        term *= decay
    return -math.expm1(log_free)


def _start_probability(spec: LaserSpec, *, dt_s: float) -> float:
    """Probability that a dropout starts at a given ECU sample."""
    return -math.expm1(-spec.dropout_rate_hz * dt_s)


def random_dropouts(spec: LaserSpec, *, n_samples: int, dt_s: float,
                    rng: np.random.Generator) -> np.ndarray:
    """bool mask of the random dropouts over ``n_samples`` ECU samples."""
    starts = np.flatnonzero(rng.random(n_samples) < _start_probability(spec, dt_s=dt_s))
    lengths = np.maximum(np.ceil(rng.exponential(spec.dropout_mean_s, starts.size) / dt_s), 1)
    ends = np.minimum(starts + lengths.astype(np.int64), n_samples)
    edges = np.zeros(n_samples + 1, dtype=np.int64)
    np.add.at(edges, starts, 1)
    np.add.at(edges, ends, -1)
    return np.cumsum(edges[:-1]) > 0


def kerb_edges(spec: LaserSpec, *, road_m: np.ndarray, ground_mps: np.ndarray,
               dt_s: float) -> np.ndarray:
    """bool mask of the samples where the ground under the spot is steeper than the limit.

    The slope is ``|r_k - r_{k-1}| / ds`` with ``ds`` the distance travelled over the
    sample (trapezoidal in the ground speed); a sample where the car does not move has no
    slope (the road height is a function of the distance, so it does not change either).
    """
    rise = np.abs(np.diff(road_m, prepend=road_m[:1]))
    ds = 0.5 * (ground_mps + np.concatenate((ground_mps[:1], ground_mps[:-1]))) * dt_s
    steep = rise > math.tan(math.radians(spec.tilt_limit_deg)) * ds
    return steep & (rise > 0.0)


def failed_samples(spec: LaserSpec, *, n_samples: int, dt_s: float,
                   trace_start_s: float) -> np.ndarray:
    """bool mask of the samples at and after the laser's failure (none without one).

    Raises
    ------
    ParameterError
        The failure falls after the run's last sample.
    """
    failed = np.zeros(n_samples, dtype=np.bool_)
    if spec.fail_at_s is None:
        return failed
    k = round((trace_start_s + spec.fail_at_s) / dt_s)
    if k > n_samples - 1:
        raise ParameterError(f"laser plan: expected fail_at_s within the trace (at most "
                             f"{(n_samples - 1) * dt_s - trace_start_s:g} s), got "
                             f"{spec.fail_at_s!r}")
    failed[k:] = True
    return failed


def _track_array(values: np.ndarray | None, name: str, n_samples: int) -> np.ndarray:
    """``values`` as a finite float array of ``n_samples`` (zeros when ``None``)."""
    if values is None:
        return np.zeros(n_samples)
    a = np.asarray(values, dtype=float)
    if a.shape != (n_samples,) or not np.all(np.isfinite(a)):
        raise ParameterError(f"laser plan: expected {name} as {n_samples} finite values, got "
                             f"shape {a.shape} ({np.count_nonzero(~np.isfinite(a))} not finite)")
    return a


def laser_plan(spec: LaserSpec, *, n_samples: int, dt_s: float, seed: int,
               road_m: np.ndarray | None = None,
               ground_mps: np.ndarray | None = None, trace_start_s: float = 0.0,
               stream: int = LASER_STREAM) -> LaserPlan:
    """The laser's measurement samples, noises, ground and dropouts of a run.

    Parameters
    ----------
    spec
        The sensor.
    n_samples
        ECU samples of the run.
    dt_s
        ECU sample time [s]; ``spec.rate_hz`` must divide ``1 / dt_s``.
    seed
        The run's seed (the same as the other sensors'; the laser's streams are its own).
    road_m
        Road height under the wheel at every ECU sample [m] (``None``: a flat track).
    ground_mps
        Ground speed at every ECU sample [m/s], needed with ``road_m`` for the slope.
    trace_start_s
        Where the trace begins in the run [s] (after its run-up and hold): the origin of
        ``spec.fail_at_s``.
    stream
        The spawn key of the plan's streams: :data:`LASER_STREAM` (the quarter car's laser,
        the half car's front one) or another laser's (:data:`REAR_LASER_STREAM`).

    Raises
    ------
    ParameterError
        A rate not dividing the ECU rate, arrays of another length or not finite, a
        negative speed, ``road_m`` without ``ground_mps``, or a failure after the run.
    """
    period = spec.period_samples(dt_s)
    if isinstance(n_samples, bool) or not isinstance(n_samples, int | np.integer) \
            or n_samples < 1:
        raise ParameterError(f"laser plan: expected n_samples an integer >= 1, got {n_samples!r}")
    if road_m is not None and ground_mps is None:
        raise ParameterError("laser plan: expected ground_mps with road_m (the kerb's slope "
                             "needs the distance travelled), got road_m alone")
    road = _track_array(road_m, "road_m", n_samples)
    speed = _track_array(ground_mps, "ground_mps", n_samples)
    if np.any(speed < 0.0):
        raise ParameterError(f"laser plan: expected ground_mps >= 0, got {speed.min()!r}")
    noise_ss, texture_ss, dropout_ss = np.random.SeedSequence(
        seed, spawn_key=(stream,)).spawn(3)
    edge = kerb_edges(spec, road_m=road, ground_mps=speed, dt_s=dt_s)
    failed = failed_samples(spec, n_samples=n_samples, dt_s=dt_s, trace_start_s=trace_start_s)
    dropped = random_dropouts(spec, n_samples=n_samples, dt_s=dt_s,
                              rng=np.random.default_rng(dropout_ss)) | edge | failed
    return LaserPlan(
        measure=np.arange(n_samples) % period == 0,
        unit_noise=np.random.default_rng(noise_ss).standard_normal(n_samples),
        unit_texture=np.random.default_rng(texture_ss).standard_normal(n_samples),
        ground_m=road, dropped=dropped, kerb_edge=edge, failed=failed,
    )

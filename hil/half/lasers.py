"""The half car's two ride-height lasers in its closed loop: their readings and the float path.

One laser at each axle reads the floor's distance to the ground under the axle (the floor's
ride height there, a kerb under the tyre raising the ground under the spot), as the quarter
car's laser reads its floor (:mod:`plant_sim.laser`: rate, latency, noise, texture,
dropouts, range, a failure), each from its own random streams (the front from the quarter
car's, the rear from :data:`~plant_sim.laser_plan.REAR_LASER_STREAM`). The delivered
readings go to the float laser path (:mod:`firmware_model.half_laser_float`).

A run starts in steady state: the lasers were already measuring, so the ``latency`` samples
before the run are the sensors measuring the starting floor (:func:`pre_measure`), and
the first readings arrive from the run's first samples, as the loop's remembered estimates
hold the starting estimate (:func:`~firmware_model.half_laser_float.fill_rings`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from firmware_model.half_design import HalfControllerDesign
from firmware_model.half_laser_float import (
    AxleReading,
    HalfLaserController,
    fill_rings,
    no_half_laser,
    realise_half_laser,
)
from firmware_model.laser_float import LaserState, laser_init, no_laser
from firmware_model.tuning import LaserTuning
from hil.errors import SimulationError
from hil.loop.laser_loop import LaserLoop, laser_loop, laser_sense, no_laser_loop
from plant_sim.jit import jit_inline
from plant_sim.laser import LaserSpec, LaserStatus
from plant_sim.laser_plan import LASER_STREAM, REAR_LASER_STREAM

VALID = int(LaserStatus.VALID)
"""A laser reading the sensor flags valid."""


@dataclass(frozen=True)
class LaserSetup:
    """What a closed-loop run needs to read its lasers: the front and the rear sensor (the
    path is designed for the front's data sheet), the path's tuning, the ground speed at
    every half step (a kerb's flank is a dropout: its slope needs the distance travelled)
    and where the trace begins in the run [s] (a failure's origin)."""

    specs: tuple[LaserSpec, LaserSpec]
    ground_half_mps: np.ndarray
    tuning: LaserTuning = field(default_factory=LaserTuning)
    trace_start_s: float = 0.0


class HalfLasers(NamedTuple):
    """The two lasers of a closed-loop run: the sensors (:class:`~hil.loop.laser_loop.
    LaserLoop`, their plans over ``pre + n`` samples, the first ``pre`` before the run), the
    float path's constants and each axle's state; ``on`` false: a run without them."""

    on: bool
    pre: int
    front: LaserLoop
    rear: LaserLoop
    ctrl: HalfLaserController
    front_state: LaserState
    rear_state: LaserState

    def delivered(self) -> np.ndarray:
        """``(n, 4)`` int64: the front's and the rear's delivered count and status per
        sample of the run (:data:`~hil.loop.laser_loop.NOT_DELIVERED` between readings)."""
        return np.hstack([self.front.log[self.pre:], self.rear.log[self.pre:]])


def half_lasers(design: HalfControllerDesign, setup: LaserSetup, *, phi: np.ndarray,
                ts: float, n_samples: int, seed: int, road_front_m: np.ndarray,
                road_rear_m: np.ndarray, xh0: np.ndarray) -> HalfLasers:
    """The lasers of a run of ``n_samples`` (the road under each axle at every sample),
    their float path designed for ``setup.specs[0]`` (the data sheet's, as the quarter
    car's) with the observer matrix ``phi``, the rings holding the starting estimate
    ``xh0``.

    Raises
    ------
    SimulationError
        Two lasers of another rate or latency (the path is designed for one pattern).
    """
    front, rear = setup.specs
    ground_mps = np.ascontiguousarray(setup.ground_half_mps[0:2 * n_samples:2])
    if (front.rate_hz, front.latency_samples) != (rear.rate_hz, rear.latency_samples):
        raise SimulationError(
            f"the half car's lasers must share their rate and latency, got {front.rate_hz:g} "
            f"Hz/{front.latency_samples} samples (front) and {rear.rate_hz:g} "
            f"Hz/{rear.latency_samples} samples (rear)")
    ctrl = realise_half_laser(design, phi=phi, laser=front, ts=ts, tuning=setup.tuning)
    pre = ctrl.latency
    start = setup.trace_start_s + pre * ts  # the plans count from their first sample

    def sensor(spec: LaserSpec, road: np.ndarray, stream: int) -> LaserLoop:
        return laser_loop(spec, n_samples=pre + n_samples, dt_s=ts, seed=seed,
                          road_m=_before(road, pre), ground_mps=_before(ground_mps, pre),
                          ctrl=no_laser(), trace_start_s=start, stream=stream)

    states = (laser_init(), laser_init())
    fill_rings(states, ctrl, xh0)
    return HalfLasers(on=True, pre=pre, front=sensor(front, road_front_m, LASER_STREAM),
                      rear=sensor(rear, road_rear_m, REAR_LASER_STREAM), ctrl=ctrl,
                      front_state=states[0], rear_state=states[1])


def _before(values: np.ndarray, pre: int) -> np.ndarray:
    """``values`` with ``pre`` copies of its first in front (the samples before the run)."""
    return np.ascontiguousarray(np.concatenate([np.full(pre, values[0]), values]))


def no_half_lasers() -> HalfLasers:
    """The lasers' part of a run without them."""
    return HalfLasers(on=False, pre=0, front=no_laser_loop(), rear=no_laser_loop(),
                      ctrl=no_half_laser(), front_state=laser_init(), rear_state=laser_init())


@jit_inline
def pre_measure(h: HalfLasers, z_front_m: float, z_rear_m: float) -> None:
    """The ``pre`` samples before the run: both sensors measure the starting floor (none of
    their readings is delivered yet: the latency is ``pre``)."""
    for i in range(h.pre):
        laser_sense(h.front, z_front_m, i)
        laser_sense(h.rear, z_rear_m, i)


@jit_inline
def sense_axles(h: HalfLasers, z_front_m: float, z_rear_m: float, k: int
                ) -> tuple[AxleReading, AxleReading]:
    """Sample ``k`` of the run: both lasers measure (when their plans say so) and deliver."""
    f_fresh, f_count, f_status = laser_sense(h.front, z_front_m, h.pre + k)
    r_fresh, r_count, r_status = laser_sense(h.rear, z_rear_m, h.pre + k)
    return (AxleReading(f_fresh == 1, f_status == VALID, f_count),
            AxleReading(r_fresh == 1, r_status == VALID, r_count))

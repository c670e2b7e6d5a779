"""The ride-height laser inside the compiled loop: the sensor's reading, its latency, and the
float laser design that takes it (:mod:`firmware_model.laser_float`).

Everything the loop needs of the laser travels in one :class:`LaserLoop`: the seeded plan
(:func:`plant_sim.laser_plan.laser_plan`), the sensor's constants and delay ring, the
controller's constants and state, and a log of what was delivered. A loop without the
laser gets :func:`no_laser_loop` (``on`` false, one-sample arrays): the loop's code and
results are then those of the two-sensor loop.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from firmware_model.laser_fixed import LaserFixed, LaserFwState, laser_fw_init, no_laser_fixed
from firmware_model.laser_float import LaserController, LaserState, laser_init, no_laser
from plant_sim.jit import jit_inline
from plant_sim.laser import LaserConstants, LaserSpec, laser_reading
from plant_sim.laser_delay import LaserDelay, laser_delay_init, laser_delay_step
from plant_sim.laser_plan import LASER_STREAM, laser_plan

NOT_DELIVERED = -1
"""Count and status of :attr:`LaserLoop.log` at a sample that delivered no reading."""


class LaserLoop(NamedTuple):
    """The laser's part of one run of the loop (arrays over its samples)."""

    on: bool
    measure: np.ndarray  # bool: a measurement at this sample
    unit_noise: np.ndarray
    unit_texture: np.ndarray
    ground_m: np.ndarray  # ground under the spot [m]
    dropped: np.ndarray  # bool
    sensor: LaserConstants
    delay: LaserDelay
    ctrl: LaserController
    state: LaserState
    fixed: LaserFixed
    fw_state: LaserFwState
    log: np.ndarray  # (n, 2) int64: delivered count and status, NOT_DELIVERED between


def laser_loop(spec: LaserSpec, *, n_samples: int, dt_s: float, seed: int,
               road_m: np.ndarray, ground_mps: np.ndarray, ctrl: LaserController,
               fixed: LaserFixed | None = None, trace_start_s: float = 0.0,
               stream: int = LASER_STREAM) -> LaserLoop:
    """The laser of a run of ``n_samples`` (road height and ground speed per sample; the
    trace, where a failure's time counts from, begins at ``trace_start_s``; its random
    streams spawned with ``stream``): the float laser path ``ctrl`` and, for the firmware,
    its integer twin ``fixed``."""
    plan = laser_plan(spec, n_samples=n_samples, dt_s=dt_s, seed=seed, road_m=road_m,
                      ground_mps=ground_mps, trace_start_s=trace_start_s, stream=stream)
    return LaserLoop(
        on=True, measure=plan.measure, unit_noise=plan.unit_noise,
        unit_texture=plan.unit_texture, ground_m=np.ascontiguousarray(plan.ground_m),
        dropped=plan.dropped, sensor=spec.constants(dt_s=dt_s),
        delay=laser_delay_init(spec.latency_samples), ctrl=ctrl, state=laser_init(),
        fixed=no_laser_fixed() if fixed is None else fixed, fw_state=laser_fw_init(),
        log=np.full((n_samples, 2), NOT_DELIVERED, np.int64),
    )


def no_laser_loop() -> LaserLoop:
    """The laser's part of a loop without one."""
    flags, zeros = np.zeros(1, np.bool_), np.zeros(1)
    return LaserLoop(on=False, measure=flags, unit_noise=zeros, unit_texture=zeros,
                     ground_m=zeros, dropped=flags, sensor=LaserSpec().constants(dt_s=1e-4),
                     delay=laser_delay_init(0), ctrl=no_laser(), state=laser_init(),
                     fixed=no_laser_fixed(), fw_state=laser_fw_init(),
                     log=np.zeros((1, 2), np.int64))


@jit_inline
def laser_sense(ll: LaserLoop, z_m: float, i: int) -> tuple[int, int, int]:
    """Sample ``i``: the sensor measures a floor at ``z_m`` when its plan says so; return
    what it delivers now ``(fresh, count, status)`` and log it."""
    fresh, count, status = 0, 0, 0
    if ll.measure[i]:
        count, status = laser_reading(z_m, ll.ground_m[i], ll.unit_noise[i],
                                      ll.unit_texture[i], ll.dropped[i], ll.sensor)
        fresh = 1
    fresh, count, status = laser_delay_step(ll.delay, fresh, count, status)
    if fresh:
        ll.log[i, 0] = count
        ll.log[i, 1] = status
    return fresh, count, status

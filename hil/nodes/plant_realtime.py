"""The plant node's realtime run on a raw port: the compiled loop
(:func:`hil.tasks.plant_realtime.realtime_cycles`) on the node's own state.

:meth:`hil.nodes.plant.PlantNode.run` calls :func:`run_realtime_on_wire` for a realtime run
on a :class:`~hil.frames.raw_port.RawPort` (vcan0, or a socket pair): the same run as the
node's Python realtime loop, on the same arrays (plant state, log, counts, commands, send
times), its monitor and counters handed back to the node afterwards, so that
:meth:`~hil.nodes.plant.PlantNode.finish` reports both alike. Without ``progress`` the whole
run is one compiled call (no Python between two cycles); with it, runs of
``progress_every`` cycles.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

from hil.errors import HilError
from hil.frames.codec import SENSOR_SIZE, SPEED_SIZE, RxCode
from hil.frames.raw_port import CANFD_MTU, RawPort
from hil.frames.truth_codec import TRUTH_SIZE
from hil.frames.wire import frame_buffer
from hil.frames.wire_clock import NS_PER_S
from hil.tasks.plant_realtime import RealtimeSlot, realtime_cycles, realtime_state
from hil.tasks.plant_wire import WireSlot, WireStatus
from plant_sim.jit import entry_point

PlantNode = Any
"""A :class:`hil.nodes.plant.PlantNode` (not imported: that module imports this one)."""

READ_TIMEOUT_S = 1.0
"""The socket's ``SO_RCVTIMEO`` meanwhile (the loop never waits in a read: it polls)."""


def _ids(node: PlantNode) -> np.ndarray:
    """The :class:`~hil.tasks.plant_wire.WireSlot` array of ``node``'s run."""
    c = node.codec
    ids = np.zeros(len(WireSlot), dtype=np.int64)
    ids[[WireSlot.SENSOR_DATA_ID, WireSlot.ACTUATOR_ID, WireSlot.ACTUATOR_DATA_ID,
         WireSlot.ACTUATOR_MAX_DELTA, WireSlot.SPEED_DATA_ID, WireSlot.SPEED_PERIOD]] = (
        c.sensor_data_id, c.actuator_id, c.actuator_data_id,
        node.actuator_rx.max_delta_counter, c.speed_data_id, node._speed_period)
    return ids


def _hand_back(node: PlantNode, mon: np.ndarray, fallback_cycles: np.ndarray,
               latencies_ns: np.ndarray, rejected: np.ndarray) -> None:
    """The loop's monitor, counters and latencies into the node's own objects."""
    m = node.monitor
    m.force, m.passive = int(mon[RealtimeSlot.FORCE]), bool(mon[RealtimeSlot.PASSIVE])
    m.missing_in_a_row = int(mon[RealtimeSlot.MISSING_IN_A_ROW])
    m.missing = int(mon[RealtimeSlot.MISSING])
    m.passive_cycles = int(mon[RealtimeSlot.PASSIVE_CYCLES])
    m.fallbacks = int(mon[RealtimeSlot.FALLBACKS])
    m.fallback_cycles = [int(c) for c in fallback_cycles[:m.fallbacks]]
    node._misses = int(mon[RealtimeSlot.DEADLINE_MISSES])
    node._sleep_late_max_s = int(mon[RealtimeSlot.SLEEP_LATE_MAX_NS]) / NS_PER_S
    n = int(mon[RealtimeSlot.LATENCIES])
    node._latencies = list(latencies_ns[:n] / NS_PER_S)
    if mon[RealtimeSlot.LATENCIES_DROPPED]:
        raise HilError(f"expected at most one answer per cycle ({latencies_ns.size}), got "
                       f"{n + int(mon[RealtimeSlot.LATENCIES_DROPPED])} valid answers")
    for code in np.flatnonzero(rejected):
        for _ in range(int(rejected[code])):
            node.actuator_rx.record(int(code))


def run_realtime_on_wire(node: PlantNode, raw: RawPort,
                         progress: Callable[[int, int], None] | None, *,
                         progress_every: int) -> None:
    """The realtime run of ``node`` (begun: :meth:`~hil.nodes.plant.PlantNode.begin`) on
    ``raw``, in compiled code (see the module docstring).

    Raises
    ------
    HilError
        The socket refused a frame, or more valid answers came than cycles were run.
    """
    prep, cfg, c = node._prep, node.config, node.codec
    n = cfg.n_steps
    fd = raw.wire(read_timeout_s=READ_TIMEOUT_S)
    period_s = cfg.dt_s / node.time_scale
    mon = realtime_state(hold_cycles=node.monitor.hold_cycles,
                         spin_ns=round(node.pace.spin_s(period_s) * NS_PER_S))
    fallback_cycles = np.zeros(n, dtype=np.int64)
    rejected = np.zeros(len(RxCode), dtype=np.int64)
    sent_at_ns = np.zeros(n, dtype=np.int64)
    latencies_ns = np.zeros(n, dtype=np.int64)
    args = (node._ps, prep.v_half, prep.r_half, prep.noise, prep.plant, prep.sensors,
            node._log, node._counts, node._commands, cfg.dt_s, cfg.actuator.lsb_n, _ids(node),
            node.actuator_rx.e2e.state, mon, fallback_cycles, node._truth_layout,
            frame_buffer(c.sensor_id, SENSOR_SIZE), frame_buffer(node._truth_id, TRUTH_SIZE),
            np.zeros(CANFD_MTU, dtype=np.uint8), rejected, node._speed,
            frame_buffer(c.speed_id, SPEED_SIZE), sent_at_ns, latencies_ns)
    cycles = entry_point(realtime_cycles, fd, 0, 0, 0, 0, *args)
    period_ns = round(period_s * NS_PER_S)
    step = progress_every if progress else max(n, 1)
    node._t_start = time.perf_counter()  # the run starts now, its loop resolved (as begin's)
    t0_ns = round(node._t_start * NS_PER_S)  # perf_counter: CLOCK_MONOTONIC, as the loop's
    k = 0
    while k < n:
        k, status = cycles(fd, k, min(n, k + step), t0_ns, period_ns, *args)
        if status == WireStatus.WRITE_FAILED:
            raise HilError(f"cycle {k}: the socket refused a frame")
        if progress and k % progress_every == 0:
            progress(k, n)
    _hand_back(node, mon, fallback_cycles, latencies_ns, rejected)

"""The plant's realtime cycles on a raw socket, compiled whole.

The realtime counterpart of :mod:`hil.tasks.plant_wire`: on a raw port (vcan0's AF_CAN
socket, or one end of an ``AF_UNIX`` socket pair carrying ``can_frame`` bytes) the plant
node (:class:`hil.nodes.plant.PlantNode`) hands its realtime run to :func:`realtime_cycles`,
which does per cycle ``k`` what the node's Python realtime loop
(``PlantNode._run_realtime``) does, in the same order:

1. wait for the cycle's start, ``t0 + k * period`` (a sleep to an absolute time, then a
   spin over the last ``mon[RealtimeSlot.SPIN_NS]``, as the Python loop's sleep and spin;
   the latest wake-up after a sleep's end is kept for the report); a start a whole period
   late is a deadline miss. The spin is the run's :class:`~hil.config.pacing.Pace`: 0.1 ms
   (sleep) or a whole period (spin: it never sleeps). A margin raised to the wake-ups'
   lateness beside an ECU that blocks was tried (December 2026) and dropped: in the
   emulated VM a spinning vCPU delays its sibling's wake-ups by milliseconds, so the ECU
   answered later (x0.02: 0 commands missing with the fixed margin, 63-151 of 800 with the
   raised one, over two VM boots and both ECUs); spinning pays beside an ECU that
   busy-polls (docs/hil.md, "Realtime");
2. if the previous cycle's answer was not found after its step, look again (take every
   frame queued, without waiting): the newest valid command, or none (missing), goes to the
   actuator monitor for cycle ``k - 1``;
3. the VehicleSpeed frame when due, the sensors and the SensorData frame, its send time;
4. the step's integration with the monitor's force, the PlantTruth frame every 10th cycle;
5. look for answers: the newest valid command, if any, is cycle ``k``'s.

Every valid ActuatorCmd found records its command for the cycle it echoes (the newest
cycle sent with those 16 bits) and the latency from that cycle's SensorData frame to the
look that found it; rejected ones are counted by :class:`~hil.frames.codec.RxCode`, other
frames skipped, exactly as the Python loop does with the same compiled checks
(:func:`~hil.tasks.plant_task.check_reply`). The actuator monitor
(:class:`hil.nodes.actuator_monitor.ActuatorMonitor`: hold, then 0 N) is
:func:`monitor_take` here, its state and counters in ``mon`` (:class:`RealtimeSlot`).
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np

from hil.config.pacing import SLEEP_MIN_S, SPIN_S
from hil.frames.codec import SPEED_SIZE, RxCode, pack_sensor, pack_speed
from hil.frames.wire import DATA_OFFSET, can_id_of, wire_write
from hil.frames.wire_clock import monotonic_ns, sleep_until_ns, wire_poll
from hil.tasks.plant_step import PlantState, plant_advance, plant_sense
from hil.tasks.plant_task import check_reply, truth_frame
from hil.tasks.plant_wire import _FLAGS, TRUTH_EVERY, WireSlot, WireStatus
from plant_sim.jit import jit, jit_inline
from plant_sim.params import PlantConstants
from plant_sim.sensors import SensorConstants

SPIN_NS = round(SPIN_S * 1e9)
"""The default spin (:class:`~hil.config.pacing.Pace`'s ``SLEEP``); a run's own is
``mon[RealtimeSlot.SPIN_NS]``."""
SLEEP_MIN_NS = round(SLEEP_MIN_S * 1e9)
"""No sleep shorter than this (:data:`hil.config.pacing.SLEEP_MIN_S`)."""


class RealtimeSlot(IntEnum):
    """The monitor's state, its counters and the loop's own in ``mon``."""

    FORCE = 0  # counts applied in the next step
    PASSIVE = 1  # 1 while the actuator is passive (0 N)
    MISSING_IN_A_ROW = 2
    MISSING = 3  # cycles whose command came in neither look
    PASSIVE_CYCLES = 4
    FALLBACKS = 5  # fallbacks to 0 N, their cycles in fallback_cycles
    HOLD_CYCLES = 6  # input: missing commands bridged by holding the last one
    TAKEN = 7  # 1: the previous cycle's answer was found after its step
    DEADLINE_MISSES = 8
    LATENCIES = 9  # latencies recorded in ``latencies``
    LATENCIES_DROPPED = 10  # valid answers beyond the capacity of ``latencies``
    SLEEP_LATE_MAX_NS = 11  # the latest wake-up after a sleep's end seen
    SPIN_NS = 12  # input: the spin before each cycle's start (a period or more: never sleeps)


def realtime_state(*, hold_cycles: int, spin_ns: int = SPIN_NS) -> np.ndarray:
    """A fresh ``mon`` array: force 0, active, no answer awaited."""
    mon = np.zeros(len(RealtimeSlot), dtype=np.int64)
    mon[RealtimeSlot.HOLD_CYCLES] = hold_cycles
    mon[RealtimeSlot.SPIN_NS] = spin_ns
    mon[RealtimeSlot.TAKEN] = 1
    return mon


@jit_inline
def monitor_take(mon: np.ndarray, fallback_cycles: np.ndarray, cycle: int, found: bool,
                 command: int) -> None:
    """:meth:`~hil.nodes.actuator_monitor.ActuatorMonitor.take` of cycle ``cycle`` on
    ``mon`` (``found`` false: its command is missing)."""
    if found:
        mon[RealtimeSlot.FORCE] = command
        mon[RealtimeSlot.PASSIVE] = 0
        mon[RealtimeSlot.MISSING_IN_A_ROW] = 0
        return
    mon[RealtimeSlot.MISSING] += 1
    mon[RealtimeSlot.MISSING_IN_A_ROW] += 1
    if mon[RealtimeSlot.MISSING_IN_A_ROW] > mon[RealtimeSlot.HOLD_CYCLES]:
        if not mon[RealtimeSlot.PASSIVE]:
            i = mon[RealtimeSlot.FALLBACKS]
            if i < fallback_cycles.size:
                fallback_cycles[i] = cycle
            mon[RealtimeSlot.FALLBACKS] = i + 1
        mon[RealtimeSlot.PASSIVE] = 1
        mon[RealtimeSlot.FORCE] = 0
        mon[RealtimeSlot.PASSIVE_CYCLES] += 1


@jit_inline
def pace(deadline_ns: int, period_ns: int, mon: np.ndarray) -> int:
    """Wait for the cycle's start; 1 if it had already passed by a whole period. The latest
    wake-up after a sleep's end goes to ``mon``; the spin is ``mon``'s too."""
    now = monotonic_ns()
    if now > deadline_ns + period_ns:
        return 1
    spin_ns = mon[RealtimeSlot.SPIN_NS]
    while now < deadline_ns:
        if deadline_ns - now > spin_ns + SLEEP_MIN_NS:
            wake = deadline_ns - spin_ns
            sleep_until_ns(wake)
            now = monotonic_ns()
            mon[RealtimeSlot.SLEEP_LATE_MAX_NS] = max(mon[RealtimeSlot.SLEEP_LATE_MAX_NS],
                                                      now - wake)
        else:
            now = monotonic_ns()
    return 0


@jit_inline
def drain(fd: int, k: int, rx: np.ndarray, ids: np.ndarray, rx_state: np.ndarray,
          rejected: np.ndarray, commands: np.ndarray, sent_at_ns: np.ndarray,
          latencies_ns: np.ndarray, mon: np.ndarray) -> tuple[bool, int]:
    """Take every frame queued, as of cycle ``k``: (a valid command found, the newest)."""
    found, newest = False, 0
    actuator_id = ids[WireSlot.ACTUATOR_ID]
    while wire_poll(fd, rx) > 0:
        can_id = can_id_of(rx)
        if can_id & _FLAGS or (can_id & 0x7FF) != actuator_id:
            continue
        length = int(rx[4])
        code, echo, force = check_reply(rx_state, ids[WireSlot.ACTUATOR_DATA_ID],
                                        ids[WireSlot.ACTUATOR_MAX_DELTA],
                                        rx[DATA_OFFSET:DATA_OFFSET + length])
        if code > RxCode.OK_SOME_LOST:
            rejected[code] += 1
            continue
        found, newest = True, force
        now = monotonic_ns()
        cycle = k - ((k - echo) & 0xFFFF)  # the newest cycle sent with these low 16 bits
        if 0 <= cycle < commands.size:
            commands[cycle] = force
            i = mon[RealtimeSlot.LATENCIES]
            if i < latencies_ns.size:
                latencies_ns[i] = now - sent_at_ns[cycle]
                mon[RealtimeSlot.LATENCIES] = i + 1
            else:
                mon[RealtimeSlot.LATENCIES_DROPPED] += 1
    return found, newest


@jit
def realtime_cycles(fd: int, k0: int, k1: int, t0_ns: int, period_ns: int, ps: PlantState,
                    v_half: np.ndarray, r_half: np.ndarray, noise: np.ndarray,
                    c: PlantConstants, s: SensorConstants, log: np.ndarray,
                    counts: np.ndarray, commands: np.ndarray, dt: float, force_lsb: float,
                    ids: np.ndarray, rx_state: np.ndarray, mon: np.ndarray,
                    fallback_cycles: np.ndarray, layout: np.ndarray, tx_sensor: np.ndarray,
                    tx_truth: np.ndarray, rx: np.ndarray, rejected: np.ndarray,
                    speed: np.ndarray, tx_speed: np.ndarray, sent_at_ns: np.ndarray,
                    latencies_ns: np.ndarray) -> tuple[int, int]:
    """Cycles ``k0`` to ``k1 - 1`` of a run of ``commands.size`` cycles started at
    ``t0_ns`` (see the module docstring): (the cycle it stopped at, a
    :class:`~hil.tasks.plant_wire.WireStatus`, ``DONE`` or ``WRITE_FAILED``). After the
    run's last cycle it waits for the next start and looks for that cycle's answer, if it
    was not found after its step, as the Python loop does."""
    period = ids[WireSlot.SPEED_PERIOD]
    n = commands.size
    for k in range(k0, k1):
        mon[RealtimeSlot.DEADLINE_MISSES] += pace(t0_ns + k * period_ns, period_ns, mon)
        if not mon[RealtimeSlot.TAKEN]:
            found, command = drain(fd, k - 1, rx, ids, rx_state, rejected, commands,
                                   sent_at_ns, latencies_ns, mon)
            monitor_take(mon, fallback_cycles, k - 1, found, command)
        if period > 0 and k % period == 0:
            pack_speed(tx_speed[DATA_OFFSET:DATA_OFFSET + SPEED_SIZE],
                       ids[WireSlot.SPEED_DATA_ID], k // period, speed[k])
            if wire_write(fd, tx_speed) < 0:
                return k, WireStatus.WRITE_FAILED
        a, p = plant_sense(ps, v_half[2 * k], r_half[2 * k], noise[k, 0], noise[k, 1], c, s,
                           log, k)
        counts[k, 0] = a
        counts[k, 1] = p
        pack_sensor(tx_sensor[DATA_OFFSET:], ids[WireSlot.SENSOR_DATA_ID], k, k, a, p)
        if wire_write(fd, tx_sensor) < 0:
            return k, WireStatus.WRITE_FAILED
        sent_at_ns[k] = monotonic_ns()
        force = mon[RealtimeSlot.FORCE] * force_lsb
        ps.acting[0] = force
        log[k, 2] = force
        plant_advance(ps, v_half[2 * k], v_half[2 * k + 1], v_half[2 * k + 2],
                      r_half[2 * k], r_half[2 * k + 1], r_half[2 * k + 2], dt, c)
        if k % TRUTH_EVERY == 0:
            truth_frame(tx_truth[DATA_OFFSET:], layout, log[k], mon[RealtimeSlot.PASSIVE], k)
            if wire_write(fd, tx_truth) < 0:
                return k, WireStatus.WRITE_FAILED
        found, command = drain(fd, k, rx, ids, rx_state, rejected, commands, sent_at_ns,
                               latencies_ns, mon)
        mon[RealtimeSlot.TAKEN] = 1 if found else 0
        if found:
            monitor_take(mon, fallback_cycles, k, True, command)
    if k1 == n and n > 0 and not mon[RealtimeSlot.TAKEN]:
        pace(t0_ns + n * period_ns, period_ns, mon)
        found, command = drain(fd, n - 1, rx, ids, rx_state, rejected, commands, sent_at_ns,
                               latencies_ns, mon)
        monitor_take(mon, fallback_cycles, n - 1, found, command)
        mon[RealtimeSlot.TAKEN] = 1
    return k1, WireStatus.DONE

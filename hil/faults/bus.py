"""The fault layer: a :class:`can.BusABC` that wraps a node's bus and breaks what it sends.

A node sends through a :class:`FaultyBus` exactly as through any python-can bus; the
faults of :mod:`hil.faults.spec` that act on its frames drop, hold back, repeat, reorder,
truncate or corrupt them inside their window, or rewrite a sensor reading (re-protected with
a valid CRC and counter, as a faulty sensor behind a healthy transceiver would look).
Everything that reaches the wire is counted per identifier (:attr:`FaultyBus.on_wire`), so
that the harness can account for every frame in the log. Reception is passed through.

The harness tells the bus the loop cycle (:attr:`FaultyBus.cycle`) before each cycle's
frames and calls :meth:`FaultyBus.release` to send the frames a delay holds back.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import can

from hil.faults.laser import LASER_BUS_FAULTS, LaserMemory, rewrite_laser
from hil.faults.spec import FaultKind, FaultSpec
from hil.frames.codec import LoopCodec

SENSOR_FAULTS = frozenset({
    FaultKind.DROP, FaultKind.DELAY, FaultKind.DUPLICATE, FaultKind.REORDER,
    FaultKind.CORRUPT_CRC, FaultKind.WRONG_DLC, FaultKind.STALE_COUNTER,
    FaultKind.SENSOR_STUCK, FaultKind.SENSOR_SATURATED, FaultKind.SENSOR_TIMEOUT,
})
"""Faults acting on the plant's SensorData frames."""

ACTUATOR_FAULTS = frozenset({FaultKind.ACTUATOR_TIMEOUT})
"""Faults acting on the ECU's ActuatorCmd frames."""


@dataclass
class _Memory:
    """What a fault remembers across frames inside its window."""

    frozen: tuple[int, int] | None = None  # stuck sensor reading
    counter: int | None = None  # frozen alive counter
    group: list[can.Message] = field(default_factory=list)  # reorder
    held: list[tuple[int, can.Message]] = field(default_factory=list)  # delay: (due, frame)
    laser: LaserMemory = field(default_factory=LaserMemory)  # the laser's faults


class FaultyBus(can.BusABC):
    """``inner`` with the ``faults`` acting on frames with identifier ``target_id``, the
    laser's (:data:`~hil.faults.laser.LASER_BUS_FAULTS`) on the codec's LaserHeight."""

    def __init__(self, inner: can.BusABC, *, faults: Sequence[FaultSpec], target_id: int,
                 codec: LoopCodec, **kwargs: Any) -> None:
        super().__init__(channel=getattr(inner, "channel_info", "faulty"), **kwargs)
        self.inner, self.faults, self.target_id, self.codec = inner, list(faults), target_id, codec
        self.cycle = 0
        self.on_wire: Counter[int] = Counter()
        self._memory = {id(f): _Memory() for f in self.faults}

    # -- python-can interface -----------------------------------------------------------------
    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        """Send ``msg`` through the faults active in the current cycle."""
        frames = [msg]
        for fault in self.faults:
            target = (self.codec.laser_id if fault.kind in LASER_BUS_FAULTS
                      else self.target_id)
            if msg.arbitration_id == target:
                frames = [out for f in frames for out in self._apply(fault, f)]
        for frame in frames:
            self._wire(frame)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        return self.inner.recv(timeout=timeout), False

    def shutdown(self) -> None:
        """Shut the wrapped bus down."""
        super().shutdown()
        self.inner.shutdown()

    # -- harness interface ----------------------------------------------------------------------
    def release(self) -> None:
        """Send the frames whose delay has expired (all of them once the window is over)."""
        for fault in self.faults:
            mem = self._memory[id(fault)]
            over = not fault.active(self.cycle)
            due = [m for t, m in mem.held if over or t <= self.cycle]
            mem.held = [(t, m) for t, m in mem.held if not (over or t <= self.cycle)]
            for frame in due:
                self._wire(frame)

    def _wire(self, msg: can.Message) -> None:
        self.inner.send(msg)
        self.on_wire[msg.arbitration_id] += 1

    # -- the faults -------------------------------------------------------------------------
    def _apply(self, fault: FaultSpec, msg: can.Message) -> list[can.Message]:
        k, kind = self.cycle, fault.kind
        mem = self._memory[id(fault)]
        if not fault.active(k):
            return [*self._flush_group(mem), msg]
        if kind in (FaultKind.DROP, FaultKind.SENSOR_TIMEOUT, FaultKind.ACTUATOR_TIMEOUT):
            return []
        if kind in LASER_BUS_FAULTS:
            return rewrite_laser(fault, mem.laser, msg, self.codec)
        if kind is FaultKind.DELAY:
            mem.held.append((k + fault.value, msg))
            return []
        if kind is FaultKind.DUPLICATE:
            return [msg] + [_copy(msg) for _ in range(fault.value)]
        if kind is FaultKind.REORDER:
            mem.group.append(msg)
            return self._flush_group(mem) if len(mem.group) >= max(fault.value, 2) else []
        return [self._rewrite(fault, mem, msg)]

    @staticmethod
    def _flush_group(mem: _Memory) -> list[can.Message]:
        group, mem.group = mem.group[::-1], []
        return group

    def _rewrite(self, fault: FaultSpec, mem: _Memory, msg: can.Message) -> can.Message:
        data = bytearray(msg.data)
        kind = fault.kind
        if kind is FaultKind.CORRUPT_CRC:
            if (self.cycle - fault.start) % max(fault.value, 1) == 0:
                data[0] ^= 0xFF
            return _copy(msg, data)
        if kind is FaultKind.WRONG_DLC:
            data = (data + bytes(8))[:min(fault.value, 8)]
            return _copy(msg, data)
        s = self.codec.decode_sensor(data)
        acc, pot, counter = s.acc_counts, s.pot_counts, s.counter
        if kind is FaultKind.SENSOR_STUCK:
            mem.frozen = mem.frozen or (acc, pot)
            acc, pot = mem.frozen
        elif kind is FaultKind.SENSOR_SATURATED:
            acc = fault.value
        elif kind is FaultKind.STALE_COUNTER:
            mem.counter = (counter - 1) % 15 if mem.counter is None else mem.counter
            counter = mem.counter
        return _copy(msg, self.codec.encode_sensor(counter=counter, cycle=s.cycle, acc=acc,
                                                   pot=pot))


def _copy(msg: can.Message, data: bytes | bytearray | None = None) -> can.Message:
    return can.Message(arbitration_id=msg.arbitration_id, is_extended_id=msg.is_extended_id,
                       data=bytes(msg.data if data is None else data))

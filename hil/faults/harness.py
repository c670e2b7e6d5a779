"""One run of the ECU and the plant with a fault injected, cycle by cycle, on one CAN channel.

The harness drives both nodes' clocks, so that every run is deterministic on python-can's
virtual bus and on SocketCAN vcan0 alike. Each node has its own :class:`can.BusABC` on the
channel, wrapped in a :class:`~hil.faults.bus.FaultyBus`; a third bus is the injector (run
control, unknown identifiers, the flood) and a fourth the monitor, which logs every frame.
Per loop cycle ``k``:

1. the plant reads its sensors and sends ``SensorData`` ``k`` (through the sensor faults),
   integrates step ``k`` with the force its actuator monitor selected;
2. the injector sends its frames of the cycle;
3. the ECU receives every frame on the wire (the harness knows how many were sent), answers
   each valid sensor frame, and its 100 us timer ticks;
4. the plant receives the ECU's frames and takes the command answering ``k`` (if any);
5. the monitor logs the cycle's frames.

Without a fault the commands are those of the lockstep HIL and of the co-simulation.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import can
import numpy as np

from can_dbc import Frame, load_database
from can_dbc.database import message
from firmware_model.calibration import Calibration
from firmware_model.supervisor import EcuState, SupervisorLimits
from firmware_model.tuning import SensorSet
from hil.errors import HilError
from hil.faults.bus import ACTUATOR_FAULTS, SENSOR_FAULTS, FaultyBus
from hil.faults.external_ecu import EXTERNAL_ECU, check_external
from hil.faults.laser import LASER_BUS_FAULTS, LaserTrace, inject_plant
from hil.faults.spec import FaultKind, FaultSpec
from hil.frames.codec import Rejection, loop_codec
from hil.frames.port import FramePath
from hil.frames.run_control import RunCommand, RunController, decode_raw
from hil.loop.laser_firmware import LaserFirmware, laser_firmware
from hil.loop.simulation import SimConfig
from hil.nodes.ecu import EcuNode
from hil.nodes.ecu_laser import EcuLaserNode
from hil.nodes.plant import PlantNode, PlantRunReport

DRAIN_TIMEOUT_S = 2.0
UNKNOWN_IDS = (0x7FF, 0x123, 0x555, 0x0FF, 0x3A0)
FLOOD_ID = 0x000


class TransportError(HilError):
    """A frame put on the wire never arrived at a node (the transport lost it)."""


@dataclass
class CycleTrace:
    """Per-cycle record of a run."""

    ecu_state: np.ndarray  # EcuState per cycle (INIT while the ECU is down)
    passive: np.ndarray  # the plant applied its passive fallback
    command: np.ndarray  # force of the last ActuatorCmd on the wire in the cycle (NaN: none)
    unknown_counted: list[tuple[int, int]] = field(default_factory=list)  # (cycle, RejUnknownId)
    laser: LaserTrace | None = None  # a laser run's laser path, readings and reports


@dataclass
class HarnessRun:
    """What a run produced."""

    plant: PlantRunReport
    trace: CycleTrace
    max_command_counts: int
    on_wire: Counter[int]
    logged: Counter[int]
    ecu_frames_received: int  # what the ECU nodes counted as received
    ecu_frames_accounted: int  # ... and as answered, rejected, ignored or run control
    ecu_frames_delivered: int  # what the harness handed them from the wire
    ecu_unknown_counted: int  # frames the ECU nodes counted as unknown identifiers
    log_path: Path | None


@dataclass
class _Receiver:
    """A bus and how many of the others' frames it has taken."""

    bus: FaultyBus
    baseline: int = 0
    taken: int = 0


class FaultHarness:
    """See the module docstring. A laser run (``config.sensor_set`` ``ACC_POT_LASER``) runs
    the laser ECU node on the laser firmware of ``config`` (``calibration`` then unused):
    the model's, the C receive path's (``ecu`` ``c``,
    :class:`firmware_harness.ecu_laser_node.CEcuLaserNode`) or the C executable's
    (``c-exe``, its compiled-in laser firmware, which must be the run's), on any bus (the
    harness's nodes take python-can's path everywhere; the executable its own socket)."""

    def __init__(self, config: SimConfig, *, calibration: Calibration, fault: FaultSpec | None,
                 interface: str = "virtual", channel: str = "porpoise-faults",
                 log_path: Path | None = None, ecu: str = "model") -> None:
        self.config, self.calibration, self.fault = config, calibration, fault
        self.ecu = ecu  # the ECU's firmware: the model, or the C receive path
        self.limits = SupervisorLimits()  # the ECU's state machine thresholds
        self.interface, self.channel = interface, channel
        self.codec = loop_codec()
        db = load_database()
        self._status = message(db, Frame.ECU_STATUS)
        self._log_path = log_path
        faults = [fault] if fault is not None else []
        self._sensor_faults = [f for f in faults if f.kind in SENSOR_FAULTS | LASER_BUS_FAULTS]
        self._actuator_faults = [f for f in faults if f.kind in ACTUATOR_FAULTS]
        self._buses: list[FaultyBus] = []  # every bus of the run, for the frame ledger
        self._dead: list[FaultyBus] = []  # buses already shut down (a killed ECU's)
        self._external: Counter[int] = Counter()  # what an ECU process sent (c-exe)
        self.laser: LaserFirmware | None = None
        if config.sensor_set is SensorSet.ACC_POT_LASER:
            self.laser = laser_firmware(config)
            self.calibration = self.laser.calibration
        self._laser_msg = message(db, Frame.ECU_LASER)

    # -- buses --------------------------------------------------------------------------------
    def _bus(self, faults: list[FaultSpec], target_id: int) -> FaultyBus:
        inner = can.Bus(interface=self.interface, channel=self.channel)
        bus = FaultyBus(inner, faults=faults, target_id=target_id, codec=self.codec)
        self._buses.append(bus)
        return bus

    def _total_on_wire(self) -> int:
        return sum(sum(b.on_wire.values()) for b in self._buses) + sum(self._external.values())

    def _wire_counts(self) -> Counter[int]:
        on_wire: Counter[int] = Counter(self._external)
        for bus in self._buses:
            on_wire.update(bus.on_wire)
        return on_wire

    def _receiver(self, bus: FaultyBus) -> _Receiver:
        return _Receiver(bus, baseline=self._total_on_wire())

    def _pending(self, rx: _Receiver) -> list[can.Message]:
        """Every frame the others put on the wire since ``rx`` last looked."""
        expected = self._total_on_wire() - sum(rx.bus.on_wire.values()) - rx.baseline
        frames = []
        while rx.taken < expected:
            msg = rx.bus.recv(timeout=DRAIN_TIMEOUT_S)
            if msg is None:
                raise TransportError(f"{expected - rx.taken} frame(s) sent on "
                                     f"{self.interface}:{self.channel} never arrived "
                                     f"within {DRAIN_TIMEOUT_S} s")
            rx.taken += 1
            frames.append(msg)
        return frames

    # -- the ECU ------------------------------------------------------------------------------
    def _start_ecu(self) -> tuple[EcuNode, _Receiver]:
        bus = self._bus(self._actuator_faults, self.codec.actuator_id)
        rx = self._receiver(bus)
        from firmware_harness.ecu_node import ecu_node_class

        # python-can's path: every frame passes the fault layer (FaultyBus)
        if self.laser is not None:
            from firmware_harness.ecu_laser_node import laser_node_class

            cls = laser_node_class(self.ecu)
            return cls(bus=bus, calibration=self.laser.calibration, firmware=self.laser,
                       limits=self.limits, frame_path=FramePath.PYTHON_CAN), rx
        node = ecu_node_class(self.ecu)(bus=bus, calibration=self.calibration,
                                        limits=self.limits, frame_path=FramePath.PYTHON_CAN)
        return node, rx

    def _ecu_restart(self, k: int) -> bool:
        f = self.fault
        return f is not None and f.kind is FaultKind.ECU_RESTART and f.active(k)

    # -- a run --------------------------------------------------------------------------------
    def run(self) -> HarnessRun:
        """Run the whole scenario; buses are shut down afterwards, whatever happens."""
        try:
            if self.ecu == EXTERNAL_ECU:
                check_external(self.fault, interface=self.interface)
                return self._run_external()
            return self._run()
        finally:
            for bus in self._buses:
                if bus not in self._dead:
                    bus.shutdown()

    def _run(self) -> HarnessRun:
        n = self.config.n_steps
        plant_bus = self._bus(self._sensor_faults, self.codec.sensor_id)
        injector = self._bus([], -1)
        monitor = self._bus([], -1)
        plant_rx, mon_rx = self._receiver(plant_bus), self._receiver(monitor)
        ecus: list[EcuNode] = []
        ecu, ecu_rx_first = self._start_ecu()
        ecu_rx: _Receiver | None = ecu_rx_first
        ecus.append(ecu)
        plant = PlantNode(bus=plant_bus, config=self.config, codec=self.codec,
                          frame_path=FramePath.PYTHON_CAN)
        ctl = RunController(injector)
        trace = CycleTrace(np.zeros(n, dtype=np.int8), np.zeros(n, dtype=bool),
                           np.full(n, np.nan))
        if self.laser is not None:
            trace.laser = LaserTrace.empty(n, self.laser.laser)
        receivers = [ecu_rx_first]
        logged: Counter[int] = Counter()
        max_cmd = 0
        writer = can.Logger(str(self._log_path)) if self._log_path else None
        ctl.send(RunCommand.START, run_id=1)
        try:
            plant.begin()
            if self.fault is not None and plant.laser is not None:
                inject_plant(self.fault, plant.laser.loop)
            for k in range(n):
                for bus in self._buses:
                    bus.cycle = k
                plant_bus.release()
                plant.sense(k)
                plant.advance(k)
                self._inject(injector, k)
                down = self._ecu_restart(k)
                if down and ecu_rx is not None:  # killed: its bus is gone, its state lost
                    ecu_rx.bus.shutdown()
                    self._dead.append(ecu_rx.bus)
                    ecu_rx = None
                elif not down and ecu_rx is None:
                    ecu, ecu_rx = self._start_ecu()
                    ecus.append(ecu)
                    receivers.append(ecu_rx)
                    ctl.send(RunCommand.START, run_id=2)
                if ecu_rx is not None:
                    for msg in self._pending(ecu_rx):
                        ecu.handle(msg)
                    ecu.timer_tick()
                if trace.laser is not None and isinstance(ecu, EcuLaserNode):
                    trace.laser.record(k, ecu.laser_state)
                trace.ecu_state[k] = int(ecu.state) if ecu_rx is not None else EcuState.INIT
                max_cmd = max(max_cmd, self._end_cycle(k, plant, plant_rx, mon_rx, trace,
                                                       logged, writer))
        finally:
            if writer is not None:
                writer.stop()
        on_wire = self._wire_counts()
        received = sum(e.stats.frames_received for e in ecus)
        accounted = sum(e.stats.accounted(e.sensor_rx.rejected) for e in ecus)
        unknown = sum(e.sensor_rx.rejected[Rejection.UNKNOWN_ID] for e in ecus)
        return HarnessRun(plant=plant.finish(), trace=trace, max_command_counts=max_cmd,
                          on_wire=on_wire, logged=logged, ecu_frames_received=received,
                          ecu_frames_accounted=accounted,
                          ecu_frames_delivered=sum(r.taken for r in receivers),
                          ecu_unknown_counted=unknown, log_path=self._log_path)

    def _run_external(self) -> HarnessRun:
        """:meth:`_run` with the C ECU executable as the ECU (:mod:`hil.faults.external_ecu`)."""
        from hil.faults.external_ecu import ExternalEcu, accounted

        n = self.config.n_steps
        plant_bus = self._bus(self._sensor_faults, self.codec.sensor_id)
        injector, monitor = self._bus([], -1), self._bus([], -1)
        plant_rx, mon_rx = self._receiver(plant_bus), self._receiver(monitor)
        out_dir = self._log_path.parent if self._log_path else Path(".")
        ecu = ExternalEcu(channel=self.channel, out_dir=out_dir, interface=self.interface,
                          laser_hash32=None if self.laser is None else self.laser.hash32)
        self._external = ecu.on_wire
        plant = PlantNode(bus=plant_bus, config=self.config, codec=self.codec,
                          frame_path=FramePath.PYTHON_CAN)
        ctl = RunController(injector)
        trace = CycleTrace(np.zeros(n, dtype=np.int8), np.zeros(n, dtype=bool),
                           np.full(n, np.nan))
        if self.laser is not None:
            trace.laser = LaserTrace.empty(n, self.laser.laser, disagreed_seen=False)
        logged: Counter[int] = Counter()
        max_cmd = 0
        writer = can.Logger(str(self._log_path)) if self._log_path else None
        sensor_id = self.codec.sensor_id
        try:
            ctl.send(RunCommand.START, run_id=1)
            ecu.announced()
            plant.begin()
            if self.fault is not None and plant.laser is not None:
                inject_plant(self.fault, plant.laser.loop)
            for k in range(n):
                for bus in self._buses:
                    bus.cycle = k
                sent = plant_bus.on_wire[sensor_id]
                plant_bus.release()
                plant.sense(k)
                plant.advance(k)
                self._inject(injector, k)
                trace.ecu_state[k] = ecu.settle(plant_bus.on_wire[sensor_id] - sent)
                if trace.laser is not None:  # the EcuLaser of the cycle's SensorData
                    trace.laser.degraded[k] = ecu.laser.degraded
                    trace.laser.refused[k] = ecu.laser.refused
                max_cmd = max(max_cmd, self._end_cycle(k, plant, plant_rx, mon_rx, trace,
                                                       logged, writer))
            on_wire = self._wire_counts()
            ctl.send(RunCommand.STOP)
            report = ecu.stop()
        except BaseException:
            ecu.kill()
            raise
        finally:
            if writer is not None:
                writer.stop()
        delivered = sum(sum(b.on_wire.values()) for b in self._buses)  # STOP included
        return HarnessRun(plant=plant.finish(), trace=trace, max_command_counts=max_cmd,
                          on_wire=on_wire, logged=logged,
                          ecu_frames_received=int(report["frames_received"]),
                          ecu_frames_accounted=accounted(report),
                          ecu_frames_delivered=delivered,
                          ecu_unknown_counted=int(report["rejected_frames"]["unknown_id"]),
                          log_path=self._log_path)

    def _end_cycle(self, k: int, plant: PlantNode, plant_rx: _Receiver, mon_rx: _Receiver,
                   trace: CycleTrace, logged: Counter[int], writer: can.Listener | None) -> int:
        """Steps 4 and 5 of cycle ``k`` (module docstring): the plant takes the command
        answering ``k``, the monitor logs the cycle's frames; the largest |force| logged."""
        command = None
        for msg in self._pending(plant_rx):
            if (force := plant.command_for(k, msg)) is not None:
                command = force
        plant.apply(k, command)
        trace.passive[k] = plant.monitor.passive
        largest = 0
        for msg in self._pending(mon_rx):
            logged[msg.arbitration_id] += 1
            largest = max(largest, self._observe(msg, k, trace))
            if writer is not None:
                writer.on_message_received(msg)
        return largest

    def _inject(self, injector: FaultyBus, k: int) -> None:
        f = self.fault
        if f is None or not f.active(k) or f.kind not in (FaultKind.UNKNOWN_ID, FaultKind.FLOOD):
            return
        for i in range(f.value):
            arb = FLOOD_ID if f.kind is FaultKind.FLOOD else UNKNOWN_IDS[i % len(UNKNOWN_IDS)]
            injector.send(can.Message(arbitration_id=arb, data=bytes(8), is_extended_id=False))

    def _observe(self, msg: can.Message, k: int, trace: CycleTrace) -> int:
        """Largest |force| of an ActuatorCmd; EcuStatus unknown-id counts into the trace."""
        if msg.arbitration_id == self.codec.actuator_id and len(msg.data) >= 6:
            force = self.codec.decode_actuator(msg.data).force_counts
            trace.command[k] = force
            return abs(force)
        if msg.arbitration_id == self._status.frame_id and len(msg.data) == self._status.length:
            raw = decode_raw(self._status, msg.data)
            trace.unknown_counted.append((k, raw["EcuStatus_RejUnknownId"]))
        if trace.laser is not None:
            self._observe_laser(msg, k, trace.laser)
        return 0

    def _observe_laser(self, msg: can.Message, k: int, trace: LaserTrace) -> None:
        """LaserHeight readings and EcuLaser reports into the laser trace."""
        if msg.arbitration_id == self.codec.laser_id:
            r = self.codec.decode_laser(msg.data)
            trace.readings.append((k, r.height_counts, r.status))
        elif (msg.arbitration_id == self._laser_msg.frame_id
              and len(msg.data) == self._laser_msg.length):
            trace.reports.append((k, decode_raw(self._laser_msg, msg.data)))

"""The plant simulator as a CAN node: it owns simulated time.

Per cycle ``k`` it calls the same compiled :func:`~hil.tasks.plant_step.plant_sense` and
:func:`~hil.tasks.plant_step.plant_advance` as the in-process loop, in the same order, and sends a
``SensorData`` frame with the raw counts:

* **lockstep**: after sending sample ``k`` and integrating step ``k`` (with the command of
  ``k-1``: the one-sample actuation delay), it waits for the ``ActuatorCmd`` echoing ``k``
  (at most ``reply_timeout_s``: a missing answer goes to the
  :class:`~hil.nodes.actuator_monitor.ActuatorMonitor`, which holds, then applies 0 N).
  Deterministic: the run is bit-identical to the co-simulation of the same firmware,
  plant and seed.
* **realtime**: it paces itself to the wall clock at 10 kHz (or ``time_scale`` times it)
  and applies the latest valid command received by the start of the next cycle (the ECU's
  deadline is one period); it measures the achieved rate, the cycle latency (sensor frame
  sent to the matching command in hand), deadline misses and missing commands.
  On a raw port the run is compiled whole (:mod:`hil.nodes.plant_realtime`), with the same
  semantics and counters.

Every 10 cycles (1 ms) a ``PlantTruth`` frame carries speed, floor height, floor C_L and the
stall flag for logs and plots. In a scheduled run (``config.schedule_kmh``) every 100 cycles
(10 ms) a ``VehicleSpeed`` frame, sent just before that cycle's SensorData, carries the
ground speed the ECU is to hold from that cycle on: the co-simulation's held speed
(:func:`~hil.loop.simulation.held_speed`), so that a lockstep run stays bit-identical to it.
In a laser run (``config.sensor_set`` ``ACC_POT_LASER``) a ``LaserHeight`` frame, sent
just before the SensorData of every cycle at which the laser delivers a reading
(:mod:`hil.tasks.laser_feed`: the co-simulation's laser, read after the cycle's sensors), so
that the laser ECU's lockstep run stays bit-identical to the co-simulation; on a raw port
the compiled lockstep loop sends the same frames (:mod:`hil.tasks.plant_wire`), the
compiled realtime loop does not (a realtime laser run there is refused: python-can's path).
The node talks only to a :class:`can.BusABC`.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import can
import numpy as np

from can_dbc import Frame, load_database
from can_dbc.database import message
from firmware_model.tuning import SensorSet
from hil.config.pacing import SLEEP_MIN_S, Pace
from hil.errors import HilError
from hil.frames.codec import (
    ACTUATOR_SIZE,
    LASER_SIZE,
    SENSOR_SIZE,
    SPEED_SIZE,
    LoopCodec,
    LoopReceiver,
    RxCode,
    loop_codec,
)
from hil.frames.port import FramePath, FramePort, ReceivedFrame, open_port
from hil.frames.raw_port import CANFD_MTU, RawPort
from hil.frames.run_control import LoopMode
from hil.frames.truth_codec import TRUTH_SIZE, truth_layout
from hil.frames.wire import frame_buffer
from hil.loop.laser_loop import no_laser_loop
from hil.loop.simulation import (
    PlantStart,
    SimConfig,
    SimResult,
    held_speed,
    prepare_plant,
    result_from_log,
    speed_period_samples,
)
from hil.nodes.actuator_monitor import ActuatorMonitor
from hil.tasks.laser_feed import LaserFeed, laser_feed
from hil.tasks.plant_step import N_LOG, plant_advance, plant_init
from hil.tasks.plant_task import check_reply, sense_frame, truth_frame
from hil.tasks.plant_wire import (
    TRUTH_EVERY,
    LaserTx,
    MonitorSlot,
    WireSlot,
    WireStatus,
    lockstep_cycles,
)
from plant_sim.jit import entry_point

PROGRESS_EVERY = 10_000
"""Cycles between two progress reports (1 s of loop time)."""


class ReplyTimeoutError(HilError):
    """In lockstep, the ECU did not answer a sensor frame in time."""


@dataclass
class PlantRunReport:
    """What a plant run produced beyond the traces."""

    result: SimResult
    commands: np.ndarray  # force command counts received, per cycle (lockstep: answer to k)
    mode: LoopMode
    wall_s: float
    rejected: dict[str, int]
    latencies_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    deadline_misses: int = 0
    actuator: dict[str, int | None] = field(default_factory=dict)  # ActuatorMonitor counters
    frame_path: str = "python-can"  # the port's path: raw or python-can (hil.frames.port)
    sleep_late_max_s: float = 0.0  # realtime: the latest wake-up after a sleep's end

    @property
    def cycles_per_s(self) -> float:
        """Achieved loop rate."""
        return self.commands.size / self.wall_s if self.wall_s > 0 else 0.0

    def latency_percentiles_s(self) -> dict[str, float] | None:
        """Realtime: ``p50``, ``p99`` and ``max`` of :attr:`latencies_s` [s] (None: none)."""
        if self.latencies_s.size == 0:
            return None
        lat = self.latencies_s
        return {"p50": float(np.percentile(lat, 50)), "p99": float(np.percentile(lat, 99)),
                "max": float(lat.max())}



@dataclass
class PlantNode:
    """The plant on a bus (see the module docstring)."""

    bus: can.BusABC
    config: SimConfig
    codec: LoopCodec = field(default_factory=loop_codec)
    reply_timeout_s: float = 2.0
    max_missing_replies: int = 5
    frame_path: FramePath = FramePath.AUTO  # raw SocketCAN where the bus allows it
    time_scale: float = 1.0  # realtime: simulated time at this many times wall time
    pace: Pace = Pace.SLEEP  # realtime: how it waits for a cycle's start (hil/config/pacing.py)
    use_port: FramePort | None = None  # the port to use (default: open_port(bus, frame_path))
    start: PlantStart | None = None  # the run's inputs computed elsewhere (the host, for the
    # VM: hil/config/plant_inputs.py); None: begin() computes them

    def __post_init__(self) -> None:
        self.port: FramePort = self.use_port or open_port(self.bus, self.frame_path)
        db = load_database()
        self._truth_id = message(db, Frame.PLANT_TRUTH).frame_id
        self._truth_layout = truth_layout(db)
        c = self.codec
        self.actuator_rx = LoopReceiver(frame_id=c.actuator_id, dlc=c.actuator_dlc,
                                        data_id=c.actuator_data_id, max_delta_counter=14)
        rx = self.actuator_rx
        # resolved once: no numba dispatch per reply (python-can's Message.data: bytearray)
        self._check = entry_point(check_reply, rx.e2e.state, 0, 0, bytearray(ACTUATOR_SIZE))
        self._check_args = (rx.e2e.state, rx.data_id, rx.max_delta_counter)
        self._warm_up()

    def _warm_up(self) -> None:
        """Compile (or load) the plant functions before the run, not in its first cycle."""
        pc, sc = self.config.plant.constants(), self.config.sensors.constants(dt_s=1e-4)
        ps = plant_init(np.array([0.1, 0.0, 0.1, 0.0]), v0=0.0, c=pc)
        entry_point(sense_frame, ps, np.zeros(2), np.zeros(2), np.zeros((1, 2)), pc, sc,
                    np.empty((1, N_LOG)), np.empty((1, 2), np.int64), 0, 0,
                    bytearray(SENSOR_SIZE))
        entry_point(plant_advance, ps, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1e-4, pc)
        self._truth_frame = entry_point(truth_frame, np.zeros(TRUTH_SIZE, np.uint8),
                                        self._truth_layout, np.zeros(N_LOG), 0, 0)
        if self.config.schedule_kmh:  # the VehicleSpeed packer of python-can's path
            self.codec.encode_speed(counter=0, speed=0)
        if self.config.sensor_set is SensorSet.ACC_POT_LASER:  # the laser and its packer:
            # a first compile in begin() outlasted the ECU's idle timeout
            LaserFeed(loop=no_laser_loop(), codec=self.codec)
            self.codec.encode_laser(counter=0, height=0, status=0)

    def _send(self, arbitration_id: int, data: bytes | bytearray) -> None:
        self.port.send(arbitration_id, data)

    def _send_truth(self, k: int, row: np.ndarray, *, passive: bool) -> None:
        data = np.zeros(TRUTH_SIZE, np.uint8)
        self._truth_frame(data, self._truth_layout, row, int(passive), k)
        self._send(self._truth_id, data.tobytes())

    def _command(self, msg: ReceivedFrame | None) -> tuple[int, int] | None:
        """(cycle echo, force counts) of a valid actuator frame, else None (a rejection is
        counted in ``actuator_rx.rejected``)."""
        if (msg is None or msg.arbitration_id != self.codec.actuator_id or msg.is_extended_id
                or msg.is_error_frame or msg.is_remote_frame):
            return None
        data = msg.data if type(msg.data) is bytearray else bytearray(msg.data)
        code, echo, force = self._check(*self._check_args, data)
        if code > RxCode.OK_SOME_LOST:
            self.actuator_rx.record(code)
            return None
        return echo, force

    def command_for(self, k: int, msg: ReceivedFrame) -> int | None:
        """The force of ``msg`` if it is a valid ActuatorCmd answering cycle ``k``."""
        got = self._command(msg)
        return got[1] if got is not None and got[0] == (k & 0xFFFF) else None

    def _wait_reply(self, k: int) -> int | None:
        """Lockstep: the answer to cycle ``k``; None after ``reply_timeout_s`` (the monitor
        then holds or goes passive). ``max_missing_replies`` in a row: the ECU is gone."""
        wait = self.reply_timeout_s  # the same timeout for every cycle's first read
        deadline = time.monotonic() + wait
        while wait > 0:
            msg = self.port.recv(wait)
            if msg is not None and (force := self.command_for(k, msg)) is not None:
                return force
            wait = deadline - time.monotonic()
        self._missing(k)
        return None

    def _missing(self, k: int) -> None:
        """No answer to cycle ``k`` in time: the monitor will hold, then go passive; after
        ``max_missing_replies`` in a row, the end (:class:`ReplyTimeoutError`)."""
        if self.monitor.missing_in_a_row + 1 >= self.max_missing_replies:
            raise ReplyTimeoutError(
                f"no ActuatorCmd answering cycles {k - self.max_missing_replies + 1}..{k}, "
                f"{self.reply_timeout_s} s each: is the ECU running?")

    def begin(self, *, mode: LoopMode = LoopMode.LOCKSTEP) -> None:
        """Prepare a run of ``config``: afterwards call :meth:`sense`, :meth:`advance` and
        :meth:`apply` for every cycle (or let :meth:`run` do it), then :meth:`finish`."""
        cfg = self.config
        prep = prepare_plant(cfg, self.start)
        n = cfg.n_steps
        self._prep, self._mode = prep, mode
        self._ps = plant_init(prep.x0, v0=float(prep.v_half[0]), c=prep.plant)
        self._log = np.empty((n, N_LOG))
        # resolved once for this run's objects: no numba dispatch in the cycle
        self._counts = np.empty((n, 2), dtype=np.int64)
        self._sense_args = (self._ps, prep.v_half, prep.r_half, prep.noise, prep.plant,
                            prep.sensors, self._log, self._counts)
        self._sense = entry_point(sense_frame, *self._sense_args, 0, 0, bytearray(SENSOR_SIZE))
        self._advance = entry_point(plant_advance, self._ps, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                                    prep.plant)
        self._commands = np.zeros(n, dtype=np.int64)
        # a scheduled run's VehicleSpeed: the held count per cycle, every period cycles
        self._speed = held_speed(cfg) if cfg.schedule_kmh else np.zeros(0, dtype=np.int64)
        self._speed_period = speed_period_samples(cfg) if cfg.schedule_kmh else 0
        self._sent_at = np.zeros(n)
        self.laser: LaserFeed | None = (laser_feed(cfg, prep, self.codec)
                                        if cfg.sensor_set is SensorSet.ACC_POT_LASER else None)
        self._latencies: list[float] = []
        self._misses = 0
        self._sleep_late_max_s = 0.0  # realtime: the latest wake-up after a sleep's end
        self.monitor = ActuatorMonitor()
        self.actuator_rx.reset()  # a new run: the ECU's counter restarts (rejections kept)
        self._t_start = time.perf_counter()

    def sense(self, k: int) -> None:
        """Cycle ``k``: in a scheduled run the VehicleSpeed frame when due; read the sensors,
        send the SensorData frame."""
        period = self._speed_period
        if period and k % period == 0:
            self._send(self.codec.speed_id, self.codec.encode_speed(
                counter=k // period, speed=int(self._speed[k])))
        out = bytearray(SENSOR_SIZE)
        self._sense(*self._sense_args, k, self.codec.sensor_data_id, out)
        reading = None if self.laser is None else self.laser.frame(k, self._log[k, 0])
        if reading is not None:
            self._send(self.codec.laser_id, reading)
        self._send(self.codec.sensor_id, out)
        self._sent_at[k] = time.perf_counter()

    def advance(self, k: int) -> None:
        """Integrate step ``k`` with the force of the last :meth:`apply` (one-sample delay);
        every 10th cycle a PlantTruth frame."""
        prep, force = self._prep, self.monitor.force * self.config.actuator.lsb_n
        self._ps.acting[0] = force
        self._log[k, 2] = force
        v, r = prep.v_half, prep.r_half
        self._advance(self._ps, v[2 * k], v[2 * k + 1], v[2 * k + 2], r[2 * k], r[2 * k + 1],
                      r[2 * k + 2], self.config.dt_s, prep.plant)
        if k % TRUTH_EVERY == 0:
            self._send_truth(k, self._log[k], passive=self.monitor.passive)

    def apply(self, k: int, command: int | None) -> None:
        """The valid command answering cycle ``k`` (None: missing), for the next step."""
        self.monitor.take(k, command)
        if command is not None:
            self._commands[k] = command

    def finish(self) -> PlantRunReport:
        """The run's traces and counters."""
        wall = time.perf_counter() - self._t_start
        cfg, prep, log = self.config, self._prep, self._log
        result = result_from_log(cfg, log=log, counts=self._counts,
                                 commands=self._commands.astype(float),
                                 impacts=int(self._ps.impacts[0]), v_used_mps=prep.v_used_mps)
        if self.laser is not None:
            result = replace(result, laser_log=self.laser.loop.log)
        return PlantRunReport(result=result, commands=self._commands, mode=self._mode,
                              wall_s=wall,
                              rejected={r.value: v for r, v in self.actuator_rx.rejected.items()},
                              latencies_s=np.array(self._latencies),
                              deadline_misses=self._misses, actuator=self.monitor.as_dict(),
                              frame_path=self.port.path,
                              sleep_late_max_s=self._sleep_late_max_s)

    def run(self, *, mode: LoopMode = LoopMode.LOCKSTEP,
            progress: Callable[[int, int], None] | None = None) -> PlantRunReport:
        """Run the whole scenario of ``config`` against the ECU on the bus."""
        self.begin(mode=mode)
        if mode is LoopMode.LOCKSTEP and isinstance(self.port, RawPort):
            self._run_on_wire(self.port, progress)
            return self.finish()
        if mode is LoopMode.REALTIME:
            if isinstance(self.port, RawPort):  # compiled, as the lockstep wire loop
                if self.laser is not None:
                    raise HilError("expected a lockstep laser run on the compiled loops, got "
                                   "--mode realtime (its compiled loop sends no LaserHeight):"
                                   " run it with --frame-path python-can")
                from hil.nodes.plant_realtime import run_realtime_on_wire

                run_realtime_on_wire(self, self.port, progress,
                                     progress_every=PROGRESS_EVERY)
            else:
                self._run_realtime(progress)
            return self.finish()
        n = self.config.n_steps
        for k in range(n):
            self.sense(k)
            self.advance(k)
            self.apply(k, self._wait_reply(k))
            if progress and k % PROGRESS_EVERY == 0:
                progress(k, n)
        return self.finish()

    def _run_realtime(self, progress: Callable[[int, int], None] | None) -> None:
        """Paced to the wall clock; the ECU has until the next cycle starts to answer.

        After step ``k`` the commands that have arrived are taken at once (the answer to
        ``k`` is often there: the step's integration takes longer than the ECU's reply); if
        none has, the plant looks again when cycle ``k + 1`` starts, before it senses: the
        command for step ``k + 1`` is the newest one received by then. A cycle whose
        command came in neither look is a missing one (the monitor holds, then goes
        passive). A latency is the time from a SensorData frame sent to the look that found
        its answer: exact to the integration's length when found at once, at most one
        period otherwise.
        """
        n = self.config.n_steps
        period = self.config.dt_s / self.time_scale
        taken = True
        for k in range(n):
            self._misses += self._pace(self._t_start + k * period, period)
            if not taken:
                self.monitor.take(k - 1, self._drain(k - 1))
            self.sense(k)
            self.advance(k)
            newest = self._drain(k)
            taken = newest is not None
            if taken:
                self.monitor.take(k, newest)
            if progress and k % PROGRESS_EVERY == 0:
                progress(k, n)
        if not taken:
            self._pace(self._t_start + n * period, period)
            self.monitor.take(n - 1, self._drain(n - 1))

    def _run_on_wire(self, raw: RawPort, progress: Callable[[int, int], None] | None) -> None:
        """Lockstep on the raw socket: the cycles in compiled runs of up to
        :data:`PROGRESS_EVERY` (:func:`~hil.tasks.plant_wire.lockstep_cycles`), a missing
        answer and the progress here."""
        prep, c = self._prep, self.codec
        fd = raw.wire(read_timeout_s=self.reply_timeout_s)
        ids = np.zeros(len(WireSlot), dtype=np.int64)
        ids[[WireSlot.SENSOR_DATA_ID, WireSlot.ACTUATOR_ID, WireSlot.ACTUATOR_DATA_ID,
             WireSlot.ACTUATOR_MAX_DELTA, WireSlot.SPEED_DATA_ID, WireSlot.SPEED_PERIOD,
             WireSlot.LASER_DATA_ID]] = (
            c.sensor_data_id, c.actuator_id, c.actuator_data_id,
            self.actuator_rx.max_delta_counter, c.speed_data_id, self._speed_period,
            c.laser_data_id)
        feed = self.laser
        laser_tx = np.zeros(len(LaserTx), dtype=np.int64)
        if feed is not None:
            laser_tx[[LaserTx.COUNTER, LaserTx.FRAMES]] = (feed.counter, feed.frames)
        monitor = np.zeros(len(MonitorSlot), dtype=np.int64)
        rejected = np.zeros(len(RxCode), dtype=np.int64)
        args = (self._ps, prep.v_half, prep.r_half, prep.noise, prep.plant, prep.sensors,
                self._log, self._counts, self._commands, self.config.dt_s,
                self.config.actuator.lsb_n,
                ids, self.actuator_rx.e2e.state, monitor, self._truth_layout,
                frame_buffer(c.sensor_id, SENSOR_SIZE), frame_buffer(self._truth_id, TRUTH_SIZE),
                np.zeros(CANFD_MTU, dtype=np.uint8), rejected, self._speed,
                frame_buffer(c.speed_id, SPEED_SIZE),
                no_laser_loop() if feed is None else feed.loop, laser_tx,
                frame_buffer(c.laser_id, LASER_SIZE))
        cycles = entry_point(lockstep_cycles, fd, 0, 0, *args)
        n, k = self.config.n_steps, 0
        while k < n:
            m = self.monitor
            monitor[:] = (m.force, int(m.passive), m.missing_in_a_row)
            k, status = cycles(fd, k, min(n, (k // PROGRESS_EVERY + 1) * PROGRESS_EVERY),
                               *args)
            m.force, m.passive = int(monitor[MonitorSlot.FORCE]), bool(monitor[MonitorSlot.PASSIVE])
            m.missing_in_a_row = int(monitor[MonitorSlot.MISSING_IN_A_ROW])
            if status == WireStatus.WRITE_FAILED:
                raise HilError(f"cycle {k}: the CAN socket refused a frame")
            if status == WireStatus.TIMEOUT:
                self._missing(k)
                self.apply(k, None)
                k += 1
            if progress and k % PROGRESS_EVERY == 0:
                progress(k, n)
        if feed is not None:  # the sender's state, as python-can's path leaves it
            feed.counter = int(laser_tx[LaserTx.COUNTER])
            feed.frames = int(laser_tx[LaserTx.FRAMES])
        for code in np.flatnonzero(rejected):
            for _ in range(int(rejected[code])):
                self.actuator_rx.record(int(code))

    def _pace(self, deadline: float, period: float) -> int:
        """Wait for the cycle's start; 1 if it had already passed by a whole ``period``
        (sleep, then spin over the last of :attr:`pace`'s spin, as the compiled loop's
        ``pace``; the latest wake-up after a sleep's end is kept)."""
        now = time.perf_counter()
        if now > deadline + period:
            return 1
        spin = self.pace.spin_s(period)
        while now < deadline:
            if deadline - now > spin + SLEEP_MIN_S:
                wake = deadline - spin
                time.sleep(wake - now)
                now = time.perf_counter()
                self._sleep_late_max_s = max(self._sleep_late_max_s, now - wake)
            else:  # a spin that lets the process's other threads run (the GIL released)
                time.sleep(0)
                now = time.perf_counter()
        return 0

    def _drain(self, k: int) -> int | None:
        """Realtime: take every command that has arrived; the newest (None if none)."""
        newest = None
        while (msg := self.port.recv(0.0)) is not None:
            got = self._command(msg)
            if got is None:
                continue
            echo, newest = got
            now = time.perf_counter()
            cycle = k - ((k - echo) & 0xFFFF)  # the newest cycle sent with these low 16 bits
            if 0 <= cycle < self._commands.size:
                self._commands[cycle] = newest
                self._latencies.append(now - self._sent_at[cycle])
        return newest

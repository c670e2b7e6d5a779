"""A HIL run of the two nodes on one bus, and its comparison with the co-simulation.

:func:`run_pair` starts the ECU node in a thread and drives the plant node in the caller,
each on its own :class:`can.BusABC` of the same channel: python-can's ``virtual`` bus for
in-process tests, or ``socketcan`` on vcan0. (``porpoise ecu`` and ``porpoise plant`` run the
same nodes as two processes.) :func:`cosim_reference` runs the in-process co-simulation of
the same firmware, plant and seed; :func:`compare_with_cosim` checks every actuator command.
With a ``schedule`` the ECU runs it (its first point as its calibration) and the plant sends
the VehicleSpeed frames (:func:`scheduled_config`); with a ``laser`` firmware (a laser run:
``config.sensor_set`` ``ACC_POT_LASER``) the laser ECU node (:mod:`hil.nodes.ecu_laser`)
runs it and the plant sends the LaserHeight frames.
"""

from __future__ import annotations

import socket
import threading
import uuid
from dataclasses import dataclass, replace
from typing import Any

import can
import numpy as np

from firmware_model.calibration import Calibration
from firmware_model.schedule_cal import ScheduledCalibration
from firmware_model.tuning import SensorSet
from hil.errors import HilError
from hil.frames.fd_bus import node_bus
from hil.frames.null_bus import NullBus
from hil.frames.raw_port import RawPort
from hil.frames.run_control import LoopMode, RunCommand, RunController, wait_for_calibration_id
from hil.loop.laser_firmware import LaserFirmware
from hil.loop.simulation import ControllerKind, PlantStart, SimConfig, SimResult, simulate
from hil.nodes.ecu import EcuNode, ecu_node
from hil.nodes.ecu_laser import laser_ecu_node
from hil.nodes.plant import PlantNode, PlantRunReport


class CalibrationMismatchError(HilError):
    """The ECU announced another calibration than the run expects."""


@dataclass(frozen=True)
class Comparison:
    """Lockstep HIL against the co-simulation, command by command."""

    cycles: int
    mismatches: int
    first_mismatch: int | None

    @property
    def bit_identical(self) -> bool:
        """Every command equal, and as many commands on both sides."""
        return self.mismatches == 0

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        return {"cycles": self.cycles, "mismatches": self.mismatches,
                "first_mismatch": self.first_mismatch, "bit_identical": self.bit_identical}


def open_bus(interface: str, channel: str, **kwargs: Any) -> can.BusABC:
    """A python-can bus (classical CAN frames); ``--interface fd``: an inherited socket
    pair's end (:mod:`hil.frames.fd_bus`)."""
    return node_bus(interface, channel, **kwargs)


def scheduled_config(config: SimConfig, schedule: ScheduledCalibration | None) -> SimConfig:
    """``config`` on ``schedule``'s grid (the plant then sends VehicleSpeed); unchanged
    without one."""
    return config if schedule is None else replace(config, schedule_kmh=schedule.speeds_kmh)


def _check_laser(config: SimConfig, laser: LaserFirmware | None) -> None:
    """Refuse the laser firmware without a laser run, and a laser run without it."""
    if (laser is not None) != (config.sensor_set is SensorSet.ACC_POT_LASER):
        raise HilError(f"expected the laser firmware exactly for a laser run; got sensors "
                       f"{config.sensor_set.value} and "
                       f"{'a' if laser is not None else 'no'} laser firmware")


def run_pair(config: SimConfig, *, calibration: Calibration, mode: LoopMode = LoopMode.LOCKSTEP,
             interface: str = "virtual", channel: str | None = None,
             timeout_s: float = 10.0, time_scale: float = 1.0,
             schedule: ScheduledCalibration | None = None,
             laser: LaserFirmware | None = None, start: PlantStart | None = None,
             ) -> tuple[PlantRunReport, EcuNode]:
    """Run ``config`` with the ECU node in a thread and the plant node here (realtime: at
    ``time_scale`` times wall time); scheduled on ``schedule`` when given; the laser ECU on
    ``laser`` (``calibration`` then not used) for a laser run; the plant on the inputs
    ``start`` when given (:mod:`hil.config.plant_inputs`)."""
    _check_laser(config, laser)
    channel = channel or f"porpoise-{uuid.uuid4().hex[:8]}"
    buses = [open_bus(interface, channel) for _ in range(3)]
    ecu_bus, plant_bus, ctl_bus = buses
    config = scheduled_config(config, schedule)
    try:
        ecu = (laser_ecu_node(ecu_bus, firmware=laser) if laser is not None
               else ecu_node(ecu_bus, calibration=calibration, schedule=schedule))
        # built before the ECU serves: on a cold cache its compile outlasts the ECU's idle
        # timeout, and an ECU that stopped waiting never answers the first cycle
        plant = PlantNode(bus=plant_bus, config=config, time_scale=time_scale, start=start)
        thread = threading.Thread(target=ecu.serve, kwargs={"timeout_s": timeout_s},
                                  daemon=True, name="ecu")
        thread.start()
        ctl = RunController(ctl_bus)
        ctl.send(RunCommand.START, run_id=1, mode=mode)
        announced = wait_for_calibration_id(plant_bus, timeout_s=timeout_s)
        if announced != ecu.identity:
            raise CalibrationMismatchError(f"expected calibration 0x{ecu.identity:08x}, the "
                                           f"ECU announced 0x{announced:08x}")
        report = plant.run(mode=mode)
        ctl.send(RunCommand.STOP)
        thread.join(timeout=timeout_s)
        if thread.is_alive():
            raise HilError(f"the ECU thread did not stop within {timeout_s} s")
        return report, ecu
    finally:
        for bus in buses:
            bus.shutdown()


SOCKET_PAIR_IDLE_S = 120.0
"""The ECU's default idle timeout in :func:`run_socket_pair`: the plant compiles its wire loop
only once the ECU serves, and on a cold cache that took 76 s with the laser (host warm-up of
the VM's cache, 2 shared cores, 2026-12-24; the 10 s before failed it); the pair ends the
ECU by shutting its socket down, so the timeout ends only a plant that never sends."""


def run_socket_pair(config: SimConfig, *, calibration: Calibration,
                    timeout_s: float = SOCKET_PAIR_IDLE_S,
                    schedule: ScheduledCalibration | None = None,
                    laser: LaserFirmware | None = None,
                    mode: LoopMode = LoopMode.LOCKSTEP, time_scale: float = 1.0,
                    ) -> tuple[PlantRunReport, EcuNode]:
    """Run ``config`` with the two nodes on the two ends of a datagram socket pair, each on
    a raw port (:class:`~hil.frames.raw_port.RawPort`): their compiled wire loops, frames in
    the kernel's ``can_frame`` layout, where the kernel has no AF_CAN (the host's cache
    warm-up for the VM, the tests). The ECU runs in a thread, and the run starts at once (no
    RunControl frame: the pair has no third socket); ``timeout_s`` is the ECU's idle
    timeout; scheduled on ``schedule`` when given; the laser ECU on ``laser`` for a laser
    run (as :func:`run_pair`); realtime at ``time_scale`` times wall time with ``mode``."""
    _check_laser(config, laser)
    a, b = socket.socketpair(socket.AF_UNIX, socket.SOCK_DGRAM)
    buses = [NullBus(keep_sent=False) for _ in range(2)]
    config = scheduled_config(config, schedule)
    try:
        ecu = (laser_ecu_node(buses[0], firmware=laser, use_port=RawPort(sock=b))
               if laser is not None else
               ecu_node(buses[0], calibration=calibration, schedule=schedule,
                        use_port=RawPort(sock=b)))
        ecu.reset()
        thread = threading.Thread(target=ecu.serve, kwargs={"timeout_s": timeout_s},
                                  daemon=True, name="ecu")
        thread.start()
        report = PlantNode(bus=buses[1], config=config, use_port=RawPort(sock=a),
                           time_scale=time_scale).run(mode=mode)
        b.shutdown(socket.SHUT_RD)  # the ECU's read returns 0, serve() ends; its sends still go
        thread.join(timeout=timeout_s)
        return report, ecu
    finally:
        for s in (a, b):
            s.close()
        for bus in buses:
            bus.shutdown()


def cosim_reference(config: SimConfig, *, calibration: Calibration,
                    schedule: ScheduledCalibration | None = None) -> SimResult:
    """The in-process co-simulation with the same firmware calibration (or schedule; a
    laser run builds its laser firmware from ``config``, as the laser ECU's
    :func:`~hil.loop.laser_firmware.laser_firmware`)."""
    cfg = replace(scheduled_config(config, schedule), controller=ControllerKind.FIXED)
    own = schedule is not None or cfg.sensor_set is SensorSet.ACC_POT_LASER
    return simulate(cfg, calibration=None if own else calibration, schedule=schedule)


def compare_with_cosim(commands: np.ndarray, reference: SimResult) -> Comparison:
    """Every actuator command of a HIL run (``commands``, counts) against the
    co-simulation's."""
    hil = commands.astype(np.int64)
    ref = reference.commands.astype(np.int64)
    n = min(hil.size, ref.size)
    diff = np.flatnonzero(hil[:n] != ref[:n])
    same_length = hil.size == ref.size
    return Comparison(cycles=n, mismatches=int(diff.size) + (0 if same_length else 1),
                      first_mismatch=int(diff[0]) if diff.size else None)

"""The plant's compiled realtime loop (hil/tasks/plant_realtime.py) against its Python
realtime loop (hil/nodes/plant.py), on the same scripted answers.

A scripted ECU in a thread sits on the other end of an ``AF_UNIX`` socket pair carrying
``can_frame`` bytes and answers each SensorData frame as its script says: at once, twice
(the repeat refused as a repeated counter), after another node's frame, with a stale echo,
with a broken CRC, not at all, or late (the answer to ``k`` sent only when frame ``k + 1``
arrives, which then gets no answer of its own). Every answer goes out at a frame's arrival,
one per frame, so which look of the plant finds it (after the step, or at the next cycle's
start) does not change what the plant takes, as long as the thread answers within the
period (10 ms here). Both paths must count the same, and as the actuator monitor does on the
script's own sequence of commands.
"""

from __future__ import annotations

import socket
import threading
from enum import Enum

import numpy as np
import pytest

from hil.config.pacing import SPIN_S, Pace
from hil.frames.codec import loop_codec
from hil.frames.null_bus import NullBus
from hil.frames.raw_port import RawPort
from hil.frames.run_control import LoopMode
from hil.loop.simulation import ControllerKind, SimConfig
from hil.nodes.actuator_monitor import ActuatorMonitor
from hil.nodes.plant import PlantNode, PlantRunReport
from plant_sim.scenarios import parse_scenario

CODEC = loop_codec()
CYCLES = 60
TIME_SCALE = 0.01  # 100 cycles/s: a 10 ms period for the thread's answers
OTHER_ID = 0x123  # no frame of the DBC


class Act(Enum):
    """What the scripted ECU does with a SensorData frame."""

    ANSWER = "answer"
    TWICE = "twice"  # the same frame twice: the repeat is a repeated counter
    AFTER_OTHER = "after_other"  # another identifier first, then the answer
    STALE = "stale"  # an answer echoing cycle k - 3
    BAD_CRC = "bad_crc"
    NONE = "none"
    LATE = "late"  # answered when frame k + 1 arrives, instead of k + 1


def script(k: int) -> Act:
    """The scripted ECU's act for cycle ``k``: every kind, and a run of five missing
    answers (cycles 30-34) for the monitor's fallback to 0 N."""
    if 30 <= k <= 34:
        return Act.NONE
    return {2: Act.TWICE, 3: Act.STALE, 5: Act.NONE, 6: Act.BAD_CRC, 7: Act.LATE,
            9: Act.AFTER_OTHER}.get(k % 10, Act.ANSWER)


def force_of(k: int) -> int:
    """The scripted force answering cycle ``k`` [counts]: which answer acted is visible."""
    return k + 1


def expected_commands() -> list[int | None]:
    """The command the plant must take for each cycle, from the script alone."""
    out: list[int | None] = []
    for k in range(CYCLES):
        act = script(k)
        if k > 0 and script(k - 1) is Act.LATE:
            out.append(force_of(k - 1))
        elif act is Act.STALE:
            out.append(force_of(k - 3))
        elif act in (Act.NONE, Act.BAD_CRC, Act.LATE):
            out.append(None)
        else:
            out.append(force_of(k))
    return out


class ScriptedEcu:
    """Answers SensorData frames on ``sock`` by :func:`script` (see the module docstring)."""

    def __init__(self, sock: socket.socket) -> None:
        self.port = RawPort(sock=sock)
        self.counter = 0
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._serve, daemon=True, name="scripted-ecu")
        # the codec's compiled packers loaded now, not in the first cycle's answer
        CODEC.decode_sensor(CODEC.encode_sensor(counter=0, cycle=0, acc=0, pot=0))
        CODEC.encode_actuator(counter=0, cycle_echo=0, force=0)

    def _answer(self, echo: int, *, corrupt: bool = False, repeat: bool = False) -> None:
        data = CODEC.encode_actuator(counter=self.counter % 15, cycle_echo=echo & 0xFFFF,
                                     force=force_of(echo))
        self.counter += 1
        if corrupt:
            data[-1] ^= 0x01  # a payload bit: the CRC no longer matches
        self.port.send(CODEC.actuator_id, data)
        if repeat:
            self.port.send(CODEC.actuator_id, data)

    def _serve(self) -> None:
        late: int | None = None
        while not self.stop.is_set():
            frame = self.port.recv(0.05)
            if frame is None or frame.arbitration_id != CODEC.sensor_id:
                continue
            k = CODEC.decode_sensor(frame.data).cycle
            if late is not None:
                self._answer(late)
                late = None
                continue
            self._act(script(k), k)
            late = k if script(k) is Act.LATE else None

    def _act(self, act: Act, k: int) -> None:
        if act is Act.AFTER_OTHER:
            self.port.send(OTHER_ID, bytes(8))
        if act in (Act.ANSWER, Act.TWICE, Act.AFTER_OTHER, Act.BAD_CRC):
            self._answer(k, corrupt=act is Act.BAD_CRC, repeat=act is Act.TWICE)
        elif act is Act.STALE:
            self._answer(k - 3)


def _config() -> SimConfig:
    return SimConfig(profile=parse_scenario("const:250"), hold_s=0.0,
                     duration_s=CYCLES * 1e-4, controller=ControllerKind.FIXED,
                     run_up_from_kmh=250.0)  # no run-up


def _run(*, compiled: bool, pace: Pace = Pace.SLEEP) -> PlantRunReport:
    a, b = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
    ecu = ScriptedEcu(b)
    ecu.thread.start()
    try:
        node = PlantNode(bus=NullBus(keep_sent=False), config=_config(),
                         use_port=RawPort(sock=a), time_scale=TIME_SCALE, pace=pace)
        if compiled:
            return node.run(mode=LoopMode.REALTIME)
        node.begin(mode=LoopMode.REALTIME)
        node._run_realtime(None)  # the Python loop, on the same raw port
        return node.finish()
    finally:
        ecu.stop.set()
        ecu.thread.join()
        a.close()
        b.close()


@pytest.fixture(scope="module")
def runs() -> dict[str, PlantRunReport]:
    return {"python": _run(compiled=False), "compiled": _run(compiled=True)}


def test_both_loops_take_what_the_script_sent_and_count_as_the_monitor_does(runs):
    monitor = ActuatorMonitor()
    for k, command in enumerate(expected_commands()):
        monitor.take(k, command)
    for rep in runs.values():
        assert rep.frame_path == "raw"
        assert rep.actuator == monitor.as_dict()
        assert rep.actuator["fallbacks"] >= 1  # the five in a row: the fallback to 0 N


def test_both_loops_count_the_same(runs):
    py, jit = runs["python"], runs["compiled"]
    np.testing.assert_array_equal(py.commands, jit.commands)
    assert py.actuator == jit.actuator
    assert py.rejected == jit.rejected
    assert py.rejected["bad_crc"] == sum(script(k) is Act.BAD_CRC for k in range(CYCLES))
    assert py.rejected["wrong_sequence"] == sum(script(k) is Act.TWICE for k in range(CYCLES))
    assert py.latencies_s.size == jit.latencies_s.size
    assert py.deadline_misses == jit.deadline_misses == 0


def test_both_loops_apply_the_same_force_in_every_step(runs):
    # the force of step k is the command taken for k - 1 (held, or 0 N when passive)
    np.testing.assert_array_equal(runs["python"].result.force_n, runs["compiled"].result.force_n)
    for field in ("acc_counts", "pot_counts", "floor_height_m"):
        np.testing.assert_array_equal(getattr(runs["python"].result, field),
                                      getattr(runs["compiled"].result, field))


def test_the_compiled_loop_is_paced_and_its_latencies_are_real_times(runs):
    rep, period = runs["compiled"], 1e-4 / TIME_SCALE
    assert rep.wall_s >= (CYCLES - 1) * period  # the last cycle starts n - 1 periods on
    assert (rep.latencies_s > 0).all()
    assert rep.latencies_s.max() < 20 * period  # the stale and late answers, a few periods


@pytest.fixture(scope="module")
def spun() -> dict[str, PlantRunReport]:
    return {"python": _run(compiled=False, pace=Pace.SPIN),
            "compiled": _run(compiled=True, pace=Pace.SPIN)}


def test_a_spinning_plant_never_sleeps_and_takes_what_a_sleeping_one_takes(runs, spun):
    period = 1e-4 / TIME_SCALE
    for loop in ("python", "compiled"):
        slept, spinning = runs[loop], spun[loop]
        assert slept.sleep_late_max_s > 0  # 10 ms periods: it slept, and woke up after its end
        assert spinning.sleep_late_max_s == 0  # never slept
        assert spinning.wall_s >= (CYCLES - 1) * period  # still paced
        np.testing.assert_array_equal(spinning.commands, slept.commands)
        assert spinning.actuator == slept.actuator
        assert spinning.rejected == slept.rejected


@pytest.mark.parametrize("period_s", [1e-4, 2e-4, 5e-4, 1e-2])
def test_the_spin_of_each_pace(period_s):
    assert Pace.SLEEP.spin_s(period_s) == SPIN_S
    assert Pace.SPIN.spin_s(period_s) == period_s  # the wait is never longer: no sleep

"""The plant node's compiled per-cycle pieces: the ActuatorCmd check and the SensorData frame.

:class:`hil.plant_node.PlantNode` calls, per cycle, :func:`sense_frame` (the sensors at
``t_k`` and the SensorData payload with them) and, per received ActuatorCmd,
:func:`check_reply` (its DLC, CRC and counter, then its fields): one compiled call each on
the loop's critical path, as :mod:`hil.ecu_task` on the ECU's side. The sensor reading is
:func:`hil.plant_step.plant_sense`, the same function the in-process co-simulation calls,
so the lockstep HIL run stays bit-identical to it.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np

from firmware_model.e2e import E2eCode, e2e_check
from hil.frames import ACTUATOR_SIZE, pack_sensor, unpack_actuator
from hil.plant_step import PlantState, plant_sense
from plant_sim.jit import jit
from plant_sim.params import PlantConstants
from plant_sim.sensors import SensorConstants


class Reply(IntEnum):
    """What :func:`check_reply` found in a received ActuatorCmd payload."""

    VALID = 0  # its cycle echo and force are returned
    BAD_DLC = 1
    BAD_CRC = 2
    WRONG_SEQUENCE = 3  # repeated, or a counter jump the receiver refuses


@jit
def check_reply(rx: np.ndarray, data_id: int, max_delta_counter: int,
                data: bytes | bytearray) -> tuple[int, int, int]:
    """The :class:`Reply` code, cycle echo and force counts of an ActuatorCmd payload
    (echo and force 0 unless ``VALID``); ``rx``, the receiver's state, is updated in place."""
    if len(data) != ACTUATOR_SIZE:
        return Reply.BAD_DLC.value, 0, 0
    status = e2e_check(rx, data_id, max_delta_counter, data)
    if status == E2eCode.WRONG_CRC:
        return Reply.BAD_CRC.value, 0, 0
    if status == E2eCode.REPEATED or status == E2eCode.WRONG_SEQUENCE:
        return Reply.WRONG_SEQUENCE.value, 0, 0
    _, echo, force = unpack_actuator(data)
    return Reply.VALID.value, echo, force


@jit
def sense_frame(ps: PlantState, v_half: np.ndarray, noise: np.ndarray, c: PlantConstants,
                s: SensorConstants, log: np.ndarray, counts: np.ndarray, k: int,
                data_id: int, out: bytearray) -> None:
    """Cycle ``k``: :func:`~hil.plant_step.plant_sense` at ``t_k`` (speed ``v_half[2k]``,
    noise row ``k``), the counts into ``counts[k]`` and the SensorData payload (counter
    ``k`` mod 15, cycle index ``k`` mod 2**16) into the 8-byte ``out``."""
    a, p = plant_sense(ps, v_half[2 * k], noise[k, 0], noise[k, 1], c, s, log, k)
    counts[k, 0] = a
    counts[k, 1] = p
    pack_sensor(out, data_id, k, k, a, p)

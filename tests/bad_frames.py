"""SensorData frames of a run, and each kind of bad frame a receiver must judge: the
shared input of the tests that compare two ECU paths frame by frame
(tests/test_wire_loops.py, tests/test_c_ecu_node.py)."""

from __future__ import annotations

from typing import Any

import can

from can_dbc import Frame, load_database
from can_dbc.database import message
from hil.frames.codec import loop_codec

CODEC = loop_codec()
OTHER_NODE_ID = message(load_database(), Frame.PLANT_TRUTH).frame_id
UNKNOWN_ID = 0x123  # in no frame of the DBC

KINDS = ("", "dlc", "crc", "extended", "remote", "error", "fd", "unknown", "other-node")
"""``""``: a good frame; each other kind is one way a frame is refused or ignored."""


def sensor_frame(k: int, kind: str = "") -> can.Message:
    """Cycle ``k``'s SensorData frame (counter ``k`` mod 15), made bad as ``kind`` says."""
    data = CODEC.encode_sensor(counter=k % 15, cycle=k, acc=120 + 3 * k, pot=3000 + k)
    kw: dict[str, Any] = {"arbitration_id": CODEC.sensor_id, "is_extended_id": False,
                          "data": data}
    if kind == "dlc":
        kw["data"] = data[:5]
    elif kind == "crc":
        kw["data"] = bytes([data[0] ^ 0x40]) + bytes(data[1:])
    elif kind == "extended":
        kw["is_extended_id"] = True
    elif kind == "remote":
        kw.update(is_remote_frame=True, data=None, dlc=8)
    elif kind == "error":
        kw["is_error_frame"] = True
    elif kind == "fd":
        kw.update(is_fd=True, data=bytes(data) + bytes(8))
    elif kind == "unknown":
        kw["arbitration_id"] = UNKNOWN_ID
    elif kind == "other-node":
        kw["arbitration_id"] = OTHER_NODE_ID
    elif kind:
        raise ValueError(f"expected one of {KINDS}, got {kind!r}")
    return can.Message(**kw)

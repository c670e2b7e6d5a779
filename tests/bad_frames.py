"""SensorData frames of a run, and each kind of bad frame a receiver must judge: the
shared input of the tests that compare two ECU paths frame by frame
(tests/test_wire_loops.py, tests/test_wire_laser.py, tests/test_c_ecu_node.py); LaserHeight
frames likewise, for the laser ECU."""

from __future__ import annotations

from typing import Any

import can

from can_dbc import Frame, load_database
from can_dbc.database import message
from firmware_model.e2e import protect
from hil.frames.codec import LaserStatus, loop_codec

CODEC = loop_codec()
OTHER_NODE_ID = message(load_database(), Frame.PLANT_TRUTH).frame_id
UNKNOWN_ID = 0x123  # in no frame of the DBC

KINDS = ("", "dlc", "crc", "extended", "remote", "error", "fd", "unknown", "other-node",
         "other-node-dlc", "other-node-extended", "other-node-remote", "other-node-fd")
"""``""``: a good frame; each other kind is one way a frame is refused or ignored (the
``other-node-*`` kinds: the other node's identifier with a short payload, or with a flag that
makes it a frame of no node: the ECU's wire loop skips only the classical ones)."""


def sensor_frame(k: int, kind: str = "") -> can.Message:
    """Cycle ``k``'s SensorData frame (counter ``k`` mod 15), made bad as ``kind`` says."""
    if kind.startswith("other-node"):  # the other node's identifier, with the kind after it
        flag = kind.removeprefix("other-node").removeprefix("-")
        if flag not in ("", "dlc", "extended", "remote", "fd"):
            raise ValueError(f"expected one of {KINDS}, got {kind!r}")
        msg = sensor_frame(k, flag)
        msg.arbitration_id = OTHER_NODE_ID
        return msg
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
    elif kind:
        raise ValueError(f"expected one of {KINDS}, got {kind!r}")
    return can.Message(**kw)


LASER_KINDS = ("", "dlc", "crc", "extended", "remote", "fd", "repeat", "jump", "dropout",
               "bad-status")
"""``""``: a good LaserHeight frame; each other kind is one way a laser frame is refused,
ignored or taken as an invalid reading (``dropout``: a good frame whose Status is DROPOUT;
``bad-status``: a status outside the DBC's table, packed by hand)."""


def laser_frame(i: int, kind: str = "", height: int = 9000) -> can.Message:
    """The ``i``-th LaserHeight frame (counter ``i`` mod 15), made bad as ``kind`` says."""
    counter = {"repeat": (i - 1) % 15, "jump": (i + 6) % 15}.get(kind, i % 15)
    status = LaserStatus.DROPOUT if kind == "dropout" else LaserStatus.VALID
    data = CODEC.encode_laser(counter=counter, height=height, status=status)
    if kind == "bad-status":
        data[4] = 0x0C
        protect(CODEC.laser_data_id, data, counter)
    kw: dict[str, Any] = {"arbitration_id": CODEC.laser_id, "is_extended_id": False,
                          "data": data}
    if kind == "dlc":
        kw["data"] = data[:4]
    elif kind == "crc":
        kw["data"] = bytes([data[0] ^ 0x21]) + bytes(data[1:])
    elif kind == "extended":
        kw["is_extended_id"] = True
    elif kind == "remote":
        kw.update(is_remote_frame=True, data=None, dlc=5)
    elif kind == "fd":
        kw.update(is_fd=True, data=bytes(data) + bytes(3))
    elif kind not in ("", "repeat", "jump", "dropout", "bad-status"):
        raise ValueError(f"expected one of {LASER_KINDS}, got {kind!r}")
    return can.Message(**kw)

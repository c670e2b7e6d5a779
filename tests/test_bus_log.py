"""A log written in this process (hil/run/bus_log.py): no frame lost at its end, even when
the notifier's thread lags the sender, in each format python-can writes and reads back."""

from __future__ import annotations

import time
import uuid

import can
import pytest
from can.interfaces.virtual import VirtualBus

from hil.run.bus_log import BusLog

N = 400


class _LaggingBus(VirtualBus):
    """A virtual bus whose every receive takes a millisecond: a notifier on a loaded machine."""

    def _recv_internal(self, timeout):
        time.sleep(0.001)
        return super()._recv_internal(timeout)


def _frames():
    return [can.Message(arbitration_id=0x20 + i % 3, is_extended_id=False,
                        data=i.to_bytes(2, "little")) for i in range(N)]


def _send_all(channel):
    with can.Bus(interface="virtual", channel=channel) as tx:
        for msg in _frames():
            tx.send(msg)


def _logged(path):
    return [(m.arbitration_id, bytes(m.data)) for m in can.LogReader(str(path))]


def test_a_stopped_notifier_alone_loses_the_frames_it_had_not_taken(tmp_path):
    """The failure :class:`BusLog` exists for, shown with python-can's own parts."""
    channel = f"lag-{uuid.uuid4().hex}"
    path = tmp_path / "plain.log"
    with _LaggingBus(channel=channel) as bus:
        logger = can.Logger(str(path))
        notifier = can.Notifier(bus, [logger])
        _send_all(channel)
        notifier.stop()
    assert len(_logged(path)) < N


@pytest.mark.parametrize("ext", [".log", ".asc", ".blf", ".csv"])
def test_every_frame_sent_before_stop_is_in_the_log_in_order(tmp_path, ext):
    channel = f"lag-{uuid.uuid4().hex}"
    path = tmp_path / f"run{ext}"
    with _LaggingBus(channel=channel) as bus:
        log = BusLog(bus=bus, path=path)
        _send_all(channel)
        frames = log.stop()
    assert frames == N
    assert _logged(path) == [(m.arbitration_id, bytes(m.data)) for m in _frames()]


def test_a_log_of_a_quiet_bus_is_empty_and_closed(tmp_path):
    path = tmp_path / "quiet.log"
    with can.Bus(interface="virtual", channel=f"quiet-{uuid.uuid4().hex}") as bus:
        assert BusLog(bus=bus, path=path).stop(quiet_s=0.01) == 0
    assert path.read_text() == ""

"""The run's CAN logger: every frame on the bus, and the kernel's word on whether it missed any.

``python -m hil.logger.logger CHANNEL LOG --ready FILE --stats FILE [--rcvbuf BYTES]`` is the
third process on vcan0 during ``porpoise hil``. It reads a raw AF_CAN socket (classical, FD,
remote and error frames, no filter: :mod:`hil.logger.capture`) with

* a receive buffer sized for the run (``SO_RCVBUFFORCE`` as root, which passes
  ``net.core.rmem_max``; ``SO_RCVBUF`` otherwise, which the kernel caps at it);
* the kernel's drop counter on every datagram (``SO_RXQ_OVFL``): the frames the socket's
  full queue refused since it was opened;
* the kernel's receive timestamp (``SO_TIMESTAMP``),

drains it every :data:`DRAIN_PERIOD_S` (asleep in between, so that no frame wakes it), and at
SIGTERM drains what is left, writes every frame with python-can's candump ``-L`` writer
(:class:`can.CanutilsLogWriter`, the format ``porpoise replay``, can-utils and cantools
read) and its stats: frames written, frames the kernel dropped, the buffer it got.

:class:`LogCheck` is the caller's verdict: the log is whole only if the kernel dropped
nothing and the log holds as many frames as the interface carried meanwhile (the interface's
own ``tx_packets`` counter, read by the caller around the run).

It imports only the standard library and python-can (seconds, not tens, in the VM), and
python-can without asammdf (see ``hil/__main__.py``).
"""

from __future__ import annotations

import argparse
import json
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from types import FrameType

from hil.errors import HilError
from hil.frames.raw_port import set_rcvbuf
from hil.logger.capture import Capture, drain, open_socket, socket_drops
from hil.run.start_trace import Stage, StartTrace

FRAME_BUFFER_BYTES = 1024
"""What one queued CAN frame costs the socket's receive buffer (its skb's truesize, about
900 bytes on x86_64; rounded up)."""


@dataclass(frozen=True)
class LoggerStats:
    """What the logger process reports at its end."""

    frames: int
    dropped: int
    rcvbuf_asked: int
    rcvbuf_got: int
    capture_cpu_s: float = 0.0  # the process's CPU until the end of the capture

@dataclass(frozen=True)
class LogCheck:
    """Is the log whole? ``bus_frames`` is what the interface carried meanwhile."""

    log_frames: int
    log_dropped: int | None
    bus_frames: int | None

    @property
    def complete(self) -> bool | None:
        """Nothing dropped and every frame the bus carried in the log; ``None`` where the
        bus has no frame counter to check against (not SocketCAN)."""
        if self.log_dropped:
            return False
        if self.bus_frames is None:
            return None
        return self.log_frames == self.bus_frames

    def reason(self) -> str | None:
        """One line on why the log is not whole, or ``None``."""
        if self.log_dropped:
            return (f"the logger's socket dropped {self.log_dropped} frame(s) (its receive "
                    "buffer was full): the log is incomplete")
        if self.complete is False:
            return (f"the bus carried {self.bus_frames} frames during the run, the log holds "
                    f"{self.log_frames}: the log is incomplete")
        return None

    def as_dict(self) -> dict[str, int | bool | None]:
        """The ``summary.json`` fields."""
        return {"log_frames": self.log_frames, "log_dropped": self.log_dropped,
                "log_bus_frames": self.bus_frames, "log_complete": self.complete}


def rcvbuf_for(*, frames_per_s: float, seconds: float) -> int:
    """A receive buffer that holds ``seconds`` of frames arriving at ``frames_per_s``."""
    return int(frames_per_s * seconds) * FRAME_BUFFER_BYTES


def loop_frames_per_s() -> float:
    """Frames per second on the bus at the loop's design rate: every cyclic frame of the
    DBC at its cycle time (SensorData and ActuatorCmd every 100 us, the slower ones)."""
    from can_dbc import load_database
    from can_dbc.database import cycle_time_us

    periods = (cycle_time_us(m) for m in load_database().messages)
    return sum(1e6 / us for us in periods if us)


def buffer_bus(bus: object, *, seconds: float) -> int | None:
    """Give a python-can SocketCAN bus's socket a receive buffer for ``seconds`` of the loop
    at its design rate (a FIFO for when its process is off the CPU); the size granted, or
    ``None`` for a bus without one (left as it is)."""
    from hil.frames.raw_port import bus_socket

    sock = bus_socket(bus)
    if sock is None:
        return None
    return set_rcvbuf(sock, rcvbuf_for(frames_per_s=loop_frames_per_s(), seconds=seconds))


def interface_tx_packets(channel: str) -> int | None:
    """Frames the interface has carried since it came up (sysfs), if it can be read."""
    try:
        return int(Path(f"/sys/class/net/{channel}/statistics/tx_packets").read_text())
    except (OSError, ValueError):
        return None


class _Stop:
    """Set by SIGTERM/SIGINT: drain what is queued, then stop."""

    requested = False

    def __call__(self, signum: int, frame: FrameType | None) -> None:
        self.requested = True


DRAIN_PERIOD_S = 0.05
"""The logger sleeps this long between two drains of its socket: asleep, not waiting on the
socket, it is not woken per frame (a wake-up per frame of a third process cost the loop two
thirds of its rate in the VM); the receive buffer holds a whole second meanwhile."""

def log(channel: str, path: Path, *, ready: Path, rcvbuf: int,
        trace: StartTrace | None = None, keep: bool = False) -> LoggerStats:
    """Record ``channel`` into ``path`` until signalled; what was recorded and dropped.

    Ready as soon as the socket is bound. Every :data:`DRAIN_PERIOD_S` it takes what the
    kernel queued; once signalled, it drains until nothing came for a whole period, then
    writes the log (python-can, seconds to import in the VM, is imported only then), or with
    ``keep`` leaves the capture in :func:`capture_path` for :func:`write_log`.
    """
    stop = _Stop()
    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    sock, got = open_socket(channel, rcvbuf=rcvbuf)
    if trace is not None:
        trace.mark(Stage.READY)
        trace.write()
    ready.write_text(f"{got}\n")
    sock.setblocking(False)
    capture = Capture(spool=capture_path(path))
    dropped = 0
    while True:
        stopping = stop.requested  # read before the drain: a frame queued after it is seen
        n, ovfl = drain(sock, capture)
        dropped = ovfl if ovfl is not None else dropped
        if stopping and n == 0:
            break  # signalled, and a whole period passed with nothing new
        time.sleep(DRAIN_PERIOD_S)
    dropped = max(dropped, socket_drops(sock) or 0)  # also those after its last frame
    sock.close()
    cpu = time.process_time()  # start-up (imports) and capture, not the log's writing
    if keep:
        capture.keep()  # the caller writes the log (write_log), on the host after the VM
    else:
        capture.write(path, channel)
    return LoggerStats(frames=capture.frames, dropped=dropped, rcvbuf_asked=rcvbuf,
                       rcvbuf_got=got, capture_cpu_s=cpu)


class LoggerError(HilError):
    """The run's logger did not start, or left no stats."""


LOGGER_READY_S = 120.0
"""How long the logger process may take to listen (seconds of imports in the VM)."""


@dataclass
class RunLogger:
    """The caller's handle on the run's logger: :meth:`start` before the nodes, :meth:`stop`
    after them. ``.log`` on SocketCAN: this module's process; any other format or bus:
    python-can's :class:`can.Logger` in this process (:mod:`hil.logger.bus_log`)."""

    channel: str
    stop_logger: Callable[[], tuple[int, int | None, float | None]]
    bus_before: int | None
    cpu_s: float | None = None  # the logger process's CPU to the end of its capture (after stop)
    started_at: float = 0.0  # epoch seconds: the logger's start (for its start-up trace)
    until_listening: Callable[[], None] = lambda: None  # what :meth:`wait_listening` waits for

    @classmethod
    def start(cls, *, interface: str, channel: str, path: Path, rcvbuf: int,
              start_trace: Path | None = None, keep_capture: bool = False,
              wait: bool = True) -> RunLogger:
        """Start logging ``channel`` into ``path``; return once it listens, or at once
        without ``wait`` (then call :meth:`wait_listening` before the first frame). The
        logger process writes its start-up's marks to ``start_trace``
        (:mod:`hil.run.start_trace`) and, with ``keep_capture``, leaves its capture for
        :func:`write_log` (the ``.log`` of a SocketCAN bus: the other formats are written
        as they come)."""
        started_at = time.time()
        listening: Callable[[], None] = lambda: None  # noqa: E731
        if interface == "socketcan" and path.suffix == ".log":
            stop, listening = _start_process(channel, path, rcvbuf=rcvbuf,
                                             start_trace=start_trace, keep=keep_capture)
        else:
            stop = _start_python_can(interface, channel, path)
        before = interface_tx_packets(channel) if interface == "socketcan" else None
        logger = cls(channel=channel, stop_logger=stop, bus_before=before,
                     started_at=started_at, until_listening=listening)
        if wait:
            logger.wait_listening()
        return logger

    def wait_listening(self) -> None:
        """Return once the logger listens (at once if it did already).

        Raises
        ------
        LoggerError
            It exited, or did not listen within :data:`LOGGER_READY_S`.
        """
        self.until_listening()
        self.until_listening = lambda: None

    def stop(self) -> LogCheck:
        """Stop (after the nodes) and judge the log (a logger not yet waited for is first:
        one that never listened raises why)."""
        self.wait_listening()
        after = interface_tx_packets(self.channel) if self.bus_before is not None else None
        frames, dropped, self.cpu_s = self.stop_logger()
        bus = after - self.bus_before if after is not None and self.bus_before is not None \
            else None
        return LogCheck(log_frames=frames, log_dropped=dropped, bus_frames=bus)


def _start_process(channel: str, path: Path, *, rcvbuf: int, start_trace: Path | None,
                   keep: bool) -> tuple[Callable[[], tuple[int, int | None, float | None]],
                                        Callable[[], None]]:
    """This module's logger as a process: its stop, and the wait until it listens."""
    ready, stats = path.with_suffix(".logger-ready"), path.with_suffix(".logger-stats")
    trace = ["--start-trace", str(start_trace)] if start_trace else []
    trace += ["--keep-capture"] if keep else []
    proc = subprocess.Popen([sys.executable, "-m", "hil.logger.logger", channel, str(path),
                             "--ready", str(ready), "--stats", str(stats),
                             "--rcvbuf", str(rcvbuf), *trace])
    deadline = time.monotonic() + LOGGER_READY_S

    def listening() -> None:
        while not ready.exists():
            if proc.poll() is not None or time.monotonic() > deadline:
                proc.kill()
                raise LoggerError(f"the logger on {channel} did not start listening within "
                                  f"{LOGGER_READY_S:.0f} s (exit code {proc.poll()})")
            time.sleep(0.02)
        ready.unlink()

    def stop() -> tuple[int, int | None, float | None]:
        ready.unlink(missing_ok=True)  # a run that failed before it waited for it
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=60)
        if not stats.exists():
            raise LoggerError(f"the logger exited with {proc.returncode} and left no stats")
        s = LoggerStats(**json.loads(stats.read_text()))
        stats.unlink()
        return s.frames, s.dropped, s.capture_cpu_s

    return stop, listening


def capture_path(log: Path) -> Path:
    """Where the logger keeps the capture of ``log`` (its spool file, beside it)."""
    return log.with_suffix(".logger-spool")


def write_log(log: Path, *, channel: str, frames: int) -> bool:
    """Write ``log`` from the capture the logger kept (``--keep-capture``); ``False`` when
    there is none (the logger wrote ``log`` itself).

    Raises
    ------
    LoggerError
        The capture does not hold the ``frames`` the logger counted.
    """
    from hil.logger.capture import write_kept

    kept = capture_path(log)
    if not kept.is_file():
        return False
    written = write_kept(kept, log, channel)
    if written != frames:
        raise LoggerError(f"expected the {frames} frames the logger counted in {kept}, "
                          f"wrote {written} into {log}")
    return True


def _start_python_can(interface: str, channel: str,
                      path: Path) -> Callable[[], tuple[int, int | None, float | None]]:
    import can

    from hil.logger.bus_log import BusLog

    bus = can.Bus(interface=interface, channel=channel)
    log = BusLog(bus=bus, path=path)

    def stop() -> tuple[int, int | None, float | None]:
        try:
            frames = log.stop()
        finally:
            bus.shutdown()
        return frames, None, None  # python-can's bus reports no drops; in this process

    return stop


def main(argv: list[str] | None = None) -> int:
    """``python -m hil.logger.logger``."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("channel")
    p.add_argument("log", type=Path)
    p.add_argument("--ready", type=Path, required=True, help="written once listening")
    p.add_argument("--stats", type=Path, required=True, help="the stats JSON, at the end")
    p.add_argument("--rcvbuf", type=int, required=True, help="receive buffer [bytes]")
    p.add_argument("--start-trace", type=Path, help="its start-up's marks (hil.run.start_trace)")
    p.add_argument("--keep-capture", action="store_true",
                   help="leave the capture beside LOG for the caller to write LOG from")
    args = p.parse_args(argv)
    trace = StartTrace(path=args.start_trace)
    trace.mark(Stage.IMPORTS)
    stats = log(args.channel, args.log, ready=args.ready, rcvbuf=args.rcvbuf, trace=trace,
                keep=args.keep_capture)
    args.stats.write_text(json.dumps(asdict(stats)))
    return 0


if __name__ == "__main__":
    sys.modules.setdefault("asammdf", None)  # type: ignore[arg-type]  # see hil/__main__.py
    sys.exit(main())

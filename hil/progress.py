"""The console progress bar of long commands (``porpoise report``, ``porpoise campaign``)."""

from __future__ import annotations

import sys
import time
from typing import TextIO


class ProgressBar:
    """One line: ``label [####....] done/total  elapsed  ETA  message``.

    On a terminal the line is redrawn in place. Otherwise (a log, a pipe) every item
    announced with a call prints a line of its own, and :meth:`update` prints one whenever
    another tenth of the total is done, so that a long campaign does not flood a log.

    Parameters
    ----------
    label : str
        The stage.
    total : int
        How many items the stage has.
    stream : TextIO, optional
        Where to draw (default: stderr).

    Notes
    -----
    The ETA is the rate since the first report, so that a warm-up (numba loading its
    cache, a pool starting) does not inflate it.
    """

    width = 24

    def __init__(self, label: str, total: int, stream: TextIO | None = None) -> None:
        self.label, self.total, self.done = label, max(total, 1), 0
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty()
        self.t0 = time.perf_counter()
        self._first: tuple[int, float] | None = None
        self._decile = -1

    def _eta(self, now: float) -> str:
        if self._first is None:
            self._first = (self.done, now)
        d0, t0 = self._first
        if self.done <= d0 or self.done >= self.total or now <= t0:
            return ""
        return f"  ETA {(self.total - self.done) * (now - t0) / (self.done - d0):.0f} s"

    def _line(self, message: str) -> str:
        count = min(self.done, self.total)
        filled = round(self.width * count / self.total)
        now, digits = time.perf_counter(), len(str(self.total))
        return (f"{self.label:<15} [{'#' * filled}{'.' * (self.width - filled)}] "
                f"{count:>{digits}}/{self.total} {now - self.t0:5.1f} s{self._eta(now)}  "
                f"{message}")

    def _draw(self, text: str, *, final: bool = False) -> None:
        if self.tty:
            self.stream.write("\r\x1b[2K" + text + ("\n" if final else ""))
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def __call__(self, message: str) -> None:
        """Start the next item, described by ``message``."""
        self._draw(self._line(message))
        self.done += 1

    def update(self, done: int, *, total: int | None = None, note: str = "") -> None:
        """``done`` items of the total (``total``: a new total) are finished, in any order
        (a pool's results)."""
        self.done = done
        if total is not None:
            self.total = max(total, 1)
        decile = done * 10 // self.total
        if self.tty or decile != self._decile or done >= self.total:
            self._decile = decile
            self._draw(self._line(note), final=done >= self.total)

    def close(self) -> None:
        """Mark the stage complete."""
        self.done = self.total
        self._draw(self._line("done"), final=True)

    def __enter__(self) -> ProgressBar:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, *_: object) -> None:
        if exc_type is None:
            self.close()
        elif self.tty:  # leave the interrupted line as it stands
            self.stream.write("\n")

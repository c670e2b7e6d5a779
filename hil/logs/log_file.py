"""Reading a CAN log for a replay or a play: its frames, and what of the file was not read.

python-can's :class:`can.LogReader` reads every format (candump ``.log``, ``.asc``,
``.blf``, ``.trc``, ``.csv``, ``.mf4``). Around it:

* a candump file is checked line by line first (one message naming the file and the line
  for a line that is not ``(time) iface ID#DATA``), and each frame keeps its line number;
* a text log (``.log``, ``.asc``, ``.csv``, ``.trc``) whose last line has no end of line
  was cut while it was written (a stopped recorder, a full disk, a copy cut short): that
  line is not read, and :attr:`LogFile.cut_line` says so (the log is then incomplete, not
  unusable);
* a directory, a missing file and a ``.mf4`` without asammdf are refused with what was
  expected.
"""

from __future__ import annotations

import re
import tempfile
from dataclasses import dataclass
from pathlib import Path

import can

from hil.logs.log_support import (  # noqa: F401  (their home before; read here too)
    MF4_INSTALL,
    MissingMf4SupportError,
    ReplayInputError,
    require_log_support,
)

_CANDUMP = re.compile(r"^\(\d+(\.\d+)?\) \S+ [0-9A-Fa-f]{1,8}#(R\d?|#?[0-9A-Fa-f]*)( [RT])?$")
TEXT_FORMATS = (".log", ".asc", ".csv", ".trc")
"""Line-based formats: a last line without its end of line is a cut line."""


@dataclass
class LogFile:
    """A log's frames as read (:func:`read_log_file`), and what was not read."""

    path: Path
    frames: list[can.Message]
    skipped: list[int]  # candump lines not read (``allow_partial`` only)
    unreadable: str | None  # why the rest of the file could not be read
    cut_line: int | None  # the last line, without its end of line: not read
    lines: list[int] | None  # each frame's line number (candump), or None

    def where(self, index: int) -> str:
        """``path:line: frame i`` (candump) or ``path: frame i``, for messages."""
        if self.lines is not None and index < len(self.lines):
            return f"{self.path}:{self.lines[index]}: frame {index}"
        return f"{self.path}: frame {index}"


def _check_path(path: Path) -> None:
    if path.is_dir():
        inner = path / "can.log"
        hint = f"; its run's log is {inner}" if inner.is_file() else ""
        raise ReplayInputError(f"{path}: is a directory, expected a log file{hint}")
    if not path.is_file():
        raise ReplayInputError(f"{path}: no such log file")
    require_log_support(path)


def _text_lines(path: Path) -> tuple[list[str], int | None]:
    """The whole lines of a text log, and the number of a cut last line (else None)."""
    raw = path.read_bytes()
    lines = raw.split(b"\n")
    cut = None
    if lines[-1]:  # the file does not end with an end of line
        cut = len(lines)
    return [ln.decode("ascii", errors="replace").rstrip("\r") for ln in lines[:-1]], cut


def _candump(path: Path, lines: list[str], *, allow_partial: bool
             ) -> tuple[list[str], list[int], list[int]]:
    """Good lines, their numbers, and the numbers of the bad ones (``allow_partial``)."""
    good, numbers, bad = [], [], []
    for number, text in enumerate(lines, start=1):
        if not text:
            continue
        if _CANDUMP.match(text):
            good.append(text)
            numbers.append(number)
            continue
        if not allow_partial:
            raise ReplayInputError(f"{path}:{number}: expected a candump line "
                                   f"'(time) iface ID#DATA', got {text[:60]!r}")
        bad.append(number)
    return good, numbers, bad


def _read_frames(source: Path, path: Path, *, allow_partial: bool
                 ) -> tuple[list[can.Message], str | None]:
    frames: list[can.Message] = []
    try:
        for msg in can.LogReader(str(source)):
            frames.append(msg)
    except Exception as exc:  # any reader's parse error: named, never swallowed
        if not allow_partial:
            raise ReplayInputError(
                f"{path}: unreadable after frame {len(frames)}: {exc}") from exc
        return frames, f"unreadable after frame {len(frames)}: {exc}"
    return frames, None


def read_log_file(path: Path, *, allow_partial: bool = False) -> LogFile:
    """Read ``path`` (see the module docstring).

    Raises
    ------
    ReplayInputError
        A directory, no such file, a malformed candump line or an unreadable frame (the
        last two only without ``allow_partial``, which skips such lines and reports an
        unreadable rest instead).
    """
    _check_path(path)
    suffix = path.suffix.lower()
    if suffix not in TEXT_FORMATS:
        frames, unreadable = _read_frames(path, path, allow_partial=allow_partial)
        return LogFile(path, frames, [], unreadable, None, None)
    lines, cut = _text_lines(path)
    numbers: list[int] | None = None
    skipped: list[int] = []
    if suffix == ".log":
        lines, numbers, skipped = _candump(path, lines, allow_partial=allow_partial)
    with tempfile.TemporaryDirectory() as tmp:
        source = path
        if skipped or cut is not None:
            source = Path(tmp) / path.name
            source.write_text("".join(f"{ln}\n" for ln in lines))
        frames, unreadable = _read_frames(source, path, allow_partial=allow_partial)
    if numbers is not None and len(numbers) != len(frames):
        numbers = None  # the reader did not give one frame per line: no line numbers
    return LogFile(path, frames, skipped, unreadable, cut, numbers)


def read_log(path: Path, *, allow_partial: bool = False
             ) -> tuple[list[can.Message], list[int], str | None]:
    """All frames of a log, the numbers of the lines skipped (candump only), and why the
    rest of the file could not be read (``None`` when it was read to its end)."""
    log = read_log_file(path, allow_partial=allow_partial)
    return log.frames, log.skipped, log.unreadable

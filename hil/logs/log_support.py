"""Whether python-can can read or write a log's format here, decided before anything runs.

Standard library only: ``porpoise hil`` checks its log before it starts the logger, and
inside the VM the runner's first seconds are the start phase's (``import can`` alone takes
seconds there).
"""

from __future__ import annotations

from pathlib import Path

from hil.errors import HilError

MF4_INSTALL = "pip install 'porpoise-workbench[mf4]'"
"""What installs the optional ``.mf4`` support."""


class ReplayInputError(HilError):
    """The log cannot be replayed (exit code 2); ``frame``: the log frame it names, if any."""

    def __init__(self, message: str, *, frame: int | None = None) -> None:
        super().__init__(message)
        self.frame = frame


class MissingMf4SupportError(ReplayInputError):
    """A ``.mf4`` log, and asammdf (through which python-can reads it) is not installed."""


def require_log_support(path: Path) -> None:
    """Check that python-can can read or write a log of ``path``'s format here.

    Raises
    ------
    MissingMf4SupportError
        For a ``.mf4`` log when asammdf is not installed (the ``mf4`` extra).
    """
    if path.suffix.lower() != ".mf4":
        return
    try:
        import asammdf  # noqa: F401
    except ImportError as exc:
        raise MissingMf4SupportError(
            f"{path}: a .mf4 log needs the asammdf package, which is not installed; "
            f"{MF4_INSTALL} (or use .log, .asc, .blf, .trc or .csv)") from exc

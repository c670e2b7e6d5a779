"""Exceptions raised by :mod:`hil`; all derive from :class:`HilError`."""

from __future__ import annotations


class HilError(Exception):
    """Base class of every error raised by :mod:`hil`."""


class SimulationError(HilError):
    """A simulation request is invalid (duration, options) or cannot run."""


class ReportError(HilError):
    """``porpoise report`` cannot write its report where it was asked to."""


class BenchError(HilError):
    """A benchmark cannot measure what it is asked to (its input does not fit it)."""

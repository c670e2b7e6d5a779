"""Exceptions raised by :mod:`firmware_model`; all derive from :class:`FirmwareError`."""

from __future__ import annotations


class FirmwareError(Exception):
    """Base class of every error raised by :mod:`firmware_model`."""


class DesignError(FirmwareError):
    """The control design cannot be computed (bad tuning, Riccati equation unsolvable)."""


class MarginError(FirmwareError):
    """A robustness margin cannot be measured (the nominal loop is already unstable)."""

"""The campaign's exceptions (below :class:`hil.errors.HilError`), in a module of their own so
that every campaign module can raise them without importing another's code."""

from __future__ import annotations

from hil.errors import HilError


class CampaignError(HilError):
    """A campaign request is invalid or its output folder cannot be used."""


class CampaignSpecError(CampaignError):
    """The output folder holds results of another campaign spec."""

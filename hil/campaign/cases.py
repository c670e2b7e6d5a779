"""A campaign's scenario with its environment: ``SCENARIO[@headwind=M_PER_S][@altitude=M]``.

``barcelona-lap@headwind=10`` is the Barcelona lap in a 10 m/s headwind (negative: a
tailwind), ``barcelona-lap@altitude=2285`` at Mexico City's altitude (ISA air), as
``porpoise environments`` runs them (:mod:`hil.study.environments`); a plain scenario name
is the study's calm sea-level air.
"""

from __future__ import annotations

import math

from hil.campaign.errors import CampaignError
from plant_sim.atmosphere import Atmosphere
from plant_sim.environment import Environment
from plant_sim.wind import Wind

KEYS = ("headwind", "altitude")
"""The environment keys a case may name."""


def parse_case(text: str) -> tuple[str, Environment]:
    """The scenario name and the environment of a case.

    Raises
    ------
    CampaignError
        An unknown key, a value that is not a finite number, or a key given twice.
    """
    scenario, *parts = text.split("@")
    values: dict[str, float] = {}
    for part in parts:
        key, eq, value = part.partition("=")
        if key not in KEYS or not eq:
            raise CampaignError(f"a campaign case is SCENARIO[@KEY=VALUE...] with KEY one of "
                                f"{list(KEYS)}, got {part!r} in {text!r}")
        if key in values:
            raise CampaignError(f"{key} given twice in {text!r}")
        try:
            values[key] = float(value)
        except ValueError:
            raise CampaignError(f"{key} expects a number, got {value!r} in {text!r}") from None
        if not math.isfinite(values[key]):
            raise CampaignError(f"{key} expects a finite number, got {value!r} in {text!r}")
    return scenario, Environment(wind=Wind(headwind_mps=values.get("headwind", 0.0)),
                                 atmosphere=Atmosphere(altitude_m=values.get("altitude", 0.0)))

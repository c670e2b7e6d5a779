"""Where a run happens: the wind, the air and the kerbs, as the plant's inputs.

One :class:`Environment` per run (``SimConfig.environment``) turns the scenario's ground speed
into what the quarter-car integrates: the airspeed (:mod:`plant_sim.wind`), the air density
(:mod:`plant_sim.atmosphere`) and the road height under the tyre (:mod:`plant_sim.kerbs`).
The default environment is the study's (calm, 1.225 kg/m3, a flat track) and leaves every
run bit-identical to one without it.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from plant_sim.atmosphere import Atmosphere
from plant_sim.kerbs import Kerb, road_height
from plant_sim.params import PlantParams
from plant_sim.wind import Wind


@dataclass(frozen=True)
class PlantInputs:
    """The plant's inputs at every half step of a run."""

    airspeed_mps: np.ndarray
    """Airspeed the aerodynamics see [m/s]."""
    road_m: np.ndarray
    """Road height under the tyre [m]."""


@dataclass(frozen=True)
class Environment:
    """Wind, air and kerbs of a run.

    Parameters
    ----------
    wind
        Constant headwind and gust.
    atmosphere
        Altitude and ambient temperature.
    kerbs
        Kerbs on the car's path, in any order.
    """

    wind: Wind = field(default_factory=Wind)
    atmosphere: Atmosphere = field(default_factory=Atmosphere)
    kerbs: tuple[Kerb, ...] = ()

    def plant_params(self, params: PlantParams) -> PlantParams:
        """``params`` with the air density of this atmosphere (``params`` itself at the
        study's: its ``rho`` is the sea-level density)."""
        rho = self.atmosphere.density(params.aero.rho)
        if rho == params.aero.rho:
            return params
        return dataclasses.replace(params, aero=dataclasses.replace(params.aero, rho=rho))

    def inputs(self, ground_mps: np.ndarray, *, dt_s: float, trace_start_s: float) -> PlantInputs:
        """The plant's inputs at the samples of ``ground_mps`` (spaced ``dt_s``).

        Raises
        ------
        ParameterError
            A kerb lies past the run's end.
        """
        return PlantInputs(
            airspeed_mps=self.wind.airspeed(ground_mps, dt_s=dt_s, trace_start_s=trace_start_s),
            road_m=road_height(ground_mps, self.kerbs, dt_s=dt_s, trace_start_s=trace_start_s),
        )

    def label(self) -> str:
        """A short line for a plot's title: what differs from the study's ("" if nothing)."""
        parts = [] if self.wind.calm else [self.wind.describe()]
        if not self.atmosphere.is_standard_sea_level:
            parts.append(self.atmosphere.describe())
        if self.kerbs:
            parts.append("kerbs " + ", ".join(k.spec for k in self.kerbs))
        return "; ".join(parts)

    def describe(self) -> dict[str, object]:
        """What a report says of it."""
        return {"wind": self.wind.describe(), "atmosphere": self.atmosphere.describe(),
                "air_density_kg_m3": self.atmosphere.density(PlantParams().aero.rho),
                "kerbs": [k.spec for k in self.kerbs]}

"""Air density from altitude and ambient temperature: the International Standard Atmosphere.

The aerodynamic loads scale with the dynamic pressure ``rho v^2 / 2``; the study uses
``rho = 1.225 kg/m3`` (sea level, 15 degC) throughout and names altitude as further work
(section 4.2: Mexico City's Autodromo Hermanos Rodriguez at 2285 m, Sao Paulo's Interlagos
at about 760 m).

The pressure is the ISA troposphere's at the altitude (ISO 2533:1975; ICAO Doc 7488), valid
below 11 000 m, with the geometric altitude ``z`` (a circuit's elevation) turned into the
geopotential one ``h`` the standard is written in::

    h        = r0 z / (r0 + z)
    T_isa(h) = T0 - L h
    p(h)     = p0 (T_isa(h) / T0) ** (g0 / (R L))

and the density follows from the ideal gas law at the *ambient* temperature ``T`` (the ISA
one when none is given)::

    rho = rho_sl * (p / p0) * (T0 / T)

written as a ratio to the study's sea-level density, so that the default (no altitude, no
temperature) is ``rho_sl`` exactly, bit for bit, and changes no existing figure. A given
temperature at the altitude models a hot or cold day at that pressure altitude; humidity is
neglected (it lowers the density by under 1 % at track temperatures).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from plant_sim.errors import ParameterError

T0_K = 288.15
"""ISA sea-level temperature [K]."""
P0_PA = 101_325.0
"""ISA sea-level pressure [Pa]."""
LAPSE_K_PER_M = 0.0065
"""ISA temperature lapse rate of the troposphere [K/m]."""
G0_MPS2 = 9.80665
"""Standard gravity [m/s^2]."""
R_AIR = 287.05287
"""Specific gas constant of dry air [J/(kg K)] (ISO 2533)."""
KELVIN = 273.15
"""0 degC in kelvin."""
EARTH_RADIUS_M = 6_356_766.0
"""The Earth's radius of ISO 2533's geopotential altitude [m]."""

ALTITUDE_RANGE_M = (-500.0, 5000.0)
"""Altitudes accepted: every circuit lies inside, and the ISA troposphere is valid there."""
TEMPERATURE_RANGE_C = (-30.0, 60.0)
"""Ambient temperatures accepted [degC]."""


def geopotential_m(altitude_m: float) -> float:
    """The geopotential altitude of the geometric ``altitude_m`` [m]."""
    return EARTH_RADIUS_M * altitude_m / (EARTH_RADIUS_M + altitude_m)


def isa_temperature_k(altitude_m: float) -> float:
    """The ISA temperature at the geometric ``altitude_m`` [K]."""
    return T0_K - LAPSE_K_PER_M * geopotential_m(altitude_m)


def isa_pressure_pa(altitude_m: float) -> float:
    """The ISA pressure at the geometric ``altitude_m`` [Pa]."""
    return P0_PA * (isa_temperature_k(altitude_m) / T0_K) ** (G0_MPS2 / (R_AIR * LAPSE_K_PER_M))


@dataclass(frozen=True)
class Atmosphere:
    """Where the car runs: altitude and ambient temperature.

    Parameters
    ----------
    altitude_m
        Geometric altitude above mean sea level [m] (a circuit's elevation); 0 is the
        study's.
    temperature_c
        Ambient temperature [degC]; ``None`` takes the ISA temperature at the altitude
        (15 degC at sea level).
    """

    altitude_m: float = 0.0
    temperature_c: float | None = None

    def __post_init__(self) -> None:
        lo, hi = ALTITUDE_RANGE_M
        if not (math.isfinite(self.altitude_m) and lo <= self.altitude_m <= hi):
            raise ParameterError(f"altitude must be within {lo:g}..{hi:g} m, "
                                 f"got {self.altitude_m!r}")
        t = self.temperature_c
        lo, hi = TEMPERATURE_RANGE_C
        if t is not None and not (math.isfinite(t) and lo <= t <= hi):
            raise ParameterError(f"temperature must be within {lo:g}..{hi:g} degC, got {t!r}")

    @property
    def is_standard_sea_level(self) -> bool:
        """The study's air: sea level at the ISA temperature (or 15 degC given)."""
        return self.altitude_m == 0.0 and self.temperature_c in (None, T0_K - KELVIN)

    @property
    def temperature_k(self) -> float:
        """The ambient temperature [K]."""
        if self.temperature_c is None:
            return isa_temperature_k(self.altitude_m)
        return self.temperature_c + KELVIN

    def density(self, rho_sea_level: float) -> float:
        """Air density here [kg/m3], as a ratio to ``rho_sea_level`` (ISA sea level, 15 degC).

        ``rho_sea_level`` itself, exactly, for the standard sea level.
        """
        if self.is_standard_sea_level:
            return rho_sea_level
        pressure_ratio = isa_pressure_pa(self.altitude_m) / P0_PA
        return rho_sea_level * pressure_ratio * (T0_K / self.temperature_k)

    def describe(self) -> str:
        """One line for reports, e.g. ``2285 m, 0.2 degC (ISA)``."""
        how = "ISA" if self.temperature_c is None else "given"
        return f"{self.altitude_m:g} m, {self.temperature_k - KELVIN:.1f} degC ({how})"

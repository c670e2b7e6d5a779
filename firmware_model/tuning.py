"""The design's tuning: the study's weights of section 3.2.4 and the linearisation speed.

Plain dataclasses, no numpy: the command line reads their defaults at start-up
(:mod:`hil.cli.options`), and under the VM's emulation every import of numpy costs seconds.
:mod:`firmware_model.design` turns them into gains.
"""

from __future__ import annotations

from dataclasses import dataclass

from firmware_model.errors import DesignError

V_STAR_MPS = 70.0
"""The linearisation speed [m/s] (the study's 252 km/h)."""
SCHEDULE_GRID_KMH = (100.0, 200.0, 300.0)
"""The grid of the shipped speed schedule [km/h] (:mod:`firmware_model.schedule_artefact`)."""


@dataclass(frozen=True)
class LqiTuning:
    """Controller tuning of section 3.2.4 (``eps*_max`` are the inverse weights)."""

    eps1_max_m: float = 1.3e-4
    eps3_max_g: float = 8e-3
    eps4_max_g: float = 1.5e-2
    u_max_n: float = 5000.0
    alpha: float = 6.0

    def __post_init__(self) -> None:
        for name in ("eps1_max_m", "eps3_max_g", "eps4_max_g", "u_max_n"):
            if not getattr(self, name) > 0:
                raise DesignError(f"LqiTuning.{name} must be > 0, got {getattr(self, name)!r}")
        if not self.alpha >= 0:
            raise DesignError(f"LqiTuning.alpha must be >= 0, got {self.alpha!r}")


@dataclass(frozen=True)
class ObserverTuning:
    """Observer tuning of sections 3.2.3/3.2.4."""

    sigma_acc_g: float = 5e-4
    sigma_pot_m: float = 1e-5
    w_max_mps: float = 70.0
    alpha_d: float = 0.0

    def __post_init__(self) -> None:
        for name in ("sigma_acc_g", "sigma_pot_m", "w_max_mps"):
            if not getattr(self, name) > 0:
                raise DesignError(
                    f"ObserverTuning.{name} must be > 0, got {getattr(self, name)!r}"
                )
        if not self.alpha_d >= 0:
            raise DesignError(f"ObserverTuning.alpha_d must be >= 0, got {self.alpha_d!r}")

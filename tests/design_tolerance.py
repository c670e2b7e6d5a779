"""How closely a shipped artefact must agree with the design run afresh on this machine.

The observer's Riccati equation is badly conditioned (cond(Rd + D'QD) ~ 2.5e13: the
potentiometer's sigma of 1e-5 m gives Rd ~ 1e-10), so OpenBLAS's CPU-dependent kernels move
its gain by up to 3.6e-6 relative (measured: Haswell/Zen vs Prescott/Nehalem kernels of one
scipy build), which reaches the last digits of the integers built on it: the calibration's
``b``, ``bias`` and ``eta_max``, and the laser path's gains ``lq`` and ``cphi`` (designed on
that observer's matrix: 2.4e-7 relative between the Haswell kernel, ``OPENBLAS_CORETYPE=
Haswell``, and this machine's own, measured 2026-12-24). A real design change moves them by
far more (``sigma_pot`` +10 % moves the gain by ~5 %). So a shipped integer coefficient must
agree with a fresh design to :data:`REL_TOL` (plus :data:`LSB_SLACK` counts), every other
field exactly. This is why the artefacts ship as files: every process on every machine runs
the file's integers, whatever its BLAS would have designed.
"""

from __future__ import annotations

from typing import Any

import numpy as np

REL_TOL = 1e-5
LSB_SLACK = 2
CALIBRATION_COEFFICIENTS = ("a", "b", "bias", "ks", "ki", "u0", "ce", "e0", "eta_max")
"""The calibration's integer coefficients (compared to :data:`REL_TOL`)."""
LASER_GAINS = ("lq", "cphi")
"""The laser path's designed gains (compared to :data:`REL_TOL`); its other fields are the
tuning's and the sensor's constants, exact."""


def _flat(value: Any) -> list[int]:
    return [int(v) for v in np.ravel(np.array(value, dtype=object))]


def disagreements(shipped: Any, fresh: Any, names: tuple[str, ...]) -> list[str]:
    """The entries of the fields ``names`` further apart than the tolerance."""
    out = []
    for name in names:
        for i, (s, f) in enumerate(zip(_flat(getattr(shipped, name)),
                                       _flat(getattr(fresh, name)), strict=True)):
            if abs(s - f) > REL_TOL * abs(f) + LSB_SLACK:
                out.append(f"{name}[{i}]: shipped {s}, fresh {f}")
    return out


def calibration_disagreements(shipped: Any, fresh: Any) -> list[str]:
    """A calibration's coefficients beyond the tolerance, and any other field that differs."""
    rest = [k for k in vars(shipped) if k not in CALIBRATION_COEFFICIENTS
            and vars(shipped)[k] != vars(fresh)[k]]
    return [f"{k}: differs" for k in rest] + disagreements(shipped, fresh,
                                                           CALIBRATION_COEFFICIENTS)


def laser_disagreements(shipped: Any, fresh: Any) -> list[str]:
    """A laser table's gains beyond the tolerance, and any other field that differs."""
    rest = [k for k, v in shipped._asdict().items() if k not in LASER_GAINS
            and not np.array_equal(np.asarray(v), np.asarray(getattr(fresh, k)))]
    return [f"{k}: differs" for k in rest] + disagreements(shipped, fresh, LASER_GAINS)

"""The plank's ground impact at both ends: the half-car's form of the study's elastic impact.

The plank (the skid block under the floor's centreline) is the floor's lowest part; the
floor is a rigid plane, so the first point to touch the tarmac is one of its two ends, at
``x_front`` and ``x_rear`` metres behind the front axle (their positions are assumptions,
docs/half-car.md). The study's impact (section 3.1.2, errata point 5) is perfectly elastic
and applied *between* integration steps; on a body that pitches it becomes an elastic
impact at a point: the impulse ``J`` that reverses the contact point's vertical velocity::

    m_eff = 1 / (1/m + s^2/I)            s: the contact point's lever behind the CG
    J     = -2 m_eff v_c                 (only while v_c < 0: moving down)
    dz_s' = J/m,   dtheta' = J s/I       (theta nose-down positive: z(s) = z_s + s theta)

and, as the quarter car mirrors its floor about the tarmac, the contact point's height is
mirrored the same way (``dz_c = -2 z_c``), split between heave and pitch as the impulse
is. With the pitch locked (``1/I = 0``) this is the quarter car's impact exactly. Energy is
conserved up to the step's position error; the wheels are untouched.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from plant_sim.errors import ParameterError
from plant_sim.jit import jit

State8 = tuple[float, float, float, float, float, float, float, float]


def as_state8(x: Sequence[float] | np.ndarray) -> State8:
    """The half-car's state as the compiled functions take it, from any sequence of 8."""
    if len(x) != 8:
        raise ParameterError(f"expected the half-car's 8 states, got {len(x)}")
    return (float(x[0]), float(x[1]), float(x[2]), float(x[3]), float(x[4]), float(x[5]),
            float(x[6]), float(x[7]))


@dataclass(frozen=True)
class PlankParams:
    """Where the plank starts and ends, metres behind the front axle."""

    front_x_m: float = 1.0
    rear_x_m: float = 3.6

    def __post_init__(self) -> None:
        if not self.front_x_m < self.rear_x_m:
            raise ParameterError(f"the plank's front end must be ahead of its rear end, got "
                                 f"{self.front_x_m!r} >= {self.rear_x_m!r}")


@jit
def point_impact(zs: float, vs: float, th: float, om: float, z_c: float, lever: float,
                 inv_m: float, inv_i: float) -> tuple[float, float, float, float]:
    """Elastic impact of one contact point at height ``z_c < 0``, ``lever`` m behind the CG.

    Returns the body's heave, heave rate, pitch and pitch rate after it.
    """
    m_eff = 1.0 / (inv_m + lever * lever * inv_i)
    v_c = vs + lever * om
    shift = -2.0 * z_c * m_eff  # mirror the point about the tarmac
    zs, th = zs + shift * inv_m, th + shift * lever * inv_i
    if v_c < 0.0:  # moving down: reverse it (already moving up: keep it)
        j = -2.0 * m_eff * v_c
        vs, om = vs + j * inv_m, om + j * lever * inv_i
    return zs, vs, th, om


@jit
def plank_impact(x: State8, z_front_end: float, z_rear_end: float, lever_front: float,
                 lever_rear: float, inv_m: float, inv_i: float) -> tuple[State8, int]:
    """The state after the plank's impacts (the lower end first), and how many there were.

    ``x`` is ``[z_s, z_s', theta, theta', z_uf, z_uf', z_ur, z_ur']``; ``z_*_end`` the heights
    of the plank's ends now, ``lever_*`` their positions behind the centre of gravity.
    """
    zs, vs, th, om = x[0], x[1], x[2], x[3]
    hits = 0
    first_front = z_front_end <= z_rear_end
    for i in range(2):
        is_front = first_front if i == 0 else not first_front
        lever = lever_front if is_front else lever_rear
        z_c = (zs + lever * th) - (x[0] + lever * x[2]) + (z_front_end if is_front
                                                            else z_rear_end)
        if z_c < 0.0:
            zs, vs, th, om = point_impact(zs, vs, th, om, z_c, lever, inv_m, inv_i)
            hits += 1
    return (zs, vs, th, om, x[4], x[5], x[6], x[7]), hits

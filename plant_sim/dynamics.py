"""Nonlinear quarter-car dynamics of eq. (2.1) in the state of eq. (2.4).

State ``x = [z_s - z_u, z_s' - z_u', z_u, z_u']``; input the actuator force ``u`` [N]
(positive pushes the masses apart); disturbances the airspeed ``v`` [m/s] and the road
height ``r`` under the tyre [m] (a kerb, :mod:`plant_sim.kerbs`: the tyre spring acts on
``z_u - r``; 0 on the flat track, where every result is bit-identical to the study's form).
The derivative follows the appendix's plant function, which keeps the ``+k_t/m_u (x3 - l_t)``
term that eq. (2.6) drops (errata point 1).

Integration is a fixed-step classical RK4 (:func:`rk4_step`). Two discontinuous events are
handled *between* steps, never inside the four RK4 stages, so each stage sees a smooth
right-hand side:

* the stall hysteresis flag is held constant over a step and updated from the new state by
  :func:`plant_sim.aero.update_stall_flag`;
* a perfectly elastic impact of the sprung mass with the ground (section 3.1.2): if the
  step ends with the floor below the tarmac, :func:`ground_impact` mirrors the floor height
  about zero and reverses the sprung mass's vertical velocity, leaving the unsprung mass
  untouched. Energy is conserved up to the step's position error.

Tyre lift-off (tyre force ``k_t (l_t - z_u) <= 0``) is not modelled; the tyre stays a linear
spring as in the study and :func:`tyre_force` lets the simulator detect and report it, as the
study's assertion blocks do.
"""

from __future__ import annotations

import numpy as np

from plant_sim.aero import aero_force, floor_cl_attached
from plant_sim.errors import ParameterError
from plant_sim.jit import jit
from plant_sim.params import PlantConstants, PlantParams

State4 = tuple[float, float, float, float]


@jit
def derivative(
    x1: float, x2: float, x3: float, x4: float, u: float, v: float, r: float, stalled: bool,
    c: PlantConstants,
) -> State4:
    """State derivative of the nonlinear plant (appendix 5.2, ``F_trial``).

    Parameters
    ----------
    x1, x2, x3, x4 : float
        State components [m, m/s, m, m/s].
    u : float
        Actuator force [N].
    v : float
        Airspeed [m/s].
    r : float
        Road height under the tyre [m].
    stalled : bool
        Hysteresis flag of the floor.
    c : PlantConstants
        Plant constants.

    Returns
    -------
    tuple of float
        ``(x1', x2', x3', x4')``.
    """
    z = x1 + x3 - c.h
    fz = aero_force(z, x2 + x4, stalled, v, c)
    spring = c.ks * (x1 - c.ls) + c.cs * x2
    tyre_z = x3 - r  # x3 itself on the flat track (r = 0.0): the same bits
    dx2 = c.mr * (u - spring) + c.kt * (tyre_z - c.lt) / c.mu - fz / c.ms
    dx4 = -c.g + (spring - u) / c.mu - c.kt * (tyre_z - c.lt) / c.mu
    return x2, dx2, x4, dx4


@jit
def sprung_acceleration(
    x1: float, x2: float, x3: float, x4: float, u: float, v: float, stalled: bool,
    c: PlantConstants,
) -> float:
    """Inertial vertical acceleration of the sprung mass ``z_s''`` [m/s^2]."""
    z = x1 + x3 - c.h
    fz = aero_force(z, x2 + x4, stalled, v, c)
    return (u - c.ks * (x1 - c.ls) - c.cs * x2 - fz) / c.ms - c.g


@jit
def tyre_force(x3: float, r: float, c: PlantConstants) -> float:
    """Vertical tyre force on the ground (road height ``r``) [N]; ``<= 0`` means the tyre
    has lifted off."""
    return c.kt * (c.lt - (x3 - r))


@jit
def rk4_step(
    x1: float, x2: float, x3: float, x4: float, u: float,
    v0: float, v_mid: float, v1: float, r0: float, r_mid: float, r1: float, stalled: bool,
    dt: float, c: PlantConstants,
) -> State4:
    """One classical RK4 step of length ``dt`` with the force held and the flag frozen.

    ``v0``, ``v_mid`` and ``v1`` are the airspeeds at the start, middle and end of the step,
    ``r0``, ``r_mid`` and ``r1`` the road heights there.
    """
    k1 = derivative(x1, x2, x3, x4, u, v0, r0, stalled, c)
    h2 = 0.5 * dt
    k2 = derivative(x1 + h2 * k1[0], x2 + h2 * k1[1], x3 + h2 * k1[2], x4 + h2 * k1[3], u,
                    v_mid, r_mid, stalled, c)
    k3 = derivative(x1 + h2 * k2[0], x2 + h2 * k2[1], x3 + h2 * k2[2], x4 + h2 * k2[3], u,
                    v_mid, r_mid, stalled, c)
    k4 = derivative(x1 + dt * k3[0], x2 + dt * k3[1], x3 + dt * k3[2], x4 + dt * k3[3], u,
                    v1, r1, stalled, c)
    s = dt / 6.0
    return (
        x1 + s * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
        x2 + s * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
        x3 + s * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]),
        x4 + s * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3]),
    )


@jit
def ground_impact(x1: float, x2: float, x3: float, x4: float, c: PlantConstants) -> tuple[
    float, float, float, float, bool
]:
    """Perfectly elastic impact of the floor with the ground, applied between steps.

    Returns
    -------
    tuple
        The state after the impact and whether an impact happened.
    """
    z = x1 + x3 - c.h
    if z >= 0.0:
        return x1, x2, x3, x4, False
    zs = c.h - z  # mirror the floor height about the tarmac
    vs = -(x2 + x4)
    if vs < 0.0:  # already moving up after a previous impact: keep it moving up
        vs = -vs
    return zs - x3, vs - x4, x3, x4, True


def open_loop_equilibrium(v_mps: float, params: PlantParams) -> np.ndarray:
    """Attached-flow equilibrium state at constant speed with no actuator force.

    Solves the static force balance of eq. (2.1) with ``u = 0``. Of the attached-branch
    solutions above ``z_stall`` the highest floor height is returned: the one a car reaches
    coming up from low speed.

    Parameters
    ----------
    v_mps : float
        Airspeed [m/s], ``>= 0``.
    params : PlantParams
        Plant parameters.

    Returns
    -------
    numpy.ndarray
        The state ``[x1, 0, x3, 0]``.

    Raises
    ------
    ParameterError
        If the speed is negative or no attached equilibrium exists (the floor would stall).
    """
    if not v_mps >= 0.0:
        raise ParameterError(f"speed must be >= 0 m/s, got {v_mps!r}")
    c = params.constants()
    q = 0.5 * c.rho * v_mps**2

    def force(zs: np.ndarray | float) -> np.ndarray | float:
        z = zs - c.h
        fz = q * (c.sw_clw + c.area * z * c.cl_max / c.z_max * np.exp((c.z_max - z) / c.z_max))
        zu = c.lt - (c.mu * c.g + c.ms * c.g + fz) / c.kt
        return -c.ms * c.g - c.ks * (zs - zu - c.ls) - fz

    zs_grid = c.h + np.linspace(c.z_stall, 0.5, 4001)
    values = np.asarray(force(zs_grid))
    roots = np.nonzero(np.sign(values[:-1]) != np.sign(values[1:]))[0]
    if roots.size == 0:
        raise ParameterError(
            f"no attached-flow equilibrium at {v_mps * 3.6:.1f} km/h: the floor would sit "
            f"at or below z_stall = {c.z_stall} m"
        )
    i = int(roots[-1])
    from scipy.optimize import brentq  # here: 15 s to import in the VM, and a plant given its
    # prepared inputs (``porpoise plant --plant-inputs``, hil/config/plant_inputs.py) never
    # solves an equilibrium
    zs = brentq(force, zs_grid[i], zs_grid[i + 1], xtol=1e-14)
    fz = q * (c.sw_clw + c.area * floor_cl_attached(zs - c.h, c))
    zu = c.lt - (c.ms * c.g + c.mu * c.g + fz) / c.kt
    return np.array([zs - zu, 0.0, zu, 0.0])


def starting_equilibrium(v_mps: float, params: PlantParams) -> tuple[np.ndarray, float]:
    """Open-loop equilibrium to start a run from, and the speed it belongs to.

    Above the porpoising onset no attached equilibrium exists; the run then starts from the
    equilibrium at the highest speed that still has one (found by bisection to 0.01 km/h),
    which the caller should report.

    Returns
    -------
    tuple
        ``(state, speed_mps)``.
    """
    try:
        return open_loop_equilibrium(v_mps, params), v_mps
    except ParameterError:
        if not v_mps > 0:
            raise
    lo, hi = 0.0, v_mps
    while hi - lo > 0.01 / 3.6:
        mid = 0.5 * (lo + hi)
        try:
            open_loop_equilibrium(mid, params)
            lo = mid
        except ParameterError:
            hi = mid
    return open_loop_equilibrium(lo, params), lo

"""The half-car's compiled open-loop run: one RK4 step per sample, logged.

:func:`run_open_loop` integrates a whole run in one compiled loop, as the quarter car's
co-simulation kernel does (:mod:`hil.loop.cosim_kernel`): at each sample ``t_k`` it logs the
state, then steps to ``t_{k+1}`` with the airspeed and road heights of the step's start,
middle and end (arrays at every half step, ``2 n + 1`` long), applies the plank's impacts
and updates the stall flag (set at ``h_eff <= z_stall``, cleared at ``h_eff >= z_recovery``:
:func:`plant_sim.aero.update_stall_flag` on the effective height).
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np

from plant_sim.aero import update_stall_flag
from plant_sim.half_aero import AeroLoads, aero_heave_pitch
from plant_sim.half_dynamics import (
    accelerations_with,
    floor_height,
    loads_at,
    plank_heights,
    ride_heights,
    rk4_step,
)
from plant_sim.half_params import HalfConstants
from plant_sim.half_suspension import tyre_force
from plant_sim.jit import jit
from plant_sim.plank import State8, plank_impact


class Log(IntEnum):
    """Columns of a half-car log row."""

    HEAVE = 0  # z_s [m]
    PITCH = 1  # theta [rad], nose-down positive
    FRONT_RIDE = 2  # floor at the front axle [m]
    REAR_RIDE = 3  # floor at the rear axle [m]
    FLOOR_HEIGHT = 4  # effective height h_eff [m]
    HEAVE_ACCEL = 5  # z_s'' [m/s^2] (inertial)
    PITCH_ACCEL = 6  # theta'' [rad/s^2]
    FLOOR_CL = 7
    STALLED = 8  # hysteresis flag, 0 or 1
    AIRSPEED = 9  # [m/s]
    FRONT_TYRE = 10  # [N]
    REAR_TYRE = 11  # [N]
    DOWNFORCE = 12  # [N]
    PLANK_MIN = 13  # lower of the plank's ends [m]


N_LOG = len(Log)


@jit
def log_row(x: State8, stalled: bool, v: float, r_f: float, r_r: float, u_f: float,
            u_r: float, c: HalfConstants, log: np.ndarray, k: int) -> None:
    """Row ``k`` of ``log`` (:class:`Log`) at state ``x``, the actuators' forces acting."""
    log_row_with(x, loads_at(x, v, stalled, c), stalled, v, r_f, r_r, u_f, u_r, c, log, k)


@jit
def log_row_with(x: State8, loads: AeroLoads, stalled: bool, v: float, r_f: float,
                 r_r: float, u_f: float, u_r: float, c: HalfConstants, log: np.ndarray,
                 k: int) -> None:
    """:func:`log_row` with the aero loads already known (one evaluation per sample)."""
    z_f, z_r, _, _ = ride_heights(x, c)
    fz, _ = aero_heave_pitch(loads, c.a, c.aero)
    heave, pitch, _, _ = accelerations_with(x, u_f, u_r, loads, c)
    p_f, p_r = plank_heights(x, c)
    log[k, 0] = x[0]
    log[k, 1] = x[2]
    log[k, 2] = z_f
    log[k, 3] = z_r
    log[k, 4] = floor_height(x, c)
    log[k, 5] = heave
    log[k, 6] = pitch
    log[k, 7] = loads.floor_cl
    log[k, 8] = 1.0 if stalled else 0.0
    log[k, 9] = v
    log[k, 10] = tyre_force(x[4], r_f, c.front)
    log[k, 11] = tyre_force(x[6], r_r, c.rear)
    log[k, 12] = fz
    log[k, 13] = min(p_f, p_r)


@jit
def run_open_loop(x0: np.ndarray, v_half: np.ndarray, rf_half: np.ndarray,
                  rr_half: np.ndarray, dt: float, c: HalfConstants, log: np.ndarray) -> int:
    """Integrate ``log.shape[0]`` samples from ``x0`` with the actuators passive.

    Parameters
    ----------
    x0 : numpy.ndarray
        ``(8,)`` initial state.
    v_half, rf_half, rr_half : numpy.ndarray
        Airspeed [m/s] and front and rear road heights [m] at every half step.
    dt : float
        Step [s].
    c : HalfConstants
        The car.
    log : numpy.ndarray
        ``(n, N_LOG)``, filled row by row (:class:`Log`).

    Returns
    -------
    int
        The plank's ground impacts.
    """
    x = (x0[0], x0[1], x0[2], x0[3], x0[4], x0[5], x0[6], x0[7])
    stalled = False
    impacts = 0
    for k in range(log.shape[0]):
        j = 2 * k
        log_row(x, stalled, v_half[j], rf_half[j], rr_half[j], 0.0, 0.0, c, log, k)
        x, stalled, hits = step_sample(x, 0.0, 0.0, v_half, rf_half, rr_half, j, stalled, dt, c)
        impacts += hits
    return impacts


@jit
def step_sample(x: State8, u_f: float, u_r: float, v_half: np.ndarray, rf_half: np.ndarray,
                rr_half: np.ndarray, j: int, stalled: bool, dt: float,
                c: HalfConstants) -> tuple[State8, bool, int]:
    """One sample from half step ``j`` (``2 k``): RK4 with the forces held and the flag
    frozen, the plank's impacts, the stall flag updated; (the state, the flag, impacts)."""
    x = rk4_step(x, u_f, u_r, v_half[j], v_half[j + 1], v_half[j + 2], rf_half[j],
                 rf_half[j + 1], rf_half[j + 2], rr_half[j], rr_half[j + 1], rr_half[j + 2],
                 stalled, dt, c)
    p_f, p_r = plank_heights(x, c)
    x, hits = plank_impact(x, p_f, p_r, c.plank_front, c.plank_rear, c.inv_ms, c.inv_iyy)
    return x, update_stall_flag(floor_height(x, c), stalled, c.floor), hits

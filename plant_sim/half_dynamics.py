"""The half-car's equations of motion and their fixed-step RK4, as the quarter car's.

State ``x = [z_s, z_s', theta, theta', z_uf, z_uf', z_ur, z_ur']``: the body's centre of
gravity height and its pitch (nose-down positive, small angles: a point ``s`` metres behind
the centre of gravity stands at ``z_s + s theta``), and the front and rear wheels' heights.
Inputs: the actuator forces ``u_f``, ``u_r`` (0 open loop), the airspeed ``v`` and the road
heights under the front and rear tyres ``r_f``, ``r_r``::

    m_s z_s''     = F_sf + F_sr - m_s g - F_aero
    I_yy theta''  = -a F_sf + b F_sr + M_aero          (M_aero: nose-down, half_aero)
    m_uf z_uf''   = F_tf - F_sf - m_uf g,   and the same at the rear

with ``F_s*`` the suspensions' forces on the body (:func:`plant_sim.half_suspension.
suspension_force`, at the body-to-wheel length ``z_s -+ a|b theta - z_u*``) and ``F_t*`` the
tyres'. The floor's ride heights at the axles are the body's heights there less ``h``.

As in :mod:`plant_sim.dynamics`, the stall flag is held over a step and updated from the
new state, and the plank's impacts (:mod:`plant_sim.plank`) are applied between steps.
"""

from __future__ import annotations

from plant_sim.half_aero import AeroLoads, aero_heave_pitch, aero_loads, effective_height
from plant_sim.half_params import HalfConstants
from plant_sim.half_suspension import suspension_force
from plant_sim.jit import jit
from plant_sim.plank import State8


@jit
def ride_heights(x: State8, c: HalfConstants) -> tuple[float, float, float, float]:
    """The floor's heights at the front and rear axles [m] and their rates [m/s]."""
    z_f = x[0] - c.a * x[2] - c.h
    z_r = x[0] + c.b * x[2] - c.h
    return z_f, z_r, x[1] - c.a * x[3], x[1] + c.b * x[3]


@jit
def loads_at(x: State8, v: float, stalled: bool, c: HalfConstants) -> AeroLoads:
    """The aero loads at state ``x`` (they do not depend on the actuators' forces)."""
    z_f, z_r, zd_f, zd_r = ride_heights(x, c)
    return aero_loads(z_f, z_r, zd_f, zd_r, stalled, v, c.aero, c.floor)


@jit
def accelerations(x: State8, u_f: float, u_r: float, v: float, stalled: bool,
                  c: HalfConstants) -> tuple[float, float, float, float]:
    """``(z_s'', theta'', F_sf, F_sr)``: the body's accelerations (inertial; gravity
    included) and the suspensions' forces on it."""
    return accelerations_with(x, u_f, u_r, loads_at(x, v, stalled, c), c)


@jit
def accelerations_with(x: State8, u_f: float, u_r: float, loads: AeroLoads,
                       c: HalfConstants) -> tuple[float, float, float, float]:
    """:func:`accelerations` with the aero loads already known (:func:`loads_at`)."""
    z_f, z_r, zd_f, zd_r = ride_heights(x, c)
    fz, moment = aero_heave_pitch(loads, c.a, c.aero)
    f_sf = suspension_force(z_f + c.h - x[4], zd_f - x[5], u_f, c.front)
    f_sr = suspension_force(z_r + c.h - x[6], zd_r - x[7], u_r, c.rear)
    heave = (f_sf + f_sr - fz) * c.inv_ms - c.g
    pitch = (-c.a * f_sf + c.b * f_sr + moment) * c.inv_iyy
    return heave, pitch, f_sf, f_sr


@jit
def derivative(x: State8, u_f: float, u_r: float, v: float, r_f: float, r_r: float,
               stalled: bool, c: HalfConstants) -> State8:
    """The state's derivative (see the module docstring)."""
    heave, pitch, f_sf, f_sr = accelerations(x, u_f, u_r, v, stalled, c)
    t_f = c.front.kt * (c.front.lt - (x[4] - r_f))
    t_r = c.rear.kt * (c.rear.lt - (x[6] - r_r))
    return (x[1], heave, x[3], pitch,
            x[5], (t_f - f_sf) / c.front.mu - c.g,
            x[7], (t_r - f_sr) / c.rear.mu - c.g)


@jit
def _axpy(x: State8, h: float, k: State8) -> State8:
    return (x[0] + h * k[0], x[1] + h * k[1], x[2] + h * k[2], x[3] + h * k[3],
            x[4] + h * k[4], x[5] + h * k[5], x[6] + h * k[6], x[7] + h * k[7])


@jit
def suspension_lengths(x: State8, c: HalfConstants) -> tuple[float, float]:
    """The body-to-wheel lengths at the front and rear axles [m] (the suspensions' own)."""
    z_f, z_r, _, _ = ride_heights(x, c)
    return z_f + c.h - x[4], z_r + c.h - x[6]


@jit
def axle_readings(x: State8, u_f: float, u_r: float, loads: AeroLoads,
                  c: HalfConstants) -> tuple[float, float, float, float]:
    """What an accelerometer and a potentiometer at each axle measure, gravity left out:
    the body's vertical acceleration over the front and the rear axle [m/s^2] and the two
    suspensions' lengths [m]."""
    heave, pitch, _, _ = accelerations_with(x, u_f, u_r, loads, c)
    l_f, l_r = suspension_lengths(x, c)
    return heave - c.a * pitch, heave + c.b * pitch, l_f, l_r


@jit
def rk4_step(x: State8, u_f: float, u_r: float, v0: float, v_mid: float, v1: float,
             rf0: float, rf_mid: float, rf1: float, rr0: float, rr_mid: float, rr1: float,
             stalled: bool, dt: float, c: HalfConstants) -> State8:
    """One classical RK4 step of ``dt``, forces held and the flag frozen; airspeeds and road
    heights at the step's start, middle and end."""
    k1 = derivative(x, u_f, u_r, v0, rf0, rr0, stalled, c)
    h2 = 0.5 * dt
    k2 = derivative(_axpy(x, h2, k1), u_f, u_r, v_mid, rf_mid, rr_mid, stalled, c)
    k3 = derivative(_axpy(x, h2, k2), u_f, u_r, v_mid, rf_mid, rr_mid, stalled, c)
    k4 = derivative(_axpy(x, dt, k3), u_f, u_r, v1, rf1, rr1, stalled, c)
    s = dt / 6.0
    return (
        x[0] + s * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
        x[1] + s * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
        x[2] + s * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]),
        x[3] + s * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3]),
        x[4] + s * (k1[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4]),
        x[5] + s * (k1[5] + 2.0 * k2[5] + 2.0 * k3[5] + k4[5]),
        x[6] + s * (k1[6] + 2.0 * k2[6] + 2.0 * k3[6] + k4[6]),
        x[7] + s * (k1[7] + 2.0 * k2[7] + 2.0 * k3[7] + k4[7]),
    )


@jit
def floor_height(x: State8, c: HalfConstants) -> float:
    """The floor's effective height ``h_eff`` [m] (the stall's and hysteresis's height)."""
    z_f, z_r, _, _ = ride_heights(x, c)
    return effective_height(z_f, z_r, c.aero)


@jit
def plank_heights(x: State8, c: HalfConstants) -> tuple[float, float]:
    """Heights of the plank's front and rear ends above the tarmac [m]."""
    z_floor_cg = x[0] - c.h
    return z_floor_cg + c.plank_front * x[2], z_floor_cg + c.plank_rear * x[2]

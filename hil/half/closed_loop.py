"""The half-car in closed loop with its MIMO design in floats (issue 26, before the firmware).

The compiled open-loop run (:func:`plant_sim.half_run.run_open_loop`) with the discrete
controller of :func:`firmware_model.half_loop.half_realise` in the loop, at the ECU's
sample time, as the quarter car's float reference runs its realisation: at sample ``k`` the
accelerometers over the axles read the state with the force of the step just ended (their
feed-through, :mod:`firmware_model.half_loop`'s convention) and the potentiometers the
suspensions' lengths; the observer and the integrators update; the command computed at
``k`` acts from ``k + 1`` (one sample's actuation delay, the quarter car's default),
saturated at :data:`AXLE_FORCE_LIMIT_N` per axle with the integrators frozen while it
saturates. No quantisation yet: this is the design's check on the nonlinear car (stall
hysteresis, bump stops, the plank), before its fixed-point firmware. Its measurements are
exact, or (``sensors``) read as the quarter car reads its own, one accelerometer and one
potentiometer per axle (:mod:`plant_sim.sensors`: the accelerometer's filter, noise and
counts, the potentiometer's mounting offset, noise and counts; unit normals drawn from a
seed, ``(n, 4)``), and converted back to metres and m/s^2 as the quarter car's firmware does
(its 1 g is the standard gravity, the car's is 9.81: the same 0.34 mg bias as the quarter
car's). With the lasers (:mod:`hil.half.lasers`), a laser at each axle reads the floor's
ride height there and its float path (:mod:`firmware_model.half_laser_float`) corrects the
estimate and drives each axle's integrator with its laser's readings.

A run starts where the loop would hold the car at its starting airspeed (the set points'
balance there, :func:`~firmware_model.half_reference.reference_balance`; with the lasers,
the set points raised by their ``ref_raise_m``), bumpless: the
estimate is that state's deviation from the design point and the integrators give that
balance's forces (:func:`bumpless_start`). It logs the open loop's columns
(:class:`plant_sim.half_run.Log`, the accelerations with the actuators' forces) and the
loop's own (:class:`CtlLog`).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from firmware_model.half_counts import AXLE_ACTUATOR
from firmware_model.half_design import HalfControllerDesign
from firmware_model.half_laser_float import half_laser_sample, remember
from firmware_model.half_loop import HalfRealisation
from firmware_model.half_reference import balance, reference_balance
from hil.half.lasers import (
    HalfLasers,
    LaserSetup,
    half_lasers,
    no_half_lasers,
    pre_measure,
    sense_axles,
)
from plant_sim.half_dynamics import axle_readings, loads_at, ride_heights
from plant_sim.half_params import HalfCarParams, HalfConstants
from plant_sim.half_run import N_LOG, Log, log_row_with, step_sample
from plant_sim.jit import jit
from plant_sim.sensors import (
    SensorConstants,
    SensorSuite,
    accelerometer_counts,
    accelerometer_filter,
    potentiometer_counts,
)

AXLE_FORCE_LIMIT_N = AXLE_ACTUATOR.force_limit_n
"""An axle's two corners' actuators: twice the quarter car's limit
(:data:`firmware_model.half_counts.AXLE_ACTUATOR`)."""


class CtlLog(IntEnum):
    """Columns of the loop's own log."""

    FORCE_FRONT = 0  # the forces acting [N]
    FORCE_REAR = 1
    SATURATED = 2  # 1: the command computed at this sample was saturated
    SPRING_FRONT = 3  # the suspensions' lengths [m]
    SPRING_REAR = 4
    TRUSTED_FRONT = 5  # 1: the axle's laser is trusted at this sample (0 without lasers)
    TRUSTED_REAR = 6


N_CTL_LOG = len(CtlLog)


@dataclass(frozen=True)
class BumplessStart:
    """The plant's starting state, the estimate, the integrators and the forces acting."""

    x0: np.ndarray  # (8,)
    xh0: np.ndarray  # (8,)
    eta0: np.ndarray  # (2,)
    u0: np.ndarray  # (2,)


@dataclass(frozen=True)
class HalfClosedRun:
    """A closed-loop run's logs (:class:`~plant_sim.half_run.Log`, :class:`CtlLog`), the
    plank's impacts and, with the lasers, what they delivered (``(n, 4)``: front count and
    status, rear count and status, :data:`~hil.loop.laser_loop.NOT_DELIVERED` between
    readings; ``None`` without)."""

    log: np.ndarray
    ctl: np.ndarray
    plank_impacts: int
    lasers: np.ndarray | None = None

    @property
    def front_ride_m(self) -> np.ndarray:
        return self.log[:, Log.FRONT_RIDE]

    @property
    def rear_ride_m(self) -> np.ndarray:
        return self.log[:, Log.REAR_RIDE]

    @property
    def floor_height_m(self) -> np.ndarray:
        return self.log[:, Log.FLOOR_HEIGHT]

    @property
    def stalled(self) -> np.ndarray:
        return self.log[:, Log.STALLED] > 0.5

    @property
    def force_n(self) -> np.ndarray:
        """``(n, 2)``: the forces acting, front and rear [N]."""
        return self.ctl[:, CtlLog.FORCE_FRONT:CtlLog.FORCE_REAR + 1]

    @property
    def saturated(self) -> np.ndarray:
        """Samples whose command was saturated."""
        return self.ctl[:, CtlLog.SATURATED] > 0.5

    @property
    def trusted(self) -> np.ndarray:
        """``(n, 2)`` bool: each axle's laser trusted, front and rear."""
        return self.ctl[:, CtlLog.TRUSTED_FRONT:CtlLog.TRUSTED_REAR + 1] > 0.5

    @property
    def springs_m(self) -> np.ndarray:
        """``(n, 2)``: the suspensions' lengths, front and rear [m]."""
        return self.ctl[:, CtlLog.SPRING_FRONT:CtlLog.SPRING_REAR + 1]


@jit
def _mv(m: np.ndarray, v: np.ndarray, out: np.ndarray) -> None:
    """``out += m @ v`` (no BLAS in compiled code)."""
    for i in range(m.shape[0]):
        s = 0.0
        for j in range(m.shape[1]):
            s += m[i, j] * v[j]
        out[i] += s


@jit
def _measure(readings: tuple[float, float, float, float], c: HalfConstants,
             y_star: np.ndarray, sensed: bool, s: SensorConstants, noise: np.ndarray,
             acc_filter: np.ndarray, y: np.ndarray) -> None:
    """The four measurements' deviations from the design point's into ``y``, from the
    axles' ``readings`` (:func:`~plant_sim.half_dynamics.axle_readings`): exact, or
    (``sensed``) read as the quarter car's sensors read them, one of each per axle (module
    docstring), and converted back as its firmware does."""
    ls = (c.front.ls, c.rear.ls)
    for i in range(2):
        acc, length = readings[i], readings[2 + i]
        if sensed:
            specific = acc + c.g
            if s.acc_alpha > 0.0:
                acc_filter[i] = accelerometer_filter(acc_filter[i], specific, s)
                specific = acc_filter[i]
            a_cnt = accelerometer_counts(specific, noise[i], s)
            p_cnt = potentiometer_counts(length - ls[i], noise[2 + i], s)
            y[i] = a_cnt * s.acc_lsb - s.g - y_star[i]  # the firmware's 1 g: G_STANDARD
            y[2 + i] = p_cnt * s.pot_lsb - s.pot_offset + ls[i] - y_star[2 + i]
        else:
            y[i] = acc - y_star[i]
            y[2 + i] = length - y_star[2 + i]


@jit
def closed_loop_cycles(x0: np.ndarray, xh0: np.ndarray, eta0: np.ndarray, u0: np.ndarray,
                       v_half: np.ndarray, rf_half: np.ndarray, rr_half: np.ndarray,
                       dt: float, c: HalfConstants, obs: np.ndarray, gains: np.ndarray,
                       ts_ce: np.ndarray, u_star: np.ndarray, y_star: np.ndarray,
                       limit: float, ref: np.ndarray, sensed: bool, s: SensorConstants,
                       noise: np.ndarray, lz: HalfLasers, log: np.ndarray, ctl: np.ndarray
                       ) -> int:
    """Integrate ``log.shape[0]`` samples from ``x0`` (the estimate ``xh0``, integrators
    ``eta0``, forces ``u0`` acting) in closed loop (module docstring), the measurements
    exact or ``sensed`` (``noise``: unit normals, ``(n, 4)``), with the lasers ``lz`` when
    they are on; ``obs`` is the observer's ``[phi g_act g_meas g_y]`` (8 x 16) on ``[x^,
    u_act - u*, u_meas - u*, y~]``, ``gains`` ``[K_S K_I]`` (2 x 10) on ``[x^, eta]``;
    returns the plank's impacts."""
    x = (x0[0], x0[1], x0[2], x0[3], x0[4], x0[5], x0[6], x0[7])
    z = np.zeros(16)  # the observer's inputs: x^ (0-7), u_act~, u_meas~, y~ (8-15)
    w = np.zeros(10)  # the gains' inputs: x^ (0-7), eta (8-9)
    z[:8], w[:8], w[8:] = xh0, xh0, eta0
    u_act, u_meas = u0.copy(), u0.copy()  # acting now; acting when last read
    y, nxt, cmd = np.zeros(4), np.zeros(8), np.zeros(2)
    stalled, impacts = False, 0
    first = axle_readings(x, u0[0], u0[1], loads_at(x, v_half[0], False, c), c)
    acc_filter = np.array([first[0] + c.g, first[1] + c.g])
    set_point, eta_step, trusted = np.zeros(2), np.zeros(2), np.zeros(2)
    if lz.on:
        z_f0, z_r0, _, _ = ride_heights(x, c)
        pre_measure(lz, z_f0, z_r0)
    for k in range(log.shape[0]):
        j = 2 * k
        loads = loads_at(x, v_half[j], stalled, c)  # one evaluation for the sensors and log
        readings = axle_readings(x, u_meas[0], u_meas[1], loads, c)
        _measure(readings, c, y_star, sensed, s, noise[k], acc_filter, y)
        cmd[0], cmd[1] = u_star[0], u_star[1]
        _mv(gains, w, cmd)
        saturated = False
        for i in range(2):
            if abs(cmd[i]) > limit:
                cmd[i] = limit if cmd[i] > 0 else -limit
                saturated = True
        log_row_with(x, loads, stalled, v_half[j], rf_half[j], rr_half[j], u_act[0], u_act[1],
                     c, log, k)
        ctl[k, 0], ctl[k, 1] = u_act[0], u_act[1]
        ctl[k, 2] = 1.0 if saturated else 0.0
        ctl[k, 3], ctl[k, 4] = readings[2], readings[3]
        if lz.on:
            remember(lz.front_state, 0, k, z, lz.ctrl)
            remember(lz.rear_state, 1, k, z, lz.ctrl)
        for i in range(2):  # no temporaries in the loop
            z[8 + i] = u_act[i] - u_star[i]
            z[10 + i] = u_meas[i] - u_star[i]
        for i in range(4):
            z[12 + i] = y[i]
        nxt[:] = 0.0
        _mv(obs, z, nxt)
        if lz.on:
            z_f, z_r, _, _ = ride_heights(x, c)
            at_f, at_r = sense_axles(lz, z_f, z_r, k)
            set_point[0], set_point[1] = ref[k, 0], ref[k, 1]
            half_laser_sample(lz.front_state, lz.rear_state, at_f, at_r, k, z, nxt, set_point,
                              eta_step, trusted, lz.ctrl)
            ctl[k, 5], ctl[k, 6] = trusted[0], trusted[1]
        else:  # eta' = Ce x^ - r~, r~ the set points' deviation from the design's
            for i in range(2):
                acc = -dt * ref[k, i]
                for m in range(8):
                    acc += ts_ce[i, m] * z[m]
                eta_step[i] = acc
        if not saturated:
            w[8], w[9] = w[8] + eta_step[0], w[9] + eta_step[1]
        for m in range(8):
            z[m] = nxt[m]
            w[m] = nxt[m]
        x, stalled, hits = step_sample(x, u_act[0], u_act[1], v_half, rf_half, rr_half, j,
                                       stalled, dt, c)
        impacts += hits
        u_meas[0], u_meas[1] = u_act[0], u_act[1]
        u_act[0], u_act[1] = cmd[0], cmd[1]  # the command computed at k acts from k + 1
    return impacts


def bumpless_start(design: HalfControllerDesign, v0_mps: float, *,
                   raise_m: float = 0.0) -> BumplessStart:
    """Where the loop would hold the nominal car at ``v0_mps`` (module docstring), its set
    points raised by ``raise_m`` (the lasers' :attr:`~firmware_model.tuning.LaserTuning.
    ref_raise_m`; then at the table's set points, as the loop interpolates them)."""
    params = design.inputs.params
    if raise_m:
        rides = design.set_points_at(v0_mps) + raise_m
        b = balance(params, v0_mps, rides_m=rides, springs_m=np.zeros(2))
    else:
        b = reference_balance(params, v0_mps)
    op = design.op
    xh0 = b.x - op.x_star
    eta0 = np.linalg.solve(design.K_I, b.u_n - op.u_star_n - design.K_S @ xh0)
    return BumplessStart(x0=b.x, xh0=xh0, eta0=eta0, u0=b.u_n)


def run_half_closed_loop(design: HalfControllerDesign, r: HalfRealisation, *,
                         airspeed_half: np.ndarray, road_front_half: np.ndarray,
                         road_rear_half: np.ndarray, car: HalfCarParams | None = None,
                         start: BumplessStart | None = None,
                         sensors: SensorSuite | None = None, seed: int = 0,
                         lasers: LaserSetup | None = None) -> HalfClosedRun:
    """``(len(airspeed_half) - 1) / 2`` samples in closed loop (the airspeed and road
    heights at every half step, as :func:`~plant_sim.half_run.run_open_loop` takes them),
    the design's set points (its :func:`~firmware_model.half_reference.reference_table`)
    at each sample's airspeed; on ``car`` (default: the design's own), from ``start`` (default:
    :func:`bumpless_start` at the first airspeed); the measurements exact, or read by
    ``sensors`` with noise drawn from ``seed``; with the ``lasers`` (a laser at each axle,
    :mod:`hil.half.lasers`) when given, their noise drawn from ``seed`` too."""
    n = (airspeed_half.size - 1) // 2
    log, ctl = np.zeros((n, N_LOG)), np.zeros((n, N_CTL_LOG))
    params = design.inputs.params
    c = (car or params).constants()
    op = design.op
    raise_m = 0.0 if lasers is None else lasers.tuning.ref_raise_m
    s = start or bumpless_start(design, float(airspeed_half[0]), raise_m=raise_m)
    ref = design.set_points_at(airspeed_half[0:2 * n:2]) - op.ride_star_m
    lz = no_half_lasers() if lasers is None else half_lasers(
        design, lasers, phi=r.phi, ts=r.ts, n_samples=n, seed=seed,
        road_front_m=road_front_half[0:2 * n:2], road_rear_m=road_rear_half[0:2 * n:2],
        xh0=s.xh0)
    obs = np.ascontiguousarray(np.hstack([r.phi, r.g_act, r.g_meas, r.g_y]))
    gains = np.ascontiguousarray(np.hstack([r.k_s, r.k_i]))
    impacts = closed_loop_cycles(s.x0, s.xh0, s.eta0, s.u0, airspeed_half, road_front_half,
                                 road_rear_half, r.ts, c, obs, gains,
                                 np.ascontiguousarray(r.ts_ce), op.u_star_n, op.y_star,
                                 AXLE_FORCE_LIMIT_N, ref, sensors is not None,
                                 (sensors or SensorSuite()).constants(dt_s=r.ts),
                                 np.random.default_rng(seed).standard_normal((n, 4)), lz,
                                 log, ctl)
    return HalfClosedRun(log=log, ctl=ctl, plank_impacts=int(impacts),
                         lasers=lz.delivered() if lz.on else None)

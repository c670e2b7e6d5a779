"""Discretisation of the observer + LQI at the ECU's sample time, as a counts-in realisation.

The continuous observer ``x^' = A x^ + B_1 u~ + K_O (y~ - C x^ - D_1 u~)`` is discretised
with :func:`scipy.signal.cont2discrete` (ZOH by default, Tustin selectable) and rewritten
so that it takes the ECU's raw integers directly; every offset (the accelerometer's +1 g,
the potentiometer's mounting offset and the equilibrium output, the equilibrium force
``u*``) is folded into one constant bias vector::

    x^[k+1] = Phi x^[k] + g_act u_act + g_meas u_meas + g_acc acc + g_pot pot + bias
    u[k]    = u* + K_S x^[k] + K_I eta[k]            (saturated at the actuator limit)
    eta[k+1] = eta[k] + T_s (C_e x^[k] - r~)          (frozen while u saturates)

``u_act`` is the force [N] that acts from sample ``k`` to ``k+1`` and ``u_meas`` the one that
acted when the accelerometer was read (they differ by the actuation delay). The float
reference (:mod:`firmware_model.float_controller`) runs this realisation in floats, the
firmware (:mod:`firmware_model.controller`) runs its quantised copy in integers.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from typing import NamedTuple

import numpy as np

from firmware_model.design import ControllerDesign
from firmware_model.errors import DesignError
from plant_sim.sensors import SensorSuite

SAMPLE_TIME_S = 1e-4
"""The ECU's 10 kHz sample time."""

WARMUP_S = 1.0
"""Observer warm-up after reset: the actuator stays passive while the estimate converges."""


class Discretisation(StrEnum):
    """Discretisation method of the observer."""

    ZOH = "zoh"
    TUSTIN = "bilinear"


@dataclass(frozen=True)
class ActuatorSpec:
    """Hydraulic actuator (not given by the study; its limit never binds in its runs).

    Parameters
    ----------
    force_limit_n : float
        Symmetric saturation of the force command [N].
    lsb_n : float
        Force command resolution [N per count] (the CAN actuator signal's factor).
    """

    force_limit_n: float = 20_000.0
    lsb_n: float = 1.0

    def __post_init__(self) -> None:
        if not (self.force_limit_n > 0 and self.lsb_n > 0):
            raise DesignError(f"invalid actuator spec {self!r}")

    @property
    def limit_counts(self) -> int:
        """Force limit in command counts."""
        return round(self.force_limit_n / self.lsb_n)


class DiscreteController(NamedTuple):
    """The float realisation of the controller (see the module docstring)."""

    phi: np.ndarray  # (4, 4)
    g_in: np.ndarray  # (4, 4): columns u_act [N], u_meas [N], acc [counts], pot [counts]
    bias: np.ndarray  # (4,)
    k_s: np.ndarray  # (4,)
    k_i: float
    u_star: float
    ts_ce: np.ndarray  # (4,): T_s C_e
    eta_bias: float  # -T_s r~
    force_limit: float  # N
    acc_max: float  # counts: inputs are clamped to [-acc_max, acc_max]
    pot_max: float  # counts: inputs are clamped to [0, pot_max]
    warmup: int  # samples of passive actuator after reset
    delay: int  # actuation delay [samples], 0 or 1
    ts: float  # sample time [s]
    bumpless: bool  # preset the integrator so that the first command after warm-up is 0 N


def idle_controller() -> DiscreteController:
    """All-zero tables for a loop in which the float controller does not run (the firmware
    does): the compiled loop takes both sets of tables, of the same types as
    :func:`realise`'s."""
    return DiscreteController(
        phi=np.zeros((4, 4)), g_in=np.zeros((4, 4)), bias=np.zeros(4), k_s=np.zeros(4),
        k_i=0.0, u_star=0.0, ts_ce=np.zeros(4), eta_bias=0.0, force_limit=0.0, acc_max=0.0,
        pot_max=0.0, warmup=0, delay=1, ts=SAMPLE_TIME_S, bumpless=False,
    )


def observer_matrices(design: ControllerDesign, *, ts: float, method: Discretisation) -> tuple[
    np.ndarray, np.ndarray
]:
    """Discrete ``Phi`` and ``Gamma = [Gamma_u, Gamma_y]`` (4x3) of the observer."""
    import scipy.signal  # imported here: 30 s under emulation, and the ECU never needs it

    if not ts > 0:
        raise DesignError(f"sample time must be > 0 s, got {ts!r}")
    B = np.hstack([design.model.B1, design.K_O])
    phi, gam, *_ = scipy.signal.cont2discrete(
        (design.A_O, B, np.eye(4), np.zeros((4, 3))), ts, method=method.value
    )
    return np.asarray(phi), np.asarray(gam)


def realise(
    design: ControllerDesign, *, sensors: SensorSuite, actuator: ActuatorSpec,
    ts: float = SAMPLE_TIME_S, method: Discretisation = Discretisation.ZOH,
    ref_raise_m: float = 0.0, delay: int = 1, warmup_s: float = WARMUP_S,
    bumpless: bool = True,
) -> DiscreteController:
    """Discretise the design and fold the sensor offsets into a counts-in realisation."""
    if delay not in (0, 1):
        raise DesignError(f"actuation delay must be 0 or 1 samples, got {delay!r}")
    if not warmup_s >= 0:
        raise DesignError(f"warm-up must be >= 0 s, got {warmup_s!r}")
    phi, gam = observer_matrices(design, ts=ts, method=method)
    g_u, g_y1, g_y2 = gam[:, 0], gam[:, 1], gam[:, 2]
    acc, pot = sensors.accelerometer, sensors.potentiometer
    g = design.params.car.g
    acc_lsb, d1 = acc.lsb_g * g, float(design.model.D1[0, 0])
    pot0 = (pot.mount_offset_m + float(design.op.y_star[1])) / pot.lsb_m  # counts at y~2 = 0
    u_star = design.op.u_star_n
    g_in = np.column_stack([g_u, -d1 * g_y1, acc_lsb * g_y1, pot.lsb_m * g_y2])
    bias = -g_u * u_star + d1 * u_star * g_y1 - acc.one_g_counts * acc_lsb * g_y1
    bias = bias - pot0 * pot.lsb_m * g_y2
    return DiscreteController(
        phi=np.ascontiguousarray(phi), g_in=np.ascontiguousarray(g_in),
        bias=np.ascontiguousarray(bias), k_s=np.ascontiguousarray(design.K_S[0]),
        k_i=float(design.K_I[0, 0]), u_star=u_star,
        ts_ce=np.ascontiguousarray(ts * design.model.Ce[0]), eta_bias=-ts * ref_raise_m,
        force_limit=actuator.force_limit_n, acc_max=float(acc.max_count),
        pot_max=float(pot.max_count), warmup=round(warmup_s / ts), delay=delay, ts=ts,
        bumpless=bumpless,
    )

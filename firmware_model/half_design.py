"""The half-car's MIMO LQI and observer: two actuators, integral action on both ride heights.

The quarter car's design (:mod:`firmware_model.design`) carried over to two axles, term for
term, on the half-car's linear model (:mod:`firmware_model.half_linearise`):

* **integral action on the floor's ride heights at the front and the rear axle** (not on
  heave and pitch): the aero maps are in front and rear ride height, the floor's stall in
  its effective height between them, so holding both at their set point holds the floor's
  height and its rake, whatever the weight distribution; the integrators' states are in the
  same unit as the quarter car's (metres times seconds), one per actuator;
* **controller**: the extended state ``[x; eta]`` (10), ``eta' = Ce x - r~``; the
  performance outputs the quarter car's three per axle: the ride height, the body's
  acceleration over the axle, the wheel's acceleration (six rows ``C_eps``, ``D_eps``);
  ``Q = inv(6 diag(eps^2))``, ``R = inv(2 diag(u_max^2))`` (the quarter car's
  ``inv(3 diag(eps^2))`` and ``1/u_max^2``, one share per output and per input), ``eps``
  the quarter car's tuning, ``u_max`` twice its (an axle carries two corners' actuators);
  the ARE with the ``alpha`` shift and the cross term as the quarter car's, ``[K_S K_I] =
  -K_m`` (2 x 10);
* **observer**: the dual ARE (errata point 10) with the quarter car's process noise, the
  airspeed through ``B2``'s and ``D2``'s first columns (``w_max``), and its sensor noises
  (``sigma_acc``, ``sigma_pot``) on each axle's accelerometer and potentiometer:
  ``K_O`` (8 x 4).

The laser at each axle (issue 26) is not in this design yet: the quarter car's laser is a
multi-rate observer of its own (:mod:`firmware_model.laser_design`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from firmware_model.design import _solve_are_gain
from firmware_model.half_linearise import (
    MEASURED,
    N_INPUTS,
    N_STATES,
    HalfLinearModel,
    HalfOperatingPoint,
    half_linearise,
    half_operating_point,
)
from firmware_model.half_reference import reference_table
from firmware_model.linearise import pbh_rank
from firmware_model.tuning import V_STAR_MPS, LqiTuning, ObserverTuning
from plant_sim.half_params import CORNERS_PER_AXLE, HalfCarParams

N_EXTENDED = N_STATES + N_INPUTS
"""The extended state: the plant's eight and one integrator per actuator."""


@dataclass(frozen=True)
class HalfDesignInputs:
    """The car, the linearisation speed and the quarter car's tunings (study defaults)."""

    params: HalfCarParams = field(default_factory=HalfCarParams)
    v_star_mps: float = V_STAR_MPS
    lqi: LqiTuning = field(default_factory=LqiTuning)
    observer: ObserverTuning = field(default_factory=ObserverTuning)


@dataclass(frozen=True)
class HalfControllerDesign:
    """Everything the half-car's design produces."""

    inputs: HalfDesignInputs
    op: HalfOperatingPoint
    model: HalfLinearModel
    Q: np.ndarray  # (6, 6)
    R: np.ndarray  # (2, 2)
    Qd: np.ndarray  # (1, 1)
    Rd: np.ndarray  # (4, 4)
    K_S: np.ndarray  # (2, 8)
    K_I: np.ndarray  # (2, 2)
    K_O: np.ndarray  # (8, 4)
    set_point_speeds_mps: np.ndarray  # (n,) the set points' table (half_reference): speeds
    set_points_m: np.ndarray  # (n, 2) front and rear ride heights there

    @property
    def A_e(self) -> np.ndarray:
        """The extended state matrix ``[[A, 0], [Ce, 0]]``."""
        m = self.model
        return np.block([[m.A, np.zeros((N_STATES, N_INPUTS))],
                         [m.Ce, np.zeros((N_INPUTS, N_INPUTS))]])

    @property
    def B_1e(self) -> np.ndarray:
        """The extended input matrix ``[B1; 0]``."""
        return np.vstack([self.model.B1, np.zeros((N_INPUTS, N_INPUTS))])

    @property
    def A_O(self) -> np.ndarray:
        """The observer's dynamics ``A - K_O C``."""
        return self.model.A - self.K_O @ self.model.C

    def set_points_at(self, v_mps: np.ndarray | float) -> np.ndarray:
        """The set points' table interpolated linearly at ``v_mps`` [m/s] (as the firmware
        will): ``(..., 2)``, front and rear [m]."""
        return np.stack([np.interp(v_mps, self.set_point_speeds_mps, self.set_points_m[:, i])
                         for i in range(N_INPUTS)], axis=-1)

    def eig_closed_loop(self) -> np.ndarray:
        """Eigenvalues of ``A_e + B_1e [K_S K_I]`` (full state feedback)."""
        return np.linalg.eigvals(self.A_e + self.B_1e @ np.hstack([self.K_S, self.K_I]))

    def eig_observer(self) -> np.ndarray:
        """Eigenvalues of ``A - K_O C``."""
        return np.linalg.eigvals(self.A_O)

    def ranks(self) -> dict[str, int]:
        """Reachability of the extended plant and observability, also per axle's sensors
        (:func:`~firmware_model.linearise.pbh_rank`: the Kalman matrix loses this model's
        small columns to rounding)."""
        m = self.model

        def observable(rows: list[str]) -> int:
            return pbh_rank(m.A.T, m.C[[MEASURED.index(r) for r in rows]].T)

        return {"reachable_extended": pbh_rank(self.A_e, self.B_1e),
                "observable": observable(list(MEASURED)),
                "observable_front_only": observable(["acc_f", "pot_f"]),
                "observable_rear_only": observable(["acc_r", "pot_r"]),
                "observable_accelerometers_only": observable(["acc_f", "acc_r"]),
                "observable_potentiometers_only": observable(["pot_f", "pot_r"])}


def performance_outputs(model: HalfLinearModel) -> tuple[np.ndarray, np.ndarray]:
    """``C_eps`` (6 x 10) and ``D_eps`` (6 x 2): the ride heights, the body's accelerations
    over the axles, the wheels' accelerations (module docstring)."""
    m = model
    wheels = [5, 7]
    zeros = np.zeros((N_INPUTS, N_INPUTS))
    c_eps = np.vstack([np.hstack([m.Ce, zeros]), np.hstack([m.C[0:2], zeros]),
                       np.hstack([m.A[wheels], zeros])])
    d_eps = np.vstack([np.zeros((N_INPUTS, N_INPUTS)), m.D1[0:2], m.B1[wheels]])
    return c_eps, d_eps


def design_half_lqi(inputs: HalfDesignInputs, model: HalfLinearModel) -> tuple[
        np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``K_S`` (2 x 8), ``K_I`` (2 x 2), ``Q``, ``R`` (module docstring)."""
    t, g = inputs.lqi, inputs.params.g
    a_e = np.block([[model.A, np.zeros((N_STATES, N_INPUTS))],
                    [model.Ce, np.zeros((N_INPUTS, N_INPUTS))]])
    b_1e = np.vstack([model.B1, np.zeros((N_INPUTS, N_INPUTS))])
    c_eps, d_eps = performance_outputs(model)
    eps = np.repeat([t.eps1_max_m, t.eps3_max_g * g, t.eps4_max_g * g], N_INPUTS)
    Q = np.linalg.inv(eps.size * np.diag(eps**2))
    u_max = CORNERS_PER_AXLE * t.u_max_n
    R = np.linalg.inv(N_INPUTS * np.diag(np.full(N_INPUTS, u_max**2)))
    k_m = _solve_are_gain(a_e + t.alpha * np.eye(N_EXTENDED), b_1e, c_eps.T @ Q @ c_eps,
                          R + d_eps.T @ Q @ d_eps, c_eps.T @ Q @ d_eps, "half-car controller")
    K = -k_m
    return K[:, :N_STATES], K[:, N_STATES:], Q, R


def design_half_observer(inputs: HalfDesignInputs, model: HalfLinearModel) -> tuple[
        np.ndarray, np.ndarray, np.ndarray]:
    """``K_O`` (8 x 4) by the dual ARE, ``Q_d``, ``R_d`` (module docstring)."""
    t, g = inputs.observer, inputs.params.g
    b2v, d2v = model.B2[:, :1], model.D2[:, :1]  # the airspeed's columns
    Qd = np.array([[t.w_max_mps**2]])
    sigma = {"acc_f": t.sigma_acc_g * g, "acc_r": t.sigma_acc_g * g,
             "pot_f": t.sigma_pot_m, "pot_r": t.sigma_pot_m}
    Rd = np.diag([sigma[name] ** 2 for name in MEASURED])
    k_m = _solve_are_gain(model.A.T + t.alpha_d * np.eye(N_STATES), model.C.T,
                          b2v @ Qd @ b2v.T, Rd + d2v @ Qd @ d2v.T, b2v @ Qd @ d2v.T,
                          "half-car observer")
    return k_m.T, Qd, Rd


def design_half(inputs: HalfDesignInputs | None = None) -> HalfControllerDesign:
    """The whole continuous-time design of the half-car (module docstring).

    Raises
    ------
    DesignError
        No design point (:func:`~firmware_model.half_linearise.half_operating_point`) or a
        Riccati equation without a stabilising solution.
    """
    inputs = inputs or HalfDesignInputs()
    op = half_operating_point(inputs.params, v_star_mps=inputs.v_star_mps)
    model = half_linearise(inputs.params, op)
    K_S, K_I, Q, R = design_half_lqi(inputs, model)
    K_O, Qd, Rd = design_half_observer(inputs, model)
    speeds, rides = reference_table(inputs.params, through_mps=inputs.v_star_mps)
    return HalfControllerDesign(inputs=inputs, op=op, model=model, Q=Q, R=R, Qd=Qd, Rd=Rd,
                                K_S=K_S, K_I=K_I, K_O=K_O, set_point_speeds_mps=speeds,
                                set_points_m=rides)

"""LQI state feedback with integral action and the optimal observer (sections 2.3, 3.2.4).

Both gains come from algebraic Riccati equations with a cross term, solved by
:func:`scipy.linalg.solve_continuous_are` exactly as the appendix's ``icare`` calls pose
them (errata point 8: the extraction lost the transpose quotes):

* controller: ``A_m = A_e + alpha I``, ``B_m = B_1e``, ``Q_m = C_eps' Q C_eps``,
  ``S_m = C_eps' Q D_eps``, ``R_m = R + D_eps' Q D_eps``; ``K_m = R_m^-1 (B_m' X + S_m')`` and
  ``[K_S K_I] = -K_m``, so that ``u = u* + K_S x~ + K_I eta``;
* observer (duality, errata point 10): ``A_d = A'``, ``B_d = C'``, ``C_d = B_2'``,
  ``D_d = D_2'``, ``alpha_d`` shift, ``K_O = K_m'``.

``Q = inv(3 diag(eps1^2, eps3^2, eps4^2))`` and ``R = 1/u_max^2`` follow the code, not the
printed ``Q`` of section 3.2.4 (errata point 9).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from firmware_model.errors import DesignError
from firmware_model.linearise import (
    V_STAR_MPS,
    LinearModel,
    OperatingPoint,
    linearise,
    observability_rank,
    operating_point,
    reachability_rank,
)
from firmware_model.tuning import LqiTuning, ObserverTuning
from plant_sim.params import PlantParams


@dataclass(frozen=True)
class ControllerDesign:
    """Everything the design produces; the float and fixed-point controllers start here."""

    params: PlantParams
    op: OperatingPoint
    model: LinearModel
    lqi: LqiTuning
    observer: ObserverTuning
    Q: np.ndarray
    R: np.ndarray
    Qd: np.ndarray
    Rd: np.ndarray
    K_S: np.ndarray  # (1, 4)
    K_I: np.ndarray  # (1, 1)
    K_O: np.ndarray  # (4, 2)

    @property
    def A_e(self) -> np.ndarray:
        """Extended-state matrix of eq. (2.29)."""
        m = self.model
        return np.block([[m.A, np.zeros((4, 1))], [m.Ce, np.zeros((1, 1))]])

    @property
    def B_1e(self) -> np.ndarray:
        """Extended input matrix of eq. (2.29)."""
        return np.vstack([self.model.B1, self.model.De1])

    @property
    def A_O(self) -> np.ndarray:
        """Observer dynamics ``A - K_O C``."""
        return self.model.A - self.K_O @ self.model.C

    @property
    def B_O(self) -> np.ndarray:
        """Observer input matrix ``B_1 - K_O D_1``."""
        return self.model.B1 - self.K_O @ self.model.D1

    def eig_A(self) -> np.ndarray:
        """Open-loop eigenvalues of the linearised plant."""
        return np.linalg.eigvals(self.model.A)

    def eig_closed_loop(self) -> np.ndarray:
        """Eigenvalues of the state-feedback + integral loop ``A_e + B_1e [K_S K_I]``."""
        return np.linalg.eigvals(self.A_e + self.B_1e @ np.hstack([self.K_S, self.K_I]))

    def eig_observer(self) -> np.ndarray:
        """Eigenvalues of ``A - K_O C``."""
        return np.linalg.eigvals(self.A_O)

    def ranks(self) -> dict[str, int]:
        """Reachability and observability ranks, also with one sensor only (2.2.3, 2.2.4)."""
        m = self.model
        return {
            "reachable": reachability_rank(m.A, m.B1),
            "reachable_extended": reachability_rank(self.A_e, self.B_1e),
            "observable": observability_rank(m.A, m.C),
            "observable_accelerometer_only": observability_rank(m.A, m.C[0:1]),
            "observable_potentiometer_only": observability_rank(m.A, m.C[1:2]),
        }


def _solve_are_gain(
    A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray, S: np.ndarray, what: str
) -> np.ndarray:
    """Solve the ARE with cross term and return ``K_m = R^-1 (B' X + S')``."""
    import scipy.linalg  # imported here, so that loading a calibration needs no scipy
    Q = 0.5 * (Q + Q.T)  # exact symmetry; C' Q C is symmetric only to rounding
    try:
        X = scipy.linalg.solve_continuous_are(A, B, Q, R, s=S)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise DesignError(
            f"the {what} Riccati equation has no stabilising solution: {exc}"
        ) from exc
    return np.linalg.solve(R, B.T @ X + S.T)


def design_lqi(params: PlantParams, model: LinearModel, tuning: LqiTuning) -> tuple[
    np.ndarray, np.ndarray, np.ndarray, np.ndarray
]:
    """State-feedback and integral gains ``K_S (1x4)``, ``K_I (1x1)`` and ``Q``, ``R``."""
    car = params.car
    g, ms, mu = car.g, car.sprung_mass_kg, car.unsprung_mass_kg
    ks, cs, kt = car.k_s, car.c_s, car.k_t
    A_e = np.block([[model.A, np.zeros((4, 1))], [model.Ce, np.zeros((1, 1))]])
    B_1e = np.vstack([model.B1, model.De1])
    C_eps = np.array([
        [1.0, 0.0, 1.0, 0.0, 0.0],
        [-ks / ms, -cs / ms, 0.0, 0.0, 0.0],
        [ks / mu, cs / mu, -kt / mu, 0.0, 0.0],
    ])
    D_eps = np.array([[0.0], [1.0 / ms], [-1.0 / mu]])
    eps = np.array([tuning.eps1_max_m, tuning.eps3_max_g * g, tuning.eps4_max_g * g])
    Q = np.linalg.inv(3.0 * np.diag(eps**2))
    R = np.array([[1.0 / tuning.u_max_n**2]])
    K_m = _solve_are_gain(
        A_e + tuning.alpha * np.eye(5), B_1e, C_eps.T @ Q @ C_eps,
        R + D_eps.T @ Q @ D_eps, C_eps.T @ Q @ D_eps, "controller",
    )
    K = -K_m
    return K[:, :4], K[:, 4:], Q, R


def design_observer(params: PlantParams, model: LinearModel, tuning: ObserverTuning) -> tuple[
    np.ndarray, np.ndarray, np.ndarray
]:
    """Observer gain ``K_O (4x2)`` by the dual ARE, and ``Q_d``, ``R_d``."""
    g = params.car.g
    Ad, Bd, Cd, Dd = model.A.T, model.C.T, model.B2.T, model.D2.T
    Qd = np.diag([tuning.w_max_mps**2, 0.0, 0.0, 0.0])
    Rd = np.diag([(tuning.sigma_acc_g * g) ** 2, tuning.sigma_pot_m**2])
    K_m = _solve_are_gain(
        Ad + tuning.alpha_d * np.eye(4), Bd, Cd.T @ Qd @ Cd, Rd + Dd.T @ Qd @ Dd,
        Cd.T @ Qd @ Dd, "observer",
    )
    return K_m.T, Qd, Rd


@dataclass(frozen=True)
class DesignInputs:
    """What the design takes: plant, linearisation speed and tunings (all with study defaults)."""

    params: PlantParams = field(default_factory=PlantParams)
    v_star_mps: float = V_STAR_MPS
    lqi: LqiTuning = field(default_factory=LqiTuning)
    observer: ObserverTuning = field(default_factory=ObserverTuning)


def design(inputs: DesignInputs | None = None) -> ControllerDesign:
    """Run the whole continuous-time design of the study."""
    inputs = inputs or DesignInputs()
    op = operating_point(inputs.params, v_star_mps=inputs.v_star_mps)
    model = linearise(inputs.params, op)
    K_S, K_I, Q, R = design_lqi(inputs.params, model, inputs.lqi)
    K_O, Qd, Rd = design_observer(inputs.params, model, inputs.observer)
    return ControllerDesign(
        params=inputs.params, op=op, model=model, lqi=inputs.lqi, observer=inputs.observer,
        Q=Q, R=R, Qd=Qd, Rd=Rd, K_S=K_S, K_I=K_I, K_O=K_O,
    )

"""Equilibrium triplet and analytic linearisation of the design model (section 2.2.1).

The design model is the plant with the smooth aerodynamic force of eq. (2.13) (no stall, no
hysteresis), linearised at ``v* = 70 m/s`` and ``r* = z_max + h`` (eq. 2.16). Because
``dC_L/dz = 0`` at ``z_max``, ``A`` carries no aerodynamic stiffness (errata point 6).
The exogenous vector is ``w = [v, nu1, nu2, r]``.

The measured output is taken, as in the appendix, as ``y1 = z_s''`` (gravity removed; the
firmware subtracts the accelerometer's +1 g) and ``y2 = x1 - l_s``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from firmware_model.errors import DesignError
from firmware_model.tuning import V_STAR_MPS
from plant_sim.params import PlantParams

"""Linearisation speed of the study (252 km/h)."""


@dataclass(frozen=True)
class OperatingPoint:
    """Equilibrium triplet ``(x*, u*, w*)`` and the outputs there (eq. 2.16)."""

    v_star_mps: float
    x_star: np.ndarray
    u_star_n: float
    r_star_m: float
    y_star: np.ndarray


@dataclass(frozen=True)
class LinearModel:
    """Matrices of eq. (2.21)/(2.23); ``w = [v, nu1, nu2, r]``."""

    A: np.ndarray
    B1: np.ndarray
    B2: np.ndarray
    C: np.ndarray
    D1: np.ndarray
    D2: np.ndarray
    Ce: np.ndarray
    De1: np.ndarray
    De2: np.ndarray


def operating_point(params: PlantParams, *, v_star_mps: float = V_STAR_MPS) -> OperatingPoint:
    """Equilibrium with the floor at ``z_max`` at speed ``v*`` (appendix 5.1).

    Raises
    ------
    DesignError
        If ``v_star_mps`` is not positive.
    """
    if not v_star_mps > 0:
        raise DesignError(f"v_star must be > 0 m/s, got {v_star_mps!r}")
    car, aero = params.car, params.aero
    load = car.total_mass_kg * car.g + 0.5 * aero.rho * v_star_mps**2 * (
        aero.sw_clw_m2 + aero.floor_area_m2 * aero.cl_max
    )
    r_star = aero.z_max_m + aero.h_m
    x1 = r_star + load / car.k_t - car.l_t
    x3 = -load / car.k_t + car.l_t
    u_star = -car.unsprung_mass_kg * car.g + car.k_s * (x1 - car.l_s) - car.k_t * (x3 - car.l_t)
    x_star = np.array([x1, 0.0, x3, 0.0])
    y_star = np.array([0.0, x1 - car.l_s])
    return OperatingPoint(v_star_mps, x_star, float(u_star), r_star, y_star)


def linearise(params: PlantParams, op: OperatingPoint) -> LinearModel:
    """Analytic Jacobians of the design model at ``op`` (eq. 2.23, appendix 5.1)."""
    car, aero = params.car, params.aero
    ms, mu, ks, cs, kt, mr = (
        car.sprung_mass_kg, car.unsprung_mass_kg, car.k_s, car.c_s, car.k_t, car.m_r,
    )
    A = np.array([
        [0.0, 1.0, 0.0, 0.0],
        [-mr * ks, -mr * cs, kt / mu, 0.0],
        [0.0, 0.0, 0.0, 1.0],
        [ks / mu, cs / mu, -kt / mu, 0.0],
    ])
    B1 = np.array([[0.0], [mr], [0.0], [-1.0 / mu]])
    dfz_dv = -aero.rho * op.v_star_mps / ms * (aero.sw_clw_m2 + aero.floor_area_m2 * aero.cl_max)
    B2 = np.zeros((4, 4))
    B2[1, 0] = dfz_dv
    C = np.array([[-ks / ms, -cs / ms, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]])
    D1 = np.array([[1.0 / ms], [0.0]])
    D2 = np.array([[dfz_dv, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]])
    Ce = np.array([[1.0, 0.0, 1.0, 0.0]])
    return LinearModel(
        A=A, B1=B1, B2=B2, C=C, D1=D1, D2=D2, Ce=Ce,
        De1=np.zeros((1, 1)), De2=np.array([[0.0, 0.0, 0.0, -1.0]]),
    )


def reachability_rank(A: np.ndarray, B: np.ndarray) -> int:
    """Rank of ``[B, AB, ..., A^(n-1)B]``."""
    n = A.shape[0]
    blocks = [B]
    for _ in range(n - 1):
        blocks.append(A @ blocks[-1])
    return int(np.linalg.matrix_rank(np.hstack(blocks)))


def observability_rank(A: np.ndarray, C: np.ndarray) -> int:
    """Rank of ``[C; CA; ...; CA^(n-1)]``."""
    return reachability_rank(A.T, C.T)


def pbh_rank(A: np.ndarray, B: np.ndarray) -> int:
    """The reachable dimension by the Popov-Belevitch-Hautus test: ``n`` less the largest
    rank deficiency of ``[A - lambda I, B]`` over ``A``'s eigenvalues.

    For badly scaled models (the half-car's: metres, radians and newtons, entries from 1e-3
    to 1e4) the Kalman matrix's powers of ``A`` lose the small columns to rounding; here
    ``A`` is balanced first (a diagonal similarity, :func:`scipy.linalg.matrix_balance`) and
    ``B``'s columns are scaled to unit norm, neither of which changes a rank.
    """
    import scipy.linalg

    n = A.shape[0]
    a_bal, T = scipy.linalg.matrix_balance(A)  # a_bal = T^-1 A T
    b_bal = np.linalg.solve(T, B)
    b_bal = b_bal / np.linalg.norm(b_bal, axis=0)
    worst = 0
    for lam in np.linalg.eigvals(a_bal):
        m = np.hstack([a_bal - lam * np.eye(n), b_bal])
        worst = max(worst, n - int(np.linalg.matrix_rank(m)))
    return n - worst

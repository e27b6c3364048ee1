r"""Nonholonomic constraints: J(q), R(q), Ṙ, B(q) of eqs. (1), (2), (4).

.. math::

    J(q)\,\dot q = 0 \quad (2), \qquad \dot q = R(q)\,v \quad (4), \qquad J R = 0 \quad (5),

with J ∈ ℝ^{m×n} (m constraints), R ∈ ℝ^{n×p} (p = n − m independent velocities v) and
B ∈ ℝ^{n×r} mapping the r actuator torques τ [N m] to generalized forces.
"""

from __future__ import annotations

import abc
import math
from typing import Any

import numpy as np

from . import _checks
from .errors import TrajectoryError


class NonholonomicConstraints(abc.ABC):
    """J, R, Ṙ and B of a robot, as pure functions of the world coordinates q."""

    #: number of generalized coordinates
    n: int
    #: number of constraints (rows of J)
    m: int
    #: number of actuators (columns of B)
    r: int

    @property
    def p(self) -> int:
        """Number of independent velocities, p = n − m."""
        return self.n - self.m

    @property
    def names(self) -> list[str]:
        """What each row of J (each component of λ) constrains, e.g. "no side slip"
        (runs record it as ``meta["constraint_names"]``; "constraint j" if not known)."""
        return [f"constraint {j + 1}" for j in range(self.m)]

    @abc.abstractmethod
    def J(self, q: np.ndarray) -> np.ndarray:
        """Constraint matrix J(q), m×n, of eq. (2)."""

    @abc.abstractmethod
    def R(self, q: np.ndarray) -> np.ndarray:
        """Null-space basis R(q), n×p, of eq. (4): J R = 0."""

    @abc.abstractmethod
    def Rdot(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """Ṙ = dR/dt along q̇, n×p."""

    @abc.abstractmethod
    def B(self, q: np.ndarray) -> np.ndarray:
        """Input matrix B(q), n×r, of eq. (1)."""

    def symbolic(self, q: tuple[Any, ...]) -> dict[str, Any] | None:
        """``{"R": n×2 sympy Matrix, "J": m×n Matrix, "B": n×r Matrix}`` in the symbols
        ``q``, or None.

        For :mod:`nhmf.fused` ("J" and "B" are optional: without J the simulator keeps its
        numeric path, without B its numeric path for wheel actuation).  The default (None) keeps the numeric path everywhere.
        """
        return None

    def velocities(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """v with q̇ = R(q) v (least squares; exact for feasible q̇)."""
        R = self.R(q)
        RtR = R.T @ R
        return (
            _checks.solve2(RtR, R.T @ qdot)
            if RtR.shape == (2, 2)
            else np.linalg.solve(RtR, R.T @ qdot)
        )

    def check_feasible(
        self, q: np.ndarray, qdot: np.ndarray, *, t: float | None = None, tol: float = 1e-8
    ) -> np.ndarray:
        """Return v_d with q̇_d = R(q_d) v_d (eq. (11)), or raise :class:`TrajectoryError`."""
        q = _checks.vector(q, self.n, "q_d")
        qdot = _checks.vector(qdot, self.n, "qdot_d")
        v = self.velocities(q, qdot)
        r = self.R(q) @ v - qdot
        residual = math.sqrt(float(r @ r))
        if residual > tol * (1.0 + math.sqrt(float(qdot @ qdot))):
            when = f" at t = {t:g} s" if t is not None else ""
            raise TrajectoryError(
                f"the desired trajectory violates the constraint J(q_d) q̇_d = 0 (eq. (11)){when}: "
                f"J q̇_d = {self.J(q) @ qdot}, |q̇_d − R v_d| = {residual:.3g}"
            )
        return v


class TrolleyConstraints(NonholonomicConstraints):
    r"""The trolley of Sec. IV, eqs. (33)–(35).

    q = [x, y, θ]; the body +y axis is forward, the axle lies along body x:

    .. math::

        J = [\cos\theta,\ \sin\theta,\ 0], \quad
        R = \begin{bmatrix} -\sin\theta & 0 \\ \cos\theta & 0 \\ 0 & 1 \end{bmatrix}, \quad
        B = \frac1P \begin{bmatrix} -\sin\theta & -\sin\theta \\ \cos\theta & \cos\theta \\
        L & -L \end{bmatrix},

    v = (forward speed v₁ [m/s], yaw rate v₂ [rad/s]); L [m] half the axle, P [m] the
    wheel radius; τ = (τ₁, τ₂) [N m] the wheel torques (wheel 1 at +L).
    """

    n, m, r = 3, 1, 2

    @property
    def names(self) -> list[str]:
        """J's one row: no velocity along the axle."""
        return ["no side slip"]

    def __init__(self, *, L: float = 1.0, P: float = 1.0) -> None:
        self.L = _checks.positive(L, "L")
        self.P = _checks.positive(P, "P")

    def J(self, q: np.ndarray) -> np.ndarray:
        th = q[2]
        return np.array([[np.cos(th), np.sin(th), 0.0]])

    def R(self, q: np.ndarray) -> np.ndarray:
        th = q[2]
        return np.array([[-np.sin(th), 0.0], [np.cos(th), 0.0], [0.0, 1.0]])

    def symbolic(self, q: tuple[Any, ...]) -> dict[str, Any]:
        import sympy as sp

        th = q[2]
        s, c = sp.sin(th), sp.cos(th)
        L, P = sp.Float(self.L), sp.Float(self.P)
        return {
            "R": sp.Matrix([[-s, 0], [c, 0], [0, 1]]),
            "J": sp.Matrix([[c, s, 0]]),
            "B": sp.Matrix([[-s, -s], [c, c], [L, -L]]) / P,
        }

    def Rdot(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        th, w = q[2], qdot[2]
        return np.array([[-np.cos(th) * w, 0.0], [-np.sin(th) * w, 0.0], [0.0, 0.0]])

    def B(self, q: np.ndarray) -> np.ndarray:
        s, c = np.sin(q[2]), np.cos(q[2])
        L = self.L
        return np.array([[-s, -s], [c, c], [L, -L]]) / self.P


def force_reachability(
    J: np.ndarray, R: np.ndarray, B: np.ndarray, *, tol: float = 1e-9
) -> dict[str, int]:
    """Which constraint directions the actuators can reach at one state.

    With the motion rows fixed (Rᵀ B τ = Rᵀ F), τ can still move in N = null(Rᵀ B), and
    λ responds to τ through (J Jᵀ)⁻¹ J B.  ``reachable`` = rank(J B N) is the number of
    independent constraint-force components the actuators can set; ``rank_J_B`` is
    rank(J B).  For the paper's trolley both are 0: λ is fixed by the motion.
    """
    A = R.T @ B
    _, sv, vt = np.linalg.svd(A)
    scale = max(1.0, float(np.abs(B).max()))
    rank_a = int(np.sum(sv > tol * scale))
    N = vt[rank_a:].T
    JB = J @ B
    reachable = int(np.linalg.matrix_rank(JB @ N, tol=tol * scale)) if N.size else 0
    return {
        "m": int(J.shape[0]),
        "rank_J_B": int(np.linalg.matrix_rank(JB, tol=tol * scale)),
        "reachable": reachable,
        "motion_rank": rank_a,
    }

r"""Baseline controllers on the same plant, trajectory and kinematic loop as eqs. (15)–(19).

All controllers share one interface (the one :func:`nhmf.simulate.simulate` drives):
``tick(t, q, qdot, eta, des, beta_hat=None) -> Command`` returning the motion part
F_motion of the generalized force (the simulator adds −Jᵀλ_c with the same force loop
λ_c = λ_d − K_λ(λ − λ_d) for all of them), plus ``constraints``, ``gains``, ``K_lambda``,
``adaptation``, ``initial_beta_hat()`` and ``project()``.  Both baselines keep the
kinematic loop of the paper: the embedded control z of eq. (17) with its η of eq. (19).

- :class:`ComputedTorqueController` — model-based: eq. (15) with the nominal parameters
  and no robust term (ρ = 0),

  .. math:: F = \Phi_1(y, \dot y, z, \dot z)\,\beta_0 - K_e R_2\tilde u
               - R_2(R_2^T R_2)^{-1}\Lambda .

  With the true parameters it is exact model compensation; with wrong ones it leaves a
  residual the robust term of (16) would have bounded.

- :class:`KinematicPDController` — model-free, Fierro–Lewis style: the kinematic tracking
  law gives the velocity command z, an inner PD velocity loop servoes u to it,

  .. math:: F = K_p R_2 (z - u) + K_d R_2 \dot z,

  K_p, K_d n×n (or scalars, ×I) acting on the world-frame vectors R₂(·), [N s/m]-like
  and [kg]-like (a sweep scales them by the nominal D(0) for URDF bases: a gain choice,
  not model compensation).  The D term
  acts on the command (derivative on the set-point: the plant's acceleration is not
  measured).  It has no Λ cross term and no model, so it tracks with a residual error
  that shrinks as K_p grows.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from .chained import ChainedForm
from .constraints import NonholonomicConstraints
from .controller import (
    Command,
    Gains,
    RobustMotionForceController,
    _as_matrix,
    _frozen,
    _gain_matrix,
)
from .model import PlanarBaseModel
from .trajectory import Desired


def pd_force(K_p: Any, K_d: Any, R2: Any, u: Any, z: Any, z_dot: Any) -> Any:
    r"""The PD baseline's force, :math:`F = K_p R_2 (z - u) + K_d R_2 \dot z` (module
    docstring).  Written once: NumPy arrays on the Python paths; :mod:`nhmf.fused` calls
    it on sympy matrices to print the compiled tick's C (``k_pd``)."""
    return K_p @ (R2 @ (z - u)) + K_d @ (R2 @ z_dot)


class ComputedTorqueController(RobustMotionForceController):
    """Eq. (15) with the nominal β₀ and no robust term (see the module docstring).

    ``beta0`` defaults to the controller model's own β (projected on ``basis`` when one
    is given, Pᵀβ); ``gains.rho`` is ignored (set to 0).
    """

    def __init__(
        self,
        model: PlanarBaseModel,
        constraints: NonholonomicConstraints,
        chained: ChainedForm,
        gains: Gains,
        *,
        basis: np.ndarray | None = None,
        beta0: Any = None,
    ) -> None:
        if not isinstance(gains, Gains):
            raise TypeError(f"gains must be a nhmf.controller.Gains, got {type(gains).__name__}")
        if beta0 is None:
            beta0 = model.beta if basis is None else np.asarray(basis).T @ model.beta
        super().__init__(
            model, constraints, chained, replace(gains, rho=0.0), basis=basis, beta0=beta0
        )


class KinematicPDController(RobustMotionForceController):
    """The kinematic law's z servoed by a model-free PD velocity loop (module docstring).

    ``gains`` supplies the kinematic part (k₀ … k_n) and K_λ; K_e, ρ and ε are unused.
    ``K_p``, ``K_d``: scalars (×I) or n×n positive (semi-)definite matrices.
    """

    def __init__(
        self,
        model: PlanarBaseModel,
        constraints: NonholonomicConstraints,
        chained: ChainedForm,
        gains: Gains,
        *,
        K_p: Any = 20.0,
        K_d: Any = 1.0,
    ) -> None:
        super().__init__(model, constraints, chained, gains)
        n = constraints.n
        # fixed like the base class's settings (read-only; the compiled step copies them)
        K_p = _frozen(_as_matrix(_gain_matrix(K_p, "K_p", definite=True), n, "K_p"))
        K_d = _frozen(_as_matrix(_gain_matrix(K_d, "K_d", definite=False), n, "K_d"))
        object.__setattr__(self, "K_p", K_p)
        object.__setattr__(self, "K_d", K_d)

    _FIXED = RobustMotionForceController._FIXED | frozenset(("K_p", "K_d"))
    K_p: np.ndarray
    K_d: np.ndarray

    def tick(
        self,
        t: float,
        q: np.ndarray,
        qdot: np.ndarray,
        eta: float,
        des: Desired,
        beta_hat: np.ndarray | None = None,
    ) -> Command:
        """F = K_p R₂(z − u) + K_d R₂ż at time ``t`` [s] and state (q, q̇, η), by the
        numeric path (:func:`nhmf.accel.fast_tick` gives its fast version, through the
        same generated kinematic loop as the robust law's, so wall times compare fairly).
        """
        q, qdot = self._state(q, qdot, des)
        cs, b = self.kinematic_loop(t, q, qdot, eta, des)
        return self._command(self._force(cs["R2"], cs["u"], b["z"], b["z_dot"]), cs, b)

    def _force(self, R2: np.ndarray, u: np.ndarray, z: np.ndarray, z_dot: np.ndarray) -> np.ndarray:
        return pd_force(self.K_p, self.K_d, R2, u, z, z_dot)

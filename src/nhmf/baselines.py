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

import enum
from dataclasses import replace
from typing import Any

import numpy as np

from .chained import ChainedForm
from .constraints import NonholonomicConstraints
from .controller import (
    Adaptation,
    Command,
    Gains,
    RobustMotionForceController,
    _as_matrix,
    _frozen,
    _gain_matrix,
)
from .errors import SettingError
from .model import PlanarBaseModel
from .trajectory import Desired


class ControllerKind(str, enum.Enum):
    """The controllers nhmf runs and sweeps compare (one interface: ``tick`` → ``Command``):
    the robust law of eqs. (15)–(19), its adaptive variant (Remark 4), and the two
    baselines of this module."""

    ROBUST = "robust"
    ADAPTIVE = "adaptive"
    COMPUTED_TORQUE = "computed-torque"
    KINEMATIC_PD = "kinematic-pd"


#: every controller's name (``--controller``, ``--controllers``)
ALL_CONTROLLERS = tuple(k.value for k in ControllerKind)
#: short names accepted for a controller (``pd``: ``kinematic-pd``)
CONTROLLER_ALIASES = {"pd": "kinematic-pd"}


def controller_kind(name: Any) -> ControllerKind:
    """The :class:`ControllerKind` named ``name`` (an alias of
    :data:`CONTROLLER_ALIASES` too); else one line naming the choices."""
    if isinstance(name, ControllerKind):
        return name
    key = CONTROLLER_ALIASES.get(name, name) if isinstance(name, str) else name
    try:
        return ControllerKind(key)
    except ValueError:
        import difflib

        names = [*ALL_CONTROLLERS, *CONTROLLER_ALIASES]
        close = difflib.get_close_matches(str(name), names, n=1)
        hint = f" (did you mean {close[0]}?)" if close else ""
        raise SettingError(
            f"unknown controller {name!r}{hint}; the controllers are "
            f"{', '.join(ALL_CONTROLLERS)} (pd for kinematic-pd)"
        ) from None


#: how results name each controller (``meta["controller"]``; ``{n}``: the chain)
CONTROLLER_LABELS = {
    "robust": "robust motion/force (Oya, Su & Katoh 2003, eqs. (15)-(19), {n})",
    "adaptive": "adaptive motion/force (Remark 4 of Oya, Su & Katoh 2003, eqs. (15)-(19), {n})",
    "computed-torque": "computed torque (eq. (15) with the nominal beta_0, rho = 0, {n})",
    "kinematic-pd": "kinematic PD (z of eq. (17) servoed by a PD velocity loop, {n})",
}


def controller_kind_of(controller: Any) -> str:
    """The :class:`ControllerKind` name of a controller object."""
    if isinstance(controller, KinematicPDController):
        return ControllerKind.KINEMATIC_PD.value
    if isinstance(controller, ComputedTorqueController):
        return ControllerKind.COMPUTED_TORQUE.value
    if getattr(controller, "adaptation", None) is not None:
        return ControllerKind.ADAPTIVE.value
    return ControllerKind.ROBUST.value


def controller_label(controller: Any, n: str) -> str:
    """``meta["controller"]`` of a run with ``controller`` (``n``: e.g. ``"n = 3"``)."""
    return CONTROLLER_LABELS[controller_kind_of(controller)].format(n=n)


def pd_gains(model: PlanarBaseModel) -> tuple[np.ndarray, np.ndarray]:
    """The PD baseline's (K_p, K_d) for a system or robot with a nominal model:
    (20·D(0), D(0)), scaled by the nominal inertia (a gain choice, not model compensation)."""
    D0 = model.D(np.zeros(model.n))
    return 20.0 * D0, D0


#: the PD baseline's (K_p, K_d) on the paper's trolley (no nominal model)
PAPER_PD_GAINS = (20.0, 0.5)


def make_controller(
    kind: Any,
    model: PlanarBaseModel,
    constraints: NonholonomicConstraints,
    chained: ChainedForm,
    gains: Gains,
    *,
    basis: np.ndarray | None = None,
    beta0: Any = None,
    pd: tuple[Any, Any] = PAPER_PD_GAINS,
    gamma: Any = 1.0,
    box: tuple[Any, Any] | None = None,
    classes: tuple[type, type, type] | None = None,
) -> RobustMotionForceController:
    """The controller ``kind`` (:func:`controller_kind`) on one model, kinematics and
    gains: ``robust`` (eqs. (15)–(19), nominal β₀ = ``beta0``, None: the paper's setting
    without one), ``adaptive`` (Remark 4: β̂(0) = the nominal β, Γ = ``gamma``, projected
    on ``box`` = (lower, upper) when given), ``computed-torque`` (the nominal β, ρ = 0) and
    ``kinematic-pd`` (``pd`` = (K_p, K_d)).  The nominal β is ``beta0``, else the model's
    β (Pᵀβ with a ``basis``).  ``classes``: the (robust, computed-torque, kinematic-PD)
    controller classes (default: this module's and eqs. (15)–(19)'s; a base with an arm:
    :mod:`nhmf.arm`'s)."""
    robust, computed, kinematic = classes or (
        RobustMotionForceController,
        ComputedTorqueController,
        KinematicPDController,
    )
    k = controller_kind(kind)
    args = (model, constraints, chained)
    nominal = beta0
    if nominal is None:
        nominal = model.beta if basis is None else np.asarray(basis).T @ model.beta
    if k is ControllerKind.ROBUST:
        return robust(*args, gains, basis=basis, beta0=beta0)
    if k is ControllerKind.ADAPTIVE:
        lo, hi = (None, None) if box is None else box
        adapt = Adaptation(gamma=gamma, beta_hat0=nominal, lower=lo, upper=hi)
        return robust(*args, gains, basis=basis, beta0=nominal, adaptation=adapt)
    if k is ControllerKind.COMPUTED_TORQUE:
        return computed(*args, gains, basis=basis, beta0=nominal)
    return kinematic(*args, gains, K_p=pd[0], K_d=pd[1])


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

r"""The robust motion/force tracking law of Oya, Su & Katoh (2003), eqs. (14)–(19).

Any chain length n ≥ 3 with p = 2: the embedded control z, Λ and η̇ come from
:mod:`nhmf.backstepping` (derived symbolically per n).  The n = 3 case reads:

With e = y − y_d, s = e − α (eq. (14)) and ũ = u − z, the law is

.. math::

    B_2\tau &= \Phi_1(y, \dot y, z, \dot z)\,\varphi - K_e R_2 \tilde u
               - R_2 (R_2^T R_2)^{-1}\Lambda - J_2^T \lambda_c \qquad (15) \\
    \varphi &= -\rho\, \frac{\Phi_1^T R_2 \tilde u}{\lVert \Phi_1^T R_2 \tilde u\rVert + \epsilon}
               \qquad (16,\ \text{boundary layer of Remark 3}) \\
    \lambda_c &= \lambda_d - K_\lambda (\lambda - \lambda_d),

with the embedded control z (17), Λ (18) and η̇ (19).  For n = 3 (l = 1), after the
errata of the documentation's ``docs/paper-notes.md`` (items 1–4: the inner sum of (20) runs to n − 1;
the u_d1 factor on ∂α/∂e_i e_{i+1} in z; η̇ keeps −k₀η and the k₂ s₃ y₃ u_d1 term;
z₂ has −k₂ e₂ u̇_d1):

.. math::

    s_1 = e_1,\quad s_2 = e_2,\quad s_3 = e_3 + k_2 e_2 u_{d1}, \\
    z = \begin{bmatrix} u_{d1} + \eta \\
        u_{d2} - s_2 u_{d1} - k_3 s_3 - k_2 u_{d1}^2 e_3 - k_2 e_2 \dot u_{d1} \end{bmatrix},\quad
    \Lambda = \begin{bmatrix} k_1 s_1 + s_2 y_3 + k_2 s_3 y_3 u_{d1} \\ s_3 \end{bmatrix},\quad
    \dot\eta = -k_0\eta - \Lambda_1 ,

for which V₁ = ½(s₂² + s₃² + k₁s₁² + η²) obeys eq. (27) exactly:
V̇₁ = −k₂u_d1²s₂² − k₃s₃² − k₀η² + ũᵀΛ.  K_e is n×n (erratum 5: a scalar means K_e I).

Φ₁ is *not* hand-coded: Φ₁(y, ẏ, z, ż) = Φ(q, q̇, R₂z, R₂ż + Ṙ₂z) from the model layer
(Property 5 follows from Property 1 because C₂ = D Ṙ₂ + C R₂), optionally restricted to a
parameter basis P (β = P β_P, Φ₁ → Φ₁ P) so that ρ bounds the parameters that matter.

Speed: this module states the law and evaluates it by its numeric reference path
(:meth:`RobustMotionForceController.tick`); it does not know how it is accelerated.  The
simulator asks :func:`nhmf.accel.fast_tick` for a fast version (the same law, generated
from these methods' symbolic forms and compiled), which gives the same command to
round-off, or gets none.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import _checks
from .backstepping import law
from .chained import ChainedForm
from .constraints import NonholonomicConstraints
from .errors import SettingError, ShapeError
from .model import PlanarBaseModel
from .trajectory import Desired


def robust_term(w: Any, norm_w: Any, rho: Any, eps: Any) -> Any:
    r"""The robust term of eq. (16), with the boundary layer ε of Remark 3:

    .. math:: \varphi = -\rho\, \frac{w}{\lVert w\rVert + \epsilon},\qquad
              w = \Phi_1^T R_2 \tilde u ,

    for ``w`` (l) or one of its entries, ``norm_w`` = ‖w‖.  Written once: the Python
    paths call it on arrays, and :mod:`nhmf.fused` calls it on sympy symbols to print the
    compiled tick's C (``k_phi``, one entry).  (‖w‖ + ε = 0, i.e. w = 0 with ε = 0, is
    the caller's: φ = 0 there.)
    """
    return w * (-rho / (norm_w + eps))


def sensor_rate(lam: Any, lam_f: Any, omega: Any) -> Any:
    r"""The force sensor's first-order filter (the measured λ_f of the force loop
    λ_c = λ_d − K_λ(λ_f − λ_d) with ``force_feedback="sensor"``):

    .. math:: \dot\lambda_f = \omega\,(\lambda - \lambda_f)\quad [\text{N/s}],

    λ, λ_f [N] (m, or one entry), ω [rad/s] the sensor's bandwidth.  Written once: the
    simulator's paths call it on arrays, and :mod:`nhmf.fused` calls it on sympy symbols
    to print the compiled loop's C (``k_sensor``, one entry).
    """
    return omega * (lam - lam_f)


def box(beta_hat: Any, lower: Any, upper: Any, *, minimum: Any = None, maximum: Any = None) -> Any:
    r"""β̂ projected onto the adaptation box of :class:`Adaptation` (Remark 4), entrywise

    .. math:: \hat\beta \mapsto \min(\max(\hat\beta, \text{lower}), \text{upper}),

    (units of β; ±∞ for an open side).  ``minimum``, ``maximum``: NumPy's by default;
    :mod:`nhmf.fused` passes sympy's ``Min`` and ``Max`` to print the compiled loop's C
    (``k_box``, one entry) from this one source.
    """
    mn = np.minimum if minimum is None else minimum
    mx = np.maximum if maximum is None else maximum
    return mn(mx(beta_hat, lower), upper)


@dataclass(frozen=True, eq=False)
class Gains:
    """Gains of eqs. (15)–(19) and the boundary layer of Remark 3.

    ``K_e``: scalar (K_e I) or n×n positive definite matrix; ``k0…k3`` > 0 (and
    ``k_tail`` = (k₄, …) for n > 3); ``rho`` ≥ 0 the
    bound ‖β‖ ≤ ρ (units of β); ``K_lambda``: scalar or m×m, ≥ 0 (force feedback);
    ``eps`` ≥ 0 the boundary-layer thickness (0: the discontinuous law (16)).
    The defaults are the paper's Sec. IV values.
    """

    K_e: Any = 5.0
    k0: float = 5.0
    k1: float = 5.0
    k2: float = 5.0
    k3: float = 5.0
    rho: float = 1.0
    K_lambda: Any = 10.0
    eps: float = 2.0
    k_tail: tuple[float, ...] = ()
    """k₄, k₅, … for chains n > 3; missing ones repeat the last given k."""
    k_arm: float = 2.0
    """k_a [1/s], the arm joints' error rate: z_a = q̇_a,d − k_a (q_a − q_a,d)
    (:mod:`nhmf.arm`; unused without an arm)."""

    def __post_init__(self) -> None:
        for name in ("k0", "k1", "k2", "k3", "k_arm"):
            object.__setattr__(self, name, _checks.positive(getattr(self, name), name))
        if isinstance(self.k_tail, (str, bytes)) or not hasattr(self.k_tail, "__iter__"):
            raise SettingError(f"k_tail must be a sequence of gains, got {self.k_tail!r}")
        object.__setattr__(
            self,
            "k_tail",
            tuple(_checks.positive(x, f"k{i + 4}") for i, x in enumerate(self.k_tail)),
        )
        object.__setattr__(self, "rho", _checks.positive(self.rho, "rho", allow_zero=True))
        object.__setattr__(self, "eps", _checks.positive(self.eps, "eps", allow_zero=True))
        object.__setattr__(self, "K_e", _gain_matrix(self.K_e, "K_e", definite=True))
        object.__setattr__(
            self, "K_lambda", _gain_matrix(self.K_lambda, "K_lambda", definite=False)
        )

    def replace(self, **changes: Any) -> Gains:
        """These gains with only the named fields changed (``gains.replace(k0=2)``),
        checked as the constructor checks them; an unknown name is refused with a
        did-you-mean."""
        check_gain_names(changes)
        return dataclasses.replace(self, **changes)

    def k_vector(self, n: int) -> np.ndarray:
        """(k₁, …, k_n) for chain length n (k_tail padded with its last value, or k₃)."""
        ks = [self.k1, self.k2, self.k3, *self.k_tail]
        ks += [ks[-1]] * max(0, n - len(ks))
        return np.array(ks[:n])

    def K_e_matrix(self, n: int) -> np.ndarray:
        """K_e as an n×n matrix."""
        return _as_matrix(self.K_e, n, "K_e")

    def K_lambda_matrix(self, m: int) -> np.ndarray:
        """K_λ as an m×m matrix."""
        return _as_matrix(self.K_lambda, m, "K_lambda")

    def as_dict(self) -> dict[str, Any]:
        """JSON-friendly copy."""

        def conv(x: Any) -> Any:
            if isinstance(x, np.ndarray):
                return x.tolist()
            return list(x) if isinstance(x, tuple) else x

        return {k: conv(getattr(self, k)) for k in GAIN_NAMES}


#: the fields of :class:`Gains`, in the order they are written (config.toml, meta)
GAIN_NAMES = ("K_e", "k0", "k1", "k2", "k3", "k_tail", "rho", "K_lambda", "eps")


def check_gain_names(names: Any) -> None:
    """Raise :class:`SettingError` (one line, with a did-you-mean) for a name that is not
    a field of :class:`Gains`."""
    import difflib

    for name in names:
        if name not in GAIN_NAMES:
            look = str.maketrans("oli", "011")  # look-alikes: kO, kl for k0, k1

            lower = {g.lower().translate(look): g for g in GAIN_NAMES}
            key = str(name).lower().translate(look)
            close = difflib.get_close_matches(key, list(lower), n=1, cutoff=0.5)
            hint = f" (did you mean {lower[close[0]]}?)" if close else ""
            raise SettingError(
                f"unknown gain {name!r}{hint}; the gains are {', '.join(GAIN_NAMES)}"
            )


def resolve_gains(default: Gains, gains: Gains | Mapping[str, Any] | None) -> Gains:
    """The gains a run uses: ``default`` (the system's or robot's own, e.g.
    :func:`nhmf.scenario.urdf_gains`) when ``gains`` is None, ``gains`` itself when it is a
    :class:`Gains` (taken whole), and ``default`` with only the named fields changed when
    it is a mapping (``{"k0": 2}``: :meth:`Gains.replace`)."""
    if gains is None:
        return default
    if isinstance(gains, Gains):
        return gains
    if isinstance(gains, Mapping):
        return default.replace(**gains)
    raise SettingError(
        f"gains must be a nhmf.controller.Gains or a mapping of gain names to values "
        f"(e.g. {{'k0': 2}}), got {type(gains).__name__}"
    )


def parse_gain(text: str) -> tuple[str, Any]:
    """One ``NAME=V`` gain setting (``--gain``), checked: ``V`` a number (``k0=2``; for
    ``K_e``/``K_lambda`` a scalar means V·I), a comma-separated list (``k_tail=1,2``; for
    ``K_e``/``K_lambda`` the diagonal, ``K_e=5,5,1``) or rows separated by ``;``
    (``K_e=2,0,0;0,2,0;0,0,1``: a full matrix)."""
    name, eq, value = str(text).partition("=")
    name, value = name.strip(), value.strip()
    if not eq or not name or not value:
        raise SettingError(
            f"a gain setting is NAME=VALUE (e.g. k0=2, K_e=5,5,1, k_tail=1,2), got {text!r}"
        )
    check_gain_names([name])
    try:
        rows = [[float(x) for x in row.split(",")] for row in value.split(";")]
    except ValueError:
        raise SettingError(
            f"gain {name}={value!r}: VALUE must be a number, a comma-separated list or "
            "rows separated by ';' (e.g. k0=2, K_e=5,5,1, K_e=2,0;0,2)"
        ) from None
    if not all(math.isfinite(x) for row in rows for x in row):
        raise SettingError(f"gain {name}={value!r} must be finite")
    if len(rows) > 1:
        if name not in ("K_e", "K_lambda"):
            raise SettingError(f"gain {name} is not a matrix: give a number, not rows ({value!r})")
        return name, rows
    row = rows[0]
    if name == "k_tail":
        return name, tuple(row)
    if len(row) == 1:
        return name, row[0]
    if name in ("K_e", "K_lambda"):
        return name, np.diag(row).tolist()
    raise SettingError(f"gain {name} is one number, got {len(row)} ({value!r})")


def _gain_matrix(value: Any, name: str, *, definite: bool) -> float | np.ndarray:
    try:
        arr = np.array(value, dtype=float)  # a copy: the caller's array stays writeable
    except (TypeError, ValueError):  # ragged rows, text
        raise SettingError(
            f"{name} must be a number or a square matrix of numbers, got {value!r}"
        ) from None
    if arr.ndim == 0:
        return _checks.positive(float(arr), name, allow_zero=not definite)
    if arr.ndim != 2 or arr.shape[0] != arr.shape[1]:
        raise ShapeError(name, (arr.shape[0], arr.shape[0]), arr.shape)
    if not np.all(np.isfinite(arr)):
        raise SettingError(f"{name} must be finite, got {arr.tolist()}")
    if not np.allclose(arr, arr.T):
        raise SettingError(f"{name} must be symmetric, got {arr.tolist()}")
    eig = np.linalg.eigvalsh(arr)
    if eig[0] < 0 or (definite and eig[0] <= 0):
        kind = "positive definite" if definite else "positive semi-definite"
        raise SettingError(f"{name} must be {kind}; eigenvalues {eig.tolist()}")
    arr.setflags(write=False)
    return arr


def _frozen(arr: np.ndarray) -> np.ndarray:
    """A read-only copy of ``arr`` (the caller's array stays writeable)."""
    out = np.array(arr, dtype=float)
    out.setflags(write=False)
    return out


def _as_matrix(value: float | np.ndarray, size: int, name: str) -> np.ndarray:
    if np.ndim(value) == 0:
        return float(value) * np.eye(size)
    arr = np.asarray(value)
    if arr.shape != (size, size):
        raise ShapeError(name, (size, size), arr.shape)
    return arr


@dataclass
class Command:
    """One controller tick.

    The applied generalized force is F = ``F_motion`` − Jᵀ λ_c with
    λ_c = λ_d − K_λ(λ − λ_d); the simulator closes that loop (λ is measured in the same
    instant).  ``eta_dot`` is eq. (19); the rest are diagnostics.
    """

    F_motion: np.ndarray
    eta_dot: float
    y: np.ndarray
    e: np.ndarray
    s: np.ndarray
    u: np.ndarray
    z: np.ndarray
    z_dot: np.ndarray
    Lambda: np.ndarray
    V1: float
    R2: np.ndarray
    extra: dict[str, Any] = field(default_factory=dict)
    beta_hat_dot: np.ndarray | None = None
    """The adaptive law's β̂̇ (Remark 4), when the controller adapts."""


@dataclass(frozen=True, eq=False)
class Adaptation:
    """The adaptive variant of Remark 4: φ → β̂ with β̂̇ = −Γ Φ₁ᵀ R₂ (u − z).

    ``gamma``: Γ, a scalar (Γ I) or l×l positive definite matrix; ``beta_hat0``: β̂(0)
    (default: the controller's β₀, else 0); ``lower``/``upper``: an optional box onto
    which β̂ is projected after every step (keeps it bounded without persistent
    excitation).  Lengths are l, the width of the controller's parameter basis.
    """

    gamma: Any = 1.0
    beta_hat0: Any = None
    lower: Any = None
    upper: Any = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "gamma", _gain_matrix(self.gamma, "gamma", definite=True))
        for name in ("beta_hat0", "lower", "upper"):
            value = getattr(self, name)
            if value is not None:
                arr = np.array(value, dtype=float).ravel()
                if not np.all(np.isfinite(arr)):
                    raise SettingError(f"{name} must be finite, got {arr.tolist()}")
                object.__setattr__(self, name, arr)
        if self.lower is not None and self.upper is not None:
            if self.lower.shape != self.upper.shape or np.any(self.lower > self.upper):
                raise SettingError(
                    f"lower must be <= upper elementwise: {self.lower.tolist()} vs {self.upper.tolist()}"
                )


class RobustMotionForceController:
    """Eqs. (15)–(19) for chain length n ≥ 3, p = 2 (see the module docstring).

    Parameters
    ----------
    model
        The controller's model: only its regressor Φ is used (the inertial parameters are
        unknown to the robust law).
    constraints, chained
        J, R, B and Ψ, Ω₁ of the robot.
    gains
        :class:`Gains`.
    basis
        Optional β-basis P (len(β) × l): Φ₁ is replaced by Φ₁ P and ρ bounds ‖β_P‖.
    beta0
        Optional nominal parameters β₀ (in the basis, if one is given): the law applies
        Φ₁(β₀ + φ) and ρ must bound ‖β − β₀‖.  Without it (the paper's setting) ρ bounds
        ‖β‖ and the robust term alone supplies the model compensation.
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
        adaptation: Adaptation | None = None,
    ) -> None:
        if not isinstance(gains, Gains):
            raise TypeError(f"gains must be a nhmf.controller.Gains, got {type(gains).__name__}")
        if chained.n < 3:
            raise SettingError(
                f"the chained-form law needs n >= 3; the chained form has n = {chained.n}"
            )
        arm = int(getattr(constraints, "n_arm", 0))  # an arm's joint rates (nhmf.arm)
        if constraints.p - arm != 2:
            raise SettingError(
                f"the law needs p = 2 independent velocities{' of the base' if arm else ''}, "
                f"got p = {constraints.p - arm}"
            )
        if model.n != constraints.n or chained.n > constraints.n:
            raise ShapeError("model/constraints/chained n", (constraints.n,), (model.n, chained.n))
        self.model = model
        self.constraints = constraints
        self.chained = chained
        self.gains = gains
        nb = model.beta.size
        if basis is not None:
            cols = np.shape(basis)[1] if np.ndim(basis) == 2 else 1
            basis = _frozen(_checks.matrix(basis, (nb, cols), "basis"))
        self.basis = basis
        # a diagonal P (friction_basis, arm.relative_basis): Φ₁P is a column scaling, the
        # same numbers as the product (each sum has one non-zero term) without a dense
        # l×l product per step (49 ms for tiago_dual's 180 parameters on a busy machine)
        self._basis_diag = (
            None
            if basis is None or basis.shape[0] != basis.shape[1]
            or np.count_nonzero(basis - np.diag(np.diag(basis)))
            else _frozen(np.diag(basis).copy())
        )  # fmt: skip
        width = nb if basis is None else basis.shape[1]
        self.beta0 = None if beta0 is None else _frozen(_checks.vector(beta0, width, "beta0"))
        self.n_params = width
        self.adaptation = adaptation
        if adaptation is not None:
            self.Gamma = _frozen(_as_matrix(adaptation.gamma, width, "gamma"))
            for name in ("beta_hat0", "lower", "upper"):
                value = getattr(adaptation, name)
                if value is not None and value.shape != (width,):
                    raise ShapeError(f"adaptation.{name}", (width,), value.shape)
        self.law = law(chained.n)
        self.k = _frozen(gains.k_vector(chained.n))
        self.K_e = _frozen(gains.K_e_matrix(constraints.n))
        self.K_lambda = _frozen(gains.K_lambda_matrix(constraints.m))
        self._shapes = ((constraints.n,), (chained.n,))
        self._configured = True

    #: fixed at construction: the fast path precomputes its operands from them
    _FIXED = frozenset(
        (
            "model",
            "constraints",
            "chained",
            "gains",
            "basis",
            "beta0",
            "adaptation",
            "n_params",
            "Gamma",
            "law",
            "k",
            "K_e",
            "K_lambda",
        )
    )

    def __setattr__(self, name: str, value: Any) -> None:
        if name in self._FIXED and getattr(self, "_configured", False):
            raise AttributeError(
                f"{type(self).__name__}.{name} is fixed at construction (the tick precomputes "
                "from it); build a new controller with the new setting"
            )
        super().__setattr__(name, value)

    # ------------------------------------------------------------------ the law
    def backstepping(
        self, y: np.ndarray, u: np.ndarray, eta: float, des: Desired
    ) -> dict[str, Any]:
        """e, s, z, ż, Λ, η̇ and V₁ of eqs. (14), (17)–(19) (see :mod:`nhmf.backstepping`)."""
        return self.law.evaluate(y, des.y, des.ud1, des.ud2, eta, u, self.gains.k0, self.k)

    def chained_state(self, q: np.ndarray, qdot: np.ndarray) -> dict[str, np.ndarray]:
        """y, u, R₂ and Ṙ₂ at (q, q̇)."""
        cons, ch = self.constraints, self.chained
        R = cons.R(q)
        Om = ch.omega1(q)
        v = cons.velocities(q, qdot)
        return {
            "y": ch.psi(q),
            "u": _checks.solve_small(Om, v),
            "R2": R @ Om,
            "R2_dot": cons.Rdot(q, qdot) @ Om + R @ ch.omega1_dot(q, qdot),
        }

    def regressor(
        self,
        q: np.ndarray,
        qdot: np.ndarray,
        z: np.ndarray,
        z_dot: np.ndarray,
        R2: np.ndarray,
        R2_dot: np.ndarray,
    ) -> np.ndarray:
        """Φ₁(y, ẏ, z, ż) = Φ(q, q̇, R₂z, R₂ż + Ṙ₂z) (times the basis P, if any)."""
        Phi = self.model.Phi(q, qdot, R2 @ z, R2 @ z_dot + R2_dot @ z)
        diag = getattr(self, "_basis_diag", None)
        if diag is not None:
            return Phi * diag
        return Phi if self.basis is None else Phi @ self.basis

    def initial_beta_hat(self) -> np.ndarray:
        """β̂(0) of the adaptive law, projected onto the adaptation box (empty when the
        controller does not adapt)."""
        if self.adaptation is None:
            return np.zeros(0)
        if self.adaptation.beta_hat0 is not None:
            start = self.adaptation.beta_hat0.copy()
        else:
            start = np.zeros(self.n_params) if self.beta0 is None else self.beta0.copy()
        return np.array(self.project(start))

    def project(self, beta_hat: np.ndarray) -> np.ndarray:
        """β̂ projected onto the adaptation box (identity without one)."""
        a = self.adaptation
        if a is None or (a.lower is None and a.upper is None):
            return beta_hat
        return box(
            beta_hat,
            a.lower if a.lower is not None else -np.inf,
            a.upper if a.upper is not None else np.inf,
        )

    def tick(
        self,
        t: float,
        q: np.ndarray,
        qdot: np.ndarray,
        eta: float,
        des: Desired,
        beta_hat: np.ndarray | None = None,
    ) -> Command:
        """Evaluate the law at time ``t`` [s] and state (q, q̇, η[, β̂]), by the objects'
        numeric methods (:meth:`_tick_reference`; it validates its input).

        The fast version of this tick (the same command to round-off) is
        :func:`nhmf.accel.fast_tick`'s, which the simulator asks for.
        """
        q, qdot = self._state(q, qdot, des)
        return self._tick_reference(t, q, qdot, eta, des, beta_hat)

    def _check_beta_hat(self, beta_hat: np.ndarray | None) -> None:
        """:class:`ShapeError` unless the adaptive law's β̂ has length l."""
        got = () if beta_hat is None else np.shape(beta_hat)
        if beta_hat is None or got != (self.n_params,):
            raise ShapeError("beta_hat", (self.n_params,), got)

    def _state(self, q: Any, qdot: Any, des: Desired) -> tuple[np.ndarray, np.ndarray]:
        """(q, q̇) as float arrays, or :class:`ShapeError` for q, q̇ or y_d of the wrong size."""
        if type(q) is not np.ndarray or q.dtype != np.float64:
            q = np.asarray(q, dtype=float)
        if type(qdot) is not np.ndarray or qdot.dtype != np.float64:
            qdot = np.asarray(qdot, dtype=float)
        shape = self._shapes
        if q.shape != shape[0] or qdot.shape != shape[0]:
            bad, arr = ("q", q) if q.shape != shape[0] else ("qdot", qdot)
            raise ShapeError(bad, shape[0], arr.shape)
        if np.shape(des.y) != shape[1]:
            raise ShapeError("des.y", shape[1], np.shape(des.y))
        return q, qdot

    def _tick_reference(
        self,
        t: float,
        q: np.ndarray,
        qdot: np.ndarray,
        eta: float,
        des: Desired,
        beta_hat: np.ndarray | None = None,
    ) -> Command:
        """:meth:`tick` through the objects' numeric methods (the reference path)."""
        cs, b = self.kinematic_loop(t, q, qdot, eta, des)
        u, R2 = cs["u"], cs["R2"]
        z, Lam = b["z"], b["Lambda"]
        ut = u - z
        Phi1 = self.regressor(q, qdot, z, b["z_dot"], R2, cs["R2_dot"])
        if self.adaptation is not None:
            self._check_beta_hat(beta_hat)
        r2ut = R2 @ ut
        rest = -self.K_e @ r2ut - R2 @ _checks.solve_small(R2.T @ R2, Lam)
        F, phi, beta_hat_dot = self._assemble(Phi1, r2ut, rest, beta_hat)
        return self._command(F, cs, b, extra={"phi": phi}, beta_hat_dot=beta_hat_dot)

    def _assemble(
        self, Phi1: np.ndarray, r2ut: np.ndarray, rest: np.ndarray, beta_hat: np.ndarray | None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        r"""The law's last step, from Φ₁ (N×l), R₂ũ (N) and the rest of eq. (15),
        ``rest`` = −K_e R₂ũ − R₂(R₂ᵀR₂)⁻¹Λ:

        .. math::

            w = \Phi_1^T R_2\tilde u,\quad
            \varphi = -\rho\,\frac{w}{\lVert w\rVert + \epsilon}\ (16),\quad
            F = \Phi_1\theta + \text{rest}\ (15),

        with θ = φ (the paper), β₀ + φ (a nominal β₀) or β̂ (Remark 4, then also
        β̂̇ = −Γ w).  Returns (F, φ, β̂̇ or None).  Both Python paths of :meth:`tick` end
        here; the compiled tick (:mod:`nhmf.native`) makes the same products in C around
        the C that :mod:`nhmf.fused` prints from :func:`robust_term`, and is tested
        against this method.
        """
        w = Phi1.T @ r2ut
        norm_w, eps = math.sqrt(float(w @ w)), self.gains.eps
        phi = robust_term(w, norm_w, self.gains.rho, eps) if norm_w + eps > 0 else 0.0 * w
        beta_hat_dot = None
        if self.adaptation is not None:
            theta = np.asarray(beta_hat, dtype=float)
            beta_hat_dot = -self.Gamma @ w
        else:
            theta = phi if self.beta0 is None else self.beta0 + phi
        return Phi1 @ theta + rest, phi, beta_hat_dot

    def kinematic_loop(
        self, t: float, q: np.ndarray, qdot: np.ndarray, eta: float, des: Desired
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """The chart check, :meth:`chained_state` and :meth:`backstepping` at (t, q, q̇, η)."""
        self.chained.check_chart(q, t=t)
        cs = self.chained_state(q, qdot)
        return cs, self.backstepping(cs["y"], cs["u"], eta, des)

    @staticmethod
    def _command(F: np.ndarray, cs: dict[str, np.ndarray], b: dict[str, Any], **kw: Any) -> Command:
        """A :class:`Command` from the reference path's chained state and embedded control."""
        return Command(
            F_motion=F,
            eta_dot=float(b["eta_dot"]),
            y=cs["y"],
            e=b["e"],
            s=b["s"],
            u=cs["u"],
            z=b["z"],
            z_dot=b["z_dot"],
            Lambda=b["Lambda"],
            V1=float(b["V1"]),
            R2=cs["R2"],
            **kw,
        )

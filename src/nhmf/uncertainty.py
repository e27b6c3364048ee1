r"""Parametric uncertainty: identifiable (base) parameters and the bound ρ.

Only some combinations of β act on a robot: the base parameters.  Stacking the
regressor at random states, Y = [Φ(q_k, q̇_k, v_k, a_k)]_k, its right singular vectors with
non-zero singular values span them:

.. math::

    \Phi\,\beta = \Phi\,P P^T \beta \quad\text{for all states},\qquad
    \beta_B = P^T \beta \in \mathbb{R}^{l_B},

so the controller can use Φ₁P and a bound ρ on ‖β_B‖ (or on ‖β_B − β_B0‖) instead of
the full ‖β‖, whose unidentifiable entries (I_xx of a planar base, …) would only inflate
the robust term.

A box of parameters, lower ≤ β ≤ upper, gives the guaranteed bound
ρ = max over the box of ‖Pᵀ(β − β₀)‖ ≤ ‖max(|lower − β₀|, |upper − β₀|)‖ (P has
orthonormal columns, so ‖Pᵀx‖ ≤ ‖x‖); :func:`rho_bound` returns that value, exactly
(the maximum of a convex function over a box is at a vertex) when at most
:data:`MAX_VERTEX_ENTRIES` entries vary, else the bound on the right.

Physical ranges (:class:`BodyRange`, :class:`ParameterRanges`) — mass, centre of mass,
inertia about the centre of mass, or one scale per body — map to such a box by interval
arithmetic on β_body = [m, m c, I_C + m(‖c‖²𝟙 − c cᵀ)] (Pinocchio's order
m, mc_x, mc_y, mc_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz about the body origin), and are
sampled (seeded) to make plants.
"""

from __future__ import annotations

import itertools
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import _checks
from .errors import RhoBoundWarning, SettingError
from .model import PARAMETER_NAMES, PlanarBaseModel

#: rho_bound enumerates the box's vertices when at most this many entries vary
MAX_VERTEX_ENTRIES = 14


def base_parameter_basis(
    model: PlanarBaseModel,
    *,
    samples: int = 40,
    seed: int = 0,
    constraints: Any = None,
    rtol: float = 1e-9,
) -> np.ndarray:
    """P (len(β) × l_B) with orthonormal columns spanning the identifiable parameters.

    States are random (seeded); with ``constraints`` the velocities are feasible
    (q̇ = R v, and the regressor is projected on the motion directions Rᵀ), which is what
    matters for a nonholonomic loop.
    """
    if samples < 1:
        raise SettingError(f"samples must be >= 1, got {samples}")
    rng = np.random.default_rng(seed)
    rows = []
    for _ in range(samples):
        q = rng.uniform(-3.0, 3.0, model.n)
        if constraints is not None:
            R = constraints.R(q)
            qd, vr, ar = (R @ rng.normal(size=R.shape[1]) for _ in range(3))
            rows.append(
                R.T
                @ model.Phi(q, qd, vr, ar + constraints.Rdot(q, qd) @ rng.normal(size=R.shape[1]))
            )
        else:
            qd, vr, ar = rng.normal(size=(3, model.n))
            rows.append(model.Phi(q, qd, vr, ar))
    Y = np.vstack(rows)
    _, sv, vt = np.linalg.svd(Y, full_matrices=False)
    rank = int(np.sum(sv > rtol * max(sv[0], 1e-300)))
    return np.ascontiguousarray(vt[:rank].T)


def rho_bound(
    lower: Any, upper: Any, *, basis: np.ndarray | None = None, beta0: Any = None
) -> float:
    """A guaranteed ρ ≥ ‖Pᵀ(β − β₀)‖ for every β in the box [lower, upper] (see module doc)."""
    lo, hi = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    if lo.shape != hi.shape or lo.ndim != 1:
        raise SettingError(
            f"lower and upper must be vectors of one length, got {lo.shape}, {hi.shape}"
        )
    lo = _checks.vector(lo, lo.size, "lower")
    hi = _checks.vector(hi, hi.size, "upper")
    if np.any(lo > hi):
        bad = np.flatnonzero(lo > hi).tolist()
        raise SettingError(f"lower > upper at entries {bad}")
    b0 = np.zeros(lo.size) if beta0 is None else _checks.vector(beta0, lo.size, "beta0")
    free = np.flatnonzero(hi > lo)
    norm_bound = float(np.linalg.norm(np.maximum(np.abs(lo - b0), np.abs(hi - b0))))
    if basis is None:
        return norm_bound
    P = _orthonormal_basis(basis, lo.size)
    if free.size > MAX_VERTEX_ENTRIES:  # centre + half-widths: ‖Pᵀ(c − β₀)‖ + Σ rᵢ‖Pᵢ‖
        c, r = (lo + hi) / 2, (hi - lo) / 2
        cheap = float(np.linalg.norm(P.T @ (c - b0)) + r @ np.linalg.norm(P, axis=1))
        return min(norm_bound, cheap)
    best = 0.0
    x = lo - b0
    for corner in itertools.product((0, 1), repeat=free.size):
        x[free] = np.where(np.array(corner, dtype=bool), hi[free], lo[free]) - b0[free]
        best = max(best, float(np.linalg.norm(P.T @ x)))
    return best


def _orthonormal_basis(basis: Any, rows: int) -> np.ndarray:
    """``basis`` as a finite rows×l matrix with orthonormal columns, or SettingError."""
    P = np.asarray(basis, dtype=float)
    if P.ndim != 2 or P.shape[0] != rows:
        raise SettingError(f"basis must be a {rows}×l matrix, got shape {P.shape}")
    if not np.all(np.isfinite(P)):
        raise SettingError("basis must be finite")
    if not np.allclose(P.T @ P, np.eye(P.shape[1]), atol=1e-8):
        raise SettingError(
            "basis must have orthonormal columns (PᵀP = I), e.g. base_parameter_basis"
        )
    return P


def box_in_basis(lower: Any, upper: Any, basis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    r"""The interval image of the box under Pᵀ: the smallest box holding Pᵀβ, β in the box.

    .. math:: l_B = P_+^T l + P_-^T u,\qquad u_B = P_+^T u + P_-^T l

    (P₊, P₋ the positive and negative parts of P).  For a selection matrix it is the
    selected entries' box.
    """
    lo, hi = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    P = np.asarray(basis, dtype=float)
    Pp, Pm = np.maximum(P, 0.0), np.minimum(P, 0.0)
    return Pp.T @ lo + Pm.T @ hi, Pp.T @ hi + Pm.T @ lo


def check_rho(rho: float, bound: float) -> None:
    """Warn :class:`RhoBoundWarning` (with the actual bound) when ρ < ``bound``."""
    if rho < bound * (1 - 1e-12):
        warnings.warn(RhoBoundWarning(rho, bound), stacklevel=2)


def _interval_mul(a: tuple[float, float], b: tuple[float, float]) -> tuple[float, float]:
    p = (a[0] * b[0], a[0] * b[1], a[1] * b[0], a[1] * b[1])
    return min(p), max(p)


def _interval_add(a: tuple[float, float], b: tuple[float, float]) -> tuple[float, float]:
    return a[0] + b[0], a[1] + b[1]


def _interval_sq(a: tuple[float, float]) -> tuple[float, float]:
    lo, hi = sorted((a[0] ** 2, a[1] ** 2))
    return (0.0 if a[0] <= 0.0 <= a[1] else lo), hi


def _body_intervals(
    m: tuple[float, float], com: Any, inertia: Any, Ic: np.ndarray
) -> list[tuple[float, float]]:
    """Intervals of one body's ten parameters (Pinocchio's order m, mc, Ixx, Ixy, Iyy, Ixz,
    Iyz, Izz about the body origin) from intervals of m, c (3) and diag I_C (3); the
    products of inertia about the COM are Ic's."""
    ci = [(float(com[0][i]), float(com[1][i])) for i in range(3)]
    sq = [_interval_sq(x) for x in ci]
    Id = [(float(inertia[0][i]), float(inertia[1][i])) for i in range(3)]

    def moment(i: int) -> tuple[float, float]:  # I_ii + m (c_j² + c_k²), j, k ≠ i
        j, k = (a for a in range(3) if a != i)
        return _interval_add(Id[i], _interval_mul(m, _interval_add(sq[j], sq[k])))

    def product(i: int, j: int) -> tuple[float, float]:  # I_ij − m c_i c_j
        lo, hi = _interval_mul(m, _interval_mul(ci[i], ci[j]))
        return Ic[i, j] - hi, Ic[i, j] - lo

    mc = [_interval_mul(m, x) for x in ci]
    return [m, *mc, moment(0), product(0, 1), moment(1), product(0, 2), product(1, 2), moment(2)]


def _pair(value: Any, size: int, name: str) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) of a range given as a pair, each a scalar (size 1) or a size-vector."""
    if value is None or isinstance(value, (str, bytes)) or len(value) != 2:
        raise SettingError(f"{name} must be a (lower, upper) pair, got {value!r}")
    lo = _checks.vector(np.ravel(value[0]), size, f"{name} lower")
    hi = _checks.vector(np.ravel(value[1]), size, f"{name} upper")
    if np.any(lo > hi):
        raise SettingError(
            f"{name}: lower > upper ({lo.tolist()} > {hi.tolist()} at entries "
            f"{np.flatnonzero(lo > hi).tolist()})"
        )
    return lo, hi


@dataclass(frozen=True)
class BodyRange:
    """Ranges of one body's inertial parameters (keyword-only; ``None``: keep nominal).

    ``mass`` (lower, upper) [kg]; ``com`` (lower, upper) 3-vectors [m], the centre of mass
    in the body frame; ``inertia`` (lower, upper) 3-vectors [kg m²], the diagonal
    (I_xx, I_yy, I_zz) of the inertia about the centre of mass in body axes (products of
    inertia stay nominal); or ``scale`` (lower, upper), one factor multiplying all ten of
    the body's nominal parameters (exclusive with the others).  Only positive
    semi-definiteness of the inertia is required (checked at the range's lower corner);
    the triangle inequalities (I_xx + I_yy ≥ I_zz, …) are the caller's to respect — planar
    motion does not see I_xx, I_yy.
    """

    body: str
    mass: Any = None
    com: Any = None
    inertia: Any = None
    scale: Any = None

    def __post_init__(self) -> None:
        if not isinstance(self.body, str):
            raise SettingError(f"body must be a body name, got {self.body!r}")
        if self.scale is not None and any(
            x is not None for x in (self.mass, self.com, self.inertia)
        ):
            raise SettingError(
                f"body {self.body!r}: give either scale or mass/com/inertia ranges, not both"
            )
        for name, size in (("mass", 1), ("com", 3), ("inertia", 3), ("scale", 1)):
            value = getattr(self, name)
            if value is None:
                continue
            lo, hi = _pair(value, size, f"{self.body}.{name}")
            if name in ("mass", "scale") and lo[0] < 0:
                raise SettingError(f"{self.body}.{name} must be >= 0, got lower = {lo[0]:g}")
            if name == "inertia" and np.any(lo < 0):
                raise SettingError(
                    f"{self.body}.inertia: moments about the centre of mass must be >= 0, "
                    f"got lower = {lo.tolist()}"
                )
            object.__setattr__(self, name, (lo, hi) if size == 3 else (float(lo[0]), float(hi[0])))


@dataclass(frozen=True)
class Payload:
    r"""An unknown point mass carried by one body (a gripper's load): ``mass`` (lower,
    upper) [kg], ≥ 0, at ``point`` [m] in the body's frame.  Its parameters add to the
    body's, linearly in the mass (Pinocchio's order, :data:`PARAMETER_NAMES`):

    .. math:: \pi_p = m_p\,[1,\ c,\ \lVert c\rVert^2 \mathbb{1} - c c^T],

    so the β box of :meth:`ParameterRanges.box` holds it exactly (an interval added)."""

    body: str
    mass: Any = (0.0, 1.0)
    point: Any = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if not isinstance(self.body, str):
            raise SettingError(f"payload body must be a body name, got {self.body!r}")
        lo, hi = _pair(self.mass, 1, "payload mass")
        if lo[0] < 0:
            raise SettingError(f"payload mass must be >= 0 kg, got lower = {lo[0]:g}")
        object.__setattr__(self, "mass", (float(lo[0]), float(hi[0])))
        c = _checks.vector(self.point, 3, "payload point")
        object.__setattr__(self, "point", tuple(float(x) for x in c))

    def parameters(self, mass: float) -> np.ndarray:
        """π_p of ``mass`` [kg] at :attr:`point` (10 entries)."""
        c = np.asarray(self.point)
        inertia = mass * (float(c @ c) * np.eye(3) - np.outer(c, c))
        return np.array([mass, *(mass * c), *inertia[np.tril_indices(3)]])


def nominal_com(model: Any, k: int) -> np.ndarray:
    """The centre of mass [m, in body ``k``'s frame] of the ``model``'s nominal body ``k``
    (its dynamic parameters π = β[10k : 10k + 10]: c = π[1:4] / π[0]); 0 for a massless
    body."""
    pi = model.beta[10 * k : 10 * k + 10]
    return pi[1:4] / pi[0] if pi[0] > 0 else np.zeros(3)


@dataclass(frozen=True)
class ParameterRanges:
    """Ranges on the physical parameters of some bodies of ``model`` (the nominal values).

    The other bodies keep their nominal parameters.  :meth:`box` is the β box (a guaranteed
    enclosure), :meth:`sample` draws plants, :meth:`rho` the bound for the robust law.
    ``joint_friction`` (lower, upper) > 0: one factor multiplying every entry of the
    model's joint friction [b; f] (:mod:`nhmf.friction`, the last entries of β), drawn
    like a body's ``scale``; None keeps them nominal.
    """

    model: PlanarBaseModel
    bodies: tuple[BodyRange, ...]
    joint_friction: Any = None
    payload: Payload | None = None
    """An unknown point mass on one body (:class:`Payload`), drawn after its body's range."""

    def __post_init__(self) -> None:
        if self.payload is not None:
            if not isinstance(self.payload, Payload):
                raise SettingError(
                    f"payload must be an nhmf.uncertainty.Payload, got {self.payload!r}"
                )
            if self.payload.body not in self.model.body_names:
                raise SettingError(
                    f"unknown payload body {self.payload.body!r}; bodies: "
                    f"{', '.join(self.model.body_names)}"
                )
        if self.joint_friction is not None:
            jf = getattr(self.model, "joint_friction", None)
            if jf is None:
                raise SettingError(
                    "joint_friction: the model has no joint friction (no <dynamics> on its "
                    "driven joints, or it is hidden from the controller)"
                )
            lo_f, hi_f = _pair(self.joint_friction, 1, "joint_friction")
            if not (0 < lo_f[0] <= hi_f[0]):
                raise SettingError(
                    f"joint_friction must be a (lower, upper) pair with 0 < lower <= upper, "
                    f"got {self.joint_friction!r}"
                )
            object.__setattr__(self, "joint_friction", (float(lo_f[0]), float(hi_f[0])))
        bodies = tuple(self.bodies)
        if not bodies or not all(isinstance(b, BodyRange) for b in bodies):
            raise SettingError("bodies must be a non-empty sequence of BodyRange")
        names = self.model.body_names
        seen = set()
        for b in bodies:
            if b.body not in names:
                raise SettingError(f"unknown body {b.body!r}; bodies: {', '.join(names)}")
            if b.body in seen:
                raise SettingError(f"body {b.body!r} has two ranges")
            seen.add(b.body)
            k = names.index(b.body)
            nominal = self.model.beta[10 * k : 10 * k + 10]
            if b.scale is None and nominal[0] == 0 and (b.mass is None or b.mass[0] == 0):
                if b.com is not None or b.inertia is not None:
                    raise SettingError(
                        f"body {b.body!r} is massless: give it a mass range > 0 before com/inertia"
                    )
            if b.inertia is not None:
                Ic = self._nominal_com_inertia(k)
                lo_I = Ic - np.diag(np.diag(Ic)) + np.diag(b.inertia[0])
                eig = np.linalg.eigvalsh(lo_I)
                if eig[0] < -1e-12:
                    raise SettingError(
                        f"body {b.body!r}: the inertia range's lower corner with the nominal "
                        f"products of inertia is not positive semi-definite (eigenvalues {eig.tolist()})"
                    )
        object.__setattr__(self, "bodies", bodies)

    @classmethod
    def scaled(
        cls, model: PlanarBaseModel, lower: float, upper: float, *, payload: Payload | None = None
    ) -> ParameterRanges:
        """Every body with mass scaled by one factor each in [lower, upper] (and a
        ``payload``)."""
        names = [n for k, n in enumerate(model.body_names) if model.beta[10 * k] > 0]
        bodies = tuple(BodyRange(n, scale=(lower, upper)) for n in names)
        if getattr(model, "joint_friction", None) is not None:  # and the joints' [b; f]
            return cls(model, bodies, joint_friction=(lower, upper), payload=payload)
        return cls(model, bodies, payload=payload)

    def _friction_slice(self) -> slice:
        """Where the joint friction's [b; f] sits in β (the end)."""
        return slice(10 * len(self.model.body_names), self.model.beta.size)

    def _nominal_com_inertia(self, k: int) -> np.ndarray:
        import pinocchio as pin

        pi = self.model.beta[10 * k : 10 * k + 10]
        if pi[0] == 0:
            return np.zeros((3, 3))
        return np.array(pin.Inertia.FromDynamicParameters(pi).inertia)

    def _nominal_com(self, k: int) -> np.ndarray:
        return nominal_com(self.model, k)

    @property
    def varied(self) -> tuple[str, ...]:
        """Names of the physical quantities that vary (columns of :meth:`sample`'s table)."""
        out: list[str] = []
        for b in self.bodies:
            if b.scale is not None:
                out.append(f"{b.body}.scale")
                continue
            if b.mass is not None:
                out.append(f"{b.body}.mass")
            for name, axes in (("com", "xyz"), ("inertia", ("Ixx", "Iyy", "Izz"))):
                rng = getattr(b, name)
                if rng is not None:
                    out += [
                        f"{b.body}.{name}.{a}"
                        for a, lo, hi in zip(axes, *rng, strict=True)
                        if hi > lo
                    ]
        if self.joint_friction is not None:
            out.append("joint_friction.scale")
        if self.payload is not None:
            out.append("payload.mass")
        return tuple(out)

    def box(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) of β over the ranges (interval arithmetic: it encloses every sample)."""
        lo, hi = self.model.beta.copy(), self.model.beta.copy()
        names = self.model.body_names
        for b in self.bodies:
            k = names.index(b.body)
            s = slice(10 * k, 10 * k + 10)
            nominal = self.model.beta[s]
            if b.scale is not None:
                a, c = b.scale[0] * nominal, b.scale[1] * nominal
                lo[s], hi[s] = np.minimum(a, c), np.maximum(a, c)
                continue
            m = b.mass if b.mass is not None else (float(nominal[0]),) * 2
            c0 = self._nominal_com(k)
            com = b.com if b.com is not None else (c0, c0)
            Ic = self._nominal_com_inertia(k)
            inert = b.inertia if b.inertia is not None else (np.diag(Ic), np.diag(Ic))
            ivals = _body_intervals(m, com, inert, Ic)
            lo[s] = [x[0] for x in ivals]
            hi[s] = [x[1] for x in ivals]
        if self.joint_friction is not None:
            fs = self._friction_slice()
            lo[fs], hi[fs] = self.joint_friction[0] * lo[fs], self.joint_friction[1] * hi[fs]
        if self.payload is not None:  # π_p is linear in m_p: its ends bound each entry
            k = names.index(self.payload.body)
            a, c = (self.payload.parameters(m) for m in self.payload.mass)
            s = slice(10 * k, 10 * k + 10)
            lo[s] += np.minimum(a, c)
            hi[s] += np.maximum(a, c)
        return lo, hi

    def sample(self, rng: np.random.Generator) -> tuple[np.ndarray, dict[str, float]]:
        """One β drawn uniformly in the physical ranges, and the drawn values by name."""
        import pinocchio as pin

        beta = self.model.beta.copy()
        names = self.model.body_names
        drawn: dict[str, float] = {}
        for b in self.bodies:
            k = names.index(b.body)
            s = slice(10 * k, 10 * k + 10)
            if b.scale is not None:
                f = float(rng.uniform(*b.scale))
                drawn[f"{b.body}.scale"] = f
                beta[s] = f * beta[s]
                continue
            m = float(rng.uniform(*b.mass)) if b.mass is not None else float(beta[s][0])
            c = rng.uniform(*b.com) if b.com is not None else self._nominal_com(k)
            Ic = self._nominal_com_inertia(k)
            if b.inertia is not None:
                Ic[np.diag_indices(3)] = rng.uniform(*b.inertia)
            if b.mass is not None:
                drawn[f"{b.body}.mass"] = m
            for name, axes, vals, rngs in (
                ("com", "xyz", c, b.com),
                ("inertia", ("Ixx", "Iyy", "Izz"), np.diag(Ic), b.inertia),
            ):
                if rngs is not None:
                    for a, v, lo, hi in zip(axes, vals, *rngs, strict=True):
                        if hi > lo:
                            drawn[f"{b.body}.{name}.{a}"] = float(v)
            if m == 0:
                beta[s] = 0.0
            else:
                beta[s] = np.asarray(pin.Inertia(m, np.asarray(c, float), Ic).toDynamicParameters())
        if self.joint_friction is not None:
            f = float(rng.uniform(*self.joint_friction))
            drawn["joint_friction.scale"] = f
            beta[self._friction_slice()] *= f
        if self.payload is not None:
            m_p = float(rng.uniform(*self.payload.mass))
            drawn["payload.mass"] = m_p
            k = names.index(self.payload.body)
            beta[10 * k : 10 * k + 10] += self.payload.parameters(m_p)
        return beta, drawn

    def rho(self, *, basis: np.ndarray | None = None, beta0: Any = None) -> float:
        """The guaranteed ρ ≥ ‖Pᵀ(β − β₀)‖ over the ranges (β₀, P in full-β coordinates)."""
        lo, hi = self.box()
        return rho_bound(lo, hi, basis=basis, beta0=beta0)

    def describe(self) -> dict[str, Any]:
        """JSON-friendly description of the ranges."""

        def conv(x: Any) -> Any:
            if x is None:
                return None
            return [np.asarray(v).tolist() for v in x]

        out: dict[str, Any] = {
            b.body: {k: conv(getattr(b, k)) for k in ("mass", "com", "inertia", "scale")}
            for b in self.bodies
        }
        if self.joint_friction is not None:
            out["joint_friction"] = {"scale": list(self.joint_friction)}
        if self.payload is not None:
            out["payload"] = {
                "body": self.payload.body,
                "mass": list(self.payload.mass),
                "point": list(self.payload.point),
            }
        return out


__all__ = [
    "MAX_VERTEX_ENTRIES",
    "PARAMETER_NAMES",
    "BodyRange",
    "ParameterRanges",
    "Payload",
    "base_parameter_basis",
    "box_in_basis",
    "check_rho",
    "rho_bound",
]

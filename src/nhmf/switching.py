r"""Chart switching: the forward chart re-anchored along the desired heading.

One chained-form chart cannot hold every path.  The ``forward`` chart of a planar base
(y₁ = x, y₂ = y, y₃ = tan ψ, …: the unicycle, the knife edge, the car, the trailers) needs
|ψ| < π/2; the ``heading`` chart (y₁ = ψ) needs ψ̇ ≠ 0.  A figure-eight, or a closed path
that turns through 2π one way and back, has neither.  This module re-anchors the forward
chart along the way.

**Rotation invariance.**  For a base on flat ground with vertical gravity, let T_α act on
q = (x, y, θ, q₄ …) by

.. math::

    T_\alpha q = (\mathrm R(-\alpha)(x, y),\ \theta - \alpha,\ q_4, …),\qquad
    \mathrm{d}T_\alpha = \mathrm{diag}(\mathrm R(-\alpha), 1, I),

the other coordinates (steering, hitch and wheel angles) being relative ones.  Then
D(T q) = dT D(q) dTᵀ, C(T q, dT q̇) = dT C(q, q̇) dTᵀ, G(T q) = dT G(q), J(T q) =
J(q) dTᵀ, R(T q) = dT R(q) and B(T q) = dT B(q): the world rotated by α is the same
plant (the same v, τ and λ; tested as identities in ``tests/test_switching.py``).  So the
chart *anchored at heading α*, Ψ_α = Ψ ∘ T_α, is the forward chart in the world rotated
by α, valid on |ψ − α| < π/2, and the closed loop on a segment is the existing loop
(compiled included) run on T_α q and the rotated path, its records rotated back.

**The plan** (before the run, from the desired heading ψ_d(t) = atan2(ẏ_d, ẋ_d) of the
flat-output point, unwrapped): α₀ = ψ_d(0); at the first step where |ψ_d − α| ≥ π/3
(:data:`THRESHOLD`) the chart is re-anchored at α = ψ_d(t_k).  After a switch
|ψ_d − α| = 0, so the heading must turn another π/3 before the next: a dwell time
≥ (π/3) / max|ψ̇_d|.  A path that stops or reverses (u_d1 = 0 in every chart) is refused
before the run, with the first time and place.

**What holds.**  Between switches the chart holds the desired path with margin
π/2 − π/3 = π/6 in heading and u_d1 = |ṗ_d| cos(ψ_d − α) ≥ |ṗ_d|/2 (Assumption A1 with
the path's speed), so the paper's guarantee applies on each segment: V (24) does not
increase beyond its robust bound and decays.  At a switch the state does not move: the
chained error e = Ψ_α(q) − Ψ_α(q_d) maps through Ψ_new ∘ Ψ_old⁻¹, a diffeomorphism
whose derivative is bounded on the region |ψ − α| ≤ π/3 + margin (positions rotate
isometrically, tan ψ' has slope 1/cos² ≤ 4 at π/3), so V_after ≤ c·V_before with c
bounded over the region; the controller's η and β̂ carry over.  With the dwell time
the decay between switches beats the bounded jump (a dwell-time argument); each
switch's V_before and V_after are recorded in ``meta["chart_switches"]``.

Where the jump comes from: V = V₁ + ½ xᵀ D x with x = R₂(u − z).  V₁ (the chained errors
and η) changes by a factor of order 1 (the positions rotate, tan's slope drops from 4
to 1), but the embedded control z (17) is chart-dependent — it holds terms k·u_d1·e —
so the velocity error u − z of the new chart is O(k²·|e|) where the old one had been
driven small: V_after ≤ c·V_before with c the largest generalized eigenvalue of the
two Hessians of V at the desired state (:func:`jump_constant`; both V vanish there).
It grows with the gains and the speed: tiago on the figure-eight (k = 5, 0.3 m/s) c ≈
75–96 (measured V_after/V_before ≤ 90), on the rounded square (0.7 m/s) c ≈ 300–430
(measured ≤ 300); the car (soft gains k = 1, 1 m/s): measured ≤ 25.  The decay between switches
(≥ 1.07 s apart on tiago's figure-eight) still wins: the error after 10 s stays below
5·10⁻⁴ m through every switch (``tests/test_switching.py``).
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np

from .arm import ArmMotion, ArmTrajectory
from .errors import ChartError, SettingError, SimulationDivergedError, TrajectoryError
from .trajectory import Desired, SampleBlock, Trajectory

#: re-anchor when the desired heading is this far [rad] from the chart's anchor (< π/2)
THRESHOLD = math.pi / 3
#: a path whose speed falls below this fraction of its peak "stops" (Assumption A1)
STOP_FRACTION = 0.05
#: the planning grid when no step is given [s]
PLAN_DT = 1e-3


# ------------------------------------------------------------------ T_α
def rotate(q: Any, alpha: float) -> np.ndarray:
    """T_α q (module docstring) of a configuration or of rows of them (..., n), a copy."""
    out = np.array(q, dtype=float, copy=True)
    c, s = math.cos(alpha), math.sin(alpha)
    x, y = out[..., 0].copy(), out[..., 1].copy()
    out[..., 0] = c * x + s * y
    out[..., 1] = -s * x + c * y
    out[..., 2] = out[..., 2] - alpha
    return out


def rotate_velocity(qdot: Any, alpha: float) -> np.ndarray:
    """dT_α q̇ (also the covector rule for a generalized force: dT_α is orthogonal)."""
    out = np.array(qdot, dtype=float, copy=True)
    c, s = math.cos(alpha), math.sin(alpha)
    x, y = out[..., 0].copy(), out[..., 1].copy()
    out[..., 0] = c * x + s * y
    out[..., 1] = -s * x + c * y
    return out


def _dT(n: int, alpha: float) -> np.ndarray:
    T = np.eye(n)
    c, s = math.cos(alpha), math.sin(alpha)
    T[:2, :2] = [[c, s], [-s, c]]
    return T


def planar_symmetry_error(cons: Any, *, seed: int = 0, trials: int = 4) -> float:
    """The largest of ‖J(T q) − J(q) dTᵀ‖, ‖R(T q) − dT R(q)‖, ‖B(T q) − dT B(q)‖ over
    seeded random (q, α): ~1e-15 for a planar base, O(1) for kinematics that are not
    invariant under rotations of the world (the abstract ``chain-n`` systems)."""
    rng = np.random.default_rng(seed)
    worst = 0.0
    for _ in range(trials):
        q = rng.uniform(-1.0, 1.0, cons.n)
        a = float(rng.uniform(-math.pi, math.pi))
        T, qr = _dT(cons.n, a), rotate(q, a)
        for lhs, rhs in (
            (cons.J(qr), cons.J(q) @ T.T),
            (cons.R(qr), T @ cons.R(q)),
            (cons.B(qr), T @ cons.B(q)),
        ):
            worst = max(worst, float(np.max(np.abs(lhs - rhs))))
    return worst


def require_planar(cons: Any, what: str) -> None:
    """:class:`SettingError` unless ``cons`` is invariant under T_α (a planar base)."""
    if cons.n < 3 or planar_symmetry_error(cons) > 1e-9:
        raise SettingError(
            f"{what} needs chart switching, which needs a base whose kinematics are the same "
            "in a rotated world (q = x, y, theta, relative angles); this system's are not: "
            "use circle or lane-change"
        )


# ------------------------------------------------------------------ the world path
class PathJets:
    """The desired path of the chained form's flat-output point in the world: ``jets(ts,
    K)`` = (X, Y), each (K + 1, len(ts)), the derivatives 0…K of x_d(t), y_d(t)."""

    def __init__(
        self,
        jets: Callable[[np.ndarray, int], tuple[np.ndarray, np.ndarray]],
        *,
        order: int,
        source: str,
    ) -> None:
        self._jets = jets
        self.order = order
        """The highest derivative available."""
        self.source = source

    def jets(self, ts: Any, K: int) -> tuple[np.ndarray, np.ndarray]:
        if K > self.order:
            raise TrajectoryError(
                f"{self.source}: the law needs derivatives up to {K}, the path has {self.order}"
            )
        ts = np.atleast_1d(np.asarray(ts, dtype=float))
        return self._jets(ts, K)

    @classmethod
    def from_sympy(cls, x: Any, y: Any, t: Any, *, order: int, source: str) -> PathJets:
        """x_d(t), y_d(t) given as sympy expressions in ``t`` (derivatives exact)."""
        import sympy as sp

        exprs = [sp.diff(e, t, k) for e in (x, y) for k in range(order + 1)]
        fn = sp.lambdify([t], exprs, "numpy", cse=True)

        def jets(ts: np.ndarray, K: int) -> tuple[np.ndarray, np.ndarray]:
            vals = [np.broadcast_to(np.asarray(v, dtype=float), ts.shape) for v in fn(ts)]
            return np.array(vals[: K + 1]), np.array(vals[order + 1 : order + 2 + K])

        return cls(jets, order=order, source=source)

    @classmethod
    def from_samples(cls, path: Any, *, order: int, smoothing: float = 0.0) -> PathJets:
        """Splines of degree ``order`` + 1 through a :class:`~nhmf.trajectory.PathSamples`
        (the splines of :meth:`~nhmf.trajectory.FlatTrajectory.from_samples`)."""
        from .trajectory import _Spline

        if path.t.size < order + 2:
            raise TrajectoryError(
                f"{path.source}: {path.t.size} samples are too few for a degree-{order + 1} "
                f"spline: give at least {order + 2}"
            )
        sx = _Spline(path.t, path.x, order + 1, smoothing)
        sy = _Spline(path.t, path.y, order + 1, smoothing)

        def jets(ts: np.ndarray, K: int) -> tuple[np.ndarray, np.ndarray]:
            return sx.jets(ts, K), sy.jets(ts, K)

        return cls(jets, order=order, source=str(path.source))


def figure_eight(radius: float, speed: float, *, order: int) -> PathJets:
    r"""The lemniscate of Gerono with half-width a = ``radius`` [m] and mean path speed
    v = ``speed`` [m/s]:

    .. math::

        x = a \sin\omega t,\qquad y = \tfrac a2 \sin 2\omega t,\qquad
        \omega = \frac{2\pi v}{L},\ L = a\int_0^{2\pi}\!\sqrt{\cos^2 s + \cos^2 2s}\,ds ,

    smooth and forward everywhere (its speed a ω √(cos²ωt + cos²2ωt) stays within
    [0.66, 1.42] a ω), heading 45° at the start, an inflection at each crossing."""
    import sympy as sp

    a, v = float(radius), float(speed)
    s = np.linspace(0.0, 2 * math.pi, 200_001)
    lap = a * float(np.trapezoid(np.sqrt(np.cos(s) ** 2 + np.cos(2 * s) ** 2), s))
    w = 2 * math.pi * v / lap
    t = sp.Symbol("t", real=True)
    return PathJets.from_sympy(
        a * sp.sin(w * t), a / 2 * sp.sin(2 * w * t), t, order=order, source="figure-eight"
    )


# ------------------------------------------------------------------ the plan
def heading(path: PathJets, ts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(ψ_d unwrapped, |ṗ_d|, ψ̇_d) of the path at the times ``ts``."""
    X, Y = path.jets(ts, 2)
    speed = np.hypot(X[1], Y[1])
    with np.errstate(all="ignore"):
        rate = (X[1] * Y[2] - Y[1] * X[2]) / speed**2
    return np.unwrap(np.arctan2(Y[1], X[1])), speed, rate


def check_moving(path: PathJets, ts: np.ndarray, *, fraction: float = STOP_FRACTION) -> None:
    """:class:`TrajectoryError` at the first time the path stops (speed < ``fraction`` ×
    its peak) or reverses (its velocity flips), with the place (x, y) rounded."""
    X, Y = path.jets(ts, 1)
    speed = np.hypot(X[1], Y[1])
    peak = float(np.max(speed)) if speed.size else 0.0
    slow = speed < fraction * peak if peak > 0 else np.ones(speed.shape, bool)
    flip = np.zeros(speed.shape, bool)
    flip[1:] = X[1][:-1] * X[1][1:] + Y[1][:-1] * Y[1][1:] < 0
    bad = slow | flip
    if bad.any():
        i = int(np.argmax(bad))
        # a reversal: the flip in the slow stretch that starts at i (u_d1 = 0 there in
        # every chart); else the path stops at i
        end = i + int(np.argmax(~slow[i:])) if (~slow[i:]).any() else speed.size
        flips = np.flatnonzero(flip[i : max(end, i + 1)])
        j = i + int(flips[0]) if flips.size else i
        what = (
            f"reverses at t = {ts[j]:.4g} s, (x, y) = ({X[0][j]:.4g}, {Y[0][j]:.4g}) m "
            f"(slower than {fraction:g} x its peak speed {peak:.3g} m/s from t = {ts[i]:.4g} s)"
            if flips.size
            else f"stops at t = {ts[i]:.4g} s, (x, y) = ({X[0][i]:.4g}, {Y[0][i]:.4g}) m "
            f"(speed {speed[i]:.3g} m/s < {fraction:g} x its peak {peak:.3g})"
        )
        raise TrajectoryError(
            f"{path.source}: the path {what}: the chained-form law needs the base to keep "
            "moving forward (u_d1 != 0 in every chart); slow it down smoothly without "
            "stopping, or split the run there"
        )


def plan(psi: np.ndarray, *, threshold: float = THRESHOLD) -> list[tuple[int, float]]:
    """The switches [(k, α_k)] on a grid of desired headings ``psi`` (unwrapped): (0,
    ψ[0]) first, then the first k where |ψ[k] − α| ≥ ``threshold``, α ← ψ[k], and so on."""
    if not 0 < threshold < math.pi / 2:
        raise SettingError(f"threshold must be in (0, pi/2) rad; got {threshold!r}")
    out = [(0, float(psi[0]))]
    k = 0
    while True:
        alpha = out[-1][1]
        far = np.flatnonzero(np.abs(psi[k + 1 :] - alpha) >= threshold)
        if not far.size:
            return out
        k = k + 1 + int(far[0])
        out.append((k, float(psi[k])))


# ------------------------------------------------------------------ trajectories
def _position_chain(n: int, module: str) -> tuple[int, Callable[..., Any]]:
    from .trajectory import _flat_chain_from_path

    return _flat_chain_from_path(n, "position", 0.0, module)


class AnchoredTrajectory(Trajectory):
    """The path in the chart anchored at ``alpha`` (the world rotated by α), time shifted
    by ``t0`` [s] (its t = 0 is the path's t0): the chain (12) of the rotated flat
    outputs, in ``chained`` (a forward chart: y₁, y₂ = the flat-output point)."""

    def __init__(self, path: PathJets, chained: Any, *, alpha: float, t0: float = 0.0) -> None:
        self.path, self.chained = path, chained
        self.n = int(chained.n)
        self.alpha, self.t0 = float(alpha), float(t0)
        self._K, self._fn = _position_chain(self.n, "numpy")

    def sample_block(self, ts: np.ndarray) -> SampleBlock:
        ts = np.atleast_1d(np.asarray(ts, dtype=float))
        X, Y = self.path.jets(ts + self.t0, self._K)
        c, s = math.cos(self.alpha), math.sin(self.alpha)
        with np.errstate(all="ignore"):  # at() reports what is not finite
            vals = self._fn(list(c * X + s * Y), list(-s * X + c * Y), 0.0)
            rows = np.stack(
                [np.broadcast_to(np.asarray(v, dtype=float), ts.shape) for v in vals], 1
            )
        return SampleBlock(rows)

    def at(self, t: float) -> Desired:
        row = self.sample_block(np.array([float(t)])).rows[0]
        n = self.n
        if not np.all(np.isfinite(row)):
            raise TrajectoryError(
                f"{self.path.source}: the sample at t = {self.t0 + float(t):.6g} s is not finite "
                f"in the chart anchored at {self.alpha:.4g} rad"
            )
        y = row[:n].copy()
        return Desired(
            y=y,
            ud1=row[n : 2 * n].copy(),
            ud2=row[2 * n :].copy(),
            q=self.chained.psi_inv(y),
            alpha=self.alpha,
        )


class SwitchedTrajectory(Trajectory):
    """A path tracked in the forward chart re-anchored along its heading (module
    docstring).  ``at(t)`` gives y_d, u_d in the chart active at t (``Desired.alpha`` its
    anchor) and q_d in the world; :func:`nhmf.simulate.simulate` runs it segment by
    segment through :meth:`simulate_segments` (:func:`simulate_switched`)."""

    def __init__(
        self,
        path: PathJets,
        chained: Any,
        *,
        t_end: float,
        name: str,
        threshold: float = THRESHOLD,
        fraction: float = STOP_FRACTION,
    ) -> None:
        self.path, self.chained, self.name = path, chained, name
        self.n = int(chained.n)
        self.t_end = float(t_end)
        self.threshold = float(threshold)
        K, _ = _position_chain(self.n, "math")
        if path.order < K:
            raise TrajectoryError(
                f"{path.source}: the n = {self.n} law needs derivatives up to {K}"
            )
        grid = np.arange(0, math.floor(self.t_end / PLAN_DT + 1e-9) + 1) * PLAN_DT
        check_moving(path, grid, fraction=fraction)
        self._plans: dict[tuple[float, int], list[tuple[int, float]]] = {}
        self.switches = [(k * PLAN_DT, a) for k, a in self.plan(PLAN_DT)]
        """[(t_k [s], α_k [rad])] on the planning grid (the first: t = 0, α₀)."""
        self.chart = (
            f"forward chart re-anchored along the desired heading (|psi - alpha| < pi/2, "
            f"switch at {self.threshold:.4g} rad)"
        )

    def simulate_segments(self, plant: Any, controller: Any, **kwargs: Any) -> Any:
        """The closed loop on this path, chart by chart (:func:`simulate_switched`; the
        keywords of :func:`nhmf.simulate.simulate`).  :func:`~nhmf.simulate.simulate`
        hands a trajectory that has this method to it, so the loop does not import the
        switching that imports the loop."""
        return simulate_switched(plant, controller, self, **kwargs)

    def plan(self, dt: float, steps: int | None = None) -> list[tuple[int, float]]:
        """The switches [(step k, α_k)] on the step grid t_k = k·dt (through ``steps``,
        default the horizon): :func:`plan` of the desired heading there."""
        if steps is None:
            steps = math.ceil(self.t_end / dt - 1e-9)
        key = (float(dt), int(steps))
        if key not in self._plans:
            psi, _, _ = heading(self.path, np.arange(steps + 1) * dt)
            self._plans[key] = plan(psi[:-1] if steps > 0 else psi, threshold=self.threshold)
        return self._plans[key]

    def dwell_bound(self) -> float:
        """(threshold) / max|ψ̇_d| [s]: no two switches come closer."""
        grid = np.arange(0, math.floor(self.t_end / PLAN_DT + 1e-9) + 1) * PLAN_DT
        _, _, rate = heading(self.path, grid)
        peak = float(np.max(np.abs(rate)))
        return math.inf if peak == 0 else self.threshold / peak

    def alpha_at(self, t: float) -> float:
        """The anchor of the chart active at ``t`` (on the planning grid)."""
        times = [s[0] for s in self.switches]
        return self.switches[max(bisect.bisect_right(times, float(t) + 1e-12) - 1, 0)][1]

    def segment(self, alpha: float, t0: float) -> AnchoredTrajectory:
        """The path in the chart anchored at ``alpha``, from t0 [s]."""
        return AnchoredTrajectory(self.path, self.chained, alpha=alpha, t0=t0)

    def at(self, t: float) -> Desired:
        alpha = self.alpha_at(t)
        d = AnchoredTrajectory(self.path, self.chained, alpha=alpha).at(t)
        q = d.q
        if q is not None:
            q = rotate(q, -alpha)
        return replace(d, q=q)


# ------------------------------------------------------------------ V at a switch
def lyapunov(
    controller: Any, model: Any, trajectory: SwitchedTrajectory, alpha: float, t: float,
    q: Any, qdot: Any, eta: float,
) -> float:  # fmt: skip
    """V (24) of the world state (q, q̇, η) at time t [s] in the chart anchored at
    ``alpha`` (what the loop records there, :func:`nhmf.simulate.lyapunov`)."""
    from .simulate import lyapunov as V

    qr, qdr = rotate(q, alpha), rotate_velocity(qdot, alpha)
    des = trajectory.segment(alpha, 0.0).at(t)
    cmd = controller.tick(t, qr, qdr, eta, des)
    return V(cmd, model.D(qr))


def jump_constant(
    controller: Any, model: Any, trajectory: SwitchedTrajectory, alpha_old: float,
    alpha_new: float, t: float, *, h: float = 1e-4,
) -> float:  # fmt: skip
    """c of V_after ≤ c·V_before near the desired state at a switch at t [s]: the largest
    generalized eigenvalue of the Hessians of V_new and V_old in ξ = (δq, δv, δη) about
    (q_d, q̇_d, 0) (both vanish there), by central differences of step ``h``."""
    from scipy.linalg import eigh

    cons = controller.constraints
    des = trajectory.segment(alpha_new, 0.0).at(t)
    qd = rotate(des.q, -alpha_new)
    # a base carrying an arm (nhmf.arm.ArmConstraints): the base's desired velocities from
    # its chained inputs, the arm's its desired joint rates (T_alpha leaves them alone)
    base = getattr(cons, "base", cons)
    nb = base.n
    R2 = base.R(qd[:nb]) @ trajectory.chained.omega1(rotate(qd, alpha_new)[:nb])
    vd = np.concatenate(
        [
            base.velocities(qd[:nb], R2 @ np.array([des.ud1[0], des.ud2[0]])),
            np.asarray(getattr(des, "qa_dot", np.zeros(0)), dtype=float),
        ]
    )
    n, p = cons.n, cons.p
    dim = n + p + 1

    def hessian(alpha: float) -> np.ndarray:
        def f(xi: np.ndarray) -> float:
            q = qd + xi[:n]
            qdot = cons.R(q) @ (vd + xi[n : n + p])
            return lyapunov(controller, model, trajectory, alpha, t, q, qdot, float(xi[-1]))

        H = np.zeros((dim, dim))
        E = np.eye(dim) * h
        for i in range(dim):
            for j in range(i, dim):
                H[i, j] = H[j, i] = (
                    f(E[i] + E[j]) - f(E[i] - E[j]) - f(E[j] - E[i]) + f(-E[i] - E[j])
                ) / (4 * h * h)
        return H

    return float(eigh(hessian(alpha_new), hessian(alpha_old), eigvals_only=True)[-1])


# ------------------------------------------------------------------ the closed loop
def simulate_switched(
    plant: Any,
    controller: Any,
    trajectory: SwitchedTrajectory,
    *,
    q0: Any,
    qdot0: Any = None,
    eta0: float = 0.0,
    lambda_d: Any = 0.0,
    options: Any = None,
    progress: Callable[[float], None] | None = None,
    meta: dict[str, Any] | None = None,
) -> Any:
    """:func:`nhmf.simulate.simulate` of a :class:`SwitchedTrajectory`: one run of the
    existing loop per segment of the plan on T_α q and the rotated path; the records
    rotated back to the world (q, q_d, q̇; a generalized force τ), y, y_d, u, u_d, z in
    each time's chart; η and β̂ carried over; ``meta["chart_switches"]`` = [{t, alpha,
    V_before, V_after}] (COMMON schema) and ``meta["chart_anchor"]`` = α₀."""
    from . import _checks
    from .results import Results
    from .simulate import Actuation, ForceFeedback, SimOptions, check_memory, simulate

    opts = options or SimOptions()
    if ForceFeedback(opts.force_feedback) is ForceFeedback.SENSOR:
        raise SettingError(
            "chart switching carries the controller's state from chart to chart, not a force "
            "sensor's: use force_feedback='exact' for a switched trajectory"
        )
    cons = controller.constraints
    n = cons.n
    require_planar(cons, f"the trajectory {trajectory.name!r}")
    q = _checks.vector(q0, n, "q0")
    qd = np.zeros(n) if qdot0 is None else _checks.vector(qdot0, n, "qdot0")
    adaptive = getattr(controller, "adaptation", None) is not None
    wheels = Actuation(opts.actuation) is Actuation.WHEELS
    check_memory(
        opts, n=n, m=cons.m, inputs=cons.r if wheels else n,
        params=controller.n_params if adaptive else 0,
    )  # fmt: skip
    dt = opts.dt
    steps = math.ceil(opts.t_end / dt - 1e-9)
    switches = trajectory.plan(dt, steps)
    bounds = [k for k, _ in switches[1:]] + [steps]
    eta, beta_hat = float(eta0), None
    parts: list[Results] = []
    record: list[dict[str, float]] = []
    wall = cpu = 0.0
    compiled = 0
    for (k0, alpha), k1 in zip(switches, bounds, strict=True):
        sub = replace(opts, t_end=(k1 - k0) * dt)
        report = None
        if progress is not None:

            def report(f: float, k0: int = k0, k1: int = k1) -> None:
                progress((k0 + f * (k1 - k0)) / max(steps, 1))

        try:
            res = simulate(
                plant,
                controller,
                trajectory.segment(alpha, k0 * dt),
                q0=rotate(q, alpha),
                qdot0=rotate_velocity(qd, alpha),
                eta0=eta,
                beta_hat0=beta_hat,
                lambda_d=lambda_d,
                options=sub,
                progress=report,
            )
        except SimulationDivergedError as exc:  # in world time and the world frame
            state = dict(exc.last_state)
            if "q" in state:
                state["q"] = rotate(np.asarray(state["q"]), -alpha).tolist()
            if "t" in state:
                state["t"] = k0 * dt + float(state["t"])
            raise SimulationDivergedError(
                k0 * dt + exc.t, state, f"in the chart anchored at {alpha:.4g} rad"
            ) from exc
        except ChartError as exc:
            raise ChartError(
                f"{exc}; in the chart anchored at alpha = {alpha:.4g} rad from t = "
                f"{k0 * dt:.6g} s (times from that start, q in the world rotated by alpha)"
            ) from exc
        res.q, res.q_d = rotate(res.q, -alpha), rotate(res.q_d, -alpha)
        res.qdot = rotate_velocity(res.qdot, -alpha)
        if not wheels:  # the generalized force F: dT is orthogonal, F = dTᵀ F'
            res.tau = rotate_velocity(res.tau, -alpha)
        wall += float(res.meta.get("wall_time_s", 0.0))
        cpu += float(res.meta.get("cpu_time_s", 0.0))
        compiled += int(res.meta.get("compiled_loop", 0))
        if parts:
            record.append(
                {
                    "t": k0 * dt,
                    "alpha": alpha,
                    "V_before": float(parts[-1].V[-1]),
                    "V_after": float(res.V[0]),
                }
            )
            parts[-1] = _head(parts[-1])  # its last row is the new segment's first state
        parts.append(res)
        q, qd, eta = res.q[-1].copy(), res.qdot[-1].copy(), float(res.eta[-1])
        if adaptive:
            beta_hat = res.beta_hat[-1].copy()
    first = parts[0]
    arrays = {
        name: np.concatenate([getattr(p, name) for p in parts])
        for name in (
            "q", "q_d", "qdot", "y", "y_d", "u", "u_d", "z", "eta", "tau",
            "lambda_", "lambda_d", "V", "V1", "beta_hat",
        )
    }  # fmt: skip
    total = arrays["q"].shape[0]
    info = {
        **first.meta,
        "t_end": opts.t_end,
        "wall_time_s": wall,
        "cpu_time_s": cpu,
        "compiled_loop": compiled,
        **(meta or {}),
        "chart": trajectory.chart,
        "chart_anchor": switches[0][1],
        "chart_switches": record,
        "chart_threshold": trajectory.threshold,
    }
    if "torque_limits" in info:
        limits = np.asarray(info["torque_limits"])
        info["saturated_fraction"] = (
            (np.abs(arrays["tau"]) >= limits * (1 - 1e-12)).mean(axis=0).tolist()
        )
    return Results(t=np.arange(total) * dt, meta=info, **arrays)


def _head(res: Any) -> Any:
    """``res`` without its last row."""
    from .results import ARRAYS

    for name in ARRAYS:
        setattr(res, name, getattr(res, name)[:-1])
    return res


# ------------------------------------------------------------------ a mobile manipulator
# (here, not in nhmf.arm: the arm's law is what the loop accelerates, and this module
# runs the loop, so nhmf.arm must not import it)
def arm_trajectory(base: Trajectory, motion: ArmMotion) -> ArmTrajectory:
    """The base's trajectory with the arm's motion: an :class:`ArmSwitchedTrajectory`
    when the base's path switches charts, else an :class:`ArmTrajectory`."""
    if isinstance(base, SwitchedTrajectory):
        return ArmSwitchedTrajectory(base, motion)
    return ArmTrajectory(base, motion)


class ArmSwitchedTrajectory(ArmTrajectory, SwitchedTrajectory):
    r"""A base path tracked in the re-anchored forward chart (:mod:`nhmf.switching`) with
    the arm's motion.

    The chart switch rotates the base's world coordinates only: T_α acts on (x, y, θ)
    and leaves the arm's joint coordinates — relative angles and strokes — and their
    desired motion q_a,d(t) alone, dT_α = diag(R(−α), 1, I).  The arm's bodies ride on
    the base, gravity is vertical, so D, C, G of the whole robot are T_α-equivariant as
    the base's are (D(T q) = dT D dTᵀ, C(T q, dT q̇) = dT C dTᵀ, G(T q) = dT G), and so
    are J = [J_b 0], R and B (their arm blocks are the identity, untouched by dT):
    the chart anchored at α is the loop of :class:`ArmMotionForceController` in the
    world rotated by α, and the switching argument of :mod:`nhmf.switching` carries over.
    At a switch only the base's part of V changes: e_a and ũ_a = q̇_a − z_a are the same
    in every chart, V₁'s base part and the base rows of ũ change as for the base alone
    (``tests/test_arm.py`` checks the identities and the bound V_after ≤ c·V_before).

    ``plan``, ``switches``, ``threshold``, ``dwell_bound`` and ``alpha_at`` are the base
    path's; :meth:`segment` adds the arm's motion on the segment's clock."""

    def __init__(self, base: Any, motion: ArmMotion) -> None:
        ArmTrajectory.__init__(self, base, motion)
        self.path, self.t_end, self.threshold = base.path, base.t_end, base.threshold
        self._plans, self.switches, self.chart = base._plans, base.switches, base.chart

    def segment(self, alpha: float, t0: float) -> ArmTrajectory:  # type: ignore[override]
        """The base's path in the chart anchored at ``alpha`` from t0 [s], with the arm's
        desired motion from t0."""
        base: Any = self.base
        return ArmTrajectory(base.segment(alpha, t0), self.motion, t0=t0)

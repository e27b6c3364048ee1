r"""Built-in nonholonomic systems, defined symbolically and compiled once.

A :class:`SystemSpec` gives, in sympy, the world coordinates q, the constraint matrix
J(q), the null-space basis R(q) (J R = 0), the input matrix B(q), the chained-form map
y = Ψ(q) with its inverse, and the chart on which Ψ is a diffeomorphism.  Everything else
is derived: Ṙ, Ω₁ = [[∂Ψ₁/∂q R], [∂Ψ_n/∂q R]]⁻¹ (so that u₁ = ẏ₁, u₂ = ẏ_n, eq. (9)),
Ω̇₁, and the desired chained values from a jet of q_d(t).  For cars and trailers Ψ comes
from the flat output (x, y) of the last axle by Sørdalen's construction
y_{j+1} = L_{g₁}y_j / L_{g₁}y₁.

Systems (q, n, chart):

- ``trolley`` — the paper's Sec. IV robot (forward = body +y), q = (x, y, θ), n = 3,
  Ψ of eq. (36): global.
- ``knife-edge`` — a blade / x-forward unicycle, q = (x, y, θ), n = 3,
  Ψ = (x, y, tan θ): |θ| < π/2.
- ``car`` — rear-wheel drive, front steering, wheelbase ℓ, q = (x, y, θ, φ) with (x, y)
  the rear-axle midpoint, n = 4, Ψ = (x, y, tan θ, tan φ / (ℓ cos³θ)): |θ| < π/2,
  |φ| < π/2.
- ``tractor-trailer`` — a differential-drive tractor towing one trailer hitched on the
  tractor's axle at distance d from the trailer axle; q = (x, y, θ₁, β) with (x, y) the
  trailer-axle midpoint, θ₁ the trailer heading and β = θ₀ − θ₁ the hitch angle, n = 4,
  Ψ = (x, y, tan θ₁, tan β / (d cos³θ₁)): |θ₁| < π/2, |β| < π/2.  (One trailer: k = 1.)
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .chained import ChainedForm
from .constraints import NonholonomicConstraints
from .errors import ChartError, SettingError, TrajectoryError, rounded


@dataclass(frozen=True)
class SystemSpec:
    """The symbolic description of a system (see the module docstring)."""

    name: str
    robot: str
    """Robot for :func:`nhmf.model.load` (bundled name or URDF path)."""
    q: tuple[Any, ...]
    J: Any
    R: Any
    B: Any
    psi: tuple[Any, ...]
    psi_inv: tuple[Any, ...] | None
    """Ψ⁻¹ as expressions in the symbols ``y1 … yn``; ``None``: Newton's method on Ψ."""
    chart: tuple[tuple[Any, str], ...] = ()
    """(expression that must be > 0, description) pairs."""
    chart_text: str = "all of q-space"
    params: dict[str, float] = field(default_factory=dict)
    actuators: tuple[str, ...] = ()
    description: str = ""


class SymbolicConstraints(NonholonomicConstraints):
    """J, R, Ṙ, B of a :class:`SystemSpec`, compiled."""

    def __init__(self, spec: SystemSpec) -> None:
        import sympy as sp

        q = sp.Matrix(spec.q)
        qd = sp.Matrix(sp.symbols(f"qd0:{len(q)}"))
        self.n, self.m, self.r = len(q), spec.J.shape[0], spec.B.shape[1]
        Rdot = sum((spec.R.diff(q[i]) * qd[i] for i in range(len(q))), sp.zeros(*spec.R.shape))
        self._J = sp.lambdify([q], spec.J, "numpy", cse=True)
        self._R = sp.lambdify([q], spec.R, "numpy", cse=True)
        self._Rdot = sp.lambdify([q, qd], Rdot, "numpy", cse=True)
        self._B = sp.lambdify([q], spec.B, "numpy", cse=True)
        self.spec = spec

    def symbolic(self, q: tuple[Any, ...]) -> dict[str, Any]:
        sub = dict(zip(self.spec.q, q, strict=False))
        return {
            "R": self.spec.R.xreplace(sub),
            "J": self.spec.J.xreplace(sub),
            "B": self.spec.B.xreplace(sub),
        }

    def J(self, q: np.ndarray) -> np.ndarray:
        return np.asarray(self._J(q), dtype=float)

    def R(self, q: np.ndarray) -> np.ndarray:
        return np.asarray(self._R(q), dtype=float)

    def Rdot(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        return np.asarray(self._Rdot(q, qdot), dtype=float)

    def B(self, q: np.ndarray) -> np.ndarray:
        return np.asarray(self._B(q), dtype=float)


class SymbolicChainedForm(ChainedForm):
    """Ψ, Ψ⁻¹, Ω₁, Ω̇₁ and desired jets of a :class:`SystemSpec`, compiled."""

    def __init__(self, spec: SystemSpec) -> None:
        import sympy as sp

        n = len(spec.q)
        q = sp.Matrix(spec.q)
        ys = sp.Matrix(sp.symbols(f"y1:{n + 1}"))
        psi = sp.Matrix(spec.psi)
        M = sp.Matrix(
            [[*(psi[0:1, :].jacobian(q) * spec.R)], [*(psi[n - 1 : n, :].jacobian(q) * spec.R)]]
        )
        (a, b), (c, dd) = M.tolist()
        Om = sp.Matrix([[dd, -b], [-c, a]]) / (a * dd - b * c)  # explicit 2×2 inverse
        if n <= 4:
            Om = sp.simplify(Om)
        self.n = n
        self.chart = spec.chart_text
        self.spec = spec
        self._psi = sp.lambdify([q], list(psi), "numpy", cse=True)
        self._psi_inv = (
            None
            if spec.psi_inv is None
            else sp.lambdify([ys], list(spec.psi_inv), "numpy", cse=True)
        )
        self._psi_jac = sp.lambdify([q], psi.jacobian(q), "numpy", cse=True)
        self._Om = sp.lambdify([q], Om, "numpy", cse=True)
        self._chart = [(sp.lambdify([q], expr, "numpy"), text) for expr, text in spec.chart]
        self._psi_expr = psi
        self._jac_rows: Callable[..., Any] | None = None  # ∂Ψ/∂q entries for arrays (lazy)
        self._M_expr = M
        self._jet_fn: Callable[..., Any] | None = None

    def _compile_jets(self) -> Callable[..., Any]:
        """Desired values from a jet of q_d: total time derivatives of Ψ₁ (n) and Ψ_n (2).

        Compiled on first use (it is the slow part for long chains).
        """
        import sympy as sp

        n, psi = self.n, self._psi_expr
        jet = [sp.Matrix(self.spec.q)] + [
            sp.Matrix(sp.symbols(f"q{k}_0:{n}")) for k in range(1, n + 1)
        ]

        def ddt(expr: Any) -> Any:
            return sum(
                (sp.diff(expr, jet[k][j]) * jet[k + 1][j] for k in range(n) for j in range(n)),
                sp.S(0),
            )

        d1 = [psi[0]]
        for _ in range(n):
            d1.append(ddt(d1[-1]))
        dn = [psi[n - 1]]
        for _ in range(2):
            dn.append(ddt(dn[-1]))
        return sp.lambdify(jet, [*d1[1:], *dn[1:]], "numpy", cse=True)

    def symbolic(self, q: tuple[Any, ...]) -> dict[str, Any]:
        sub = dict(zip(self.spec.q, q, strict=False))
        return {
            "psi": list(self._psi_expr.xreplace(sub)),
            "M": self._M_expr.xreplace(sub),
            "chart": [expr.xreplace(sub) for expr, _ in self.spec.chart],
        }

    def psi(self, q: np.ndarray) -> np.ndarray:
        return np.asarray(self._psi(q), dtype=float)

    def psi_inv(self, y: np.ndarray) -> np.ndarray:
        if self._psi_inv is not None:
            return np.asarray(self._psi_inv(y), dtype=float)
        return self._newton_inverse(np.asarray(y, dtype=float))

    def _newton_inverse(self, y: np.ndarray) -> np.ndarray:
        """Ψ⁻¹ for Sørdalen's chain, whose y_j depends on the angles q₃…q_j only.

        θ = atan(y₃); then each further angle by bisection on (−π/2, π/2) (y_j runs from
        −∞ to +∞ there), then two Newton polishing steps on the whole map.
        """
        q = np.zeros(self.n)
        q[0], q[1], q[2] = y[0], y[1], np.arctan(y[2])
        lim = np.pi / 2 - 1e-9
        for j in range(3, self.n):
            lo, hi = -lim, lim

            def f(a: float, j: int = j) -> float:
                q[j] = a
                return float(self.psi(q)[j] - y[j])

            flo = f(lo)
            if flo * f(hi) > 0:
                raise ChartError(
                    f"{self.spec.name}: no q with Ψ(q) = {np.round(y, 6).tolist()} inside the chart ({self.chart})"
                )
            for _ in range(200):
                mid = 0.5 * (lo + hi)
                fm = f(mid)
                if (fm < 0) == (flo < 0):
                    lo, flo = mid, fm
                else:
                    hi = mid
                if hi - lo < 1e-15:
                    break
            q[j] = 0.5 * (lo + hi)
        for _ in range(2):
            q = q - np.linalg.solve(np.asarray(self._psi_jac(q), dtype=float), self.psi(q) - y)
        return q

    def psi_inv_near(self, y: np.ndarray, q_near: np.ndarray) -> np.ndarray:
        """Newton on Ψ(q) = y from ``q_near`` (a few steps when it is the previous sample),
        kept when it converges to round-off inside the angles' chart (−π/2, π/2); else
        :meth:`psi_inv`."""
        if self._psi_inv is not None:
            return self.psi_inv(y)
        y = np.asarray(y, dtype=float)
        q = np.array(q_near, dtype=float)
        tol = 1e-13 * (1.0 + float(np.abs(y).max()))
        for _ in range(4):
            r = np.asarray(self.psi(q), dtype=float) - y
            if float(np.abs(r).max()) <= tol:
                if np.all(np.abs(q[3:]) < np.pi / 2):
                    return q
                break
            try:
                q = q - np.linalg.solve(np.asarray(self._psi_jac(q), dtype=float), r)
            except np.linalg.LinAlgError:
                break
            if not np.all(np.isfinite(q)):
                break
        return self.psi_inv(y)

    def psi_inv_rows(self, Y: np.ndarray, q_start: np.ndarray | None = None) -> np.ndarray:
        """Ψ⁻¹ of every row of ``Y`` at once: the closed form over the rows, or, for
        Sørdalen's chains (no closed form), Newton over all rows together.

        For consecutive samples of a trajectory: anchor rows (every :attr:`_STRIDE`-th)
        are located by :meth:`_bracketed` and solved by Newton; every row starts on the
        line between its anchors, with (∂Ψ/∂q)⁻¹ interpolated the same way (chord steps,
        no Jacobian per row).  A row not taken to round-off inside the angles' chart gets
        Newton from there, then from a bracket of its own; one that still fails goes to
        :meth:`psi_inv` (its :class:`ChartError` for a y outside the chart).  Rows in any
        order give the same q to round-off; ``q_start`` is not needed.
        """
        Y = self._check_rows(Y)
        if self._psi_inv is not None:
            return _rows(self._psi_inv(Y.T), len(Y))
        K, n = Y.shape
        if K == 0:
            return np.empty((0, n))
        anchors = np.unique(np.r_[np.arange(0, K, self._STRIDE), K - 1])
        Qa, ok = self._newton_from(Y[anchors], self._bracketed(Y[anchors]))
        Q, done = self._chord_from(Y, anchors[ok], Qa[ok])
        if not done.all():
            rest = np.flatnonzero(~done)
            Q[rest], done[rest] = self._newton_from(Y[rest], Q[rest])
        if not done.all():
            rest = np.flatnonzero(~done)
            Q[rest], done[rest] = self._newton_from(Y[rest], self._bracketed(Y[rest]))
        for i in np.flatnonzero(~done):
            Q[i] = self.psi_inv(Y[i])
        return np.ascontiguousarray(Q)

    def _chord_from(
        self, Y: np.ndarray, anchors: np.ndarray, Qa: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Every row from the anchors' solutions ``Qa`` (rows ``anchors`` of ``Y``): q and
        (∂Ψ/∂q)⁻¹ interpolated linearly between them, then chord steps with that inverse
        (no Jacobian per row): (q, converged as in :meth:`_newton_from`)."""
        K, n = Y.shape
        if anchors.size == 0:
            return np.full((K, n), np.nan), np.zeros(K, dtype=bool)
        ka = anchors.size
        with np.errstate(all="ignore"):
            Ma = np.linalg.inv(_rows(self._jac_fn()(Qa.T), ka).reshape(ka, n, n)).reshape(ka, -1)
            rows = np.arange(K)
            if ka == 1:
                Q, M = np.repeat(Qa, K, axis=0), np.repeat(Ma, K, axis=0)
            else:  # on the line between the anchors around each row (beyond the ends too)
                seg = np.clip(np.searchsorted(anchors, rows, side="right") - 1, 0, ka - 2)
                w = ((rows - anchors[seg]) / (anchors[seg + 1] - anchors[seg]))[:, None]
                Q = Qa[seg] + w * (Qa[seg + 1] - Qa[seg])
                M = Ma[seg] + w * (Ma[seg + 1] - Ma[seg])
            M = M.reshape(K, n, n)
            tol = 1e-13 * (1.0 + np.abs(Y).max(axis=1))
            done = np.zeros(K, dtype=bool)
            for _ in range(5):
                r = _rows(self._psi(Q.T), K) - Y
                done = (np.abs(r).max(axis=1) <= tol) & np.all(np.abs(Q[:, 3:]) < np.pi / 2, axis=1)
                todo = np.flatnonzero(~done)
                if todo.size == 0:
                    break
                Q[todo] -= np.einsum("kij,kj->ki", M[todo], r[todo])
        return Q, done & np.all(np.isfinite(Q), axis=1)

    def _jac_fn(self) -> Callable[..., Any]:
        """∂Ψ/∂q entry by entry, for arrays (constant entries come as scalars), compiled
        on first use."""
        if self._jac_rows is None:
            import sympy as sp

            q = sp.Matrix(self.spec.q)
            self._jac_rows = sp.lambdify([q], list(self._psi_expr.jacobian(q)), "numpy", cse=True)
        return self._jac_rows

    #: rows between the anchors of :meth:`psi_inv_rows` (bracketed, then Newton's start)
    _STRIDE = 32
    #: points per round and rounds of :meth:`_bracketed`: each angle to π/32² ≈ 3e-3 rad
    _SECTIONS, _ROUNDS = 32, 2

    def _bracketed(self, Y: np.ndarray) -> np.ndarray:
        """:meth:`_newton_inverse`'s start over rows: θ = atan(y₃), then each further angle
        located on (−π/2, π/2) — y_j is monotonic in it — by rounds of
        :attr:`_SECTIONS` points evaluated at once (one call per round, not one per
        halving); NaN where y_j is not bracketed there."""
        K, n = Y.shape
        M = self._SECTIONS
        Q = np.zeros((K, n))
        Q[:, 0], Q[:, 1], Q[:, 2] = Y[:, 0], Y[:, 1], np.arctan(Y[:, 2])
        lim = np.pi / 2 - 1e-9
        frac = np.linspace(0.0, 1.0, M)
        with np.errstate(all="ignore"):
            for j in range(3, n):  # y_j depends on the angles q₃…q_j only
                lo, hi = np.full(K, -lim), np.full(K, lim)
                inside = np.ones(K, dtype=bool)
                for _ in range(self._ROUNDS):
                    grid = lo[:, None] + (hi - lo)[:, None] * frac  # (K, M)
                    Qm = np.repeat(Q, M, axis=0)
                    Qm[:, j] = grid.ravel()
                    f = (_rows(self._psi(Qm.T), K * M)[:, j] - np.repeat(Y[:, j], M)).reshape(K, M)
                    change = np.signbit(f[:, :-1]) != np.signbit(f[:, 1:])
                    inside &= change.any(axis=1) | (f == 0).any(axis=1)
                    i = np.argmax(change, axis=1)
                    rows = np.arange(K)
                    lo, hi = grid[rows, i], grid[rows, i + 1]
                Q[:, j] = np.where(inside, 0.5 * (lo + hi), np.nan)
        return Q

    def _newton_from(self, Y: np.ndarray, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Newton on Ψ(q) = y for every row from ``Q``: (q, converged), converged where
        the residual is at :meth:`psi_inv_near`'s round-off inside the angles' chart (a
        converged row is not stepped further)."""
        K, n = Y.shape
        jac = self._jac_fn()
        tol = 1e-13 * (1.0 + np.abs(Y).max(axis=1))
        Q = np.array(Q, dtype=float)
        done = np.zeros(K, dtype=bool)
        with np.errstate(all="ignore"):
            for _ in range(5):
                r = _rows(self._psi(Q.T), K) - Y
                done = (np.abs(r).max(axis=1) <= tol) & np.all(np.abs(Q[:, 3:]) < np.pi / 2, axis=1)
                todo = np.flatnonzero(~done & np.all(np.isfinite(Q), axis=1))
                if todo.size == 0:
                    break
                J = _rows(jac(Q[todo].T), todo.size).reshape(todo.size, n, n)
                try:
                    Q[todo] -= np.linalg.solve(J, r[todo, :, None])[:, :, 0]
                except np.linalg.LinAlgError:
                    break
        return Q, done

    def omega1(self, q: np.ndarray) -> np.ndarray:
        return np.asarray(self._Om(q), dtype=float)

    def omega1_dot(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """dΩ₁/dt along q̇ by the complex step: Im Ω₁(q + i h q̇) / h, exact to round-off.

        (Differentiating Ω₁ symbolically takes minutes for long trailer chains.)
        """
        h = 1e-30
        return (
            np.asarray(
                self._Om(np.asarray(q, dtype=complex) + 1j * h * np.asarray(qdot)), dtype=complex
            ).imag
            / h
        )

    def check_chart(self, q: np.ndarray, *, t: float | None = None) -> None:
        for fn, text in self._chart:
            if not float(fn(q)) > 0:
                when = f" at t = {t:.4g} s" if t is not None else ""
                raise ChartError(
                    f"{self.spec.name}: state q = {rounded(np.asarray(q).tolist())}{when} leaves the chart "
                    f"of the chained form ({self.chart}): {text} fails"
                )

    def desired_from_jet(self, jet: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        jet = np.asarray(jet, dtype=float)
        n = self.n
        if jet.shape[0] < n + 1:
            raise TrajectoryError(
                f"{self.spec.name} (n = {n}) needs q_d and its first {n} derivatives, got {jet.shape[0] - 1}"
            )
        if self._jet_fn is None:
            self._jet_fn = self._compile_jets()
        vals = np.asarray(self._jet_fn(*jet[: n + 1]), dtype=float)
        return self.psi(jet[0]), vals[:n], vals[n : n + 2]


def _rows(values: Any, K: int) -> np.ndarray:
    """A lambdified function's list of outputs over K points (arrays, or scalars for the
    constant entries) as a (K, len) float64 array."""
    return np.stack([np.broadcast_to(np.asarray(v, dtype=float), (K,)) for v in values], axis=1)


def _flat_chain(
    psi1: Any, psi2: Any, g1: Any, q: Any, n: int, *, simplify: bool = True
) -> list[Any]:
    """Sørdalen: y₁ = ψ₁, y₂ = ψ₂, y_{j+1} = L_{g₁}y_j / L_{g₁}y₁ (j = 2…n−1)."""
    import sympy as sp

    qv = sp.Matrix(q)

    def lie(f: Any) -> Any:
        return (sp.Matrix([f]).jacobian(qv) * g1)[0]

    ys = [psi1, psi2]
    l1 = lie(psi1)
    for _ in range(n - 2):
        nxt = lie(ys[-1]) / l1
        ys.append(sp.simplify(nxt) if simplify else nxt)
    return ys


def _trolley() -> SystemSpec:
    import sympy as sp

    x, y, th = sp.symbols("x y theta", real=True)
    y1, y2, y3 = sp.symbols("y1:4")
    L, P = 1.0, 1.0
    c, s = sp.cos(th), sp.sin(th)
    return SystemSpec(
        name="trolley",
        robot="trolley",
        q=(x, y, th),
        J=sp.Matrix([[c, s, 0]]),
        R=sp.Matrix([[-s, 0], [c, 0], [0, 1]]),
        B=sp.Matrix([[-s, -s], [c, c], [L, -L]]) / P,
        psi=(th, x * c + y * s, -x * s + y * c),
        psi_inv=(y2 * sp.cos(y1) - y3 * sp.sin(y1), y2 * sp.sin(y1) + y3 * sp.cos(y1), y1),
        params={"L": L, "P": P},
        actuators=("tau_1", "tau_2"),
        description="the paper's trolley (Sec. IV): eqs. (33)-(36)",
    )


def _knife_edge() -> SystemSpec:
    import sympy as sp

    x, y, th = sp.symbols("x y theta", real=True)
    y1, y2, y3 = sp.symbols("y1:4")
    c, s = sp.cos(th), sp.sin(th)
    R = sp.Matrix([[c, 0], [s, 0], [0, 1]])
    return SystemSpec(
        name="knife-edge",
        robot="knife_edge",
        q=(x, y, th),
        J=sp.Matrix([[s, -c, 0]]),
        R=R,
        B=sp.Matrix([[c, 0], [s, 0], [0, 1]]),
        psi=tuple(_flat_chain(x, y, R[:, 0], (x, y, th), 3)),
        psi_inv=(y1, y2, sp.atan(y3)),
        chart=((c, "|theta| < pi/2"),),
        chart_text="|θ| < π/2",
        actuators=("thrust [N]", "yaw torque [N m]"),
        description="a knife edge (blade) on the plane: thrust along the blade, yaw torque",
    )


#: car wheelbase ℓ [m] (robots/car.urdf: steering_joint at x = ℓ)
CAR_WHEELBASE = 0.5
#: tractor-trailer hitch distance d [m] (robots/tractor_trailer.urdf: hitch_joint at x = d)
TRAILER_HITCH = 1.0


def _car() -> SystemSpec:
    import sympy as sp

    x, y, th, ph = sp.symbols("x y theta phi", real=True)
    y1, y2, y3, y4 = sp.symbols("y1:5")
    ell = CAR_WHEELBASE
    c, s = sp.cos(th), sp.sin(th)
    R = sp.Matrix([[c, 0], [s, 0], [sp.tan(ph) / ell, 0], [0, 1]])
    J = sp.Matrix([[s, -c, 0, 0], [sp.sin(th + ph), -sp.cos(th + ph), -ell * sp.cos(ph), 0]])
    th_of_y = sp.atan(y3)
    return SystemSpec(
        name="car",
        robot="car",
        q=(x, y, th, ph),
        J=J,
        R=R,
        B=sp.Matrix([[c, 0], [s, 0], [0, 0], [0, 1]]),
        psi=tuple(_flat_chain(x, y, R[:, 0], (x, y, th, ph), 4)),
        psi_inv=(y1, y2, th_of_y, sp.atan(y4 * ell * sp.cos(th_of_y) ** 3)),
        chart=((c, "|theta| < pi/2"), (sp.cos(ph), "|phi| < pi/2")),
        chart_text="|θ| < π/2, |φ| < π/2",
        params={"wheelbase": ell},
        actuators=("rear drive force [N]", "steering torque [N m]"),
        description="car-like robot: rear-wheel drive, front steering",
    )


def _tractor_trailer() -> SystemSpec:
    import sympy as sp

    x, y, th1, be = sp.symbols("x y theta1 beta", real=True)
    y1, y2, y3, y4 = sp.symbols("y1:5")
    d = TRAILER_HITCH
    th0 = th1 + be
    R = sp.Matrix(
        [
            [sp.cos(be) * sp.cos(th1), 0],
            [sp.cos(be) * sp.sin(th1), 0],
            [sp.sin(be) / d, 0],
            [-sp.sin(be) / d, 1],
        ]
    )
    J = sp.Matrix(
        [[sp.sin(th1), -sp.cos(th1), 0, 0], [-sp.sin(th0), sp.cos(th0), d * sp.cos(be), 0]]
    )
    B = sp.Matrix([[sp.cos(th0), 0], [sp.sin(th0), 0], [d * sp.sin(be), 1], [0, 1]])
    th_of_y = sp.atan(y3)
    return SystemSpec(
        name="tractor-trailer",
        robot="tractor_trailer",
        q=(x, y, th1, be),
        J=J,
        R=R,
        B=B,
        psi=tuple(_flat_chain(x, y, R[:, 0], (x, y, th1, be), 4)),
        psi_inv=(y1, y2, th_of_y, sp.atan(y4 * d * sp.cos(th_of_y) ** 3)),
        chart=((sp.cos(th1), "|theta1| < pi/2"), (sp.cos(be), "|beta| < pi/2")),
        chart_text="|θ₁| < π/2, |β| < π/2",
        params={"hitch": d, "trailers": 1},
        actuators=("tractor drive force [N]", "tractor yaw torque [N m]"),
        description="differential-drive tractor towing one on-axle-hitched trailer",
    )


def _k_trailers(k: int) -> SystemSpec:
    """A tractor towing k on-axle-hitched trailers: n = k + 3 (Sørdalen's chained form)."""
    import sympy as sp

    d = TRAILER_HITCH
    x, y, thk = sp.symbols("x y theta_k", real=True)
    betas = tuple(
        sp.Symbol(f"beta{i}", real=True) for i in range(k, 0, -1)
    )  # q order: beta_k … beta_1
    q = (x, y, thk, *betas)
    beta = {k - j: b for j, b in enumerate(betas)}  # beta[i] = theta_{i-1} - theta_i
    theta = {k: thk}
    for i in range(k, 0, -1):
        theta[i - 1] = theta[i] + beta[i]
    # drive field g1 (tractor speed v0 = 1, yaw rate 0) and steering field g2 (yaw rate 1)
    v = {0: sp.S(1)}
    thdot = {0: sp.S(0)}
    for i in range(1, k + 1):
        thdot[i] = v[i - 1] * sp.sin(beta[i]) / d
        v[i] = v[i - 1] * sp.cos(beta[i])
    g1 = [
        v[k] * sp.cos(thk),
        v[k] * sp.sin(thk),
        thdot[k],
        *[thdot[i - 1] - thdot[i] for i in range(k, 0, -1)],
    ]
    g2 = [0, 0, 0, *[sp.S(1) if i == 1 else sp.S(0) for i in range(k, 0, -1)]]
    R = sp.Matrix([g1, g2]).T
    # axle points p_k = (x, y), p_{i-1} = p_i + d (cos theta_i, sin theta_i); no lateral slip
    p = {k: sp.Matrix([x, y])}
    for i in range(k, 0, -1):
        p[i - 1] = p[i] + d * sp.Matrix([sp.cos(theta[i]), sp.sin(theta[i])])
    qv = sp.Matrix(q)
    J = sp.Matrix(
        [
            (sp.Matrix([[-sp.sin(theta[i]), sp.cos(theta[i])]]) * p[i].jacobian(qv))
            for i in range(k, -1, -1)
        ]
    )
    head0 = sp.Matrix([[sp.cos(theta[0]), sp.sin(theta[0])]])
    drive = (head0 * p[0].jacobian(qv)).T
    yaw = sp.Matrix([sp.diff(theta[0], qi) for qi in q])
    n = k + 3
    chart = [(sp.cos(thk), "|theta_k| < pi/2")] + [(sp.cos(b), f"|{b}| < pi/2") for b in betas]
    return SystemSpec(
        name=f"tractor-{k}-trailers",
        robot=f"tractor_{k}_trailers",
        q=q,
        J=J,
        R=R,
        B=sp.Matrix.hstack(drive, yaw),
        psi=tuple(_flat_chain(x, y, R[:, 0], q, n, simplify=False)),
        psi_inv=None,
        chart=tuple(chart),
        chart_text="|θ_k| < π/2, |β_i| < π/2",
        params={"hitch": d, "trailers": k},
        actuators=("tractor drive force [N]", "tractor yaw torque [N m]"),
        description=f"differential-drive tractor towing {k} on-axle-hitched trailers",
    )


def trailer_urdf(k: int) -> str:
    """The URDF of a tractor with k trailers (``robots/tractor_<k>_trailers.urdf``).

    The root is the last trailer (its axle midpoint); hitch_i joins trailer i to body
    i − 1 (tractor = body 0) at TRAILER_HITCH ahead of trailer i's axle, on body i − 1's axle.
    """
    d = TRAILER_HITCH
    wheel = (
        '  <link name="{n}"><visual><origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>'
        '<geometry><cylinder radius="0.1" length="0.05"/></geometry>'
        '<material name="tt_black"><color rgba="0.1 0.1 0.1 1"/></material></visual></link>\n'
        '  <joint name="{n}_mount" type="fixed"><parent link="{p}"/><child link="{n}"/>'
        '<origin xyz="0 {y} 0" rpy="0 0 0"/></joint>\n'
    )
    body = (
        '  <link name="{n}"><inertial><origin xyz="{c} 0 0.15" rpy="0 0 0"/><mass value="{m}"/>'
        '<inertia ixx="0.2" ixy="0" ixz="0" iyy="0.5" iyz="0" izz="{izz}"/></inertial>'
        '<visual><origin xyz="{c} 0 0.2" rpy="0 0 0"/><geometry><box size="0.7 0.45 0.25"/></geometry>'
        '<material name="{n}_color"><color rgba="{rgba}"/></material></visual></link>\n'
    )
    out = [
        '<?xml version="1.0"?>\n',
        f"<!-- generated by nhmf.systems.trailer_urdf({k}): a tractor towing {k} trailers, "
        f"on-axle hitches {d} m ahead of each trailer axle; do not edit -->\n",
        f'<robot name="tractor_{k}_trailers">\n',
    ]
    for i in range(k, -1, -1):
        name = "tractor_link" if i == 0 else f"trailer_{i}_link"
        if i == 0:
            out.append(body.format(n=name, c=0.15, m=12.0, izz=0.4, rgba="0.95 0.8 0.1 1"))
        else:
            out.append(body.format(n=name, c=0.4, m=8.0, izz=0.6, rgba="0.2 0.35 0.8 1"))
        for side, yy in (("left", 0.25), ("right", -0.25)):
            out.append(wheel.format(n=f"{name}_{side}_wheel", p=name, y=yy))
        if i < k:
            parent = f"trailer_{i + 1}_link"
            out.append(
                f'  <joint name="hitch_{i + 1}_joint" type="revolute"><parent link="{parent}"/>'
                f'<child link="{name}"/><origin xyz="{d} 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>'
                '<limit lower="-1.5" upper="1.5" effort="0" velocity="10"/></joint>\n'
            )
    out.append("</robot>\n")
    return "".join(out)


#: trailer counts with a built-in system ``tractor-<k>-trailers`` (k = 1 is ``tractor-trailer``).
#: Sørdalen's Ψ grows quickly with k (compiling k = 4 takes ~20 s), so k ≤ 3 is built in.
TRAILER_COUNTS = (2, 3)
#: trailer URDFs shipped in robots/ (also the inertia of the ``chain-<n>`` systems)
TRAILER_URDFS = (2, 3, 4, 5)
#: chain lengths of the ``chain-<n>`` systems
CHAIN_LENGTHS = (3, 4, 5, 6, 7, 8)


def _chain(n: int) -> SystemSpec:
    """The chained form (9) itself as kinematics: q = y, Ψ = identity.

    R = [g₁ g₂] with g₁ = (1, y₃, …, y_n, 0), g₂ = e_n; J's rows e_j − y_{j+1} e₁
    (j = 2…n−1) span its annihilator; B = R.  The inertia is a real robot's with n
    coordinates (knife edge for n = 3, tractor with n − 3 trailers otherwise).  Used to
    exercise and benchmark the law for n = 3…8.
    """
    import sympy as sp

    q = sp.symbols(f"y1:{n + 1}", real=True)
    g1 = [sp.S(1), *q[2:], sp.S(0)]
    g2 = [sp.S(0)] * (n - 1) + [sp.S(1)]
    R = sp.Matrix([g1, g2]).T
    J = sp.zeros(n - 2, n)
    for r, j in enumerate(range(1, n - 1)):  # 0-based column j is y_{j+1}
        J[r, 0] = -q[j + 1]
        J[r, j] = 1
    robot = (
        "knife_edge" if n == 3 else ("tractor_trailer" if n == 4 else f"tractor_{n - 3}_trailers")
    )
    return SystemSpec(
        name=f"chain-{n}",
        robot=robot,
        q=q,
        J=J,
        R=R,
        B=R,
        psi=tuple(q),
        psi_inv=tuple(sp.symbols(f"y1:{n + 1}")),
        actuators=("u1 force", "u2 force"),
        description=f"the chained form of length {n} as kinematics (q = y), {robot}'s inertia",
    )


_SPECS: dict[str, Callable[[], SystemSpec]] = {
    "trolley": _trolley,
    "knife-edge": _knife_edge,
    "car": _car,
    "tractor-trailer": _tractor_trailer,
    **{f"tractor-{k}-trailers": functools.partial(_k_trailers, k) for k in TRAILER_COUNTS},
    **{f"chain-{n}": functools.partial(_chain, n) for n in CHAIN_LENGTHS},
}


def names() -> list[str]:
    """The built-in system names."""
    return list(_SPECS)


@dataclass(frozen=True)
class System:
    """A compiled system: its spec, constraints and chained form."""

    spec: SystemSpec
    constraints: SymbolicConstraints
    chained: SymbolicChainedForm

    @property
    def name(self) -> str:
        return self.spec.name


@functools.cache
def get(name: str) -> System:
    """The compiled built-in system ``name`` (see :func:`names`; ``knife_edge`` is
    ``knife-edge``)."""
    if name not in _SPECS and name.replace("_", "-") in _SPECS:
        return get(name.replace("_", "-"))
    if name not in _SPECS:
        raise SettingError(f"unknown system {name!r}; valid systems: {', '.join(_SPECS)}")
    spec = _SPECS[name]()
    return System(
        spec=spec, constraints=SymbolicConstraints(spec), chained=SymbolicChainedForm(spec)
    )

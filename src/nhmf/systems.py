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
from .errors import ChartError, SettingError, TrajectoryError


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
    psi_inv: tuple[Any, ...]
    """Ψ⁻¹ as expressions in the symbols ``y1 … yn``."""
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
        qd = sp.Matrix(sp.symbols(f"qd0:{n}"))
        ys = sp.Matrix(sp.symbols(f"y1:{n + 1}"))
        psi = sp.Matrix(spec.psi)
        M = sp.Matrix(
            [[*(psi[0:1, :].jacobian(q) * spec.R)], [*(psi[n - 1 : n, :].jacobian(q) * spec.R)]]
        )
        Om = sp.simplify(M.inv())
        Omdot = sum((Om.diff(q[i]) * qd[i] for i in range(n)), sp.zeros(2, 2))
        self.n = n
        self.chart = spec.chart_text
        self.spec = spec
        self._psi = sp.lambdify([q], list(psi), "numpy", cse=True)
        self._psi_inv = sp.lambdify([ys], list(spec.psi_inv), "numpy", cse=True)
        self._Om = sp.lambdify([q], Om, "numpy", cse=True)
        self._Omdot = sp.lambdify([q, qd], Omdot, "numpy", cse=True)
        self._chart = [(sp.lambdify([q], expr, "numpy"), text) for expr, text in spec.chart]
        # desired values from a jet of q_d: total time derivatives of Ψ₁ and Ψ_n
        jet = [q] + [sp.Matrix(sp.symbols(f"q{k}_0:{n}")) for k in range(1, n + 1)]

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
        self._jet_fn = sp.lambdify(jet, [*d1[1:], *dn[1:]], "numpy", cse=True)

    def psi(self, q: np.ndarray) -> np.ndarray:
        return np.asarray(self._psi(q), dtype=float)

    def psi_inv(self, y: np.ndarray) -> np.ndarray:
        return np.asarray(self._psi_inv(y), dtype=float)

    def omega1(self, q: np.ndarray) -> np.ndarray:
        return np.asarray(self._Om(q), dtype=float)

    def omega1_dot(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        return np.asarray(self._Omdot(q, qdot), dtype=float)

    def check_chart(self, q: np.ndarray, *, t: float | None = None) -> None:
        for fn, text in self._chart:
            if not float(fn(q)) > 0:
                when = f" at t = {t:.6g} s" if t is not None else ""
                raise ChartError(
                    f"{self.spec.name}: state q = {np.round(q, 6).tolist()}{when} leaves the chart "
                    f"of the chained form ({self.chart}): {text} fails"
                )

    def desired_from_jet(self, jet: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        jet = np.asarray(jet, dtype=float)
        n = self.n
        if jet.shape[0] < n + 1:
            raise TrajectoryError(
                f"{self.spec.name} (n = {n}) needs q_d and its first {n} derivatives, got {jet.shape[0] - 1}"
            )
        vals = np.asarray(self._jet_fn(*jet[: n + 1]), dtype=float)
        return self.psi(jet[0]), vals[:n], vals[n : n + 2]


def _flat_chain(psi1: Any, psi2: Any, g1: Any, q: Any, n: int) -> list[Any]:
    """Sørdalen: y₁ = ψ₁, y₂ = ψ₂, y_{j+1} = L_{g₁}y_j / L_{g₁}y₁ (j = 2…n−1)."""
    import sympy as sp

    qv = sp.Matrix(q)

    def lie(f: Any) -> Any:
        return (sp.Matrix([f]).jacobian(qv) * g1)[0]

    ys = [psi1, psi2]
    l1 = lie(psi1)
    for _ in range(n - 2):
        ys.append(sp.simplify(lie(ys[-1]) / l1))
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


_SPECS: dict[str, Callable[[], SystemSpec]] = {
    "trolley": _trolley,
    "knife-edge": _knife_edge,
    "car": _car,
    "tractor-trailer": _tractor_trailer,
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
    """The compiled built-in system ``name`` (see :func:`names`)."""
    if name not in _SPECS:
        raise SettingError(f"unknown system {name!r}; valid systems: {', '.join(_SPECS)}")
    spec = _SPECS[name]()
    return System(
        spec=spec, constraints=SymbolicConstraints(spec), chained=SymbolicChainedForm(spec)
    )

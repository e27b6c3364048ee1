r"""Joint friction of a URDF's ``<dynamics damping="b" friction="f">``, derived once.

The driven joints of a base turn at rates that are linear in q̇.  Their torques enter
eq. (1) as B(q)τ, so by virtual work (τᵀφ̇ = (Bτ)ᵀq̇ for every τ) the rate of the joint
behind column k of B is

.. math::

    \dot\varphi_k = w_k(q)^T \dot q, \qquad w_k = B_{:,k}(q) ,

for both wheel models: with the full wheel model the wheel angles are coordinates and
w_k is a unit vector; with the massless model (wheels locked, q = (x, y, θ)) w_k is the
diffdrive/skid geometry σ_k/r_k (f_x, f_y, (R(θ)c_k × f)_z) of :mod:`nhmf.diffdrive`.
A free arm joint (:mod:`nhmf.arm`) is covered by the same derivation: its column of
:class:`nhmf.arm.ArmConstraints`' B is the unit vector of its coordinate, so w_k = e_j,
φ̇_k = q̇_j and its friction acts on q_j alone (:func:`nhmf.arm.friction_columns`).
Each joint's friction torque −b_k φ̇_k − f_k sgn(φ̇_k) then acts on q as the generalized
force

.. math::

    F(q, \dot q) = \sum_k w_k \big(b_k\, w_k^T \dot q + f_k\, \mathrm{sgn}_\epsilon(w_k^T \dot q)\big)
    \qquad [\mathrm{N}\ \text{or}\ \mathrm{N\,m}] ,

which the plant adds to C q̇ + G (``D q̈ + C q̇ + G + F = Jᵀλ + Bτ``).  It is linear in
(b, f): :func:`regressor` gives the columns, F(q, q̇) = Φ_F(q, q̇, q̇) [b; f].

In the controller's model (Property 1 extended) the same columns are evaluated in the
Slotine–Li form

.. math::

    \Phi_F(q, \dot q, v_r)\,[b; f] = \sum_k w_k \big(b_k\, w_k^T v_r
        + f_k\, \mathrm{sgn}_\epsilon(w_k^T \dot q)\big),

so Φβ = D a_r + C v_r + G + F(q̇, v_r).  The viscous part on v_r (not q̇) keeps V̇ ≤ 0:
with s = q̇ − v_r the plant's friction minus the model's is
Σ_k w_k b_k w_kᵀ s = B_v s, B_v = Σ_k b_k w_k w_kᵀ ⪰ 0, which adds −sᵀB_v s ≤ 0 to the
derivative of ½ sᵀ D s — dissipation the law need not cancel.  The dry part uses the
measured rate, so a model with the plant's f cancels it exactly (``dry_rate="measured"``,
the wheels'; an arm's takes v_r, "Breaking loose" below).

The price of that choice, measured on Stretch (b = 21.75 N m s/rad on 5.08 cm wheels):
the term feeds B_v R₂ũ back, B_v/D ≈ 1000 s⁻¹, so u reaches z within a few 1 ms steps and
the first torque from the 0.2 m start offset is ≈ 1 kN m (the friction-free law: 5 N m).
Cancelling the measured viscous force instead (b wᵀq̇) has no such feedback but, on
MuJoCo, where the light wheel follows τ/b within microseconds, the one-step-old
cancellation makes the wheels spin up without bound; the v_r form is the one that tracks
there (with ``--mj-timestep 1e-4``).

Every path evaluates this one arithmetic (:func:`regressor_entries`): the numeric
reference, the generated plant step, and the compiled loop of :mod:`nhmf.accel`, whose
``k_fric`` is printed from it by sympy (the per-step ticks of a law with friction take
the reference path; the compiled loop runs the law with its friction columns).

Sign at 0.  nhmf uses the smooth, odd

.. math:: \mathrm{sgn}_\epsilon(x) = \frac{x}{\sqrt{x^2 + \epsilon^2}}, \qquad
          \epsilon = \text{``velocity``} \ [\mathrm{rad/s}],

0 at rest and within ε²/(2x²) of ±1 for |x| ≫ ε.  MuJoCo imports the same URDF numbers as
``dof_damping`` (viscous, identical) and ``dof_frictionloss``, which its constraint
solver applies as a soft constraint force bounded by f: it can hold a joint at rest
under a load below f, where sgn_ε only resists with a slope f/ε (a joint under a small
steady load creeps at ≈ ε·load/f).  Moving joints see the same force in both plants up
to that ε²/(2x²) (nhmf's MuJoCo plant makes the wheels' frictionloss stiff enough to
apply f, :mod:`nhmf.plants.mujoco`).  Near φ̇ = 0 the dry friction acts as a damper
f/ε on the joint's reflected inertia I, which an explicit step h integrates stably only
if h f/(ε I) < 2; below that ε the rate rings about 0 with an amplitude of about ε
instead of resting (bounded, not divergent).  Stretch's wheels (f = 10.48 N m,
I ≈ 0.03 kg m² through the base) would need ε > 0.17 rad/s at h = 1 ms; its runs on the
circle never bring a wheel near rest (4.9 and 6.9 rad/s), where the default ε =
:data:`SIGN_VELOCITY` gives 0.9998 f.

Breaking loose (an arm's dry friction).  A plant with stiction — MuJoCo's
``frictionloss`` holds a joint at rest under any load below f — defeats the measured
form: at rest sgn_ε(q̇) = 0, so the law adds nothing to break the joint loose, and
tiago's light outer arm joints stick until the error has grown (with the arm's earlier
gains, K_e = 5 D(0), 0.2 N m s/rad on the wrist: 0.12 rad at 30 s on MuJoCo with the
measured form, 0.21 without the model; with the arm's own K_e block of
:func:`nhmf.scenario.arm_gains` 1.8e-2 rad without the model).  With ``dry_rate="reference"`` the model takes the sign of the
reference rate,

.. math:: \Phi_F(q, \dot q, v_r)[b; f] = \sum_k w_k\big(b_k\, w_k^Tv_r
          + f_k\,\mathrm{sgn}_\epsilon(w_k^Tv_r)\big),

a feedforward of f in the direction the joint is asked to move.  V̇ ≤ 0 still holds
with the same argument: the plant's friction minus the model's is
Σ_k w_k (b_k w_kᵀs + f_k (sgn_ε(w_kᵀq̇) − sgn_ε(w_kᵀv_r))), and since sgn_ε is increasing
each term's product with w_kᵀs = w_kᵀq̇ − w_kᵀv_r is ≥ 0, so it adds −(…) ≤ 0 to the
derivative of ½ sᵀDs — dissipation again, not a term to cancel.  On nhmf's plant it no
longer cancels exactly but damps (tiago's arm on ``sine``, 30 s: 1.0e-4 m and 1.1e-5
rad).  The sine's rates peak at 0.16 rad/s, where ε = 0.1 gives only 0.85 f (earlier
gains, MuJoCo: 2.3e-2 m, 5.1e-2 rad at 10 s); ε = :data:`ARM_SIGN_VELOCITY` gives
0.998 f (MuJoCo, 30 s: 2.5e-3 m and 1.8e-3 rad; 5.5e-3 m and 7.0e-3 rad with the
earlier gains).  Every run with an arm joint that has a ``<dynamics>`` takes this form and that
ε (:func:`nhmf.robot.with_joint_friction`); the wheels keep the measured form and ε =
:data:`SIGN_VELOCITY` (:func:`c_function` prints either form for the compiled loop).

Stiff joints (an arm's).  tiago's wrist joints arm_5 and arm_7 (b = 1 N m s/rad, f = 1 N m)
have a reflected inertia 1/(RᵀDR)⁻¹_jj of 4.3e-4 and 4.6e-4 kg m² at the start: h b/I =
2.3 and h f/(ε I) = 23 at h = 1 ms and ε = 0.1, and the largest eigenvalue of
h (RᵀDR)⁻¹RᵀK R is 4.4 with the viscous part alone, 49 with the dry part's slope f/ε too.  An explicit step
(F at the step's q̇) then does more than ring: it diverges, in the plant alone
(``hide``, within 0.2 s: tests/test_arm.py) and with the law cancelling F (``model``),
whatever ε (the viscous part alone is unstable).  A plant
with :attr:`JointFriction.implicit` (every run with a free arm joint that has a
``<dynamics>``) therefore steps F as a damper lagged by one step,

.. math::

    F_{k+1} = K(q_k, \dot q_k)\,\dot q_{k+1},\qquad
    K = \sum_k w_k\Big(b_k + \frac{f_k}{\sqrt{(w_k^T\dot q_k)^2 + \epsilon^2}}\Big)w_k^T
    \succeq 0 ,

(:meth:`JointFriction.damper`; F(q, q̇) = K q̇ exactly), i.e. with q̇_{k+1} ≈ q̇_k + h q̈,
the reduced dynamics Rᵀ(D + hK)R v̇ = Rᵀ(F_τ − C q̇ − G − K q̇ − D Ṙ v): backward Euler on
the viscous part (stable for any h, as MuJoCo steps ``dof_damping``), and a dry part
that cannot carry a joint through 0 by its own force (alone it scales q̇ by
I/(I + h c) > 0).  Under the law's exact cancellation (``model``) what remains is
−K(q̇_{k+1} − q̇_k), a damper.  Measured on tiago's torso and 7 arm joints on ``sine``
(1 ms, ε = :data:`ARM_SIGN_VELOCITY`, h f/(ε I) = 230 on the wrist): sgn_ε does not
ring — over 30 s (``model``) every arm rate changes sign 5–7 times, at the sine's six
turns and the start, never from one step to the next (no alternation of the sign of
its second difference; the largest deviation of q̇ from the mean of its two neighbours
is 1.4e-4 rad/s); ``hide`` over 5 s likewise, its joints lagging the sine as on MuJoCo
(1.6e-2 rad after 5 s; 0.47 rad with the earlier gains).  The correction is
O(h) (it is applied at each evaluation, the Runge–Kutta stages' too); a plant without
the flag (the wheels') steps F explicitly as before.  The compiled loop of
:mod:`nhmf.accel` takes the same step: K printed from :func:`damper_entries`
(``k_damp``), the plant's generated dynamics evaluated at (D + hK, h − hK Ṙv) for v̇ and
at (D, h + hK q̈) for λ and V (``csrc/loop.c``; tiago's 30 s run above: 0.96 s loop CPU
against 46 s per step, ``benchmarks/bench_arm.py``); nhmf.conditions' sampled loop runs
it per step.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import _checks
from .errors import SettingError

#: the default ε of :func:`sgn` [rad/s] (module docstring)
SIGN_VELOCITY = 0.1
#: ε of :func:`sgn` [rad/s or m/s] when free arm joints have a ``<dynamics>`` (module
#: docstring, "Breaking loose": their rates are of the order of 0.1)
ARM_SIGN_VELOCITY = 0.01
#: how a run treats the URDF's joint dynamics: ``model`` (the plant has it and the
#: controller's model too), ``hide`` (the plant only: an unmodelled disturbance),
#: ``ignore`` (neither: the URDF's <dynamics> is not used)
MODES = ("model", "hide", "ignore")
#: the rate whose sgn_ε the controller's model of the dry part takes: the measured q̇
#: (``measured``: it cancels nhmf's plant exactly) or the reference v_r (``reference``:
#: it breaks a sticking joint loose; an arm's, module docstring "Breaking loose")
DRY_RATES = ("measured", "reference")


def sgn(x: Any, eps: Any) -> Any:
    r"""The regularised sign :math:`x/\sqrt{x^2+\epsilon^2}` (module docstring); for
    floats, NumPy arrays and sympy expressions alike."""
    return x / (x * x + eps * eps) ** 0.5


@dataclass(frozen=True, eq=False)
class JointFriction:
    """Viscous and dry friction of the joints behind the columns of B(q) (module docstring).

    ``joints``: per column k, the URDF joints it drives; ``damping`` b_k [N m s/rad] and
    ``friction`` f_k [N m] per column (the sums over a skid-steer side's wheels, which all
    turn at the side's rate up to sign); ``velocity``: ε of :func:`sgn` [rad/s];
    ``transmission``: the object whose ``B(q)`` gives the w_k (the constraints);
    ``implicit``: the plant integrates F as the lagged damper :meth:`damper` (the module
    docstring's "Stiff joints"; an arm's columns), else explicitly at the step's q̇;
    ``dry_rate``: the rate whose sgn_ε the controller's model takes for the dry part,
    :data:`DRY_RATES` (module docstring, "Breaking loose").
    """

    joints: tuple[tuple[str, ...], ...]
    damping: tuple[float, ...]
    friction: tuple[float, ...]
    transmission: Any
    velocity: float = SIGN_VELOCITY
    implicit: bool = False
    dry_rate: str = "measured"

    def __post_init__(self) -> None:
        r = len(self.joints)
        object.__setattr__(self, "joints", tuple(tuple(j) for j in self.joints))
        for name in ("damping", "friction"):
            vals = tuple(
                _checks.positive(x, f"joint {name}", allow_zero=True) for x in getattr(self, name)
            )
            if len(vals) != r:
                raise SettingError(
                    f"joint {name} needs {r} values (one per column of B), got {len(vals)}"
                )
            object.__setattr__(self, name, vals)
        object.__setattr__(self, "velocity", _checks.positive(self.velocity, "velocity"))
        if not isinstance(self.implicit, bool):
            raise SettingError(f"implicit must be True or False, got {self.implicit!r}")
        if self.dry_rate not in DRY_RATES:
            raise SettingError(
                f"dry_rate must be one of {', '.join(DRY_RATES)}; got {self.dry_rate!r}"
            )
        if not callable(getattr(self.transmission, "B", None)):
            raise SettingError(
                f"transmission must have a B(q) method (the constraints), got {type(self.transmission).__name__}"
            )

    @property
    def r(self) -> int:
        """Number of columns of B (of friction pairs)."""
        return len(self.joints)

    @property
    def coefficients(self) -> np.ndarray:
        """[b_1 … b_r, f_1 … f_r], the parameters :func:`regressor` multiplies."""
        return np.array(self.damping + self.friction, dtype=float)

    @property
    def parameter_names(self) -> tuple[str, ...]:
        """``"<joint>.damping"`` then ``"<joint>.friction"`` per column (joints of a column
        joined with ``+``)."""
        cols = ["+".join(j) for j in self.joints]
        return tuple(f"{c}.damping" for c in cols) + tuple(f"{c}.friction" for c in cols)

    def with_coefficients(self, coeffs: Any) -> JointFriction:
        """A copy with [b; f] = ``coeffs`` (2r values ≥ 0)."""
        c = _checks.vector(coeffs, 2 * self.r, "joint friction coefficients [b; f]")
        return JointFriction(
            self.joints,
            tuple(float(x) for x in c[: self.r]),
            tuple(float(x) for x in c[self.r :]),
            self.transmission,
            self.velocity,
            self.implicit,
            self.dry_rate,
        )

    def regressor(self, q: np.ndarray, qdot: np.ndarray, v_r: np.ndarray) -> np.ndarray:
        """Φ_F(q, q̇, v_r), n × 2r: :func:`regressor` with w_k the columns of B(q)."""
        B = np.asarray(self.transmission.B(q), dtype=float)
        return regressor(B, qdot, v_r, self.velocity, dry_rate=self.dry_rate)

    def force(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """F(q, q̇) of the module docstring [N or N m] (what the plant adds to C q̇ + G)."""
        return self.regressor(q, qdot, qdot) @ self.coefficients

    def damper(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        r"""K(q, q̇) = Σ_k w_k (b_k + f_k/\sqrt{(w_k^Tq̇)^2 + ε^2}) w_kᵀ (n × n, ⪰ 0)
        [N s/m or N m s/rad]: F(q, q̇) = K(q, q̇) q̇ exactly (the dry part's sgn_ε(x) =
        x/√(x² + ε²)), the damper the plant integrates implicitly (module docstring)."""
        B = np.asarray(self.transmission.B(q), dtype=float)
        x = B.T @ np.asarray(qdot, dtype=float)
        c = damper_coefficients(
            x, np.asarray(self.damping), np.asarray(self.friction), self.velocity
        )
        return (B * c) @ B.T

    def describe(self) -> dict[str, Any]:
        """JSON-friendly summary (for ``Results.meta``)."""
        return {
            "joints": [list(j) for j in self.joints],
            "damping": list(self.damping),
            "friction": list(self.friction),
            "sign_velocity": self.velocity,
            **({"plant_step": "implicit (lagged damper)"} if self.implicit else {}),
            **({"dry_rate": self.dry_rate} if self.dry_rate != "measured" else {}),
        }


def regressor(
    B: np.ndarray, qdot: np.ndarray, v_r: np.ndarray, eps: float, *, dry_rate: str = "measured"
) -> np.ndarray:
    r"""Φ_F = [w_k (w_kᵀ v_r) …, w_k sgn_ε(w_kᵀ q̇) …] (n × 2r) for B = [w_1 … w_r]
    (``dry_rate="reference"``: sgn_ε(w_kᵀ v_r)): Φ_F(q, q̇, v_r)[b; f] is the friction
    term of Property 1 extended (module docstring).  The arithmetic is
    :func:`regressor_entries`'s (what the compiled loop prints)."""
    B = np.asarray(B, dtype=float)
    qd, vr = np.asarray(qdot).tolist(), np.asarray(v_r).tolist()
    return np.array(regressor_entries(B.tolist(), qd, vr, eps, dry_rate=dry_rate))


def regressor_entries(
    B: Any, qdot: Any, v_r: Any, eps: Any, *, dry_rate: str = "measured"
) -> list[list[Any]]:
    """The rows of Φ_F (:func:`regressor`) from B (rows of r entries), q̇ and v_r given
    as sequences of numbers or sympy symbols: the one arithmetic of the friction term,
    run by the Python paths and printed as C (:func:`c_function`, the measured rate).
    ``dry_rate``: the dry part's sgn_ε of w_kᵀq̇ (``measured``) or of w_kᵀv_r
    (``reference``)."""
    n, r = len(qdot), len(B[0])
    ref = [sum(B[i][k] * v_r[i] for i in range(n)) for k in range(r)]
    if dry_rate == "reference":
        rate = ref
    else:
        rate = [sum(B[i][k] * qdot[i] for i in range(n)) for k in range(r)]
    return [
        [B[i][k] * ref[k] for k in range(r)] + [B[i][k] * sgn(rate[k], eps) for k in range(r)]
        for i in range(n)
    ]


def damper_coefficients(x: Any, damping: Any, friction: Any, eps: Any) -> Any:
    r"""c_k = b_k + f_k/\sqrt{x_k^2 + ε^2} of :meth:`JointFriction.damper`'s
    K = Σ_k w_k c_k w_kᵀ at the joint rates x_k = w_kᵀq̇ [N m s/rad]: the one arithmetic
    of the lagged damper, for NumPy arrays (the per-step plant) and sympy symbols
    (:func:`damper_c_function`, the compiled loop's ``k_damp``) alike."""
    return damping + friction / (x * x + eps * eps) ** 0.5


def damper_entries(B: Any, qdot: Any, damping: Any, friction: Any, eps: Any) -> list[list[Any]]:
    """The rows of K = Σ_k w_k c_k w_kᵀ (:meth:`JointFriction.damper`, n × n) from B (rows
    of r entries), q̇ (n), b and f (r each) as sequences of numbers or sympy symbols, with
    c_k of :func:`damper_coefficients` (what :func:`damper_c_function` prints)."""
    n, r = len(qdot), len(B[0])
    x = [sum(B[i][k] * qdot[i] for i in range(n)) for k in range(r)]
    c = [damper_coefficients(x[k], damping[k], friction[k], eps) for k in range(r)]
    return [[sum(B[i][k] * c[k] * B[j][k] for k in range(r)) for j in range(n)] for i in range(n)]


@functools.lru_cache(maxsize=16)
def _printed(kind: str, n: int, r: int, dry_rate: str = "measured") -> Any:
    """The printed C function ``kind`` (``fric`` or ``damp``) for n coordinates and r
    columns, through nhmf's cache of generated source (keyed by this module's and
    :mod:`nhmf.codegen`'s code and sympy's version): sympy prints it once (~1 s for an
    arm's n = 11, r = 10), later runs read it back."""
    import ast
    import hashlib
    from importlib.metadata import version
    from pathlib import Path

    from ._files import source_digest as _digest
    from .backstepping import cached_source
    from .codegen import CFunction, module_tail

    here = Path(__file__)
    parts = [_digest(str(here)), _digest(str(here.with_name("codegen.py"))), version("sympy")]
    key = hashlib.sha256("\0".join(parts).encode()).hexdigest()[:16]
    make = _damper_c if kind == "damp" else functools.partial(_fric_c, dry_rate=dry_rate)
    src = cached_source(
        f"friction_{kind}_{dry_rate}_n{n}_r{r}_{key}.py", lambda: module_tail([make(n, r)])
    )
    ((name, (n_in, n_out, code)),) = ast.literal_eval(src.split("=", 1)[1].strip()).items()
    return CFunction(name, n_in, n_out, code)


def c_function(n: int, r: int, *, dry_rate: str = "measured") -> Any:
    """``k_fric(B (n×r, row-major), q̇ (n), v_r (n), ε) -> Φ_F (n×2r, row-major)``,
    printed from :func:`regressor_entries` (:class:`nhmf.codegen.Function`) with the
    law's ``dry_rate`` (the plant's F = Φ_F(q, q̇, q̇)[b; f] is the same for both);
    cached (:func:`_printed`)."""
    return _printed("fric", n, r, dry_rate)


def damper_c_function(n: int, r: int) -> Any:
    """``k_damp(B (n×r, row-major), q̇ (n), b (r), f (r), ε) -> K (n×n, row-major)``, the
    lagged damper of :meth:`JointFriction.damper` printed from :func:`damper_entries`
    (the compiled loop's implicit plant step, :mod:`nhmf.accel`); cached
    (:func:`_printed`)."""
    return _printed("damp", n, r)


def _fric_c(n: int, r: int, *, dry_rate: str) -> Any:
    """:func:`c_function`, printed now."""
    import sympy as sp

    from .codegen import Function

    B = [[sp.Symbol(f"B_{i}_{k}") for k in range(r)] for i in range(n)]
    qd = [sp.Symbol(f"qd_{i}") for i in range(n)]
    vr = [sp.Symbol(f"vr_{i}") for i in range(n)]
    eps = sp.Symbol("eps")
    fn = Function("fric", [str(x) for row in B for x in row] + [str(x) for x in (*qd, *vr, eps)])
    fn.returns([e for row in regressor_entries(B, qd, vr, eps, dry_rate=dry_rate) for e in row])
    return fn.c()


def _damper_c(n: int, r: int) -> Any:
    """:func:`damper_c_function`, printed now."""
    import sympy as sp

    from .codegen import Function

    B = [[sp.Symbol(f"B_{i}_{k}") for k in range(r)] for i in range(n)]
    qd = [sp.Symbol(f"qd_{i}") for i in range(n)]
    b = [sp.Symbol(f"b_{k}") for k in range(r)]
    f = [sp.Symbol(f"f_{k}") for k in range(r)]
    eps = sp.Symbol("eps")
    names = [str(x) for row in B for x in row] + [str(x) for x in (*qd, *b, *f, eps)]
    fn = Function("damp", names)
    rows = damper_entries(B, qd, b, f, eps)
    named = [(f"K_{i}_{j}", e) for i, row in enumerate(rows) for j, e in enumerate(row)]
    fn.returns(list(fn.assign_cse(named, "_c").values()))
    return fn.c()


def from_urdf(
    desc: Any,
    joints: Sequence[Sequence[str]],
    transmission: Any,
    *,
    velocity: float = SIGN_VELOCITY,
    implicit: bool = False,
    dry_rate: str = "measured",
) -> JointFriction | None:
    """The :class:`JointFriction` of the URDF ``desc``'s joints behind B's columns
    (``joints[k]``: the joints column k drives), or None when none of them has a
    ``<dynamics>`` damping or friction (then every result stays as without it)."""
    damping = tuple(sum(desc.joint(j).damping for j in col) for col in joints)
    friction = tuple(sum(desc.joint(j).friction for j in col) for col in joints)
    if not any(damping) and not any(friction):
        return None
    cols = tuple(tuple(c) for c in joints)
    return JointFriction(cols, damping, friction, transmission, velocity, implicit, dry_rate)


def mode(value: Any) -> str:
    """``value`` if it is one of :data:`MODES`, else a :class:`SettingError`."""
    if value not in MODES:
        raise SettingError(f"joint friction must be one of {', '.join(MODES)}; got {value!r}")
    return str(value)


def joint_dynamics_lines(desc: Any, joints: Sequence[str] | None = None) -> list[str]:
    """``nhmf info``'s table of the ``<dynamics>`` of ``joints`` (default: every moving
    joint with one), one line each: damping [N m s/rad], friction [N m]."""
    names = [j.name for j in desc.moving_joints()] if joints is None else list(joints)
    rows = []
    for nm in names:
        j = desc.joint(nm)
        if joints is None and not (j.damping or j.friction):
            continue
        rows.append(
            f"  {nm:<32} damping {j.damping:>9.4g} N m s/rad   friction {j.friction:>9.4g} N m"
        )
    if not rows:
        return ["joint dynamics: no <dynamics damping friction> on the moving joints"]
    return ["joint dynamics (URDF <dynamics>; nhmf's plant and MuJoCo apply them):", *rows]

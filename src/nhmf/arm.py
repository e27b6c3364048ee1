r"""Mobile manipulators: the arm's joints move under the same law as the base (issue #27).

The coordinates are q = (q_b, q_a): the base's world coordinates q_b = (x, y, θ) and the
free arm joints q_a ∈ ℝ^{n_a} [rad or m]; every other joint stays locked.  The rolling
constraints act on the base only, so (eqs. (2), (4))

.. math::

    J(q) = [\,J_b(q_b)\ \ 0\,],\qquad
    R(q) = \begin{bmatrix} R_b(q_b) & 0 \\ 0 & I_{n_a} \end{bmatrix},\qquad
    B(q) = \begin{bmatrix} B_b(q_b) & 0 \\ 0 & I_{n_a} \end{bmatrix},

J R = 0, and ν = (v_b, q̇_a): the base's velocities and the arm's joint rates
(:class:`ArmConstraints`).  With the chained form of the base, u_b = Ω₁⁻¹ v_b, the input
vector of the law is u = (u_b, q̇_a) and

.. math::

    \dot q = R_2 u,\qquad R_2 = \begin{bmatrix} R_b\Omega_1 & 0 \\ 0 & I \end{bmatrix},\qquad
    \dot R_2 = \begin{bmatrix} \dot R_b\Omega_1 + R_b\dot\Omega_1 & 0 \\ 0 & 0 \end{bmatrix}.

**The arm's embedded control.**  With the desired joint motion q_a,d(t) (:class:`ArmMotion`)
and the joint-space error e_a = q_a − q_a,d, the arm's part of z is the reference rate

.. math:: z_a = \nu_{a,r} = \dot q_{a,d} - \Lambda_a e_a,\qquad
          \dot z_a = \ddot q_{a,d} - \Lambda_a \dot e_a,\qquad \Lambda_a = k_a I

(k_a [1/s] is :attr:`nhmf.controller.Gains.k_arm`).  With ũ_a = q̇_a − z_a,
ė_a = −Λ_a e_a + ũ_a, so V_a = ½ e_aᵀe_a obeys V̇_a = −k_a e_aᵀe_a + ũ_aᵀ e_a: the arm's
entry of Λ is e_a, exactly as eq. (27) gives the base's V̇₁ = −W₁ + ũ_bᵀΛ_b.

**One law.**  z = (z_b, z_a), ż = (ż_b, ż_a), Λ = (Λ_b, e_a) and the full R₂ enter the one
robust law of eqs. (15)–(16) (:meth:`nhmf.controller.RobustMotionForceController._assemble`):

.. math::

    F = \Phi_1(\beta_0 + \varphi) - K_e R_2\tilde u - R_2(R_2^TR_2)^{-1}\Lambda,\qquad
    \Phi_1 = \Phi(q, \dot q, R_2 z, R_2\dot z + \dot R_2 z),\qquad \tilde u = u - z,

with the regressor Φ (Property 1) over *every* body — base and arm — so Φ₁β is the whole
robot's D(R₂ż + Ṙ₂z) + C R₂z + G, including the arm's reaction on the base; the robust
term φ of (16) runs over the whole β (w = Φ₁ᵀR₂ũ).  η̇ (19) is the base's.

**Lyapunov argument.**  Take

.. math:: V = V_1 + \tfrac12 e_a^Te_a + \tfrac12 \tilde u^T R_2^T D R_2 \tilde u .

Since q̈ = R₂u̇ + Ṙ₂u and D q̈ + C q̇ + G = F + Jᵀλ, with Rᵀ Jᵀ = 0 (so R₂ᵀJᵀ = 0: the
constraint force does no work on ũ) and Property 1 (D(R₂ż + Ṙ₂z) + C R₂z + G = Φ₁β),

.. math:: R_2^T D R_2\dot{\tilde u} + R_2^T(D\dot R_2 + C R_2)\tilde u = R_2^T(F - \Phi_1\beta).

Ḋ − 2C skew (Property 4) gives d/dt ½ũᵀR₂ᵀDR₂ũ = ũᵀR₂ᵀ(F − Φ₁β), hence

.. math::

    \dot V &= -W_1 - k_a e_a^Te_a + \tilde u^T\Lambda
             + \tilde u^TR_2^T\bigl(\Phi_1(\beta_0 + \varphi - \beta) - K_eR_2\tilde u
             - R_2(R_2^TR_2)^{-1}\Lambda\bigr) \\
           &= -W_1 - k_a e_a^Te_a - \tilde u^TR_2^TK_eR_2\tilde u + w^T(\varphi - \Delta\beta),

W₁ = Σ k_i s_i² u_d1^{2l} + k_n s_n² + k₀η² ≥ 0 (eq. (27)), Δβ = β − β₀, ‖Δβ‖ ≤ ρ.  The
Λ terms cancel because R₂ᵀR₂(R₂ᵀR₂)⁻¹ = I — for the full Λ, base and arm.  With
φ = −ρw/(‖w‖ + ε): wᵀφ − wᵀΔβ ≤ −ρ‖w‖²/(‖w‖ + ε) + ρ‖w‖ = ρε‖w‖/(‖w‖ + ε) < ρε, so

.. math:: \dot V \le -W_1 - k_a\lVert e_a\rVert^2 - \lambda_{min}(R_2^TK_eR_2)\lVert\tilde u\rVert^2 + \rho\epsilon,

V̇ ≤ 0 outside the boundary layer {W₁ + k_a‖e_a‖² + λ_min‖ũ‖² ≤ ρε} (ε = 0: V̇ ≤ 0
everywhere, the discontinuous law (16)).  The arm adds no assumption: its rows have no
constraint, its input is its own rate, and its coupling with the base is in D, C, G —
in Φ₁, not in a separate term.  The part of V̇ that the embedded control fixes (the first
line without the ũᵀR₂ᵀ(…) bracket) is tested as an identity at seeded states
(tests/test_arm.py, as the base's V̇₁ test).

Desired arm motion (:class:`ArmMotion`): ``hold`` (the reference pose), ``sine`` (from the
reference pose with zero velocity, inside the URDF limits) or a CSV of t and joint columns.
On a base path that needs chart switching (the figure-eight, a CSV path that turns past
π/3: :mod:`nhmf.switching`) the arm keeps its coordinates and its clock through every
switch (:class:`nhmf.switching.ArmSwitchedTrajectory`).  Which joints can be arm joints:
:func:`arm_joint_names`, :func:`arm_candidates`.
"""

from __future__ import annotations

import csv
import difflib
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import _checks
from .baselines import ComputedTorqueController, KinematicPDController
from .constraints import NonholonomicConstraints
from .controller import RobustMotionForceController
from .errors import JointError, SettingError, TrajectoryError, UnknownJointError, setting
from .trajectory import Desired, Trajectory

#: the built-in desired arm motions (``--arm-trajectory``; or a CSV path)
ARM_TRAJECTORIES = ("hold", "sine")
#: the sine's frequency [Hz]: q_a,d = q_ref + a (1 − cos 2πft)/2, period 10 s
SINE_FREQUENCY = 0.1
#: the sine's stroke a as a fraction of the room between q_ref and the farther limit
SINE_FRACTION = 0.5
#: the largest stroke [rad for a revolute or continuous joint, m for a prismatic one]
SINE_MAX_STROKE = {"revolute": 0.5, "continuous": 0.5, "prismatic": 0.1}
#: the wheel roles of :func:`nhmf.bases.classify` that an arm joint cannot have
WHEEL_ROLES = ("driven", "steered", "caster", "passive")


@dataclass(frozen=True)
class ArmJoint:
    """One free arm joint: its URDF name and type, its coordinate in q, its limits [rad or
    m] (None: unbounded), its ``<limit effort>`` [N m or N] (None: none given) and the
    reference pose q_ref [rad or m] (0, or the nearest limit when 0 is outside them)."""

    name: str
    type: str
    index: int
    lower: float | None
    upper: float | None
    effort: float | None
    reference: float

    def inside(self, value: float, tol: float = 1e-9) -> bool:
        lo = -math.inf if self.lower is None else self.lower
        hi = math.inf if self.upper is None else self.upper
        return lo - tol <= value <= hi + tol


def arm_joint_names(desc: Any, classification: Any, arm: Sequence[str]) -> list[str]:
    """The free arm joints named by ``arm`` (or ``("all",)``: every actuated non-wheel
    joint), checked before any work: a name not in the file (did-you-mean), a wheel
    (any role of :data:`WHEEL_ROLES`), a joint that carries a wheel (a suspension, a
    caster's swivel), or a passive joint (:func:`passive_reason`: a ``<mimic>`` follower,
    no actuation evidence, a drive shared with more joints than actuators, effort 0, no
    range of motion) is a :class:`JointError`, one line each; ``all`` leaves those out."""
    names = [str(a) for a in arm]
    if names == ["all"]:
        out = [nm for nm, why in arm_candidates(desc, classification) if why is None]
        if not out:
            raise JointError(
                f"{desc.name} ({desc.origin.name}) has no actuated non-wheel joint for "
                f"{setting('arm')} all"
            )
        return out
    moving = {j.name: j for j in desc.moving_joints()}
    wheels = _wheels(classification)
    carries = _wheel_carriers(desc, wheels)
    if len(set(names)) != len(names) or not names:
        raise SettingError(
            f"{setting('arm')} names distinct joints (or 'all'); got {','.join(names)!r}"
        )
    for nm in names:
        if nm == "all":
            raise SettingError(f"{setting('arm')} all stands alone (drop the other names)")
        if nm not in moving:
            close = difflib.get_close_matches(nm, list(moving), n=1)
            if close:
                raise JointError(
                    f"arm joint {nm!r} is not a moving joint of {desc.name}; did you mean {close[0]!r}?"
                )
            raise UnknownJointError(nm, list(moving))
        if nm in wheels:
            raise JointError(
                f"arm joint {nm!r} is a wheel of {desc.name} ({wheels[nm]}); an arm joint is "
                "an actuated non-wheel joint"
            )
        if nm in carries:
            raise JointError(
                f"arm joint {nm!r} carries the wheel {carries[nm]!r} (a suspension or a swivel): "
                "moving it would move the base's wheels; leave it out of "
                f"{setting('arm')} (it stays locked)"
            )
        why = passive_reason(desc, moving[nm])
        if why is not None:
            raise JointError(
                f"arm joint {nm!r} is passive ({why}); it cannot follow a motion: leave it out "
                f"of {setting('arm')}"
            )
    return names


def arm_candidates(desc: Any, classification: Any) -> list[tuple[str, str | None]]:
    """Every moving non-wheel joint of ``desc`` in file order, with why it cannot be an
    arm joint (None: ``--arm all`` takes it): it carries a wheel, or
    :func:`passive_reason` (what ``nhmf info`` lists)."""
    wheels = _wheels(classification)
    carries = _wheel_carriers(desc, wheels)  # in the roles' order: the same text every run
    out: list[tuple[str, str | None]] = []
    for j in desc.moving_joints():
        if j.name in wheels:
            continue
        if j.name in carries:
            out.append((j.name, f"carries the wheel {carries[j.name]!r}"))
        else:
            out.append((j.name, passive_reason(desc, j)))
    return out


def _wheels(classification: Any) -> dict[str, str]:
    """The wheel joints of a classification (any role of :data:`WHEEL_ROLES`), by name ->
    role, in the roles' order."""
    return {r.wheel.joint: r.role for r in classification.roles if r.role in WHEEL_ROLES}


def _wheel_carriers(desc: Any, wheels: dict[str, str]) -> dict[str, str]:
    """Moving joints between the root and a wheel, by name -> the first wheel below."""
    from .bases import _ancestors

    out: dict[str, str] = {}
    for wheel in wheels:
        for j in _ancestors(desc, desc.joint(wheel).parent):
            if j.type != "fixed":
                out.setdefault(j.name, wheel)
    return out


def passive_reason(desc: Any, joint: Any) -> str | None:
    """Why ``joint`` of ``desc`` cannot be driven as an arm joint (None: it can): a
    ``<mimic>`` follower; a file with actuation evidence (:meth:`nhmf.urdf.UrdfDescription.actuated`)
    that does not name it; one of a group of joints driven by fewer actuators
    (:attr:`nhmf.urdf.UrdfDescription.coupled`); ``<limit effort>`` 0; limits that leave
    no motion; a type other than revolute, continuous or prismatic."""
    if joint.mimic is not None:
        return f"it mimics {joint.mimic[0]!r}"
    if joint.effort is not None and joint.effort <= 0:
        return "its <limit effort> is 0"
    if joint.lower is not None and joint.upper is not None and joint.upper - joint.lower <= 0:
        return f"its limits [{joint.lower:g}, {joint.upper:g}] leave no motion"
    if joint.type not in SINE_MAX_STROKE:
        return f"type {joint.type!r}"
    for joints, actuators in getattr(desc, "coupled", ()):
        if joint.name in joints:
            return (
                f"it shares {'the actuator' if len(actuators) == 1 else 'the actuators'} "
                f"{', '.join(actuators)} with {len(joints) - 1} other joints: an underactuated "
                "drive, one motor for several joints"
            )
    if desc.actuated(joint.name) is False:
        if desc.transmissions:
            return "no <transmission>, <ros2_control> or drive plugin of the file names it"
        return "it has no <limit effort> where other joints of the file have one"
    return None


def arm_joints(
    desc: Any, names: Sequence[str], coordinate_names: Sequence[str]
) -> tuple[ArmJoint, ...]:
    """The :class:`ArmJoint` of each name, in the order of the model's coordinates."""
    out = []
    for nm in names:
        j = desc.joint(nm)
        lower = None if j.type == "continuous" else j.lower
        upper = None if j.type == "continuous" else j.upper
        ref = 0.0
        if lower is not None and ref < lower:
            ref = float(lower)
        if upper is not None and ref > upper:
            ref = float(upper)
        out.append(
            ArmJoint(
                name=nm, type=j.type, index=list(coordinate_names).index(nm),
                lower=lower, upper=upper, effort=j.effort, reference=ref,
            )
        )  # fmt: skip
    return tuple(sorted(out, key=lambda a: a.index))


def final_error(results: Any, index: Sequence[int] | None = None) -> float:
    """The arm's final joint error max_j |q_a,j − q_a,d,j| at the last sample of
    ``results`` [rad, m for a prismatic joint], over the coordinates ``index`` (default:
    ``meta["arm"]["index"]``)."""
    idx = list(results.meta["arm"]["index"] if index is None else index)
    return float(np.max(np.abs(results.q[-1, idx] - results.q_d[-1, idx])))


def limit_excursions(results: Any, *, tol: float = 1e-3) -> list[tuple[str, float, float]]:
    """[(joint, how far [rad or m], t [s])] of each arm joint of a run (``meta["arm"]``)
    that went more than ``tol`` [rad or m] outside its URDF limits, worst first: nhmf's
    plant has no joint stops, so a transient can carry a joint past them (the run
    summary says so; ``tol`` keeps a joint tracking a motion that ends at its limit out)."""
    arm = results.meta["arm"]
    out = []
    for k, i in enumerate(arm["index"]):
        q = np.asarray(results.q[:, i], dtype=float)
        lo, hi = arm["lower"][k], arm["upper"][k]
        over = np.maximum(
            np.zeros_like(q) if lo is None else lo - q, np.zeros_like(q) if hi is None else q - hi
        )
        j = int(np.argmax(over))
        if over[j] > tol:
            out.append((str(arm["joints"][k]), float(over[j]), float(results.t[j])))
    return sorted(out, key=lambda x: -x[1])


# ---------------------------------------------------------------- the desired arm motion
class ArmMotion:
    r"""q_a,d(t), q̇_a,d(t), q̈_a,d(t) of the free arm joints [rad, m; /s; /s²].

    ``hold``: q_a,d = q_ref.  ``sine``: per joint j,

    .. math:: q_{a,d,j}(t) = q_{ref,j} + \frac{a_j}{2}\,(1 - \cos 2\pi f t),

    f = :data:`SINE_FREQUENCY` (``frequency``), a_j = ± :data:`SINE_FRACTION` of the room
    between q_ref and the farther limit (towards it), at most :data:`SINE_MAX_STROKE`: it
    starts at the reference pose with zero velocity (the start is consistent) and stays
    inside the limits.  A CSV: a clamped cubic spline through its samples (held at the
    last one after its end), see :meth:`from_csv`.
    """

    def __init__(
        self, joints: Sequence[ArmJoint], kind: str = "hold", *, frequency: float = SINE_FREQUENCY,
        spline: Any = None, source: str | None = None,
    ) -> None:  # fmt: skip
        if kind not in (*ARM_TRAJECTORIES, "csv"):
            raise SettingError(
                f"arm trajectory must be one of {', '.join(ARM_TRAJECTORIES)} or a CSV file; got {kind!r}"
            )
        if (kind == "csv") != (spline is not None):
            raise SettingError(
                "an arm trajectory of kind 'csv' takes a spline (ArmMotion.from_csv)"
            )
        self.joints = tuple(joints)
        self.kind = kind
        self.frequency = _checks.positive(frequency, "arm sine frequency")
        self.reference = np.array([j.reference for j in self.joints])
        self.stroke = np.array([_stroke(j) for j in self.joints]) if kind == "sine" else None
        self._spline = spline
        self.source = source
        self._t_last = None if spline is None else float(spline.x[-1])

    @property
    def label(self) -> str:
        return self.source if self.kind == "csv" and self.source else self.kind

    def jet(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q_a,d, q̇_a,d, q̈_a,d) at ``t`` [s]: the row of :meth:`jets` at t."""
        qa, qa_dot, qa_ddot = self.jets(np.array([float(t)]))
        return qa[0], qa_dot[0], qa_ddot[0]

    def jets(self, ts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q_a,d, q̇_a,d, q̈_a,d) at the times ``ts`` [s] (1-D), each (len(ts), n_a):
        the desired arm motion the compiled loop reads with its samples."""
        ts = np.asarray(ts, dtype=float).reshape(-1, 1)
        na = len(self.joints)
        zero = np.zeros((ts.shape[0], na))
        if self.kind == "hold":
            return self.reference + zero, zero, zero.copy()
        if self.kind == "sine":
            w = 2 * math.pi * self.frequency
            a = self.stroke if self.stroke is not None else np.zeros(na)
            return (
                self.reference + 0.5 * a * (1 - np.cos(w * ts)),
                0.5 * a * w * np.sin(w * ts),
                0.5 * a * w * w * np.cos(w * ts),
            )
        sp = self._spline
        after = ts[:, 0] >= self._t_last  # held at the last sample after the end
        tc = np.minimum(ts[:, 0], self._t_last)  # type: ignore[arg-type]
        qa = np.asarray(sp(tc), dtype=float).reshape(-1, na)
        qa_dot = np.asarray(sp(tc, 1), dtype=float).reshape(-1, na)
        qa_ddot = np.asarray(sp(tc, 2), dtype=float).reshape(-1, na)
        qa_dot[after] = 0.0
        qa_ddot[after] = 0.0
        return qa, qa_dot, qa_ddot

    @classmethod
    def from_csv(cls, path: str | Path, joints: Sequence[ArmJoint]) -> ArmMotion:
        """A CSV with a header ``t,JOINT,…``: the columns are exactly the arm's joints (any
        order), t [s] strictly increasing from 0, every value (and the spline between
        samples) inside the joint's URDF limits.  One-line :class:`TrajectoryError` else."""
        from scipy.interpolate import CubicSpline

        p = Path(path)
        try:
            with p.open(newline="") as fh:
                rows = [r for r in csv.reader(fh) if r and not r[0].lstrip().startswith("#")]
        except OSError as exc:
            raise TrajectoryError(
                f"cannot read the arm trajectory {str(p)!r}: {exc.strerror}"
            ) from None
        if not rows:
            raise TrajectoryError(f"the arm trajectory {str(p)!r} is empty")
        header = [h.strip() for h in rows[0]]
        want = [j.name for j in joints]
        if not header or header[0] != "t" or sorted(header[1:]) != sorted(want):
            raise TrajectoryError(
                f"the arm trajectory {str(p)!r} must have the columns t,{','.join(want)} "
                f"(the --arm joints, any order); got {','.join(header)}"
            )
        try:
            data = np.array([[float(x) for x in r] for r in rows[1:]], dtype=float)
        except ValueError as exc:
            raise TrajectoryError(
                f"the arm trajectory {str(p)!r} has a value that is not a number: {exc}"
            ) from None
        if data.ndim != 2 or data.shape[0] < 2 or data.shape[1] != len(header):
            raise TrajectoryError(
                f"the arm trajectory {str(p)!r} needs at least two full rows of {len(header)} numbers"
            )
        if not np.all(np.isfinite(data)):
            raise TrajectoryError(f"the arm trajectory {str(p)!r} has a value that is not finite")
        t = data[:, 0]
        if t[0] != 0.0 or np.any(np.diff(t) <= 0):
            raise TrajectoryError(
                f"the arm trajectory {str(p)!r}: t must start at 0 and strictly increase"
            )
        cols = np.column_stack([data[:, 1 + header[1:].index(nm)] for nm in want])
        spline = CubicSpline(t, cols, bc_type="clamped")
        dense = spline(np.linspace(0.0, t[-1], 20 * len(t)))
        for k, j in enumerate(joints):
            for values, where in (
                (cols[:, k], "a sample"),
                (dense[:, k], "the spline between samples"),
            ):
                bad = [v for v in values if not j.inside(float(v))]
                if bad:
                    raise TrajectoryError(
                        f"the arm trajectory {str(p)!r}: {where} of {j.name} = {bad[0]:.6g} leaves its "
                        f"limits [{j.lower:g}, {j.upper:g}]"
                    )
        return cls(joints, "csv", spline=spline, source=str(p))


def _stroke(j: ArmJoint) -> float:
    """The signed stroke a_j of the sine (towards the farther limit)."""
    cap = SINE_MAX_STROKE[j.type]
    if j.lower is None or j.upper is None:
        return cap
    up, down = j.upper - j.reference, j.reference - j.lower
    if up >= down:
        return min(SINE_FRACTION * up, cap)
    return -min(SINE_FRACTION * down, cap)


def arm_motion(spec: str | Path, joints: Sequence[ArmJoint]) -> ArmMotion:
    """``hold``, ``sine`` or a CSV path (:class:`ArmMotion`)."""
    text = str(spec)
    if text in ARM_TRAJECTORIES:
        return ArmMotion(joints, text)
    if text.lower().endswith(".csv") or Path(text).is_file():
        return ArmMotion.from_csv(text, joints)
    raise SettingError(
        f"arm trajectory must be one of {', '.join(ARM_TRAJECTORIES)} or a CSV file; got {text!r}"
    )


@dataclass(frozen=True)
class ArmDesired(Desired):
    """A :class:`~nhmf.trajectory.Desired` sample of the base with the arm's desired joint
    motion: ``q``, ``qdot`` are the whole robot's (base, arm) and ``qa``, ``qa_dot``,
    ``qa_ddot`` the arm's [rad, m; /s; /s²]."""

    qa: np.ndarray = field(default_factory=lambda: np.zeros(0))
    qa_dot: np.ndarray = field(default_factory=lambda: np.zeros(0))
    qa_ddot: np.ndarray = field(default_factory=lambda: np.zeros(0))


class ArmTrajectory(Trajectory):
    """The base's trajectory and the arm's :class:`ArmMotion`, sampled together; ``t0``
    [s] shifts the arm's clock (a segment of a switched path, whose t = 0 is the world's
    t0: :class:`nhmf.switching.ArmSwitchedTrajectory`)."""

    name: Any

    def __init__(self, base: Trajectory, motion: ArmMotion, *, t0: float = 0.0) -> None:
        self.base = base
        self.motion = motion
        self.t0 = float(t0)
        self.n = base.n
        self.chained = getattr(base, "chained", None)
        self.name = getattr(base, "name", None)

    def at(self, t: float) -> ArmDesired:
        d = self.base.at(t)
        qa, qa_dot, qa_ddot = self.motion.jet(t + self.t0)
        q = None if d.q is None else np.concatenate([d.q, qa])
        qdot = None if d.qdot is None else np.concatenate([d.qdot, qa_dot])
        return ArmDesired(
            y=d.y, ud1=d.ud1, ud2=d.ud2, q=q, qdot=qdot, alpha=d.alpha,
            qa=qa, qa_dot=qa_dot, qa_ddot=qa_ddot,
        )  # fmt: skip


# ---------------------------------------------------------------- the constraints
class ArmConstraints(NonholonomicConstraints):
    """J, R, Ṙ, B of a base carrying ``n_arm`` free joints (module docstring): the base's
    own on q_b = q[:n_b], zero columns of J and identity blocks of R and B for the arm."""

    def __init__(self, base: NonholonomicConstraints, n_arm: int) -> None:
        if n_arm < 1:
            raise SettingError(f"an arm has at least one joint; got n_arm = {n_arm}")
        self.base = base
        self.n_base = base.n
        self.n_arm = int(n_arm)
        self.n = base.n + self.n_arm
        self.m = base.m
        self.r = base.r + self.n_arm

    def J(self, q: np.ndarray) -> np.ndarray:
        out = np.zeros((self.m, self.n))
        out[:, : self.n_base] = self.base.J(q[: self.n_base])
        return out

    def R(self, q: np.ndarray) -> np.ndarray:
        nb, pb = self.n_base, self.base.p
        out = np.zeros((self.n, pb + self.n_arm))
        out[:nb, :pb] = self.base.R(q[:nb])
        out[nb:, pb:] = np.eye(self.n_arm)
        return out

    def Rdot(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        nb, pb = self.n_base, self.base.p
        out = np.zeros((self.n, pb + self.n_arm))
        out[:nb, :pb] = self.base.Rdot(q[:nb], qdot[:nb])
        return out

    def B(self, q: np.ndarray) -> np.ndarray:
        nb, rb = self.n_base, self.base.r
        out = np.zeros((self.n, self.r))
        out[:nb, :rb] = self.base.B(q[:nb])
        out[nb:, rb:] = np.eye(self.n_arm)
        return out

    def velocities(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        nb = self.n_base
        return np.concatenate([self.base.velocities(q[:nb], qdot[:nb]), qdot[nb:]])

    def symbolic(self, q: tuple[Any, ...]) -> dict[str, Any] | None:
        """R, J (and B) of q = (q_b, q_a) as sympy matrices, from the base's own
        ``symbolic`` (None: the base has none), with ``arm`` = (n_b, n_a): the generated
        code of :mod:`nhmf.fused` reads the arm's rows and columns from it (and checks
        that the base's hook is its own, :func:`nhmf.fused.describes_itself`)."""
        base = self.base
        hook = getattr(base, "symbolic", None)
        if hook is None:
            return None
        nb, na, pb, rb = self.n_base, self.n_arm, base.p, base.r
        ex = hook(tuple(q[:nb]))
        if ex is None or "R" not in ex or "J" not in ex:
            return None
        import sympy as sp

        R = sp.zeros(self.n, pb + na)
        R[:nb, :pb] = sp.Matrix(ex["R"])
        R[nb:, pb:] = sp.eye(na)
        J = sp.zeros(self.m, self.n)
        J[:, :nb] = sp.Matrix(ex["J"])
        out: dict[str, Any] = {"R": R, "J": J, "arm": (nb, na)}
        if "B" in ex:
            B = sp.zeros(self.n, rb + na)
            B[:nb, :rb] = sp.Matrix(ex["B"])
            B[nb:, rb:] = sp.eye(na)
            out["B"] = B
        return out


# ---------------------------------------------------------------- the law
def arm_law(e_a: Any, qa_dot: Any, qad_dot: Any, qad_ddot: Any, k_a: Any) -> tuple[Any, Any, Any]:
    r"""The arm's embedded control (module docstring), the one source of both the
    reference path (:meth:`ArmKinematicLoop.kinematic_loop`) and the generated tick of
    :mod:`nhmf.fused` (called there on sympy column matrices):

    .. math:: z_a = \dot q_{a,d} - k_a e_a,\qquad
              \dot z_a = \ddot q_{a,d} - k_a(\dot q_a - \dot q_{a,d}),\qquad
              V_a = \tfrac12 e_a^Te_a

    with e_a = q_a − q_a,d [rad, m], q̇_a, q̇_a,d [/s], q̈_a,d [/s²] (n_a-vectors: NumPy
    arrays or sympy matrices) and k_a [1/s]; returns (z_a, ż_a, V_a)."""
    z_a = qad_dot - k_a * e_a
    z_a_dot = qad_ddot - k_a * (qa_dot - qad_dot)
    return z_a, z_a_dot, 0.5 * e_a.dot(e_a)


class ArmKinematicLoop:
    """The kinematic loop over a base and its arm (module docstring), for a law of
    eqs. (15)–(19) or a baseline of :mod:`nhmf.baselines` that keeps the paper's kinematic
    loop: only :meth:`kinematic_loop` is replaced; what it returns (u, z, ż, Λ, R₂, Ṙ₂ of
    the whole robot) goes through the law's own regressor and force."""

    constraints: Any
    chained: Any
    gains: Any
    law: Any
    k: Any

    @property
    def n_base(self) -> int:
        return int(self.constraints.n_base)

    @property
    def n_arm(self) -> int:
        return int(self.constraints.n_arm)

    def kinematic_loop(
        self, t: float, q: np.ndarray, qdot: np.ndarray, eta: float, des: Desired
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """The base's chart check, chained state and backstepping, and the arm's
        e_a, z_a, ż_a (module docstring), stacked: u, z, ż, Λ and R₂, Ṙ₂ of the whole robot."""
        if not isinstance(des, ArmDesired) or des.qa.shape != (self.n_arm,):
            raise TrajectoryError(
                f"an arm controller needs the arm's desired motion ({self.n_arm} joints) in each "
                "sample (an nhmf.arm.ArmTrajectory)"
            )
        nb, na = self.n_base, self.n_arm
        cons, ch = self.constraints.base, self.chained
        qb, qdb = q[:nb], qdot[:nb]
        ch.check_chart(qb, t=t)
        Rb = cons.R(qb)
        Om = ch.omega1(qb)
        ub = _checks.solve_small(Om, cons.velocities(qb, qdb))
        b = self.law.evaluate(ch.psi(qb), des.y, des.ud1, des.ud2, eta, ub, self.gains.k0, self.k)
        e_a = q[nb:] - des.qa
        z_a, z_a_dot, V_a = arm_law(e_a, qdot[nb:], des.qa_dot, des.qa_ddot, self.gains.k_arm)
        R2 = np.zeros((nb + na, 2 + na))
        R2[:nb, :2] = Rb @ Om
        R2[nb:, 2:] = np.eye(na)
        R2_dot = np.zeros_like(R2)
        R2_dot[:nb, :2] = cons.Rdot(qb, qdb) @ Om + Rb @ ch.omega1_dot(qb, qdb)
        cs = {"y": ch.psi(qb), "u": np.concatenate([ub, qdot[nb:]]), "R2": R2, "R2_dot": R2_dot}
        full = dict(b)
        full["z"] = np.concatenate([b["z"], z_a])
        full["z_dot"] = np.concatenate([b["z_dot"], z_a_dot])
        full["Lambda"] = np.concatenate([b["Lambda"], e_a])
        full["V1"] = float(b["V1"]) + float(V_a)
        full["e_arm"] = e_a
        return cs, full


def _arm_constraints(constraints: Any) -> None:
    if not isinstance(constraints, ArmConstraints):
        raise TypeError(
            f"constraints must be an nhmf.arm.ArmConstraints, got {type(constraints).__name__}"
        )


class ArmMotionForceController(ArmKinematicLoop, RobustMotionForceController):
    """Eqs. (15)–(19) over the base and its arm (module docstring): the base's chained-form
    backstepping and the arm's joint-space error, one R₂, Φ₁, Λ and robust term.

    ``constraints`` is an :class:`ArmConstraints`; ``chained`` the base's chained form;
    the arm's gain k_a is ``gains.k_arm``.
    """

    def __init__(self, model: Any, constraints: Any, chained: Any, gains: Any, **kw: Any) -> None:
        _arm_constraints(constraints)
        super().__init__(model, constraints, chained, gains, **kw)


class ArmComputedTorqueController(ArmKinematicLoop, ComputedTorqueController):
    """The computed-torque baseline (:class:`nhmf.baselines.ComputedTorqueController`:
    eq. (15) with β₀ and ρ = 0) over the base and its arm."""

    def __init__(self, model: Any, constraints: Any, chained: Any, gains: Any, **kw: Any) -> None:
        _arm_constraints(constraints)
        super().__init__(model, constraints, chained, gains, **kw)


class ArmKinematicPDController(ArmKinematicLoop, KinematicPDController):
    """The kinematic + PD baseline (:class:`nhmf.baselines.KinematicPDController`:
    F = K_p R₂(z − u) + K_d R₂ż) over the base and its arm (K_p, K_d n×n, arm included)."""

    def __init__(self, model: Any, constraints: Any, chained: Any, gains: Any, **kw: Any) -> None:
        _arm_constraints(constraints)
        super().__init__(model, constraints, chained, gains, **kw)


class WheelColumns:
    """The base's columns of an :class:`ArmConstraints`' B: the transmission of
    :mod:`nhmf.friction` when no free arm joint has a URDF ``<dynamics>`` (only the
    wheels' friction acts; :func:`friction_columns`)."""

    def __init__(self, constraints: ArmConstraints) -> None:
        self.constraints = constraints

    def B(self, q: np.ndarray) -> np.ndarray:
        return self.constraints.B(q)[:, : self.constraints.base.r]


def friction_columns(
    desc: Any, constraints: ArmConstraints, joints: Sequence[ArmJoint]
) -> tuple[list[list[str]], Any]:
    r"""(the arm's friction columns, the transmission) of :mod:`nhmf.friction` for a base
    carrying ``joints``.

    An arm joint's column of B (:class:`ArmConstraints`) is the unit vector
    :math:`e_{n_b+j}`, so its w_k is that unit vector (:mod:`nhmf.friction`): its friction
    is −b_j q̇_a,j − f_j sgn_ε(q̇_a,j) on its own coordinate.  When any of ``joints`` has
    a ``<dynamics>`` damping or friction, every arm joint gets a column (zero coefficients
    where it has none) and the transmission is the whole B; otherwise none does and it is
    :class:`WheelColumns` (the wheels' columns alone, as without an arm's friction).
    """
    if not any(desc.joint(j.name).damping or desc.joint(j.name).friction for j in joints):
        return [], WheelColumns(constraints)
    return [[j.name] for j in joints], constraints


#: the floor of a parameter's scale in :func:`relative_basis`, as a fraction of its
#: body's ‖β_b‖ (a zero first moment or product of inertia still gets an allowance)
RELATIVE_FLOOR = 1e-2


def relative_basis(model: Any) -> tuple[np.ndarray, np.ndarray]:
    r"""(basis P, β₀ in it) that give the robust term a *relative* allowance on every
    parameter of a robot with an arm (how :meth:`nhmf.robot.Robot.setup` builds the law).

    ρ bounds one Euclidean norm of β − β₀; with β in SI units a wrist's 10⁻⁴ kg m² sits
    next to a base's 60 kg, and the robust term's stiffness on the ũ dynamics,
    ρ/ε·(R₂ᵀDR₂)⁻¹R₂ᵀΦ₁Φ₁ᵀR₂, reaches 3·10⁵ s⁻¹ on tiago's wrist (an explicit step of
    1 ms needs < 2·10³).  Measuring each parameter in units of its own size,

    .. math:: P = \mathrm{diag}(s_i),\quad s_i = \max(|\beta_{0,i}|,\ f\lVert\beta_{0,b(i)}\rVert),
              \qquad \beta_{P,0} = \beta_0 / s ,

    (b(i) the body of parameter i, f = :data:`RELATIVE_FLOOR`) makes ρ = 0.2‖β_P,0‖ (of
    these inertial entries) a 20 % allowance per parameter and keeps that stiffness below
    ~10² s⁻¹ (tiago).  A joint friction coefficient c_j is measured as in
    :func:`nhmf.robot.friction_basis`, in units of c_j/‖β_P,0‖ (an allowance of 0.2 c_j;
    c_j = 0: a zero column, known).
    """
    beta = np.asarray(model.beta, dtype=float)
    jf = model.joint_friction
    k = beta.size if jf is None else beta.size - 2 * jf.r
    s = np.abs(beta[:k]).copy()
    for b in range(k // 10):
        blk = slice(10 * b, 10 * b + 10)
        s[blk] = np.maximum(s[blk], RELATIVE_FLOOR * float(np.linalg.norm(beta[blk])))
    s[s == 0] = 1.0  # a massless body: its parameters in their own units
    beta_p = beta[:k] / s
    if jf is not None:  # as friction_basis: c_j in units of c_j/‖β_P,in‖ (ρ allows 0.2 c_j)
        c = np.asarray(jf.coefficients, dtype=float)
        scale = float(np.linalg.norm(beta_p))
        s = np.concatenate([s, c / scale])
        beta_p = np.concatenate([beta_p, np.where(c > 0, scale, 0.0)])
    return np.diag(s), beta_p


def make_arm_controller(
    kind: Any, model: Any, constraints: Any, chained: Any, gains: Any, *,
    basis: np.ndarray | None = None, beta0: Any = None, pd: tuple[Any, Any] = (20.0, 1.0),
    gamma: Any = 1.0, box: tuple[Any, Any] | None = None,
) -> RobustMotionForceController:  # fmt: skip
    """:func:`nhmf.baselines.make_controller` over a base and its arm: the controller
    ``kind`` (robust, adaptive, computed-torque, kinematic-pd) with the arm's kinematic
    loop (:class:`ArmKinematicLoop`)."""
    from .baselines import make_controller

    return make_controller(
        kind, model, constraints, chained, gains, basis=basis, beta0=beta0, pd=pd,
        gamma=gamma, box=box,
        classes=(ArmMotionForceController, ArmComputedTorqueController, ArmKinematicPDController),
    )  # fmt: skip

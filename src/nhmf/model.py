r"""The dynamic model of a URDF robot on a planar base, in the paper's coordinates.

A URDF is loaded into Pinocchio and mounted on an explicit chain of three massless joints
PX → PY → RZ, so the generalized coordinates are the paper's world-frame

.. math::

    q = [x, y, \theta, q_4, \dots, q_n] \in \mathbb{R}^n, \qquad \dot q = \frac{dq}{dt},

with (x, y) [m] the position of the URDF root frame in the world plane, θ [rad] its
heading (unwrapped) and q_4… the angles [rad] or displacements [m] of the joints that are
not locked.  (A ``JointModelComposite(PX, PY, RZ)`` root would give the same coordinates,
but pin 4.1's ``computeCoriolisMatrix`` is wrong for it — upstream issue #2053; a
``JointModelPlanar`` root stores cos θ, sin θ and a body-frame velocity.  The explicit
chain gives a Christoffel C; :meth:`PlanarBaseModel.to_planar` converts.)

The robot obeys eq. (1) of Oya, Su & Katoh (2003),

.. math::

    D(q)\ddot q + C(q, \dot q)\dot q + G(q) = J^T(q)\lambda + B(q)\tau ,

where this module supplies

- :math:`D(q)` — the n×n symmetric positive definite inertia matrix (CRBA);
- :math:`C(q, \dot q)` — the n×n Christoffel Coriolis matrix, for which
  :math:`\dot D - 2C` is skew (Property 2) and :math:`C\dot q` is the Coriolis/centripetal
  torque rnea(q, q̇, 0) − G;
- :math:`G(q)` — the gravity torque rnea(q, 0, 0) [N or N m];
- :math:`\Phi(q, \dot q, v_r, a_r)` and :math:`\beta` — the Slotine–Li regressor of
  Property 1, eq. (3): :math:`\Phi\beta = D a_r + C(q, \dot q) v_r + G` for any
  :math:`v_r, a_r \in \mathbb{R}^n`, with the *same* C.

With joint friction (:mod:`nhmf.friction`, a URDF's ``<dynamics damping friction>`` on
the driven joints) Property 1 is extended:
:math:`\Phi\beta = D a_r + C(q, \dot q) v_r + G + \Phi_F(q, \dot q, v_r)[b; f]`, the
last columns of Φ being :func:`nhmf.friction.regressor`'s and the last entries of β the
joints' damping b and friction f; :meth:`PlanarBaseModel.friction_force` is what a plant
adds to C q̇ + G.

β stacks, per moving body, Pinocchio's dynamic parameters
``[m, m c_x, m c_y, m c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz]`` (mass [kg], first moment
[kg m], inertia about the body's joint frame [kg m²]); the first body is the base (the URDF
root and everything fixed or locked to it).  Φ is built from Pinocchio's joint-torque
regressor Y(q, v, a) = Y_a a + Y_v(v) + Y_g, whose velocity term is the quadratic form
of the symmetric bilinear Christoffel term (Y_v(v)β = C(q, v) v), by polarization in two
passes:

.. math::

    \Phi = \tfrac54\, Y\!\big(q, (\dot q + v_r)/\sqrt5, \tfrac45 a_r\big)
           - \tfrac14\, Y(q, \dot q - v_r, 0) ,

since ¼[Y_v(q̇ + v_r) − Y_v(q̇ − v_r)] is the bilinear term C(q, q̇) v_r, 5/4 − 1/4 = 1
keeps Y_g once and (5/4)(4/5) a_r = a_r.  (The textbook four-pass form is kept as a
private reference for the tests.)
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from . import _checks
from .errors import (
    JointError,
    SettingError,
    UnknownJointError,
    UnsupportedJointError,
    UrdfError,
    UrdfStructureError,
    option,
)
from .robots import resolve
from .urdf import UrdfDescription, read_urdf

if TYPE_CHECKING:
    from .friction import JointFriction

#: Names of the three base coordinates.
BASE_COORDINATES = ("x", "y", "theta")
#: Pinocchio's per-body dynamic-parameter names, in the order of ``toDynamicParameters``.
PARAMETER_NAMES = ("m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")
_FIRST_BODY_JOINT = 3  # pin joint index of RZ: the base body
#: the two-pass polarization of Φ (module docstring): velocity scale, acceleration scale
#: and the weights of the two regressor passes
PHI_VSCALE = 5.0**-0.5
PHI_ASCALE = 0.8
PHI_W1, PHI_W2 = 1.25, 0.25


@dataclass(frozen=True)
class Coordinate:
    """One world coordinate and where it lives in Pinocchio's q and v."""

    name: str
    kind: str
    """``"linear"`` (q stores the value) or ``"angle"`` (q stores cos, sin)."""
    idx_q: int
    idx_v: int


class PlanarBaseModel:
    """A URDF robot on a planar (x, y, θ) base, with the paper's D, C, G, Φ and β.

    Build it with :func:`load`.  The instance owns its Pinocchio ``model`` and ``data``;
    the methods are pure functions of their arguments (the ``data`` is scratch space).
    World coordinates are documented in the module docstring; ``n`` is their number.
    """

    def __init__(
        self,
        model: pin.Model,
        *,
        name: str,
        source: Path | None = None,
        locked: Mapping[str, float] | None = None,
        description: UrdfDescription | None = None,
        require_pd: bool = True,
        joint_friction: JointFriction | None = None,
    ) -> None:
        self.model = model
        self.joint_friction = joint_friction
        """The driven joints' friction (:mod:`nhmf.friction`), or None (none modelled)."""
        self.data = model.createData()
        self.name = name
        self.source = source
        self.locked: dict[str, float] = dict(locked or {})
        self.description = description
        coords = [Coordinate(nm, "linear", i, i) for i, nm in enumerate(BASE_COORDINATES)]
        for j in range(_FIRST_BODY_JOINT + 1, model.njoints):
            jm = model.joints[j]
            if jm.nq == 1 and jm.nv == 1:
                kind = "linear"
            elif jm.nq == 2 and jm.nv == 1:
                kind = "angle"
            else:
                raise UnsupportedJointError(
                    f"joint {model.names[j]!r} ({jm.shortname()}, nq={jm.nq}, nv={jm.nv}) cannot "
                    f"be a world coordinate; lock it ({option('lock')}) or remove it"
                )
            coords.append(Coordinate(model.names[j], kind, jm.idx_q, jm.idx_v))
        self.coordinates: tuple[Coordinate, ...] = tuple(coords)
        self.n = len(coords)
        if model.nv != self.n:
            raise UrdfStructureError(name, f"internal: nv={model.nv} but {self.n} coordinates")
        self._lin_w = np.array([i for i, c in enumerate(coords) if c.kind == "linear"], dtype=int)
        self._lin_q = np.array([c.idx_q for c in coords if c.kind == "linear"], dtype=int)
        self._ang_w = np.array([i for i, c in enumerate(coords) if c.kind == "angle"], dtype=int)
        self._ang_q = np.array([c.idx_q for c in coords if c.kind == "angle"], dtype=int)
        self._zero = np.zeros(self.n)
        # Pinocchio q equals world q (no continuous joints): conversions can be skipped
        self._q_is_pin = self._ang_w.size == 0 and np.array_equal(self._lin_q, np.arange(self.n))
        self._nb = model.njoints - _FIRST_BODY_JOINT
        self._cols = slice(10 * _FIRST_BODY_JOINT - 10, 10 * (model.njoints - 1))
        if require_pd:
            self._check_inertia()

    # ------------------------------------------------------------------ coordinates
    @property
    def coordinate_names(self) -> tuple[str, ...]:
        """Names of the world coordinates q: ``x, y, theta`` then the free joints."""
        return tuple(c.name for c in self.coordinates)

    @property
    def nq(self) -> int:
        """Size of Pinocchio's configuration vector."""
        return int(self.model.nq)

    def to_pinocchio(self, q: Any, qdot: Any = None) -> tuple[np.ndarray, np.ndarray | None]:
        """World (q, q̇) → Pinocchio (q, v): angles of continuous joints become (cos, sin).

        On the explicit PX→PY→RZ base Pinocchio's v equals q̇.
        """
        q = _checks.vector(q, self.n, "q")
        q_pin = np.empty(self.model.nq)
        q_pin[self._lin_q] = q[self._lin_w]
        q_pin[self._ang_q] = np.cos(q[self._ang_w])
        q_pin[self._ang_q + 1] = np.sin(q[self._ang_w])
        v = None if qdot is None else _checks.vector(qdot, self.n, "qdot").copy()
        return q_pin, v

    def from_pinocchio(self, q_pin: Any, v: Any = None) -> tuple[np.ndarray, np.ndarray | None]:
        """Pinocchio (q, v) → world (q, q̇); continuous-joint angles come back in (−π, π]."""
        q_pin = _checks.vector(q_pin, self.model.nq, "q (Pinocchio)")
        q = np.empty(self.n)
        q[self._lin_w] = q_pin[self._lin_q]
        q[self._ang_w] = np.arctan2(q_pin[self._ang_q + 1], q_pin[self._ang_q])
        qdot = None if v is None else _checks.vector(v, self.n, "v (Pinocchio)").copy()
        return q, qdot

    def to_planar(self, q: Any, qdot: Any = None) -> tuple[np.ndarray, np.ndarray | None]:
        """World (q, q̇) → the layout of a ``JointModelPlanar`` root (see :meth:`planar_model`).

        q_planar = (x, y, cos θ, sin θ, rest of Pinocchio q); v_planar = (body-frame
        linear velocity of the root frame, θ̇, joint rates).
        """
        q_pin, qd = self.to_pinocchio(q, qdot)
        th = q_pin[2]
        qp = np.concatenate([q_pin[:2], [np.cos(th), np.sin(th)], q_pin[3:]])
        if qd is None:
            return qp, None
        c, s = np.cos(th), np.sin(th)
        vp = qd.copy()
        vp[0] = c * qd[0] + s * qd[1]
        vp[1] = -s * qd[0] + c * qd[1]
        return qp, vp

    def from_planar(
        self, q_planar: Any, v_planar: Any = None
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """Inverse of :meth:`to_planar`; θ comes back in (−π, π]."""
        qp = _checks.vector(q_planar, self.model.nq + 1, "q (planar root)")
        th = float(np.arctan2(qp[3], qp[2]))
        q_pin = np.concatenate([qp[:2], [th], qp[4:]])
        q, _ = self.from_pinocchio(q_pin)
        if v_planar is None:
            return q, None
        vp = _checks.vector(v_planar, self.n, "v (planar root)")
        c, s = np.cos(th), np.sin(th)
        qd = vp.copy()
        qd[0] = c * vp[0] - s * vp[1]
        qd[1] = s * vp[0] + c * vp[1]
        return q, qd

    def planar_model(self) -> pin.Model:
        """The same robot as a Pinocchio model with a ``JointModelPlanar`` root."""
        if self.source is None:
            raise JointError("planar_model() needs a model loaded from a URDF file")
        urdf = self.description.path if self.description is not None else self.source
        full = pin.buildModelFromUrdf(str(urdf), pin.JointModelPlanar())
        return _reduce(full, self.locked)

    # ------------------------------------------------------------------ dynamics
    def D(self, q: Any) -> np.ndarray:
        """Inertia matrix D(q) of eq. (1), n×n, symmetric positive definite."""
        q_pin, _ = self.to_pinocchio(q)
        M = pin.crba(self.model, self.data, q_pin)
        return np.array(0.5 * (M + M.T))

    def C(self, q: Any, qdot: Any) -> np.ndarray:
        """Christoffel Coriolis matrix C(q, q̇) of eq. (1), n×n (Property 2)."""
        q_pin, v = self.to_pinocchio(q, qdot)
        return np.array(pin.computeCoriolisMatrix(self.model, self.data, q_pin, v))

    def G(self, q: Any) -> np.ndarray:
        """Gravity vector G(q) of eq. (1), n."""
        q_pin, _ = self.to_pinocchio(q)
        return np.array(pin.computeGeneralizedGravity(self.model, self.data, q_pin))

    def nle(self, q: Any, qdot: Any) -> np.ndarray:
        """C(q, q̇) q̇ + G(q) = rnea(q, q̇, 0)."""
        q_pin, v = self.to_pinocchio(q, qdot)
        return np.array(pin.nonLinearEffects(self.model, self.data, q_pin, v))

    def rnea(self, q: Any, qdot: Any, qddot: Any) -> np.ndarray:
        """Inverse dynamics D q̈ + C q̇ + G."""
        q_pin, v = self.to_pinocchio(q, qdot)
        a = _checks.vector(qddot, self.n, "qddot")
        return np.array(pin.rnea(self.model, self.data, q_pin, v, a))

    def Phi(self, q: Any, qdot: Any, v_r: Any, a_r: Any) -> np.ndarray:
        """Slotine–Li regressor Φ(q, q̇, v_r, a_r) of eq. (3), n × (10·bodies [+ 2r]).

        Φ β = D(q) a_r + C(q, q̇) v_r + G(q) for any v_r, a_r (Property 1); with
        :attr:`joint_friction`, + Φ_F(q, q̇, v_r)[b; f] (the module docstring).
        """
        q_pin, v = self.to_pinocchio(q, qdot)
        vr = _checks.vector(v_r, self.n, "v_r")
        ar = _checks.vector(a_r, self.n, "a_r")
        out = self._phi(q_pin, v, vr, ar)  # type: ignore[arg-type]
        jf = self.joint_friction
        if jf is None:
            return out
        qw = _checks.vector(q, self.n, "q")
        return np.hstack([out, jf.regressor(qw, v, vr)])  # type: ignore[arg-type]

    def friction_force(self, q: Any, qdot: Any) -> np.ndarray:
        """The joints' friction F(q, q̇) of :mod:`nhmf.friction` (n; zeros without
        :attr:`joint_friction`): the plant's D q̈ + C q̇ + G + F = Jᵀλ + Bτ."""
        q = _checks.vector(q, self.n, "q")
        qdot = _checks.vector(qdot, self.n, "qdot")
        jf = self.joint_friction
        return np.zeros(self.n) if jf is None else jf.force(q, qdot)

    def with_joint_friction(self, joint_friction: JointFriction | None) -> PlanarBaseModel:
        """A copy of this model (same Pinocchio model and inertial parameters, its own
        ``data``) with ``joint_friction`` (None: without)."""
        return PlanarBaseModel(
            self.model.copy(),
            name=self.name,
            source=self.source,
            locked=self.locked,
            description=self.description,
            require_pd=False,
            joint_friction=joint_friction,
        )

    def _phi(
        self,
        q_pin: np.ndarray,
        v: np.ndarray,
        vr: np.ndarray,
        ar: np.ndarray,
        data: pin.Data | None = None,
    ) -> np.ndarray:
        # two passes (module docstring) on ``data`` (default: the model's own); no
        # validation: callers pass checked float arrays
        m, d, cols = self.model, self.data if data is None else data, self._cols
        Y = pin.computeJointTorqueRegressor
        out = Y(m, d, q_pin, (v + vr) * PHI_VSCALE, PHI_ASCALE * ar)[:, cols] * PHI_W1
        out -= Y(m, d, q_pin, v - vr, self._zero)[:, cols] * PHI_W2
        return out

    def _phi_reference(
        self, q_pin: np.ndarray, v: np.ndarray, vr: np.ndarray, ar: np.ndarray
    ) -> np.ndarray:
        """Φ by the four-pass polarization Y(q, 0, a) + ½[Y(q̇+v) − Y(q̇) − Y(v) + Y(0)].

        The slow reference for the tests of :meth:`_phi` (same result to round-off).
        """
        m, d, z, cols = self.model, self.data, self._zero, self._cols
        Y = pin.computeJointTorqueRegressor
        out = np.array(Y(m, d, q_pin, v + vr, 2.0 * ar)[:, cols])
        out -= Y(m, d, q_pin, v, z)[:, cols]
        out -= Y(m, d, q_pin, vr, z)[:, cols]
        out += 3.0 * Y(m, d, q_pin, z, z)[:, cols]
        out *= 0.5
        return out

    def q_pin_unchecked(self, q: np.ndarray) -> np.ndarray:
        """Pinocchio q of a world q that is already a checked float vector (fast path).

        Returns ``q`` itself when the two coincide (no continuous joints).
        """
        if self._q_is_pin:
            return q
        q_pin = np.empty(self.model.nq)
        q_pin[self._lin_q] = q[self._lin_w]
        a = q[self._ang_w]
        q_pin[self._ang_q] = np.cos(a)
        q_pin[self._ang_q + 1] = np.sin(a)
        return q_pin

    # ------------------------------------------------------------------ parameters
    @property
    def beta(self) -> np.ndarray:
        """Parameter vector β of eq. (3) (layout: the module docstring), with the joint
        friction's [b; f] last when there is :attr:`joint_friction`."""
        parts = [
            np.asarray(self.model.inertias[j].toDynamicParameters()).ravel()
            for j in range(_FIRST_BODY_JOINT, self.model.njoints)
        ]
        if self.joint_friction is not None:
            parts.append(self.joint_friction.coefficients)
        return np.concatenate(parts)

    @property
    def body_names(self) -> tuple[str, ...]:
        """One name per moving body: the base (URDF root link), then the free joints."""
        root = self.description.root if self.description else "base"
        return (root, *self.coordinate_names[3:])

    @property
    def parameter_names(self) -> tuple[str, ...]:
        """``"<body>.<parameter>"`` for each entry of β (then ``"<joint>.damping"``,
        ``"<joint>.friction"`` of the joint friction)."""
        names = tuple(f"{b}.{p}" for b in self.body_names for p in PARAMETER_NAMES)
        jf = self.joint_friction
        return names if jf is None else names + jf.parameter_names

    def with_parameters(self, beta: Any, *, require_pd: bool = True) -> PlanarBaseModel:
        """A copy of this model whose bodies have the inertial parameters ``beta``.

        This is how a plant that differs from the controller's model is made.
        ``require_pd=False`` accepts a singular D (e.g. massless wheels kept as
        coordinates, whose reduced inertia RᵀDR is still definite).  With
        :attr:`joint_friction`, β's last 2r entries are its [b; f] (each ≥ 0).
        """
        jf = self.joint_friction
        extra = 0 if jf is None else 2 * jf.r
        beta = _checks.vector(beta, 10 * self._nb + extra, "beta")
        if jf is not None:
            jf = jf.with_coefficients(beta[10 * self._nb :])
        model = self.model.copy()
        for k, j in enumerate(range(_FIRST_BODY_JOINT, model.njoints)):
            pi = beta[10 * k : 10 * k + 10]
            body = self.body_names[k]
            if pi[0] < 0 or (pi[0] == 0 and np.any(pi)):
                raise SettingError(
                    f"beta for body {body!r}: mass {pi[0]:g} with parameters {pi.tolist()}; a body "
                    "needs a positive mass, or all ten parameters zero (massless)"
                )
            if not np.any(pi):  # massless (FromDynamicParameters divides by m)
                model.inertias[j] = pin.Inertia.Zero()
                continue
            inertia = pin.Inertia.FromDynamicParameters(pi)
            eig = np.linalg.eigvalsh(np.asarray(inertia.inertia))
            if eig[0] < -1e-12 * max(1.0, float(eig[-1])):
                raise SettingError(
                    f"beta for body {body!r}: the inertia about the centre of mass is not "
                    f"positive semi-definite (eigenvalues {eig.tolist()})"
                )
            model.inertias[j] = inertia
        return PlanarBaseModel(
            model,
            name=self.name,
            source=self.source,
            locked=self.locked,
            description=self.description,
            require_pd=require_pd,
            joint_friction=jf,
        )

    def _check_inertia(self) -> None:
        D = self.D(np.zeros(self.n))
        eig = np.linalg.eigvalsh(D)
        if eig[0] <= 1e-12 * max(1.0, eig[-1]):
            weak = self.coordinate_names[int(np.argmin(np.abs(np.diag(D))))]
            raise UrdfStructureError(
                self.name,
                f"D(q) is singular (smallest eigenvalue {eig[0]:.3g}; weakest coordinate "
                f"{weak!r}): every coordinate needs mass or inertia",
            )


def load(
    robot: str | Path | UrdfDescription,
    *,
    lock: Mapping[str, float] | Sequence[str] | None = None,
    keep: Sequence[str] | None = None,
    base_only: bool = False,
) -> PlanarBaseModel:
    """Load a URDF onto a planar (x, y, θ) base.

    Parameters
    ----------
    robot
        A URDF path, a bundled robot name (``"trolley"``, ``"diffdrive"``) or an
        example-robot-data name (``"tiago"``); or a file already read
        (:func:`nhmf.urdf.read_urdf`), which is not read again.
    lock
        Joints to lock, with their values (rad or m) as a mapping, or names (locked at
        zero).  A locked joint's bodies become part of its parent body (mass folded in).
    keep
        If given, lock every moving joint *not* named here (values from ``lock`` if
        given there, else zero).
    base_only
        Lock every moving joint that is not a wheel touching the ground
        (:func:`nhmf.bases.candidates`).

    Raises
    ------
    RobotFileNotFoundError, UrdfError
        Missing, malformed or non-physical URDF.
    UnknownJointError
        A name in ``lock`` or ``keep`` that the URDF does not have.
    UnsupportedJointError
        A free joint that is neither 1-DoF nor continuous (lock it).
    """
    if isinstance(robot, UrdfDescription):
        desc, path = robot, robot.origin
    else:
        path = resolve(robot)
        desc = read_urdf(path)
    desc.check_frame_names()  # Pinocchio's frame look-ups fail on a link and a joint of one name
    moving = [j.name for j in desc.moving_joints()]
    values = _lock_values(lock, moving)
    if base_only:
        if keep is not None:
            raise JointError(f"give either {option('keep')} or {option('base_only')}, not both")
        from .bases import candidates

        keep = [w.joint for w in candidates(desc)]
    if keep is not None:
        for nm in keep:
            if nm not in moving:
                raise UnknownJointError(nm, moving)
            if nm in values:
                raise JointError(f"joint {nm!r} is both kept and locked")
    _mimic_locks(desc, values, keep)
    if keep is not None:
        for nm in moving:
            if nm not in keep:
                values.setdefault(nm, 0.0)
    try:
        full = pin.buildModelFromUrdf(str(desc.path))  # the expanded file of a xacro
    except (RuntimeError, ValueError) as exc:  # pragma: no cover - read_urdf catches most
        raise UrdfError(str(path), f"Pinocchio could not parse it: {exc}") from exc
    reduced = _reduce(full, values)
    base, frame = planar_base()
    model = pin.appendModel(base, reduced, frame, pin.SE3.Identity())
    model.name = desc.name
    return PlanarBaseModel(model, name=desc.name, source=path, locked=values, description=desc)


def _mimic_locks(
    desc: UrdfDescription, values: dict[str, float], keep: Sequence[str] | None
) -> None:
    """Honour ``<mimic>``: a follower of a locked leader is locked at multiplier·value +
    offset; a follower of a free leader cannot be a coordinate of its own and is held at
    its value for the leader at 0, with a warning."""
    import warnings

    from .errors import UrdfWarning

    moving = {j.name for j in desc.moving_joints()}
    for leader, followers in desc.followers().items():
        free = leader not in values and (keep is None or leader in keep) and leader in moving
        lead = values.get(leader, 0.0)
        for f in followers:
            if f.mimic is None or f.name not in moving:
                continue
            _, mult, off = f.mimic
            want = mult * lead + off
            if keep is not None and f.name in keep:
                raise JointError(
                    f"joint {f.name!r} mimics {leader!r}: it moves with its leader and cannot be "
                    "kept as a coordinate of its own"
                )
            if f.name in values and abs(values[f.name] - want) > 1e-12:
                raise JointError(
                    f"joint {f.name!r} mimics {leader!r} (= {mult:g}·{leader} + {off:g}): it "
                    f"cannot be locked at {values[f.name]:g} while {leader!r} is at {lead:g} "
                    f"(it must be {want:g})"
                )
            if free:
                warnings.warn(
                    f"joint {f.name!r} mimics the free joint {leader!r}; nhmf's model has no "
                    f"mimic coordinates, so {f.name!r} is held at {want:g} (its value for "
                    f"{leader!r} = 0)",
                    UrdfWarning,
                    stacklevel=3,
                )
            values[f.name] = want


def _lock_values(
    lock: Mapping[str, float] | Sequence[str] | None, moving: list[str]
) -> dict[str, float]:
    if lock is None:
        return {}
    if isinstance(lock, str):
        raise JointError(
            f"lock must be a list of joint names or a mapping, got the string {lock!r}"
        )
    items = lock.items() if isinstance(lock, Mapping) else ((nm, 0.0) for nm in lock)
    out: dict[str, float] = {}
    for nm, val in items:
        if nm not in moving:
            raise UnknownJointError(nm, moving)
        out[nm] = float(_checks.vector([val], 1, f"lock value of {nm!r}")[0])
    return out


def planar_base() -> tuple[pin.Model, int]:
    """The explicit PX → PY → RZ chain of massless bodies, and the frame to append onto."""
    base = pin.Model()
    parent = 0
    joints = (pin.JointModelPX(), pin.JointModelPY(), pin.JointModelRZ())
    for nm, jm in zip(BASE_COORDINATES, joints, strict=True):
        parent = base.addJoint(parent, jm, pin.SE3.Identity(), f"base_{nm}")
        base.appendBodyToJoint(parent, pin.Inertia.Zero(), pin.SE3.Identity())
    frame = base.addFrame(
        pin.Frame("planar_base", parent, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME)
    )
    return base, frame


def lock_reference(full: pin.Model, values: Mapping[str, float]) -> tuple[list[int], np.ndarray]:
    """Joint ids to lock and the reference configuration holding them at ``values``."""
    ref = pin.neutral(full)
    ids = []
    for nm, val in values.items():
        jid = full.getJointId(nm)
        if jid >= full.njoints:
            raise UnknownJointError(nm, list(full.names)[1:])
        jm = full.joints[jid]
        if jm.nq == 1:
            ref[jm.idx_q] = val
        elif jm.nq == 2 and jm.nv == 1:
            ref[jm.idx_q : jm.idx_q + 2] = (np.cos(val), np.sin(val))
        elif val != 0.0:
            raise JointError(
                f"joint {nm!r} ({jm.shortname()}) can only be locked at its neutral value"
            )
        ids.append(jid)
    return sorted(ids), ref


def _reduce(full: pin.Model, values: Mapping[str, float]) -> pin.Model:
    if not values:
        return full
    ids, ref = lock_reference(full, values)
    return pin.buildReducedModel(full, ids, ref)

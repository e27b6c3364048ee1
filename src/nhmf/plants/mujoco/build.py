"""Building the MuJoCo plant from a URDF (:class:`MujocoPlant`, :func:`plant_for_base`,
:func:`plant_for_trolley`) and reading and writing it in nhmf's coordinates (its state,
its steps, the contact forces λ is measured from).  See :mod:`nhmf.plants.mujoco`."""

from __future__ import annotations

import contextlib
import math
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import SettingError, UnsupportedBaseError, UrdfError
from .settings import (
    FRICTIONLOSS_SOLIMP,
    MESH_FORMATS,
    WHEEL_MASS,
    MujocoSettings,
    _import_mujoco,
    frictionloss_solref,
)


@dataclass(frozen=True)
class _Wheel:
    joint: str
    body: str


@dataclass(frozen=True)
class PlantLayout:
    """Where a :class:`MujocoPlant`'s quantities sit in MuJoCo's model and data."""

    qpos_wheels: tuple[int, ...]
    """The driven wheels' addresses in ``qpos`` (the loop's torque order)."""
    qvel_wheels: tuple[int, ...]
    """Their addresses in ``qvel``."""
    geom_wheel: tuple[int, ...]
    """Per geom: the driven wheel it belongs to, or −1."""
    ground_geom: int
    """The ground plane's geom id."""
    free_base: bool
    """A free joint (quaternion at ``qpos[3:7]``), else slide x, y, z and hinge z."""
    elliptic: bool
    """MuJoCo's elliptic friction cone (the contact forces read from ``efc_force``), else
    pyramidal (``mj_contactForce``)."""
    J0: np.ndarray
    """The MuJoCo side's constraint rows at θ = 0 in q = (x, y, θ, φ₁, φ₂) (lateral sign
    not applied: :meth:`MujocoPlant.J`)."""


@dataclass
class Measurement:
    """What one control period measured on the MuJoCo plant (means over its steps)."""

    lam: np.ndarray
    """λ from the contact forces on the driven wheels, per constraint row [N]."""
    normal: float
    """Total normal force of the ground on the robot [N]."""
    contacts: int
    """Wheel–ground contacts in the last step."""


class MujocoPlant:
    """A URDF mobile base in MuJoCo, read and written in nhmf's coordinates.

    Parameters
    ----------
    urdf
        The URDF file (its meshes as nhmf resolves them).
    root
        The URDF's root link (the frame of nhmf's q = (x, y, θ)).
    wheels
        The driven wheel joints, in the order of the loop's torques.
    locked
        Values of the joints to fix (any other moving joint is fixed at 0).
    wheel_coordinates
        The wheel joints that are coordinates of nhmf's q after (x, y, θ) (the full wheel
        model), else empty.
    constraints
        The MuJoCo side's rolling constraints in q = (x, y, θ, φ_L, φ_R) (the full
        differential-drive model of the driven wheels): their rows measure the slip
        velocities and give the directions λ is projected on.
    settings
        :class:`MujocoSettings`.
    add_wheel_joints
        Fixed joints to make continuous about the given axis (the trolley's wheels).
    radii
        The driven wheels' radii [m] (the contact spheres of ``wheel_contact="point"``).
    arm
        The free arm joints (:class:`nhmf.arm.ArmJoint`: ``name``, ``effort``,
        ``reference``), in the order of nhmf's q after the base (and the wheel
        coordinates): kept as MuJoCo joints, without MuJoCo's joint limits (as nhmf's
        plant: the desired motion stays inside them), each driven by a motor whose force is
        limited at its ``<limit effort>`` [N m or N] (none given: unlimited), after the
        wheels' motors; empty: every non-wheel joint fixed, as before.
    """

    def __init__(
        self,
        urdf: str | Path,
        *,
        root: str,
        wheels: Sequence[str],
        locked: dict[str, float] | None = None,
        wheel_coordinates: Sequence[str] = (),
        constraints: Any,
        settings: MujocoSettings | None = None,
        add_wheel_joints: dict[str, tuple[float, float, float]] | None = None,
        radii: Sequence[float] | None = None,
        arm: Sequence[Any] = (),
    ) -> None:
        mj = _import_mujoco()
        self._mj = mj
        self.settings = settings or MujocoSettings()
        if not isinstance(self.settings, MujocoSettings):
            raise TypeError(
                f"settings must be a MujocoSettings, got {type(self.settings).__name__}"
            )
        self.urdf = Path(urdf)
        self.root = root
        self.wheel_joints = tuple(wheels)
        self.wheel_coordinates = tuple(wheel_coordinates)
        self.constraints = constraints
        self.locked = dict(locked or {})
        self.arm = tuple(arm)
        self.arm_joints = tuple(str(a.name) for a in self.arm)
        clash = sorted(set(self.arm_joints) & (set(self.wheel_joints) | set(self.locked)))
        if clash or len(set(self.arm_joints)) != len(self.arm_joints):
            raise SettingError(
                f"arm joint {(clash or list(self.arm_joints))[0]!r} is named twice, or is also "
                "a wheel or a locked joint: an arm joint is a free non-wheel joint"
            )
        self.radii = None if radii is None else tuple(float(r) for r in radii)
        if self.settings.wheel_contact == "point" and self.radii is None:
            raise SettingError("wheel_contact='point' needs the wheels' radii")
        text, converted, repaired = _mujoco_urdf(self.urdf, add_wheel_joints or {})
        self.converted_meshes: dict[str, str] = converted
        self.repaired_inertias: list[str] = repaired
        with _mujoco_warnings(mj):  # (what MuJoCo says while it reads and compiles)
            try:
                spec = mj.MjSpec.from_string(text)
            except Exception as exc:  # MuJoCo's parser: one line naming the file
                raise UrdfError(str(self.urdf), f"MuJoCo cannot read it: {_one_line(exc)}") from exc
            self.spec = spec
            self._build(spec)

    # -- building -------------------------------------------------------------------

    def _build(self, spec: Any) -> None:
        mj, s = self._mj, self.settings
        names = {b.name for b in spec.bodies}
        if self.root == "world" or self.root not in names:
            raise UnsupportedBaseError(
                str(self.urdf),
                "this",
                f"MuJoCo merges the root link {self.root!r} into its world body (a link named "
                "'world' is MuJoCo's world): give the base its own root link",
            )
        joints = {j.name: j for j in spec.joints}
        for name in (*self.wheel_joints, *self.arm_joints):
            if name not in joints:
                raise UnsupportedBaseError(
                    str(self.urdf), "this", f"MuJoCo's model has no joint {name!r}"
                )
        m0 = spec.compile() if any(self.locked.values()) else None
        for name, joint in joints.items():
            if name in self.wheel_joints or name in self.arm_joints:
                continue
            value = float(self.locked.get(name, 0.0))
            if value and m0 is not None:
                _fix_at(mj, m0, spec, joint, value)
            spec.delete(joint)
        root = spec.body(self.root)
        wheel_bodies = {}
        for j in spec.joints:  # the wheels' and the arm's
            if j.name in self.wheel_joints:
                wheel_bodies[j.name] = j.parent.name
            elif s.arm_dynamics == "none":
                j.damping = [0.0] * len(j.damping)
                j.frictionloss = 0.0
            j.actfrclimited = mj.mjtLimited.mjLIMITED_FALSE
            j.limited = mj.mjtLimited.mjLIMITED_FALSE
            if j.frictionloss > 0:  # the URDF's dry friction, applied in full
                j.solref_friction = list(frictionloss_solref(s.timestep))
                j.solimp_friction = list(FRICTIONLOSS_SOLIMP)
        self.wheels = tuple(_Wheel(w, wheel_bodies[w]) for w in self.wheel_joints)
        opt = spec.option
        opt.timestep = s.timestep
        opt.solver = getattr(mj.mjtSolver, f"mjSOL_{s.solver.upper()}")
        opt.integrator = getattr(mj.mjtIntegrator, f"mjINT_{s.integrator.upper()}")
        opt.cone = getattr(mj.mjtCone, f"mjCONE_{s.cone.upper()}")
        spec.worldbody.add_geom(
            name="nhmf_ground",
            type=mj.mjtGeom.mjGEOM_PLANE,
            size=[0.0, 0.0, 1.0],
            friction=[s.friction, 0.0, 0.0],
            contype=0,
            conaffinity=1,
            condim=3,
            solref=list(s.solref),
            solimp=list(s.solimp),
        )
        self._wheel_geoms: set[str] = set()
        others = []
        k = 0
        point = s.wheel_contact == "point"
        radius_of = dict(zip(self.wheel_joints, self.radii or (), strict=False))
        body_radius = {wheel_bodies[j]: r for j, r in radius_of.items()}
        for body in list(spec.bodies):
            if body.name == "world":
                continue
            in_wheel = _under_wheel(body, set(wheel_bodies.values()))
            geoms = list(body.geoms)
            for g in geoms:
                if not g.name:
                    g.name = f"nhmf_geom_{k}"
                k += 1
                g.priority = 1
                g.contype = 1
                g.conaffinity = 0
                g.solref = list(s.solref)
                g.solimp = list(s.solimp)
                if in_wheel and point:
                    g.contype = 0  # the contact sphere below touches the ground instead
                elif in_wheel:
                    g.friction = [s.friction, 0.0, 0.0]
                    g.condim = 3
                    self._wheel_geoms.add(g.name)
                else:
                    g.friction = [0.0, 0.0, 0.0]
                    g.condim = 1
                    others.append(g)
            if point and body.name in body_radius:
                centre = list(geoms[0].pos) if geoms else [0.0, 0.0, 0.0]
                name = f"nhmf_contact_{body.name}"
                body.add_geom(
                    name=name,
                    type=mj.mjtGeom.mjGEOM_SPHERE,
                    size=[body_radius[body.name], 0.0, 0.0],
                    pos=centre,
                    priority=1,
                    contype=1,
                    conaffinity=0,
                    condim=3,
                    friction=[s.friction, 0.0, 0.0],
                    solref=list(s.solref),
                    solimp=list(s.solimp),
                    density=0.0,
                    group=3,
                )
                self._wheel_geoms.add(name)
        if not self._wheel_geoms:
            raise UnsupportedBaseError(
                str(self.urdf),
                "this",
                "the driven wheels have no collision shape, so MuJoCo's ground cannot touch "
                "them: add a <collision> cylinder to each wheel link",
            )
        for w in self.wheels:
            spec.add_actuator(
                name=f"nhmf_motor_{w.joint}",
                target=w.joint,
                trntype=mj.mjtTrn.mjTRN_JOINT,
                gear=[1.0, 0, 0, 0, 0, 0],
            )
        for a in self.arm:  # torque (force) motors at the URDF's effort
            effort = None if a.effort is None else float(a.effort)
            spec.add_actuator(
                name=f"nhmf_motor_{a.name}",
                target=a.name,
                trntype=mj.mjtTrn.mjTRN_JOINT,
                gear=[1.0, 0, 0, 0, 0, 0],
                forcelimited=(
                    mj.mjtLimited.mjLIMITED_FALSE
                    if effort is None
                    else mj.mjtLimited.mjLIMITED_TRUE
                ),
                forcerange=[0.0, 0.0] if effort is None else [-effort, effort],
            )
        # which shapes touch the ground when the wheels do: found with a free base
        free = root.add_freejoint(name="nhmf_base")
        model = self._compile(spec)
        data = mj.MjData(model)
        z0 = self._ground_height(model, data)
        touching = self._touching(model, data, z0)
        for g in others:
            if g.name not in touching:
                g.contype = 0
        base = s.base
        if base == "auto":
            base = "free" if touching else "upright"
        self.base = base
        if base == "upright":
            spec.delete(free)
            for axis, kind in (
                ((1, 0, 0), "SLIDE"),
                ((0, 1, 0), "SLIDE"),
                ((0, 0, 1), "SLIDE"),
                ((0, 0, 1), "HINGE"),
            ):
                root.add_joint(
                    name=f"nhmf_base_{kind.lower()}_{'xyz'[axis.index(1)]}",
                    type=getattr(mj.mjtJoint, f"mjJNT_{kind}"),
                    axis=list(axis),
                )
        self.model = self._compile(spec)
        self.data = mj.MjData(self.model)
        m = self.model
        self._z0 = z0
        self._root_id = mj.mj_name2id(m, mj.mjtObj.mjOBJ_BODY, self.root)
        self._wheel_qadr = [
            int(m.jnt_qposadr[mj.mj_name2id(m, mj.mjtObj.mjOBJ_JOINT, w.joint)])
            for w in self.wheels
        ]
        self._wheel_dadr = [
            int(m.jnt_dofadr[mj.mj_name2id(m, mj.mjtObj.mjOBJ_JOINT, w.joint)]) for w in self.wheels
        ]
        self._geom_wheel = {}
        for i, w in enumerate(self.wheels):
            bid = mj.mj_name2id(m, mj.mjtObj.mjOBJ_BODY, w.body)
            for gid in range(m.ngeom):
                b = int(m.geom_bodyid[gid])
                while b not in (0, bid):
                    b = int(m.body_parentid[b])
                if b == bid:
                    self._geom_wheel[gid] = i
        self._ground_id = mj.mj_name2id(m, mj.mjtObj.mjOBJ_GEOM, "nhmf_ground")
        self._theta = 0.0
        self._f6 = np.zeros(6)
        self._R9 = np.zeros(9)
        self._elliptic = self.settings.cone == "elliptic"
        self._J0 = np.array(self.constraints.J(np.zeros(5)), dtype=float)
        self._arm_qadr, self._arm_dadr = self._arm_addresses(m)

    def _arm_addresses(self, m: Any) -> tuple[list[int], list[int]]:
        """The arm joints' addresses in ``qpos`` and ``qvel`` of model ``m``."""
        mj = self._mj
        ids = [mj.mj_name2id(m, mj.mjtObj.mjOBJ_JOINT, a) for a in self.arm_joints]
        return [int(m.jnt_qposadr[i]) for i in ids], [int(m.jnt_dofadr[i]) for i in ids]

    @property
    def n_arm(self) -> int:
        """The number of free arm joints."""
        return len(self.arm)

    @property
    def arm_start(self) -> int:
        """Where the arm's coordinates start in nhmf's q (after x, y, θ and the wheel
        coordinates)."""
        return 3 + len(self.wheel_coordinates)

    def arm_limits(self) -> np.ndarray:
        """The arm motors' force limits [N m or N] (MuJoCo's ``actuator_forcerange``; inf:
        unlimited), in the arm's order."""
        return np.array([math.inf if a.effort is None else float(a.effort) for a in self.arm])

    def joint_dynamics(self) -> dict[str, tuple[float, float]]:
        """Each wheel (then arm) joint's (``dof_damping`` [N m s/rad or N s/m],
        ``dof_frictionloss`` [N m or N]) as MuJoCo imported them from the URDF's
        ``<dynamics damping friction>``."""
        mj, m = self._mj, self.model
        out = {}
        for name in (*self.wheel_joints, *self.arm_joints):
            dof = int(m.jnt_dofadr[mj.mj_name2id(m, mj.mjtObj.mjOBJ_JOINT, name)])
            out[name] = (float(m.dof_damping[dof]), float(m.dof_frictionloss[dof]))
        return out

    def _compile(self, spec: Any) -> Any:
        try:
            return spec.compile()
        except Exception as exc:
            raise UrdfError(str(self.urdf), f"MuJoCo cannot compile it: {_one_line(exc)}") from exc

    def _ground_height(self, model: Any, data: Any) -> float:
        """Root height at which the lowest driven-wheel shape just touches the ground."""
        mj = self._mj
        data.qpos[:] = model.qpos0
        data.qpos[2] = 0.0
        self._pose_arm(model, data)
        mj.mj_kinematics(model, data)
        mj.mj_collision(model, data)
        low = math.inf
        for gid in range(model.ngeom):
            if model.geom_type[gid] == mj.mjtGeom.mjGEOM_PLANE:
                continue
            name = mj.mj_id2name(model, mj.mjtObj.mjOBJ_GEOM, gid)
            if name in self._wheel_geoms:
                low = min(low, _lowest_point(mj, model, data, gid))
        return -low

    def _touching(self, model: Any, data: Any, z0: float, tol: float = 2e-3) -> set[str]:
        """Names of the non-wheel shapes within ``tol`` of the ground at height z0."""
        mj = self._mj
        data.qpos[:] = model.qpos0
        data.qpos[2] = z0
        self._pose_arm(model, data)
        mj.mj_kinematics(model, data)
        out = set()
        for gid in range(model.ngeom):
            name = mj.mj_id2name(model, mj.mjtObj.mjOBJ_GEOM, gid)
            if model.geom_type[gid] == mj.mjtGeom.mjGEOM_PLANE or name in self._wheel_geoms:
                continue
            if model.geom_contype[gid] and _lowest_point(mj, model, data, gid) < tol:
                out.add(name)
        return out

    def _pose_arm(self, model: Any, data: Any) -> None:
        """Put the arm at its reference pose (which shapes touch the ground is decided
        there: an arm shape that does not touch it then never collides)."""
        qadr, _ = self._arm_addresses(model)
        for adr, a in zip(qadr, self.arm, strict=True):
            data.qpos[adr] = float(a.reference)

    # -- state ----------------------------------------------------------------------

    def layout(self) -> PlantLayout:
        """Where the plant's quantities sit in MuJoCo's model and data (for code that
        reads ``mjData`` itself, :mod:`nhmf.plants.mujoco.compiled`)."""
        wheel_of = np.full(int(self.model.ngeom), -1)
        for gid, w in self._geom_wheel.items():
            wheel_of[gid] = w
        return PlantLayout(
            qpos_wheels=tuple(self._wheel_qadr),
            qvel_wheels=tuple(self._wheel_dadr),
            geom_wheel=tuple(int(w) for w in wheel_of),
            ground_geom=int(self._ground_id),
            free_base=self.base == "free",
            elliptic=bool(self._elliptic),
            J0=self._J0.copy(),
        )

    @property
    def yaw(self) -> float:
        """θ as :meth:`state` last read it [rad], unwrapped (continuous over turns): the
        reference the next read unwraps against (set by :meth:`reset`)."""
        return self._theta

    @yaw.setter
    def yaw(self, value: float) -> None:
        self._theta = float(value)

    @property
    def n_wheels(self) -> int:
        """The number of driven wheels."""
        return len(self.wheels)

    def reset(self, q: np.ndarray, qdot: np.ndarray) -> None:
        """Put the robot at nhmf's (q, q̇): rest it on the ground for ``settings.settle``
        seconds first (the arm held at its pose in q), then set (x, y, θ), the wheel
        angles, the arm's joints and the velocities (the wheels spinning as rolling needs,
        when q̇ does not give their rates)."""
        mj, m, d = self._mj, self.model, self.data
        mj.mj_resetData(m, d)
        d.qpos[2] = self._z0
        steps = round(self.settings.settle / self.settings.timestep)
        a0, na = self.arm_start, self.n_arm
        qa = np.asarray(q[a0 : a0 + na], dtype=float)
        qpa, qva = self._arm_qadr, self._arm_dadr
        d.qpos[qpa] = qa
        for _ in range(steps):  # the arm held at its start pose while the base settles
            mj.mj_step(m, d)
            if na:
                d.qpos[qpa] = qa
                d.qvel[qva] = 0.0
        th = float(q[2])
        if self.base == "free":
            tilt = np.array(d.qpos[3:7])  # the settled roll and pitch, and a little yaw
            Rt = np.zeros(9)
            mj.mju_quat2Mat(Rt, tilt)
            turn = th - math.atan2(Rt[3], Rt[0])
            yaw = np.array([math.cos(turn / 2), 0.0, 0.0, math.sin(turn / 2)])
            quat = np.zeros(4)
            mj.mju_mulQuat(quat, yaw, tilt)
            d.qpos[0:2] = q[:2]
            d.qpos[3:7] = quat
        else:
            d.qpos[0:2] = q[:2]
            d.qpos[3] = th
        wq = self._wheel_rates(q, qdot)
        for i, adr in enumerate(self._wheel_qadr):
            name = self.wheels[i].joint
            d.qpos[adr] = (
                q[3 + self.wheel_coordinates.index(name)] if name in self.wheel_coordinates else 0.0
            )
        d.qvel[:] = 0.0
        if self.base == "free":
            d.qvel[0:2] = qdot[:2]
            R9 = np.zeros(9)
            mj.mju_quat2Mat(R9, d.qpos[3:7])
            d.qvel[3:6] = R9.reshape(3, 3).T @ np.array([0.0, 0.0, qdot[2]])
        else:
            d.qvel[0:2] = qdot[:2]
            d.qvel[3] = qdot[2]
        for adr, rate in zip(self._wheel_dadr, wq, strict=True):
            d.qvel[adr] = rate
        if na:
            d.qpos[qpa] = qa
            d.qvel[qva] = np.asarray(qdot[a0 : a0 + na], dtype=float)
        d.ctrl[:] = 0.0
        d.time = 0.0
        mj.mj_forward(m, d)
        self._theta = th

    def _wheel_rates(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """φ̇ of the driven wheels: from q̇ where they are coordinates, else from rolling
        (the full model's rolling rows, f·ṗ_c − σ r φ̇ = 0, solved for φ̇)."""
        if self.wheel_coordinates:
            return np.array([qdot[3 + self.wheel_coordinates.index(w.joint)] for w in self.wheels])
        qf = np.concatenate([q[:3], np.zeros(2)])
        qdf = np.concatenate([qdot[:3], np.zeros(2)])
        J = self.constraints.J(qf)
        # rows 1, 2: f·ṗ_c_i + J[i, 3 + i] φ̇_i = 0
        return np.array([-(J[1 + i, :3] @ qdf[:3]) / J[1 + i, 3 + i] for i in range(2)])

    def state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(q, q̇) in nhmf's coordinates (x, y, θ, the wheel coordinates, the arm's
        joints) and (q, q̇) of the MuJoCo side's full model (x, y, θ, φ_L, φ_R)."""
        d = self.data
        if self.base == "free":
            R9 = self._R9
            self._mj.mju_quat2Mat(R9, d.qpos[3:7])  # xmat is the last step's start
            R = R9.reshape(3, 3)
            yaw = math.atan2(R[1, 0], R[0, 0])
            dth = (yaw - self._theta + math.pi) % (2 * math.pi) - math.pi
            th = self._theta + dth
            w_world = R @ d.qvel[3:6]
            base_q = (d.qpos[0], d.qpos[1], th)
            base_v = (d.qvel[0], d.qvel[1], w_world[2])
        else:
            th = float(d.qpos[3])
            base_q = (d.qpos[0], d.qpos[1], th)
            base_v = (d.qvel[0], d.qvel[1], d.qvel[3])
        self._theta = th
        phi = [d.qpos[a] for a in self._wheel_qadr]
        phid = [d.qvel[a] for a in self._wheel_dadr]
        qf = np.array([*base_q, *phi])
        qdf = np.array([*base_v, *phid])
        if self.wheel_coordinates:
            idx = [self.wheel_joints.index(w) for w in self.wheel_coordinates]
            q = np.array([*base_q, *(phi[i] for i in idx)])
            qd = np.array([*base_v, *(phid[i] for i in idx)])
        else:
            q, qd = np.array(base_q), np.array(base_v)
        if self._arm_qadr:
            q = np.concatenate([q, d.qpos[self._arm_qadr]])
            qd = np.concatenate([qd, d.qvel[self._arm_dadr]])
        return q, qd, qf, qdf

    def apply_force(self, f: np.ndarray | None) -> None:
        r"""Hold the generalized force ``f`` on nhmf's coordinates q = (x, y, θ, wheel
        coordinates…, arm joints…) (N on x, y; N m on θ and the wheel joints; N m or N on
        the arm's; None: zero) in MuJoCo's
        ``qfrc_applied`` until the next call (each of :meth:`step`'s MuJoCo steps adds it).

        .. math::

            f_\text{mj}[0{:}3] = (f_x, f_y, 0), \qquad
            f_\text{mj}[3{:}6] = R^\mathsf{T} (0, 0, f_\theta), \qquad
            f_\text{mj}[\text{dof}(\varphi_i)] = f_{3+i}, \qquad
            f_\text{mj}[\text{dof}(q_{a,j})] = f_{a_0+j}

        for the free joint, whose translational dofs are the body origin's in the world
        frame and whose rotational dofs are in the body frame (R: the base's rotation now,
        so the torque is about the world's z and does the power f_θ θ̇); the upright base's
        slide x, y and hinge z take (f_x, f_y, f_θ) as they are."""
        d = self.data
        d.qfrc_applied[:] = 0.0
        if f is None:
            return
        d.qfrc_applied[0:2] = f[0:2]
        if self.base == "free":
            R9 = np.zeros(9)
            self._mj.mju_quat2Mat(R9, d.qpos[3:7])
            d.qfrc_applied[3:6] = R9.reshape(3, 3).T @ np.array([0.0, 0.0, float(f[2])])
        else:
            d.qfrc_applied[3] = f[2]
        for i, name in enumerate(self.wheel_coordinates):
            d.qfrc_applied[self._wheel_dadr[self.wheel_joints.index(name)]] = f[3 + i]
        a0 = self.arm_start
        for j, dof in enumerate(self._arm_dadr):
            d.qfrc_applied[dof] = f[a0 + j]

    def step(self, joint_torques: Sequence[float], steps: int, J: np.ndarray) -> Measurement:
        """Apply the wheel (then arm) ``joint_torques`` [N m or N] and take ``steps`` MuJoCo steps;
        return the mean of what the contacts measured (see :class:`Measurement`), λ
        projected on the rows of ``J`` (the MuJoCo side's constraints at the state)."""
        mj, m, d = self._mj, self.model, self.data
        d.ctrl[:] = joint_torques
        dirs = self.directions(J)
        lam = np.zeros(len(dirs))
        normal = 0.0
        ncon = 0
        bad = d.warning[mj.mjtWarning.mjWARN_BADQACC]
        for _ in range(steps):
            t = float(d.time)
            mj.mj_step(m, d)
            if bad.number:  # MuJoCo reset the state (and its clock): the run is over
                from ...errors import SimulationDivergedError

                raise SimulationDivergedError(
                    t,
                    {"t": t},
                    "MuJoCo's accelerations became non-finite or huge (its BADQACC warning)",
                )
            l_k, n_k, ncon = self.contact_forces(dirs)
            lam += l_k
            normal += n_k
        return Measurement(lam / steps, normal / steps, ncon)

    def directions(self, J: np.ndarray) -> list[np.ndarray]:
        """The unit (x, y) directions λ is measured along: the lateral row's, then (when
        the loop's model has them) each wheel's rolling row's."""
        rows = [0] if self.constraints_m_used == 1 else [0, *range(1, 1 + self.n_wheels)]
        return [J[i, :2] / math.hypot(J[i, 0], J[i, 1]) for i in rows]

    def contact_forces(self, dirs: Sequence[np.ndarray]) -> tuple[np.ndarray, float, int]:
        """(λ along ``dirs``, total normal force, wheel contacts) of the last step's
        contacts (their forces are those of the step just taken): the ground's forces on
        every driven wheel summed along the lateral direction, on each wheel along its
        rolling direction."""
        mj, m, d = self._mj, self.model, self.data
        nw = self.n_wheels
        wheel_force = [[0.0, 0.0] for _ in range(nw)]
        ncon = d.ncon
        normal = 0.0
        count = 0
        if ncon:
            con = d.contact
            geoms = con.geom[:ncon].tolist()
            frames = con.frame[:ncon].tolist()
            if self._elliptic:  # the solver's forces in the contact frame (normal, t1, t2)
                adr, dim = con.efc_address[:ncon].tolist(), con.dim[:ncon].tolist()
                f = d.efc_force
                local = [
                    f[a : a + min(3, k)].tolist() + [0.0] * (3 - min(3, k)) if a >= 0 else [0.0] * 3
                    for a, k in zip(adr, dim, strict=True)
                ]
            else:  # pyramidal: MuJoCo converts
                f6 = self._f6
                local = []
                for i in range(ncon):
                    mj.mj_contactForce(m, d, i, f6)
                    local.append(f6[:3].tolist())
            ground, wheel_of = self._ground_id, self._geom_wheel
            for (g1, g2), fr, (fn, f1, f2) in zip(geoms, frames, local, strict=True):
                if g1 == ground:
                    sign, other = 1.0, g2  # the force on geom2 (the robot)
                elif g2 == ground:
                    sign, other = -1.0, g1
                else:
                    continue
                fx = sign * (fn * fr[0] + f1 * fr[3] + f2 * fr[6])
                fy = sign * (fn * fr[1] + f1 * fr[4] + f2 * fr[7])
                normal += sign * (fn * fr[2] + f1 * fr[5] + f2 * fr[8])
                w = wheel_of.get(other)
                if w is not None:
                    wheel_force[w][0] += fx
                    wheel_force[w][1] += fy
                    count += 1
        lat = dirs[0]
        rows = [sum(wf[0] * lat[0] + wf[1] * lat[1] for wf in wheel_force)]
        rows += [
            wheel_force[i][0] * f[0] + wheel_force[i][1] * f[1] for i, f in enumerate(dirs[1:])
        ]
        return np.array(rows), normal, count

    constraints_m_used = 1
    """Rows of λ the loop's model has: 1 (lateral), or 3 (and each wheel's rolling)."""
    lateral_sign = 1.0
    """±1: the lateral row's sense, that of the loop's own J (the trolley's points along
    body +x, a differential drive's to the left of forward: :func:`close_loop` sets it)."""

    def J(self, qf: np.ndarray) -> np.ndarray:
        """The MuJoCo side's constraint rows at q = (x, y, θ, φ_L, φ_R): ``constraints.J``
        at θ = 0 with its (x, y) columns rotated by θ (they depend on θ alone)."""
        c, s = math.cos(qf[2]), math.sin(qf[2])
        J = self._J0.copy()
        J[:, 0] = self._J0[:, 0] * c - self._J0[:, 1] * s
        J[:, 1] = self._J0[:, 0] * s + self._J0[:, 1] * c
        J[0] *= self.lateral_sign
        return J

    def slip(self, qf: np.ndarray, qdf: np.ndarray) -> np.ndarray:
        """(lateral slip velocity at Q, longitudinal slip of each wheel) [m/s]: the
        MuJoCo side's constraint rows J(q) q̇ (zero for rolling without slipping)."""
        return self.J(qf) @ qdf


@contextlib.contextmanager
def _mujoco_warnings(mj: Any, *, stacklevel: int = 4) -> Iterator[list[str]]:
    """MuJoCo's warnings inside the block as Python ``RuntimeWarning`` s ("MuJoCo: …"),
    not lines of a MUJOCO_LOG.TXT in the user's folder; yields the list that collects
    them (read by the loop for its summary).  ``stacklevel`` as for ``warnings.warn``,
    counted from this generator (4: the caller of the function with the block)."""
    previous = mj.get_mju_user_warning()
    said: list[str] = []
    mj.set_mju_user_warning(said.append)
    try:
        yield said
    finally:
        mj.set_mju_user_warning(previous)
        for message in said:
            warnings.warn(f"MuJoCo: {message.strip()}", RuntimeWarning, stacklevel=stacklevel)


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())


def _under_wheel(body: Any, wheel_bodies: set[str]) -> bool:
    b = body
    while b is not None and getattr(b, "name", "world") != "world":
        if b.name in wheel_bodies:
            return True
        b = b.parent
    return False


def _lowest_point(mj: Any, model: Any, data: Any, gid: int) -> float:
    """The lowest world z of geom ``gid``'s shape (meshes: their vertices)."""
    t = model.geom_type[gid]
    pos = data.geom_xpos[gid]
    R = data.geom_xmat[gid].reshape(3, 3)
    size = model.geom_size[gid]
    if t == mj.mjtGeom.mjGEOM_SPHERE:
        return float(pos[2] - size[0])
    if t in (mj.mjtGeom.mjGEOM_CYLINDER, mj.mjtGeom.mjGEOM_CAPSULE):
        ax = R[:, 2]
        horiz = math.sqrt(max(0.0, 1.0 - ax[2] ** 2))
        low = pos[2] - abs(ax[2]) * size[1] - size[0] * horiz
        if t == mj.mjtGeom.mjGEOM_CAPSULE:
            low = pos[2] - abs(ax[2]) * size[1] - size[0]
        return float(low)
    if t == mj.mjtGeom.mjGEOM_BOX:
        return float(pos[2] - np.abs(R[2, :]) @ size[:3])
    if t == mj.mjtGeom.mjGEOM_ELLIPSOID:
        return float(pos[2] - math.sqrt(float((R[2, :] ** 2) @ (size[:3] ** 2))))
    if t == mj.mjtGeom.mjGEOM_MESH:
        mid = model.geom_dataid[gid]
        a, n = model.mesh_vertadr[mid], model.mesh_vertnum[mid]
        v = model.mesh_vert[a : a + n]
        return float(np.min(pos[2] + v @ R[2, :]))
    return float(pos[2] - model.geom_rbound[gid])


def _fix_at(mj: Any, m0: Any, spec: Any, joint: Any, value: float) -> None:
    """Move ``joint``'s child body to the pose the joint gives at ``value`` (before the
    joint is deleted): hinge — a rotation about its axis through its anchor; slide — a
    shift along its axis."""
    jid = mj.mj_name2id(m0, mj.mjtObj.mjOBJ_JOINT, joint.name)
    bid = int(m0.jnt_bodyid[jid])
    body = spec.body(mj.mj_id2name(m0, mj.mjtObj.mjOBJ_BODY, bid))
    pos = np.array(m0.body_pos[bid])
    quat = np.array(m0.body_quat[bid])
    R9 = np.zeros(9)
    mj.mju_quat2Mat(R9, quat)
    R = R9.reshape(3, 3)
    anchor = np.array(m0.jnt_pos[jid])
    axis = np.array(m0.jnt_axis[jid])
    if m0.jnt_type[jid] == mj.mjtJoint.mjJNT_SLIDE:
        body.pos = pos + R @ (axis * value)
        return
    qrot = np.zeros(4)
    mj.mju_axisAngle2Quat(qrot, axis, value)
    Rr = np.zeros(9)
    mj.mju_quat2Mat(Rr, qrot)
    new_quat = np.zeros(4)
    mj.mju_mulQuat(new_quat, quat, qrot)
    body.pos = pos + R @ (anchor - Rr.reshape(3, 3) @ anchor)
    body.quat = new_quat


def _mujoco_urdf(
    path: Path, add_wheel_joints: dict[str, tuple[float, float, float]]
) -> tuple[str, dict[str, str], list[str]]:
    """The URDF text MuJoCo reads: nhmf's resolved copy with MuJoCo's compiler options,
    collision meshes MuJoCo cannot decode converted to STL, and (for the trolley) the
    fixed wheel mounts named in ``add_wheel_joints`` made continuous about the given
    axis, their links given a small inertia (:data:`WHEEL_MASS`)."""
    root = ET.fromstring(path.read_bytes())
    for el in list(root):
        if el.tag == "mujoco":
            root.remove(el)
    repaired = []
    for link in root.iter("link"):
        for vis in link.findall("visual"):
            link.remove(vis)  # MuJoCo's discardvisual still reads their meshes
        inertia = link.find("inertial/inertia")
        if inertia is not None and _repair_inertia(inertia):
            repaired.append(link.get("name", ""))
    converted: dict[str, str] = {}
    for col in root.iter("collision"):
        for mesh in col.iter("mesh"):
            fn = mesh.get("filename", "")
            if Path(fn).suffix.lower() not in MESH_FORMATS:
                converted[fn] = str(_to_stl(path, fn))
                mesh.set("filename", converted[fn])
    for joint in root.iter("joint"):
        axis = add_wheel_joints.get(joint.get("name", ""))
        if axis is None:
            continue
        joint.set("type", "continuous")
        ET.SubElement(joint, "axis", {"xyz": " ".join(f"{a:g}" for a in axis)})
        child = joint.find("child")
        link_name = child.get("link") if child is not None else None
        for link in root.iter("link"):
            if link.get("name") == link_name and link.find("inertial") is None:
                inertial = ET.SubElement(link, "inertial")
                ET.SubElement(inertial, "mass", {"value": f"{WHEEL_MASS:g}"})
                i = f"{WHEEL_MASS:g}"
                ET.SubElement(
                    inertial,
                    "inertia",
                    {"ixx": i, "iyy": i, "izz": i, "ixy": "0", "ixz": "0", "iyz": "0"},
                )
    mj_el = ET.Element("mujoco")
    ET.SubElement(
        mj_el,
        "compiler",
        {"discardvisual": "true", "fusestatic": "false", "strippath": "false"},
    )
    root.insert(0, mj_el)
    return ET.tostring(root, encoding="unicode"), converted, repaired


def _repair_inertia(el: ET.Element) -> bool:
    """Make a rotational inertia MuJoCo accepts (positive eigenvalues, triangle
    inequality) by clipping its eigenvalues; True if it had to (tiago's 1 mg antennas
    have an indefinite one, which Pinocchio takes and MuJoCo refuses)."""
    keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    try:
        xx, xy, xz, yy, yz, zz = (float(el.get(k, "0")) for k in keys)
    except ValueError:
        return False  # nhmf's reader names it
    I = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
    w, V = np.linalg.eigh(I)
    floor = 1e-12 + 1e-6 * max(0.0, float(w.max()))
    a, b, c = sorted(w.tolist())
    if a > floor and a + b >= c:
        return False
    w = np.maximum(w, floor)
    w = np.maximum(w, 0.5 * w.max())  # triangle inequality: λ_i + λ_j >= λ_k
    fixed = V @ np.diag(w) @ V.T
    for k, (i, j) in zip(keys, ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)), strict=True):
        el.set(k, repr(float(fixed[i, j])))
    return True


def _to_stl(urdf: Path, filename: str) -> Path:
    """``filename`` (an absolute path of nhmf's resolved copy) as an STL file in the
    process's private folder, or one line saying MuJoCo cannot read it."""
    from ...urdf import _private_file

    src = Path(filename)
    try:
        import trimesh

        mesh = trimesh.load(str(src), force="mesh")
        data = trimesh.exchange.stl.export_stl(mesh)
    except Exception as exc:
        raise UrdfError(
            str(urdf),
            f"MuJoCo reads STL, OBJ and MSH meshes only; converting {src.name} failed "
            f"({_one_line(exc)}): convert it to STL or OBJ",
        ) from exc
    out = _private_file(f"STL of {src}", src.stem + ".stl")
    out.write_bytes(data)
    return out


def plant_for_base(robot: Any, settings: MujocoSettings | None = None) -> MujocoPlant:
    """The MuJoCo plant of a URDF base (a :class:`nhmf.robot.Robot`, or the
    :class:`~nhmf.robot.Setup` of one; differential drives only: skid-steer and car-like
    bases are refused), with the robot's free arm joints (:attr:`nhmf.robot.Robot.arm`)."""
    from ...diffdrive import DiffDriveConstraints

    robot = getattr(robot, "robot", robot)
    geom, model, desc = robot.geometry, robot.model, robot.description
    if geom.kind != "differential":
        raise UnsupportedBaseError(
            str(desc.origin),
            geom.kind,
            "the MuJoCo plant takes differential drives (two driven wheels) and the trolley",
        )
    full = DiffDriveConstraints(geom, wheel_model="full", wheel_index=(3, 4))
    coords = [c for c in model.coordinate_names[3:] if c in geom.wheel_joints]
    urdf = desc.with_resolved_meshes(list(robot.options.package_dirs) or None)
    plant = MujocoPlant(
        urdf,
        root=desc.root,
        wheels=geom.wheel_joints,
        locked=model.locked,
        wheel_coordinates=coords,
        constraints=full,
        settings=settings,
        radii=geom.radius,
        arm=tuple(getattr(robot, "arm", ())),
    )
    plant.constraints_m_used = robot.constraints.m
    return plant


#: the trolley's wheel mounts and the axis about which positive rotation drives forward
#: (+y; the axle lies along body x): τ₁ on wheel 1 at +L, τ₂ on wheel 2 at −L (eq. (33))
TROLLEY_WHEELS = {"wheel_1_mount": (-1.0, 0.0, 0.0), "wheel_2_mount": (-1.0, 0.0, 0.0)}


def plant_for_trolley(settings: MujocoSettings | None = None) -> MujocoPlant:
    """The paper's trolley (``robots/trolley.urdf``) in MuJoCo: its fixed wheel mounts
    become continuous joints (massless wheels get :data:`WHEEL_MASS`), driven by τ₁, τ₂."""
    from ...bases import classify
    from ...diffdrive import DiffDriveConstraints, geometry
    from ...robots import resolve
    from ...urdf import _private_file, read_urdf

    path = resolve("trolley")
    text, _, _ = _mujoco_urdf(path, TROLLEY_WHEELS)
    root = ET.fromstring(text)
    for el in root.findall("mujoco"):
        root.remove(el)
    for j in root.iter("joint"):  # effort evidence: the two wheels are the driven ones
        if j.get("name") in TROLLEY_WHEELS:
            ET.SubElement(j, "limit", {"effort": "1000", "velocity": "1000"})
    wheeled = _private_file(ET.tostring(root, encoding="unicode"), "trolley-wheeled.urdf")
    desc = read_urdf(wheeled)
    cls, _ = classify(desc)
    geom = geometry(desc, cls)
    full = DiffDriveConstraints(geom, wheel_model="full", wheel_index=(3, 4))
    return MujocoPlant(
        wheeled,
        root=desc.root,
        wheels=("wheel_1_mount", "wheel_2_mount"),
        constraints=_Reordered(full, geom, ("wheel_1_mount", "wheel_2_mount")),
        settings=settings,
        radii=(1.0, 1.0),
    )


class _Reordered:
    """Full constraints whose wheel columns and rows follow a given joint order."""

    def __init__(self, cons: Any, geom: Any, order: tuple[str, str]) -> None:
        self._c = cons
        self.m = cons.m
        lr = (geom.left.joint, geom.right.joint)
        self._perm = [lr.index(j) for j in order]

    def J(self, q: np.ndarray) -> np.ndarray:
        p = self._perm
        qq = np.array([*q[:3], *(q[3 + i] for i in np.argsort(p))])
        J = self._c.J(qq)
        rows = [0, *(1 + i for i in p)]
        cols = [0, 1, 2, *(3 + i for i in p)]
        return J[np.ix_(rows, cols)]

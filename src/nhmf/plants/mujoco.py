r"""nhmf's law on MuJoCo's contact physics: tyres that can slip.

:class:`MujocoPlant` builds the robot from the same URDF with MuJoCo's own tools
(:class:`mujoco.MjSpec`): the URDF is read with ``<compiler discardvisual="true"
fusestatic="false" strippath="false"/>`` (its meshes resolved by the same rules as nhmf's
model, :meth:`nhmf.urdf.UrdfDescription.with_resolved_meshes`; Collada collision meshes,
which MuJoCo cannot decode, converted to STL with trimesh), then

- every moving joint except the driven wheels is removed and its child fixed at the
  value nhmf locks it at (``PlanarBaseModel.locked``), so the bodies are those of nhmf's
  model;
- the root link gets a free joint (``base="free"``), or, for a base with nothing but its
  two wheels on the ground (the paper's trolley), slide x, y, z and a hinge about z
  (``base="upright"``: roll and pitch held, as in the paper's planar model);
- a ground plane is added; the driven wheels touch it with Coulomb friction μ
  (``condim=3``, elliptic cone by default), every other shape that touches it (casters,
  a caster ball) without friction (``condim=1``) — nhmf's model ignores the passive
  wheels' forces and keeps their inertia, and so does this plant; shapes that do not
  touch the ground do not collide at all;
- one motor per driven wheel joint, without MuJoCo's own force limit: the torques are
  saturated at ``<limit effort>`` by the loop, as on nhmf's plant.

:func:`simulate_mujoco` closes nhmf's loop on it.  At the control rate (``dt``) it reads
q = (x, y, θ of the root frame[, wheel angles]) and q̇ from MuJoCo, ticks the controller,
maps the motion force to wheel torques exactly as :func:`nhmf.simulate.simulate` does
(Rᵀ B τ = Rᵀ F), clips them, and steps MuJoCo ``dt / timestep`` times.  λ is *measured*:
the contact forces of the ground on the driven wheels, summed and projected on the
constraint directions — the lateral axis l (J's no-slip row) and, for the full wheel
model, each wheel's forward axis (its rolling row).  Beside it, ``meta["mujoco"]`` holds
the settings, the lateral slip velocity J_lat q̇ at the reference point Q, each wheel's
longitudinal slip f·ṗ_c − σ r φ̇ and the total normal force; :func:`compare` runs the
same scenario on nhmf's plant and overlays the two (path, λ, slip).
"""

from __future__ import annotations

import math
import time
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import _checks
from ..errors import MissingExtraError, SettingError, UnsupportedBaseError, UrdfError

#: MuJoCo's solvers, integrators and friction cones, by the names its XML uses
SOLVERS = ("Newton", "CG", "PGS")
INTEGRATORS = ("Euler", "implicitfast", "implicit", "RK4")
CONES = ("elliptic", "pyramidal")
BASES = ("auto", "free", "upright")
WHEEL_CONTACTS = ("point", "urdf")


#: the soft-constraint parameters of a wheel joint's ``frictionloss`` (the URDF's
#: ``<dynamics friction>``): MuJoCo's defaults (solref 0.02 s, solimp 0.9–0.95) let the
#: constraint act as a weak damper scaled by the joint's own inertia, so a light wheel
#: (Stretch's: 5.1e-5 kg m², damping 21.75 N m s/rad) at 5 rad/s feels 0.28 N m of its
#: 10.48 N m; with a time constant of two steps and solimp 0.99–0.999 it feels 10.48 N m
#: once it slides (checked on a single hinge, and the default kept where f = 0)
def frictionloss_solref(timestep: float) -> tuple[float, float]:
    """(time constant [s], damping ratio) of a wheel's frictionloss for a MuJoCo step."""
    return (2.0 * timestep, 1.0)


FRICTIONLOSS_SOLIMP = (0.99, 0.999, 0.001, 0.5, 2.0)
#: the friction coefficients a plant accepts (μ of rubber on concrete is about 1)
FRICTION_RANGE = (1e-3, 10.0)
#: the MuJoCo timesteps a plant accepts [s]
TIMESTEP_RANGE = (1e-5, 1e-2)
#: mesh formats MuJoCo decodes itself; others (Collada) are converted with trimesh
MESH_FORMATS = (".stl", ".obj", ".msh")
#: mass [kg] and inertia [kg m²] given to a wheel link that has none (the trolley's
#: wheels are massless fixed links in nhmf's model; MuJoCo's need a body to spin)
WHEEL_MASS = 1e-3


#: the settings' names where they are read: (command line, Python)
_WORDS = {
    "friction": ("--friction", "friction"),
    "timestep": ("--mj-timestep", "timestep"),
    "solver": ("--mj-solver", "solver"),
    "integrator": ("--mj-integrator", "integrator"),
    "cone": ("--mj-cone", "cone"),
    "solref": ("--mj-solref", "solref"),
    "solimp": ("--mj-solimp", "solimp"),
    "base": ("--mj-base", "base"),
    "settle": ("--mj-settle", "settle"),
    "wheel_contact": ("--wheel-contact", "wheel_contact"),
}


def word(name: str) -> str:
    """Setting ``name`` as the reader knows it: its option on the command line, its
    keyword in Python (see :data:`nhmf.errors.SURFACE`)."""
    from ..errors import SURFACE

    cli, python = _WORDS[name]
    return cli if SURFACE.get() == "cli" else python


def _import_mujoco() -> Any:
    try:
        import mujoco
    except ImportError as exc:
        raise MissingExtraError("mujoco", "mujoco") from exc
    return mujoco


@dataclass(frozen=True)
class MujocoSettings:
    """What a user varies on the MuJoCo plant (keyword-only, validated).

    ``friction``: μ of the wheel–ground contacts (sliding; no torsional or rolling
    friction); ``timestep`` [s]: MuJoCo's step (the control period must be a whole
    number of them); ``solver``, ``integrator``, ``cone``: MuJoCo's options of those
    names; ``solref`` (time constant [s], damping ratio) and ``solimp`` (d₀, d_width,
    width [m], midpoint, power): the contacts' softness, MuJoCo's defaults; ``base``:
    ``free`` (a free joint), ``upright`` (x, y, z and yaw only) or ``auto`` (free when
    something besides the driven wheels touches the ground, else upright);
    ``settle``: seconds the robot rests on the ground before the run (its sinking into
    the soft contacts is then not part of the run); ``wheel_contact``: ``point`` (each
    driven wheel touches the ground through a sphere of its radius at its centre: one
    contact point, the thin rolling disc nhmf's model assumes) or ``urdf`` (the wheel
    links' own collision shapes, e.g. a cylinder: MuJoCo touches it at the ends of its
    contact line, which scrub when the base turns — a yaw torque nhmf's model has not).
    """

    friction: float = 1.0
    timestep: float = 1e-3
    solver: str = "Newton"
    integrator: str = "implicitfast"
    cone: str = "elliptic"
    solref: tuple[float, float] = (0.02, 1.0)
    solimp: tuple[float, float, float, float, float] = (0.9, 0.95, 0.001, 0.5, 2.0)
    base: str = "auto"
    settle: float = 0.3
    wheel_contact: str = "point"

    def __post_init__(self) -> None:
        mu = _checks.positive(self.friction, word("friction"))
        lo, hi = FRICTION_RANGE
        if not lo <= mu <= hi:
            raise SettingError(
                f"{word('friction')} must be in [{lo:g}, {hi:g}], got {self.friction!r}"
            )
        object.__setattr__(self, "friction", mu)
        h = _checks.positive(self.timestep, word("timestep"))
        lo, hi = TIMESTEP_RANGE
        if not lo <= h <= hi:
            raise SettingError(
                f"{word('timestep')} (MuJoCo's step) must be in [{lo:g}, {hi:g}] s, "
                f"got {self.timestep!r}"
            )
        object.__setattr__(self, "timestep", h)
        for name, valid in (
            ("solver", SOLVERS),
            ("integrator", INTEGRATORS),
            ("cone", CONES),
            ("base", BASES),
            ("wheel_contact", WHEEL_CONTACTS),
        ):
            value = getattr(self, name)
            if value not in valid:
                raise SettingError(f"{word(name)} must be one of {', '.join(valid)}; got {value!r}")
        ref = _checks.vector(self.solref, 2, word("solref"))
        if ref[0] <= 0 or ref[1] <= 0:
            raise SettingError(
                f"{word('solref')} = (time constant, damping ratio) must both be > 0, "
                f"got {ref.tolist()}"
            )
        if ref[0] < 2 * h:
            raise SettingError(
                f"{word('solref')} time constant {ref[0]:g} s must be at least 2 x "
                f"{word('timestep')} = {2 * h:g} s (MuJoCo's contacts are unstable below)"
            )
        object.__setattr__(self, "solref", (float(ref[0]), float(ref[1])))
        imp = _checks.vector(self.solimp, 5, word("solimp"))
        d0, dw, width, mid, power = imp.tolist()
        if not (0 < d0 < 1 and 0 < dw < 1 and width > 0 and 0 < mid < 1 and power >= 1):
            raise SettingError(
                f"{word('solimp')} = (d0, d_width, width, midpoint, power) needs 0 < d0, "
                f"d_width < 1, width > 0, 0 < midpoint < 1, power >= 1; got {imp.tolist()}"
            )
        object.__setattr__(self, "solimp", tuple(imp.tolist()))
        object.__setattr__(
            self, "settle", _checks.positive(self.settle, word("settle"), allow_zero=True)
        )

    def as_dict(self) -> dict[str, Any]:
        """The settings as JSON-ready values (written into a run's ``meta``)."""
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items()}


@dataclass(frozen=True)
class _Wheel:
    joint: str
    body: str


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
        self.radii = None if radii is None else tuple(float(r) for r in radii)
        if self.settings.wheel_contact == "point" and self.radii is None:
            raise SettingError("wheel_contact='point' needs the wheels' radii")
        text, converted, repaired = _mujoco_urdf(self.urdf, add_wheel_joints or {})
        self.converted_meshes: dict[str, str] = converted
        self.repaired_inertias: list[str] = repaired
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
        for name in self.wheel_joints:
            if name not in joints:
                raise UnsupportedBaseError(
                    str(self.urdf), "this", f"MuJoCo's model has no joint {name!r}"
                )
        m0 = spec.compile() if any(self.locked.values()) else None
        for name, joint in joints.items():
            if name in self.wheel_joints:
                continue
            value = float(self.locked.get(name, 0.0))
            if value and m0 is not None:
                _fix_at(mj, m0, spec, joint, value)
            spec.delete(joint)
        root = spec.body(self.root)
        wheel_bodies = {}
        for j in spec.joints:
            wheel_bodies[j.name] = j.parent.name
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

    def joint_dynamics(self) -> dict[str, tuple[float, float]]:
        """Each wheel joint's (``dof_damping`` [N m s/rad], ``dof_frictionloss`` [N m]) as
        MuJoCo imported them from the URDF's ``<dynamics damping friction>``."""
        mj, m = self._mj, self.model
        out = {}
        for w in self.wheels:
            dof = int(m.jnt_dofadr[mj.mj_name2id(m, mj.mjtObj.mjOBJ_JOINT, w.joint)])
            out[w.joint] = (float(m.dof_damping[dof]), float(m.dof_frictionloss[dof]))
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
        mj.mj_kinematics(model, data)
        out = set()
        for gid in range(model.ngeom):
            name = mj.mj_id2name(model, mj.mjtObj.mjOBJ_GEOM, gid)
            if model.geom_type[gid] == mj.mjtGeom.mjGEOM_PLANE or name in self._wheel_geoms:
                continue
            if model.geom_contype[gid] and _lowest_point(mj, model, data, gid) < tol:
                out.add(name)
        return out

    # -- state ----------------------------------------------------------------------

    @property
    def n_wheels(self) -> int:
        """The number of driven wheels."""
        return len(self.wheels)

    def reset(self, q: np.ndarray, qdot: np.ndarray) -> None:
        """Put the robot at nhmf's (q, q̇): rest it on the ground for ``settings.settle``
        seconds first, then set (x, y, θ), the wheel angles and the velocities (the
        wheels spinning as rolling needs, when q̇ does not give their rates)."""
        mj, m, d = self._mj, self.model, self.data
        mj.mj_resetData(m, d)
        d.qpos[2] = self._z0
        steps = round(self.settings.settle / self.settings.timestep)
        for _ in range(steps):
            mj.mj_step(m, d)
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
        """(q, q̇) in nhmf's coordinates and (q, q̇) of the MuJoCo side's full model
        (x, y, θ, φ_L, φ_R)."""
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
        return q, qd, qf, qdf

    def step(self, joint_torques: Sequence[float], steps: int, J: np.ndarray) -> Measurement:
        """Apply the wheel ``joint_torques`` [N m] and take ``steps`` MuJoCo steps;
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
                from ..errors import SimulationDivergedError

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
    from ..urdf import _private_file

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


# -- the closed loop --------------------------------------------------------------------


def plant_for_base(parts: dict[str, Any], settings: MujocoSettings | None = None) -> MujocoPlant:
    """The MuJoCo plant of a URDF base built by :func:`nhmf.run.build_urdf_base`
    (differential drives only: skid-steer and car-like bases are refused)."""
    from ..diffdrive import DiffDriveConstraints

    geom, model, desc = parts["geometry"], parts["model"], parts["description"]
    if geom.kind != "differential":
        raise UnsupportedBaseError(
            str(desc.path),
            geom.kind,
            "the MuJoCo plant takes differential drives (two driven wheels) and the trolley",
        )
    full = DiffDriveConstraints(geom, wheel_model="full", wheel_index=(3, 4))
    coords = [c for c in model.coordinate_names[3:] if c in geom.wheel_joints]
    urdf = desc.with_resolved_meshes(parts.get("package_dirs"))
    plant = MujocoPlant(
        urdf,
        root=desc.root,
        wheels=geom.wheel_joints,
        locked=model.locked,
        wheel_coordinates=coords,
        constraints=full,
        settings=settings,
        radii=geom.radius,
    )
    plant.constraints_m_used = parts["constraints"].m
    return plant


#: the trolley's wheel mounts and the axis about which positive rotation drives forward
#: (+y; the axle lies along body x): τ₁ on wheel 1 at +L, τ₂ on wheel 2 at −L (eq. (33))
TROLLEY_WHEELS = {"wheel_1_mount": (-1.0, 0.0, 0.0), "wheel_2_mount": (-1.0, 0.0, 0.0)}


def plant_for_trolley(settings: MujocoSettings | None = None) -> MujocoPlant:
    """The paper's trolley (``robots/trolley.urdf``) in MuJoCo: its fixed wheel mounts
    become continuous joints (massless wheels get :data:`WHEEL_MASS`), driven by τ₁, τ₂."""
    from ..bases import classify
    from ..diffdrive import DiffDriveConstraints, geometry
    from ..robots import resolve
    from ..urdf import _private_file, read_urdf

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


@dataclass
class _Series:
    slip: list[Any] = field(default_factory=list)
    normal: list[float] = field(default_factory=list)
    contacts: list[int] = field(default_factory=list)


def _reach(cons: Any, q0: np.ndarray) -> dict[str, Any]:
    from ..constraints import force_reachability

    return force_reachability(cons.J(q0), cons.R(q0), cons.B(q0))


def substeps(dt: float, settings: MujocoSettings) -> int:
    """MuJoCo steps per control period ``dt``, or a :class:`SettingError` unless dt is a
    whole number (≥ 1) of ``settings.timestep``."""
    dt = _checks.positive(dt, "dt")
    h = settings.timestep
    sub = round(dt / h)
    if sub < 1 or abs(sub * h - dt) > 1e-9 * dt:
        raise SettingError(
            f"the control period dt = {dt:g} s must be a whole number of MuJoCo timesteps "
            f"({word('timestep')} = {h:g} s)"
        )
    return sub


def close_loop(
    plant: MujocoPlant,
    controller: Any,
    trajectory: Any,
    *,
    model: Any,
    q0: np.ndarray,
    qdot0: np.ndarray,
    t_end: float,
    dt: float = 1e-3,
    lambda_d: float = 0.0,
    torque_limits: Sequence[float] | None = None,
    joint_torques: Callable[[np.ndarray], Sequence[float]] | None = None,
    progress: Callable[[float], None] | None = None,
    meta: dict[str, Any] | None = None,
) -> Any:
    """nhmf's loop on ``plant`` (see the module docstring); returns
    :class:`~nhmf.simulate.Results` with λ measured from the contacts and
    ``meta["mujoco"]`` holding the settings, the slip velocities and the normal force.

    ``model`` is nhmf's model of the plant (for V and nhmf's λ), ``joint_torques`` maps
    the loop's τ to the MuJoCo motors (default: in order), ``torque_limits`` clips τ.
    """
    t_end = _checks.positive(t_end, "t_end")
    dt = _checks.positive(dt, "dt")
    sub = substeps(dt, plant.settings)
    cons = controller.constraints
    n = cons.n
    q0 = _checks.vector(q0, n, "q0")
    qdot0 = _checks.vector(qdot0, n, "qdot0")
    limits = None if torque_limits is None else _checks.vector(torque_limits, cons.r, "limits")
    plant.lateral_sign = 1.0
    qf0 = np.concatenate([q0[:3], np.zeros(2)])
    plant.lateral_sign = 1.0 if cons.J(q0)[0, :2] @ plant.J(qf0)[0, :2] >= 0 else -1.0
    mj = plant._mj
    previous = mj.get_mju_user_warning()
    said: list[str] = []
    mj.set_mju_user_warning(said.append)  # not MUJOCO_LOG.TXT in the user's folder
    try:
        return _close_loop(
            plant, controller, trajectory, model=model, q0=q0, qdot0=qdot0, t_end=t_end,
            dt=dt, sub=sub, lambda_d=lambda_d, limits=limits, joint_torques=joint_torques,
            progress=progress, meta=meta, said=said,
        )  # fmt: skip
    finally:
        mj.set_mju_user_warning(previous)
        for message in said:
            warnings.warn(f"MuJoCo: {message.strip()}", RuntimeWarning, stacklevel=2)


def _close_loop(
    plant: MujocoPlant,
    controller: Any,
    trajectory: Any,
    *,
    model: Any,
    q0: np.ndarray,
    qdot0: np.ndarray,
    t_end: float,
    dt: float,
    sub: int,
    lambda_d: float,
    limits: np.ndarray | None,
    joint_torques: Callable[[np.ndarray], Sequence[float]] | None,
    progress: Callable[[float], None] | None,
    meta: dict[str, Any] | None,
    said: list[str],
) -> Any:
    from ..simulate import (
        Results,
        _desired_q,
        _lambda_axis_body,
        _wheel_torques,
        constrained_dynamics,
    )

    cons = controller.constraints
    m = cons.m
    K = controller.K_lambda
    IK = np.eye(m) + K
    lam_d = np.full(m, float(lambda_d))
    adaptive = getattr(controller, "adaptation", None) is not None
    beta_hat = controller.initial_beta_hat() if adaptive else None
    plant.reset(q0, qdot0)
    eta = 0.0
    steps = math.ceil(t_end / dt - 1e-9)
    rec: dict[str, list[Any]] = {k: [] for k in Results.__dataclass_fields__ if k != "meta"}
    series = _Series()
    to_joints = joint_torques or (lambda tau: tau.tolist())
    wall = time.perf_counter()
    next_report = 0.0
    lam_meas = np.zeros(m)
    for k in range(steps + 1):
        t = k * dt
        q, qdot, qf, qdf = plant.state()
        des = trajectory.at(t)
        cmd = controller.tick(t, q, qdot, eta, des, beta_hat)
        R = cons.R(q)
        B = cons.B(q)
        Fm = cmd.F_motion
        RtB = R.T @ B
        if RtB.shape[0] == RtB.shape[1]:  # two wheels: τ = (Rᵀ B)⁻¹ Rᵀ F, nothing to choose
            tau = _wheel_torques(RtB, R.T @ Fm, RtB, np.zeros(RtB.shape[1]))
        else:  # as nhmf's plant: the constraint part in least squares (exact force loop)
            J = cons.J(q)
            S = _checks.solve_small(J @ J.T, J)
            v = np.linalg.lstsq(R, qdot, rcond=None)[0]
            _, lam_free = constrained_dynamics(model, cons, q, v, Fm)
            target = S @ Fm - lam_d + _checks.solve_small(IK, K @ lam_free)
            tau = _wheel_torques(RtB, R.T @ Fm, S @ B, target)
        if limits is not None:
            tau = np.clip(tau, -limits, limits)
        D = model.D(q)
        x = cmd.R2 @ (cmd.u - cmd.z)
        V = cmd.V1 + 0.5 * float(x @ (D @ x))
        Jf = plant.J(qf)
        if k < steps:
            meas = plant.step(list(to_joints(tau)), sub, Jf)
            lam_meas = meas.lam
            series.normal.append(meas.normal)
            series.contacts.append(meas.contacts)
        else:
            lam_meas = plant.contact_forces(plant.directions(Jf))[0]
            series.normal.append(series.normal[-1] if series.normal else 0.0)
            series.contacts.append(series.contacts[-1] if series.contacts else 0)
        series.slip.append((Jf @ qdf).tolist())
        for name, value in (
            ("t", t),
            ("q", q),
            ("q_d", _desired_q(des.q, q)),
            ("qdot", qdot),
            ("y", cmd.y),
            ("y_d", des.y),
            ("u", cmd.u),
            ("u_d", (des.ud1[0], des.ud2[0])),
            ("z", cmd.z),
            ("eta", eta),
            ("tau", tau),
            ("lambda_", lam_meas[:m]),
            ("lambda_d", lam_d),
            ("V", V),
            ("V1", cmd.V1),
            ("beta_hat", beta_hat if adaptive else np.zeros(0)),
        ):
            rec[name].append(value)
        if not (math.isfinite(float(np.sum(q))) and math.isfinite(float(np.sum(tau)))):
            from ..errors import SimulationDivergedError

            raise SimulationDivergedError(
                t, {"t": t, "q": q.tolist(), "qdot": qdot.tolist()}, "non-finite state on MuJoCo"
            )
        eta += dt * cmd.eta_dot
        if adaptive:
            beta_hat = controller.project(beta_hat + dt * cmd.beta_hat_dot)
        if progress is not None and t >= next_report:
            progress(t / t_end)
            next_report += t_end / 50
    if progress is not None:
        progress(1.0)
    arr = {k: np.array(v, dtype=float) for k, v in rec.items()}
    N = steps + 1
    arr["beta_hat"] = arr["beta_hat"].reshape(N, -1)
    info: dict[str, Any] = {
        "actuation": "wheels",
        "integrator": f"mujoco {plant.settings.integrator}",
        "dt": dt,
        "t_end": t_end,
        "gains": controller.gains.as_dict(),
        "adaptive": adaptive,
        "reachability": _reach(cons, q0),
        "lambda_axis_body": _lambda_axis_body(cons, q0),
        "lambda_controllable": False,
        "wall_time_s": time.perf_counter() - wall,
        **(meta or {}),
    }
    if limits is not None:
        at_limit = np.abs(arr["tau"]) >= limits * (1 - 1e-12)
        info["torque_limits"] = limits.tolist()
        info["saturated_fraction"] = at_limit.mean(axis=0).tolist()
    info["plant"] = "mujoco"
    info["mujoco"] = {
        "version": plant._mj.__version__,
        "settings": plant.settings.as_dict(),
        "base_joint": plant.base,
        "substeps": sub,
        "converted_meshes": sorted(plant.converted_meshes),
        "repaired_inertias": plant.repaired_inertias,
        "slip": series.slip,
        "slip_rows": ["lateral at Q", *(f"longitudinal {w.joint}" for w in plant.wheels)],
        "normal_force": series.normal,
        "wheel_contacts": series.contacts,
        "warnings": said,
    }
    return Results(**arr, meta=info)


def series(results: Any) -> dict[str, np.ndarray]:
    """The MuJoCo run's extra series as arrays: ``slip`` (N×3: lateral at Q, then the
    longitudinal slip of each wheel [m/s]), ``normal_force`` (N, [N])."""
    mjm = results.meta.get("mujoco")
    if not isinstance(mjm, dict):
        raise SettingError("these results are not from the MuJoCo plant (no meta['mujoco'])")
    return {k: np.asarray(mjm[k], dtype=float) for k in ("slip", "normal_force")}


def simulate_mujoco(
    robot: str,
    trajectory: str = "circle",
    *,
    settings: MujocoSettings | None = None,
    wheel_model: str = "massless",
    radius: float | None = None,
    speed: float | None = None,
    t_end: float = 60.0,
    dt: float = 1e-3,
    lambda_d: float | None = None,
    offset: Any = None,
    saturate: bool = True,
    wheel_radius: float | dict[str, float] | None = None,
    lock: dict[str, float] | None = None,
    gains: Any = None,
    progress: Callable[[float], None] | None = None,
    wheels: tuple[str, str] | None = None,
    package_dirs: Sequence[str] | None = None,
    controller: Any = None,
    joint_friction: str = "model",
) -> Any:
    """:func:`nhmf.run.simulate_urdf_base` (same options, same start, same controller)
    on the MuJoCo plant; ``robot="trolley"`` runs the paper's Sec. IV setting
    (:func:`nhmf.run.simulate`'s, with wheel torques).  ``controller`` replaces the
    default robust law (a sweep's adaptive law or baselines)."""
    settings = settings or MujocoSettings()
    if not isinstance(settings, MujocoSettings):
        raise TypeError(f"settings must be a MujocoSettings, got {type(settings).__name__}")
    _import_mujoco()  # before any work
    substeps(dt, settings)
    if str(robot) == "trolley":
        return _simulate_trolley(
            trajectory, settings=settings, radius=radius, speed=speed, t_end=t_end, dt=dt,
            lambda_d=lambda_d, offset=offset, gains=gains, progress=progress,
            controller=controller,
        )  # fmt: skip
    from .. import run

    parts = run.build_urdf_base(
        robot,
        trajectory,
        wheel_model=wheel_model,
        radius=radius,
        speed=speed,
        t_end=t_end,
        wheel_radius=wheel_radius,
        lock=lock,
        gains=gains,
        wheels=wheels,
        package_dirs=package_dirs,
        joint_friction=joint_friction,
    )
    parts["package_dirs"] = package_dirs
    geom, model, chained = parts["geometry"], parts["model"], parts["chained"]
    plant = plant_for_base(parts, settings)
    q0, qdot0 = run.urdf_start(parts, offset)
    ctrl = controller or parts["controller"]
    limits = run.wheel_limits(geom) if saturate else None
    meta = {
        "robot": str(model.source),
        "system": model.name,
        "n": model.n,
        "controller": f"robust motion/force (Oya, Su & Katoh 2003, eqs. (15)-(19), n = {chained.n} chain)",
        "trajectory": trajectory,
        "trajectory_parameters": {"radius": parts["radius"], "speed": parts["speed"]},
        "chart": chained.chart,
        "wheel_model": wheel_model,
        "wheels": run.base_meta(geom),
        "coordinates": list(model.coordinate_names),
        "locked": model.locked,
        "actuators": run.actuator_names(geom),
        "joint_friction": {
            **parts["joint_friction"],
            "mujoco": {j: list(bf) for j, bf in plant.joint_dynamics().items()},
        },
    }
    return close_loop(
        plant,
        ctrl,
        parts["trajectory"],
        model=model,
        q0=q0,
        qdot0=qdot0,
        t_end=t_end,
        dt=dt,
        lambda_d=0.0 if lambda_d is None else lambda_d,
        torque_limits=limits,
        progress=progress,
        meta=meta,
    )


def _simulate_trolley(
    trajectory: str,
    *,
    settings: MujocoSettings,
    radius: float | None,
    speed: float | None,
    t_end: float,
    dt: float,
    lambda_d: float | None,
    offset: Any,
    gains: Any,
    progress: Callable[[float], None] | None,
    controller: Any,
) -> Any:
    from .. import run

    parts = run.build("trolley", trajectory, radius=radius, speed=speed, t_end=t_end, gains=gains)
    sysm, sc, model, traj = (parts[k] for k in ("system", "scenario", "model", "trajectory"))
    off = _checks.vector(sc.offset if offset is None else offset, 3, "offset")
    q0 = traj.at(0.0).q + off
    sysm.chained.check_chart(q0, t=0.0)
    plant = plant_for_trolley(settings)
    meta = {
        "robot": sysm.spec.robot,
        "system": sysm.name,
        "n": 3,
        "controller": "robust motion/force (Oya, Su & Katoh 2003, eqs. (15)-(19), n = 3)",
        "trajectory": trajectory,
        "trajectory_parameters": {"radius": radius or sc.radius, "speed": speed or sc.speed},
        "chart": sysm.chained.chart,
        "coordinates": list(model.coordinate_names),
        "actuators": list(sysm.spec.actuators),
    }
    return close_loop(
        plant,
        controller or parts["controller"],
        traj,
        model=model,
        q0=q0,
        qdot0=np.zeros(3),
        t_end=t_end,
        dt=dt,
        lambda_d=sc.lambda_d if lambda_d is None else lambda_d,
        progress=progress,
        meta=meta,
    )


# -- the two plants side by side ----------------------------------------------------------


def comparison(native: Any, results: Any, *, after: float = 5.0) -> dict[str, float]:
    """Numbers of a MuJoCo run against nhmf's plant on the same scenario (``native``,
    or None): final position error |(x, y) − (x_d, y_d)| [m] on each, the lateral slip
    speed (peak and RMS after ``after`` s) [m/s], λ at the end and the RMS of the λ
    difference after ``after`` s [N]."""
    s = series(results)
    after = min(after, 0.5 * float(results.t[-1]))
    tail = results.t >= after
    lat = np.abs(s["slip"][tail, 0])
    out = {
        "after": after,
        "final_error_mujoco": float(np.linalg.norm(results.q[-1, :2] - results.q_d[-1, :2])),
        "slip_lateral_peak": float(lat.max()),
        "slip_lateral_rms": float(np.sqrt(np.mean(lat**2))),
        "lambda_final_mujoco": float(np.mean(results.lambda_[tail][-1000:, 0])),
    }
    if native is not None:
        n = min(len(native.t), len(results.t))
        out["final_error_nhmf"] = float(np.linalg.norm(native.q[-1, :2] - native.q_d[-1, :2]))
        out["lambda_final_nhmf"] = float(np.mean(native.lambda_[tail[:n]][-1000:, 0]))
        diff = results.lambda_[:n, 0] - native.lambda_[:n, 0]
        out["lambda_rms_difference"] = float(np.sqrt(np.mean(diff[tail[:n]] ** 2)))
    return out


def format_comparison(results: Any, native: Any = None) -> str:
    """The lines ``nhmf run --plant mujoco`` prints about the MuJoCo plant."""
    c = comparison(native, results)
    mjm = results.meta["mujoco"]
    st = mjm["settings"]
    text = (
        f"  MuJoCo {mjm['version']} plant: mu = {st['friction']:g}, timestep {st['timestep']:g} s, "
        f"{st['solver']}/{st['integrator']}/{st['cone']}, base joint {mjm['base_joint']}, "
        f"wheel contact {st['wheel_contact']}\n"
        f"  lateral slip |J_lat qdot| after {c['after']:g} s: peak {c['slip_lateral_peak']:.3e} m/s, "
        f"RMS {c['slip_lateral_rms']:.3e} m/s; lambda (contact forces) -> "
        f"{c['lambda_final_mujoco']:.4g} N"
    )
    if native is not None:
        text += (
            f"\n  nhmf's plant: final position error {c['final_error_nhmf']:.3e} m, lambda -> "
            f"{c['lambda_final_nhmf']:.4g} N; RMS lambda difference {c['lambda_rms_difference']:.3e} N"
        )
    return text


def overlay_figure(
    native: Any, results: Any, stem: str | Path, *, formats: tuple[str, ...] = ("png", "svg")
) -> list[Path]:
    """The two plants overlaid — path (x, y) with the desired one, λ(t), and the MuJoCo
    plant's slip velocities (nhmf's plant has none) — as ``stem``.png (and .svg, as
    ``formats`` say), written atomically; returns the paths."""
    from .._files import atomic_file

    try:
        import matplotlib
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise MissingExtraError("matplotlib", "viz") from exc
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = series(results)
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2), constrained_layout=True)
    ax = axes[0]
    ax.plot(native.q[:, 0], native.q[:, 1], color="C0", label="nhmf plant [m]")
    ax.plot(results.q[:, 0], results.q[:, 1], "--", color="C3", label="MuJoCo plant [m]")
    # the desired path on top (thin, dotted), so that the actual paths cannot hide it
    ax.plot(
        results.q_d[:, 0], results.q_d[:, 1], ":", color="k", lw=1.2, label="desired [m]", zorder=5
    )
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("$x$ [m]")
    ax.set_ylabel("$y$ [m]")
    ax.set_title("path")
    ax = axes[1]
    ax.plot(native.t, native.lambda_[:, 0], color="C0", label=r"$\lambda$ nhmf (constraint) [N]")
    ax.plot(
        results.t,
        results.lambda_[:, 0],
        "--",
        color="C3",
        label=r"$\lambda$ MuJoCo (contacts) [N]",
    )
    ax.set_xlabel("time $t$ [s]")
    ax.set_ylabel(r"lateral force $\lambda$ [N]")
    ax.set_title(r"$\lambda(t)$")
    ax = axes[2]
    rows = results.meta["mujoco"]["slip_rows"]
    for i, name in enumerate(rows):
        ax.plot(results.t, s["slip"][:, i], lw=1.0 if i else 1.6, label=f"{name} [m/s]")
    ax.set_xlabel("time $t$ [s]")
    ax.set_ylabel("slip velocity [m/s]")
    ax.set_title("MuJoCo: slip (nhmf's plant: 0)")
    ax.set_yscale("symlog", linthresh=1e-4)
    for a in axes:
        a.grid(True, alpha=0.3)
        a.legend(fontsize=8)
    meta = results.meta
    fig.suptitle(
        f"{meta.get('system')} on {meta.get('trajectory')}: nhmf's plant vs MuJoCo "
        f"(mu = {meta['mujoco']['settings']['friction']:g})"
    )
    stem = Path(stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    written = []
    for fmt in formats:
        path = stem.with_suffix(f".{fmt}")
        with atomic_file(path) as fh:
            fig.savefig(fh, dpi=120, format=fmt)
        written.append(path)
    plt.close(fig)
    return written


# -- sweeps -----------------------------------------------------------------------------

_SWEEP_PARTS: dict[Any, dict[str, Any]] = {}


def sweep_run(spec: Any, prob: Any, controller: Any, friction: float) -> Any:
    """One run of a ``plant="mujoco"`` sweep (:func:`nhmf.sweep.run_one`): ``controller``
    on the MuJoCo plant of ``spec``'s base with wheel–ground friction ``friction``, from
    the sweep's start, with its torque limits."""
    from ..sweep import urdf_base_parts

    parts = _SWEEP_PARTS.get(spec)
    if parts is None:
        parts = urdf_base_parts(spec)
        parts["package_dirs"] = list(spec.package_dirs) or None
        _SWEEP_PARTS.clear()
        _SWEEP_PARTS[spec] = parts
    plant = plant_for_base(parts, MujocoSettings(friction=friction))
    return close_loop(
        plant,
        controller,
        prob.trajectory,
        model=prob.model,
        q0=prob.q0,
        qdot0=prob.qdot0,
        t_end=spec.horizon,
        dt=spec.dt,
        lambda_d=prob.lambda_d,
        torque_limits=prob.torque_limits,
        meta={"friction": friction},
    )

"""What kind of mobile base a URDF describes, and which joints drive it.

:func:`classify` reads the wheels of a URDF (:meth:`nhmf.urdf.UrdfDescription.wheels`)
the way the ROS tools do and sorts every candidate into a role:

- **actuation evidence** first: joints named by ``<transmission>`` elements,
  ``<ros2_control>`` joints with a command interface or Gazebo drive plugins
  (``<left_joint>``, ``<leftFrontJoint>``, …; mimic followers with their leaders) where
  the file has any, else joints with ``<limit effort>`` > 0
  (:meth:`~nhmf.urdf.UrdfDescription.actuated`).  When no wheel has evidence either way
  (e.g. only the steering joints carry effort limits), every wheel counts as possibly
  driven;
- a wheel below a vertical-axis **swivel** is *steered* when the swivel is actuated or
  is a ``revolute`` joint with limits inside ±π (a linkage), else (a freely spinning
  swivel) a passive *caster*; a wheel without actuation evidence while others have it is
  *passive*;
- **names** are a last hint, used only where the file gives no evidence: ``caster``,
  ``castor``, ``swivel``, ``idler`` mark passive wheels; ``omni``, ``roller``, ``mecanum``
  in a wheel's joint, link or mesh file name mark an omnidirectional wheel (actuation
  cannot tell a mecanum wheel whose rollers are not modelled from a plain one).

The kinds (:data:`KINDS`):

- ``differential`` — two coaxial driven wheels;
- ``skid-steer`` — two sides of 2–3 driven wheels each, all axes parallel, each side's
  wheels on one line: the standard unicycle model at the centre of the wheel group with
  an effective track (the geometric track × ``track_scale``, like ROS's
  ``wheel_separation_multiplier``), each side's torque split equally over its wheels.
  The lateral skid forces that let such a base turn are *neglected*: the model keeps one
  lateral no-slip constraint at the group's centre;
- ``car-like`` — one or two steered wheels in front of two coaxial unsteered wheels
  (:mod:`nhmf.carlike`).

Bases the method does not apply to are refused with one line naming the kind
(:class:`~nhmf.errors.UnsupportedBaseError`): ``virtual-joint`` (prismatic x/y and
revolute z joints that move the base directly: holonomic, no rolling constraint),
``omnidirectional`` (mecanum or omni wheels with rollers, three or more driven wheels
whose axes are not parallel, all wheels steered), ``legged-wheeled`` (a driven wheel at
the end of a leg: moving joints with horizontal axes between the chassis and the wheel).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import JointError, UnsupportedBaseError, UrdfError, option
from .urdf import _SIN_TOL, UrdfDescription, UrdfJoint, Wheel, mesh_radius

KINDS = ("differential", "skid-steer", "car-like")
#: a mesh-only joint whose centre is higher than this above the lowest round wheel's
#: bottom is not read as a wheel (its meshes are not loaded) [m]
MAX_MESH_WHEEL_RADIUS = 0.5
#: a link frame this far below the wheels' contact plane means they are not wheels [m]
BELOW_GROUND = 0.1
#: names that mark passive or omnidirectional wheels, where the file gives no evidence
PASSIVE_NAMES = ("caster", "castor", "swivel", "idler")
OMNI_NAMES = ("omni", "roller", "mecanum")


class NotDifferentialDriveError(UrdfError):
    """The URDF's wheels do not form a base nhmf can drive (see the message)."""


@dataclass(frozen=True)
class WheelRole:
    """One candidate wheel and what :func:`classify` made of it."""

    wheel: Wheel
    role: str
    """``driven``, ``steered``, ``caster`` (below a passive swivel), ``passive``,
    ``omni`` or ``legged``."""
    reason: str
    swivel: str | None = None
    """The vertical-axis joint above the wheel, if any."""


@dataclass(frozen=True)
class Classification:
    """The base's kind and the wheels' roles."""

    kind: str
    roles: tuple[WheelRole, ...]

    def joints(self, *roles: str) -> list[str]:
        """Wheel joints with one of ``roles`` (file order)."""
        return [r.wheel.joint for r in self.roles if r.role in roles]

    def of(self, *roles: str) -> list[WheelRole]:
        return [r for r in self.roles if r.role in roles]


def _name_hint(name: str, words: Sequence[str]) -> bool:
    low = name.lower()
    return any(w in low for w in words)


def _ancestors(desc: UrdfDescription, link: str) -> list[UrdfJoint]:
    """Joints from ``link`` up to the root (nearest first)."""
    parent = desc.parent_joint
    out = []
    while link in parent:
        j = parent[link]
        out.append(j)
        link = j.parent
    return out


def _root_axis(desc: UrdfDescription, j: UrdfJoint, poses: dict[str, np.ndarray]) -> np.ndarray:
    return poses[j.child][:3, :3] @ np.asarray(j.axis)


def _virtual_joints(desc: UrdfDescription, chassis: str, poses: dict[str, np.ndarray]) -> list[str]:
    """Moving joints that carry the chassis through the plane directly: from the root, a
    run of planar/floating joints or horizontal prismatic joints, with the vertical
    revolute joint that usually follows them (x → y → θ)."""
    out: list[str] = []
    slide = turn = False
    for j in _ancestors(desc, chassis)[::-1]:
        if j.type == "fixed":
            continue
        a = _root_axis(desc, j, poses)
        if j.type in ("planar", "floating") or (j.type == "prismatic" and abs(a[2]) < _SIN_TOL):
            slide = True
        elif j.type in ("revolute", "continuous") and abs(a[2]) > 1 - _SIN_TOL and not turn:
            turn = True
        else:
            break
        out.append(j.name)
    return out if slide else []


def candidates(
    desc: UrdfDescription,
    *,
    radius: float | dict[str, float] | None = None,
    named: Sequence[str] = (),
    package_dirs: Sequence[str | Path] | None = None,
) -> list[Wheel]:
    """The wheel candidates of ``desc``: round shapes, and mesh-only wheels (their radius
    read from the mesh, or given) that touch the same ground as the others.

    A mesh-only joint's meshes are read when it is named (``named``), when its name says
    ``wheel``, when there is no round wheel at all, or when it is actuated and its centre
    is within :data:`MAX_MESH_WHEEL_RADIUS` of the round wheels' ground."""
    prim = desc.wheels()
    have = {w.joint for w in prim}
    meshy = [w for w in desc.wheels(meshes=True) if w.joint not in have]
    out = list(prim)
    given = (lambda n: radius.get(n)) if isinstance(radius, dict) else (lambda n: radius)
    extra = []
    floor = min((w.position[2] - w.radius for w in prim), default=None)
    for w in meshy:
        if desc.actuated(w.joint) is False and w.joint not in named:
            continue
        r = given(w.joint)
        if r is None:
            plausible = (
                floor is None
                or _name_hint(w.joint, ("wheel",))
                or (desc.actuated(w.joint) and w.position[2] < floor + MAX_MESH_WHEEL_RADIUS)
            )
            if not (plausible or w.joint in named):
                continue
            r = mesh_radius(desc, w, package_dirs)
        extra.append(Wheel(**{**w.__dict__, "radius": float(r)}))
    out += extra
    # wheels touch the ground: drop shapes far above the lowest wheel bottom (arm joints,
    # head joints, sensors with round shapes)
    sized = [w for w in out if w.radius > 0]
    if sized:
        ground = min(w.position[2] - w.radius for w in sized)
        tol = 0.3 * max(w.radius for w in sized) + 0.01
        out = [
            w
            for w in out
            if w.joint in named or w.radius <= 0 or w.position[2] - w.radius - ground < tol
        ]
        # wheels are the bottom of a base: round joints with links hanging far below them
        # (an arm, a humanoid) are not wheels
        lowest = min(pose[2, 3] for pose in desc.link_poses().values())
        if lowest < ground - BELOW_GROUND:
            out = [w for w in out if w.joint in named]
    return out


def classify(
    desc: UrdfDescription,
    *,
    wheels: Sequence[str] | None = None,
    radius: float | dict[str, float] | None = None,
    package_dirs: Sequence[str | Path] | None = None,
) -> tuple[Classification, list[Wheel]]:
    """Sort the wheels of ``desc`` into roles and name the base's kind (module docstring).

    ``wheels`` names the two driven wheels of a differential drive: every other wheel is
    then passive.  Returns the classification and the candidates (with radii).
    """
    src = str(desc.path)
    poses = desc.link_poses()
    named = list(wheels or ())
    joints = {j.name: j for j in desc.joints}
    for w in named:
        if w not in joints:
            raise JointError(f"{src}: no joint {w!r} (given with {option('wheels')})")
    cands = candidates(desc, radius=radius, named=named, package_dirs=package_dirs)
    found = {w.joint for w in cands}
    for w in named:
        if w not in found:
            j = joints[w]
            if j.type not in ("continuous", "revolute"):
                raise JointError(f"{src}: {w!r} is a {j.type} joint, not a wheel")
            pose = poses[j.child]
            cands.append(
                Wheel(
                    joint=w,
                    link=j.child,
                    radius=0.0,
                    position=tuple(float(x) for x in pose[:3, 3]),
                    axis=tuple(float(x) for x in pose[:3, :3] @ np.asarray(j.axis)),
                    effort=j.effort,
                    shape="mesh",
                    actuated=desc.actuated(w),
                )
            )
    children: dict[str, list[UrdfJoint]] = {}
    for j in desc.joints:
        children.setdefault(j.parent, []).append(j)
    chassis = (
        _common_ancestor(desc, [w.link for w in cands])
        if cands
        else max(desc.links, key=lambda link: link.mass).name
    )
    virtual = _virtual_joints(desc, chassis, poses)
    if virtual:
        raise UnsupportedBaseError(
            src,
            "virtual-joint",
            f"the joints {', '.join(virtual)} move the base through the plane directly "
            "(a holonomic point, no rolling constraint): the method controls nonholonomic "
            "bases only; use a URDF whose base rolls on its wheels",
        )
    chassis_chain = {j.name for j in _ancestors(desc, chassis)}
    evidence = any(w.actuated for w in cands)
    roles = []
    for cand in cands:
        roles.append(
            _role(desc, cand, poses, children, chassis_chain, evidence=evidence, named=named)
        )
    if named:
        roles = [
            WheelRole(r.wheel, "driven", f"named by {option('wheels')}")
            if r.wheel.joint in named
            else WheelRole(r.wheel, "passive", f"not named by {option('wheels')}", r.swivel)
            for r in roles
        ]
    return Classification(kind=_kind(src, roles, named), roles=tuple(roles)), cands


def _common_ancestor(desc: UrdfDescription, links: list[str]) -> str:
    chains = []
    for link in links:
        chain = [link] + [j.parent for j in _ancestors(desc, link)]
        chains.append(chain[::-1])
    common = desc.root
    for level in zip(*chains, strict=False):
        if all(x == level[0] for x in level):
            common = level[0]
        else:
            break
    return common


def _role(
    desc: UrdfDescription,
    w: Wheel,
    poses: dict[str, np.ndarray],
    children: dict[str, list[UrdfJoint]],
    chassis_chain: set[str],
    *,
    evidence: bool,
    named: list[str],
) -> WheelRole:
    # rollers: moving joints below the wheel link
    stack, rollers = [w.link], 0
    while stack:
        for j in children.get(stack.pop(), []):
            rollers += j.type != "fixed"
            stack.append(j.child)
    if rollers >= 3:
        return WheelRole(w, "omni", f"{rollers} moving rollers below the wheel")
    swivel, leg = None, None
    joint = desc.joint(w.joint)
    for j in _ancestors(desc, joint.parent):
        if j.name in chassis_chain or j.type == "fixed":
            continue
        a = _root_axis(desc, j, poses)
        if j.type in ("revolute", "continuous") and abs(a[2]) > 1 - _SIN_TOL:
            swivel = swivel or j
        elif j.type == "prismatic" and abs(a[2]) > 1 - _SIN_TOL:
            continue  # a suspension: locked with the rest of the body
        else:
            leg = leg or j
    if leg is not None and w.joint not in named:
        return WheelRole(w, "legged", f"below the {leg.type} joint {leg.name!r} (a leg)")
    act = w.actuated if evidence else None
    meshes = " ".join(m.filename for m in desc.link(w.link).meshes)
    if _name_hint(w.joint + " " + w.link + " " + meshes, OMNI_NAMES):
        # actuation cannot tell a mecanum wheel without modelled rollers from a plain one;
        # the file's own words (names, mesh files) are all there is
        return WheelRole(w, "omni", "named like an omni/mecanum wheel (its joint, link or mesh)")
    if swivel is not None:
        s_act = desc.actuated(swivel.name)
        limited = (
            swivel.type == "revolute"
            and swivel.lower is not None
            and swivel.upper is not None
            and max(abs(swivel.lower), abs(swivel.upper)) < math.pi
        )
        if s_act or limited:
            why = "actuated" if s_act else f"limited to [{swivel.lower:g}, {swivel.upper:g}] rad"
            return WheelRole(
                w, "steered", f"below the steering joint {swivel.name!r} ({why})", swivel.name
            )
        return WheelRole(w, "caster", f"below the passive swivel {swivel.name!r}", swivel.name)
    if act is True:
        return WheelRole(w, "driven", "actuated (" + _evidence_word(desc) + ")")
    if act is False:
        return WheelRole(w, "passive", "no actuation (" + _evidence_word(desc) + ")")
    if _name_hint(w.joint, PASSIVE_NAMES) or _name_hint(w.link, PASSIVE_NAMES):
        return WheelRole(w, "passive", "named like a caster (no actuation evidence)")
    return WheelRole(w, "driven", "no actuation evidence in the file")


def _evidence_word(desc: UrdfDescription) -> str:
    return "transmissions" if desc.transmissions else "effort limits"


def _parallel(a: np.ndarray, b: np.ndarray) -> bool:
    a, b = a[:2] / np.linalg.norm(a[:2]), b[:2] / np.linalg.norm(b[:2])
    return abs(float(a[0] * b[1] - a[1] * b[0])) < _SIN_TOL


def _kind(src: str, roles: list[WheelRole], named: list[str]) -> str:
    driven = [r for r in roles if r.role == "driven"]
    steered = [r for r in roles if r.role == "steered"]
    omni = [r for r in roles if r.role == "omni"]
    legged = [r for r in roles if r.role == "legged"]
    hint = f"name the two driven wheels with {option('wheels')}"
    if named:
        return "differential"
    if omni:
        raise UnsupportedBaseError(
            src,
            "omnidirectional",
            f"wheels {', '.join(r.wheel.joint for r in omni)} roll in every direction "
            f"({omni[0].reason}): no nonholonomic constraint to control",
        )
    if legged and not driven:
        wheely = any(_name_hint(r.wheel.joint, ("wheel",)) for r in legged)
        raise UnsupportedBaseError(
            src,
            "legged-wheeled" if wheely else "legged",
            f"the round joints {', '.join(r.wheel.joint for r in legged)} end legs "
            f"({legged[0].reason}): the method controls rigid wheeled bases with rolling "
            "constraints",
        )
    if steered:
        unsteered = driven + [r for r in roles if r.role == "passive" and r.swivel is None]
        if len(unsteered) == 1:
            raise NotDifferentialDriveError(
                src,
                "a car-like base needs two unsteered wheels on one axle; found "
                f"{unsteered[0].wheel.joint!r} beside the steered "
                f"{', '.join(r.wheel.joint for r in steered)}; {hint} to drive it as a "
                "differential drive",
            )
        if not unsteered:
            raise UnsupportedBaseError(
                src,
                "omnidirectional",
                f"every wheel steers ({', '.join(r.wheel.joint for r in steered)}): a swerve "
                "drive can move sideways, no nonholonomic constraint to control",
            )
        return "car-like"
    if not driven:
        raise NotDifferentialDriveError(
            src,
            "no driven wheels: no continuous/revolute joint with a horizontal axis and a round "
            f"shape that the file actuates; {hint} (and {option('wheel_radius')} for "
            "mesh-only wheels)",
        )
    if len(driven) == 1:
        raise NotDifferentialDriveError(
            src,
            f"only one driven wheel ({driven[0].wheel.joint!r}); a differential drive needs two; "
            f"{hint}",
        )
    if len(driven) == 2:
        return "differential"
    axes = [np.asarray(r.wheel.axis) for r in driven]
    if not all(_parallel(axes[0], a) for a in axes[1:]):
        raise UnsupportedBaseError(
            src,
            "omnidirectional",
            f"{len(driven)} driven wheels whose axes are not parallel "
            f"({', '.join(r.wheel.joint for r in driven)}): no common rolling direction",
        )
    if len(driven) in (4, 6):
        return "skid-steer"
    raise NotDifferentialDriveError(
        src,
        f"{len(driven)} driven wheels ({', '.join(r.wheel.joint for r in driven)}): a "
        f"differential drive has two, a skid-steer base 2-3 per side; {hint}",
    )

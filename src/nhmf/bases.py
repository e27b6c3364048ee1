"""What kind of mobile base a URDF describes, and which joints drive it.

:func:`classify` reads the wheels of a URDF (:meth:`nhmf.urdf.UrdfDescription.wheels`)
and sorts every candidate into a role, geometry first, evidence second:

- **geometry** first (:func:`survey`): a wheel is a round body on its joint's axis (a
  coaxial cylinder or a sphere, or a mesh whose rolling radius is its reach below, ahead
  of and behind the axle) that touches the contact plane at the standing pose (the zero
  configuration).  A candidate that does not (a wrist, a head, a gripper, a leg) gets the
  role ``none`` whatever its limits.  The radius is that of the shape on the ground,
  checked against the centre's height above the plane;
- **actuation evidence** then, among the wheels on the ground: joints named by
  ``<transmission>`` elements,
  ``<ros2_control>`` joints with a command interface or Gazebo drive plugins
  (``<left_joint>``, ``<leftFrontJoint>``, …; mimic followers with their leaders) where
  the file has any, else joints with ``<limit effort>`` > 0
  (:meth:`~nhmf.urdf.UrdfDescription.actuated`).  When no wheel has evidence either way
  (e.g. only the steering joints carry effort limits), every wheel counts as possibly
  driven;
- a wheel below a vertical-axis **swivel** is *steered* when a transmission,
  ``ros2_control`` or plugin names the swivel or it is a ``revolute`` joint with limits
  inside ±π (a linkage), else (a freely spinning swivel; an effort limit alone does not
  count) a passive *caster*; a wheel without actuation evidence while others have it is
  *passive*;
- **names** are a last hint, used only where the file gives no evidence: ``caster``,
  ``castor``, ``swivel``, ``idler`` mark passive wheels; ``omni``, ``roller``, ``mecanum``
  in a wheel's joint, link or mesh file name mark an omnidirectional wheel (actuation
  cannot tell a mecanum wheel whose rollers are not modelled from a plain one).

Every role can be set (``roles``, :data:`ROLES`: ``driven``, ``steered``, ``caster``,
``passive``, ``none``; ``--role JOINT=ROLE`` on the command line; :func:`check_roles`
refuses contradictions before any work).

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
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .errors import (
    JointError,
    PackageUriError,
    SettingError,
    UnsupportedBaseError,
    UrdfError,
    option,
)
from .urdf import _SIN_TOL, ShapeRadius, UrdfDescription, UrdfJoint, Wheel, _lowest, mesh_shapes

KINDS = ("differential", "skid-steer", "car-like")
#: the roles a joint can be given (:func:`check_roles`)
ROLES = ("driven", "steered", "caster", "passive", "none")
#: a mesh-only joint whose centre is higher than this above the lowest round wheel's
#: bottom is not read as a wheel (its meshes are not loaded) [m]
MAX_MESH_WHEEL_RADIUS = 0.5
#: a wheel touches the contact plane when its lowest point is within
#: TOUCH_REL × (the largest wheel radius) + TOUCH_ABS [m] of it (casters often sit a few
#: millimetres above it)
TOUCH_REL, TOUCH_ABS = 0.3, 0.01
#: two shapes of one wheel agree when their radii differ by at most this fraction
AGREE = 0.03
#: a mesh is round on its axis when its rolling radius and its reach below, ahead of and
#: behind the axle differ by at most this fraction
ROUND = 0.05
#: a driven or steered wheel whose radius differs from its centre's height above the
#: contact plane by more than this fraction of the height is refused
HEIGHT_MISMATCH = 0.5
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


def parse_roles(items: Sequence[str]) -> dict[str, str]:
    """``JOINT=ROLE`` texts (``--role``, repeatable) as a mapping for :func:`classify`.

    Raises :class:`~nhmf.errors.SettingError` (one line) for a text without ``=``, an
    unknown role, or a joint given twice."""
    out: dict[str, str] = {}
    for item in items:
        joint, eq, role = str(item).partition("=")
        joint, role = joint.strip(), role.strip()
        if not eq or not joint:
            raise SettingError(f"{option('role')}: expected JOINT=ROLE, got {item!r}")
        if joint in out:
            raise SettingError(
                f"{option('role')}: joint {joint!r} given twice ({out[joint]!r} and {role!r})"
            )
        out[joint] = role
    return out


def role_text(joint: str, role: str) -> str:
    """How the user sets ``joint``'s role where the message is read (``--role J=R`` on
    the command line, ``roles={'J': 'R'}`` in Python)."""
    from .errors import SURFACE

    if SURFACE.get() == "cli":
        return f"--role {joint}={role}"
    return f"roles={{{joint!r}: {role!r}}}"


def check_roles(
    desc: UrdfDescription,
    roles: Mapping[str, str] | None,
    wheels: Sequence[str] | None = None,
) -> dict[str, str]:
    """Validate role overrides (``{joint: role}``, :data:`ROLES`) against ``desc`` and
    ``wheels`` before any work, and return them with a steering joint's role moved onto
    the wheels below it.

    ``steered`` may name a vertical-axis swivel or a wheel below one.  Refused, one line
    each (:class:`~nhmf.errors.SettingError`, :class:`~nhmf.errors.JointError`): an
    unknown role, a joint the file does not have (with the closest names), a fixed or
    prismatic joint, a wheel named twice (by ``wheels`` and a role other than
    ``driven``), ``wheels`` that are not two distinct joints, a ``steered`` role beside
    ``wheels`` (a differential drive has no steering joint), ``steered`` on a wheel with
    no swivel above it.
    """
    import difflib

    src = str(desc.origin)
    given = dict(roles or {})
    names = [j.name for j in desc.joints]
    known = set(names)
    named = list(wheels or ())
    if wheels is not None:
        if len(named) != 2 or named[0] == named[1]:
            raise SettingError(
                f"{option('wheels')}: name two different wheel joints, got {', '.join(named)}"
            )
        for w in named:
            if w not in known:
                close = difflib.get_close_matches(w, names, n=3)
                hint = f"; did you mean {' or '.join(map(repr, close))}?" if close else ""
                raise JointError(f"{src}: no joint {w!r} (given with {option('wheels')}){hint}")
    out: dict[str, str] = {}
    for joint, role in given.items():
        if not isinstance(role, str) or role not in ROLES:
            raise SettingError(
                f"{option('role')}: role {role!r} for {joint!r}; valid: {', '.join(ROLES)}"
            )
        if joint not in known:
            close = difflib.get_close_matches(joint, names, n=3)
            hint = f"; did you mean {' or '.join(map(repr, close))}?" if close else ""
            raise JointError(f"{src}: no joint {joint!r} (given with {option('role')}){hint}")
        j = desc.joint(joint)
        if j.type not in ("continuous", "revolute"):
            raise JointError(
                f"{src}: {joint!r} is a {j.type} joint: only revolute/continuous joints take a "
                f"role ({option('role')})"
            )
        if role in ("driven", "passive", "caster"):
            a = _root_axis(desc, j, desc.link_poses())
            if abs(a[2]) >= _SIN_TOL:
                raise JointError(
                    f"{src}: {role_text(joint, role)}: {joint!r} turns about a non-horizontal "
                    f"axis {np.round(a, 3).tolist()}, so it cannot roll on the ground"
                    + ("; a steering joint takes steered" if abs(a[2]) > 1 - _SIN_TOL else "")
                )
        if joint in named and role != "driven":
            raise SettingError(
                f"wheel {joint!r} named twice: a driven wheel by {option('wheels')} and "
                f"{role!r} by {option('role')}"
            )
        if role == "steered" and named:
            raise SettingError(
                f"{option('role')} {joint}=steered beside {option('wheels')}: a differential "
                "drive has no steering joint (drop one of the two)"
            )
        below = _wheels_below(desc, joint) if role == "steered" else []
        if role == "steered" and below:  # a swivel: its wheels are the steered ones
            for w in below:
                if w in given and given[w] != "steered":
                    raise SettingError(
                        f"wheel {w!r} named twice: {given[w]!r}, and steered below {joint!r} "
                        f"({option('role')})"
                    )
                out[w] = "steered"
            continue
        if role == "steered" and _swivel_above(desc, joint) is None:
            raise SettingError(
                f"{option('role')} {joint}=steered: no vertical-axis joint above {joint!r} "
                "steers it; name the steering joint or a wheel below one"
            )
        out[joint] = role
    return out


def _swivel_above(desc: UrdfDescription, joint: str) -> UrdfJoint | None:
    """The nearest vertical-axis revolute/continuous joint above ``joint``."""
    poses = desc.link_poses()
    for j in _ancestors(desc, desc.joint(joint).parent):
        if (
            j.type in ("revolute", "continuous")
            and abs(_root_axis(desc, j, poses)[2]) > 1 - _SIN_TOL
        ):
            return j
    return None


def _wheels_below(desc: UrdfDescription, joint: str) -> list[str]:
    """Horizontal-axis revolute/continuous joints below a vertical-axis ``joint``."""
    poses = desc.link_poses()
    j = desc.joint(joint)
    if abs(_root_axis(desc, j, poses)[2]) <= 1 - _SIN_TOL:
        return []
    children: dict[str, list[UrdfJoint]] = {}
    for k in desc.joints:
        children.setdefault(k.parent, []).append(k)
    out, stack = [], [j.child]
    while stack:
        for k in children.get(stack.pop(), []):
            stack.append(k.child)
            if (
                k.type in ("revolute", "continuous")
                and abs(_root_axis(desc, k, poses)[2]) < _SIN_TOL
            ):
                out.append(k.name)
    return out


def survey(
    desc: UrdfDescription,
    *,
    radius: float | dict[str, float] | None = None,
    named: Sequence[str] = (),
    package_dirs: Sequence[str | Path] | None = None,
) -> tuple[list[Wheel], dict[str, str]]:
    """Every candidate wheel of ``desc`` with its radius, the source of the radius, its
    centre's height above the contact plane and whether it touches the plane at the
    standing pose (the zero configuration); and, by joint, why a candidate does not.

    The **contact plane** is the lowest point of the candidates' round shapes (cylinders
    and spheres on the axis; meshes whose rolling radius equals their reach below, ahead of
    and behind the centre within :data:`ROUND`, :func:`_round`).  A candidate **touches** it when its lowest shape ends
    within :data:`TOUCH_REL` × the largest wheel radius + :data:`TOUCH_ABS` of it with a
    round shape.  Its
    radius is that lowest shape's; where the shapes at the bottom (a collision box and a
    visual wheel) give radii more than :data:`AGREE` apart, the one closest to the
    centre's height wins, with one :class:`~nhmf.errors.UrdfWarning` naming both.
    ``radius`` (one value or per joint) replaces the radius found.

    Meshes are read (:func:`~nhmf.urdf.mesh_shapes`) for mesh-only candidates that are
    ``named`` or whose centre is within :data:`MAX_MESH_WHEEL_RADIUS` of the lowest
    round shape (of the lowest candidate centre, when there is none).
    """
    cands = desc.wheels(meshes=True)
    given = (lambda n: radius.get(n)) if isinstance(radius, dict) else (lambda n: radius)
    notes: dict[str, str] = {}
    prim = [w.position[2] - s.depth for w in cands for s in w.shapes]
    ref = min(prim) if prim else min((w.position[2] for w in cands), default=0.0)
    shapes: dict[str, list[ShapeRadius]] = {}
    for w in cands:
        found = [s for s in w.shapes if s.radius > 0]  # a radius-0 cylinder: no radius
        if not w.shapes and (w.joint in named or w.position[2] < ref + MAX_MESH_WHEEL_RADIUS):
            try:
                found = mesh_shapes(desc, w, package_dirs)
            except PackageUriError as exc:
                if given(w.joint) is None and (w.joint in named or w.actuated):
                    raise
                notes[w.joint] = f"its meshes cannot be read ({exc})"
        elif w.shapes and not found:
            notes[w.joint] = "its round shapes have radius 0"
        elif not found:
            notes[w.joint] = (
                f"mesh-only, centre {w.position[2] - ref:.3g} m above the lowest wheel shape "
                "(not read)"
            )
        shapes[w.joint] = found
    # a radius given for a wheel whose shapes cannot be read stands for its shape (the
    # contact plane comes from the others where they place it)
    stand_in = {
        w.joint: [ShapeRadius(option("wheel_radius").split()[0], w.link, r, r)]
        for w in cands
        if not shapes[w.joint] and (r := given(w.joint)) is not None and r > 0
    }
    bottoms = [(w.position[2] - s.depth, s.radius) for w in cands for s in shapes[w.joint]]
    rounded = [
        (w.position[2] - s.depth, s.radius) for w in cands for s in shapes[w.joint] if _round(s)
    ]
    if not bottoms:
        bottoms = rounded = [
            (w.position[2] - v[0].depth, v[0].radius) for w in cands if (v := stand_in.get(w.joint))
        ]
    ground = min((b for b, _ in rounded or bottoms), default=None)
    if ground is None:
        return [replace(w, touches=None) for w in cands], notes
    shapes.update(stand_in)
    r_max = max(r for b, r in rounded or bottoms if b < ground + MAX_MESH_WHEEL_RADIUS)
    tol = TOUCH_REL * r_max + TOUCH_ABS
    lowest_link = min(pose[2, 3] for pose in desc.link_poses().values())
    hanging = lowest_link < ground - BELOW_GROUND
    out: list[Wheel] = []
    disagree: list[str] = []
    for w in cands:
        found = shapes[w.joint]
        r_given = given(w.joint)
        if not found:  # no shape to place it (unread meshes, radius 0): unknown
            out.append(
                replace(
                    w,
                    radius=float(r_given) if r_given is not None else 0.0,
                    source=option("wheel_radius").split()[0] if r_given is not None else "",
                    height=w.position[2] - ground,
                    touches=None,
                )
            )
            continue
        h = w.position[2] - ground
        deepest = max(s.depth for s in found)
        bottom = [s for s in found if s.depth >= deepest - max(0.005, AGREE) * deepest]
        best = _lowest(bottom) or bottom[0]
        radii = [s.radius for s in bottom]
        gap = h - deepest
        on_ground = [s for s in found if h - s.depth < tol]
        touches = any(_round(s) for s in on_ground) and not hanging
        if hanging:
            notes[w.joint] = (
                f"links hang {ground - lowest_link:.3g} m below the wheels' contact plane (an "
                "arm, legs)"
            )
        elif not on_ground:
            notes[w.joint] = (
                f"does not touch the ground: its lowest point is {gap:.3g} m above the contact "
                "plane"
            )
        elif not touches:
            notes[w.joint] = (
                f"not round on its axis: {best.source} of {best.link!r} reaches "
                f"{best.radius:.3g} m from the axle but only {best.reach or 0:.3g} m below, "
                "ahead or behind it"
            )
        if touches and max(radii) > (1 + AGREE) * min(radii):
            best = min(bottom, key=lambda s: abs(s.radius - h))
            worst = max(bottom, key=lambda s: abs(s.radius - h))
            disagree.append(
                f"{w.joint!r}: {worst.source} r = {worst.radius:.4g} m, {best.source} "
                f"r = {best.radius:.4g} m, centre {h:.4g} m above the contact plane: "
                f"{best.source} used"
            )
        out.append(
            replace(
                w,
                radius=float(r_given) if r_given is not None else best.radius,
                shape=best.source.split()[-1] if " " in best.source else w.shape,
                source=(
                    option("wheel_radius").split()[0]
                    if r_given is not None
                    else f"{best.source} of {best.link!r}"
                ),
                shapes=tuple(found),
                height=h,
                touches=touches,
            )
        )
    if disagree:
        import warnings

        from .errors import UrdfWarning

        warnings.warn(
            f"{desc.origin}: a wheel's visual and collision shapes disagree; the one consistent "
            f"with the wheel centre's height is used ({'; '.join(disagree)})",
            UrdfWarning,
            stacklevel=3,
        )
    return out, notes


def _round(s: ShapeRadius) -> bool:
    """A cylinder or sphere on the axis, or a mesh whose rolling radius is its reach
    below, ahead of and behind the axle within :data:`ROUND` (a wheel; not a box, a leg,
    a hand or a tablet)."""
    return s.reach is None or abs(s.radius - s.reach) <= ROUND * max(s.radius, 1e-9)


def candidates(
    desc: UrdfDescription,
    *,
    radius: float | dict[str, float] | None = None,
    named: Sequence[str] = (),
    package_dirs: Sequence[str | Path] | None = None,
) -> list[Wheel]:
    """The wheels of ``desc`` that touch the ground at the standing pose (:func:`survey`),
    and the ``named`` ones whatever they touch."""
    found, _ = survey(desc, radius=radius, named=named, package_dirs=package_dirs)
    return [w for w in found if w.touches or w.joint in named]


def classify(
    desc: UrdfDescription,
    *,
    wheels: Sequence[str] | None = None,
    radius: float | dict[str, float] | None = None,
    package_dirs: Sequence[str | Path] | None = None,
    roles: Mapping[str, str] | None = None,
) -> tuple[Classification, list[Wheel]]:
    """Sort the wheels of ``desc`` into roles and name the base's kind (module docstring).

    Geometry first: a candidate that does not touch the ground at the standing pose
    (:func:`survey`) gets the role ``none``; the others get theirs from the actuation
    evidence.  ``wheels`` names the two driven wheels of a differential drive: every
    other wheel is then passive.  ``roles`` (``{joint: role}``, :data:`ROLES`, e.g. from
    :func:`parse_roles`) sets any joint's role, checked first (:func:`check_roles`).  A
    driven or steered wheel whose radius (found or given) differs from its centre's
    height above the contact plane by more than :data:`HEIGHT_MISMATCH` of that height is
    refused.  Returns the classification (every candidate, ``none`` included) and the
    wheels that take part (with radii).
    """
    src = str(desc.origin)
    poses = desc.link_poses()
    overrides = check_roles(desc, roles, wheels)
    named = list(wheels or ())
    forced = named + [j for j, r in overrides.items() if r != "none" and j not in named]
    joints = {j.name: j for j in desc.joints}
    everything, notes = survey(desc, radius=radius, named=forced, package_dirs=package_dirs)
    # wheels on the ground, those the user names, and those whose round shape on the axis
    # has no radius (refused with the option that gives one)
    cands = [
        w
        for w in everything
        if (w.touches or w.joint in forced or (w.touches is None and w.shapes))
        and overrides.get(w.joint) != "none"
    ]
    off = [w for w in everything if w not in cands]
    found = {w.joint for w in cands}
    for w in forced:
        if w not in found:
            j = joints[w]
            pose = poses[j.child]
            given = radius.get(w) if isinstance(radius, dict) else radius
            cands.append(
                Wheel(
                    joint=w,
                    link=j.child,
                    radius=float(given) if given is not None else 0.0,
                    position=tuple(float(x) for x in pose[:3, 3]),
                    axis=tuple(float(x) for x in pose[:3, :3] @ np.asarray(j.axis)),
                    effort=j.effort,
                    shape="mesh",
                    actuated=desc.actuated(w),
                    source=option("wheel_radius").split()[0] if given is not None else "",
                )
            )
    children: dict[str, list[UrdfJoint]] = {}
    for j in desc.joints:
        children.setdefault(j.parent, []).append(j)
    # no wheel on the ground: the candidates' own chain shows what the robot stands on
    # (legs end in ankles and feet)
    pool = cands or [w for w in off if overrides.get(w.joint) != "none"]
    chassis = (
        _common_ancestor(desc, [w.link for w in pool])
        if pool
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
    # the file's evidence, among the wheels whose role the user leaves to it
    evidence = any(w.actuated for w in cands if w.joint not in overrides)
    roles_out = []
    for cand in cands:
        roles_out.append(
            _role(desc, cand, poses, children, chassis_chain, evidence=evidence, named=forced)
        )
    if not cands:
        for cand in pool:
            r = _role(desc, cand, poses, children, chassis_chain, evidence=False, named=forced)
            if r.role == "legged":
                roles_out.append(r)
                off.remove(cand)
    if named:
        roles_out = [
            WheelRole(r.wheel, "driven", f"named by {option('wheels')}")
            if r.wheel.joint in named
            else WheelRole(r.wheel, "passive", f"not named by {option('wheels')}", r.swivel)
            for r in roles_out
        ]
    if overrides:
        roles_out = [_override(desc, r, overrides.get(r.wheel.joint)) for r in roles_out]
    kind = _kind(src, roles_out, named)
    for r in roles_out:
        if r.role in ("driven", "steered"):
            _check_height(src, r.wheel)
    roles_out += [
        WheelRole(
            w,
            "none",
            f"set by {role_text(w.joint, 'none')}"
            if overrides.get(w.joint) == "none"
            else notes.get(w.joint, "does not touch the ground"),
        )
        for w in off
    ]
    return Classification(kind=kind, roles=tuple(roles_out)), cands


def _override(desc: UrdfDescription, r: WheelRole, role: str | None) -> WheelRole:
    """``r`` with the role the user set (:func:`check_roles`), if any."""
    if role is None:
        return r
    why = f"set by {role_text(r.wheel.joint, role)}"
    swivel = r.swivel
    if role == "steered" and swivel is None:
        s = _swivel_above(desc, r.wheel.joint)
        swivel = s.name if s is not None else None
    return WheelRole(r.wheel, role, why, swivel if role in ("steered", "caster") else r.swivel)


def _check_height(src: str, w: Wheel) -> None:
    """Refuse a radius more than :data:`HEIGHT_MISMATCH` off the axle's height."""
    h = w.height
    if h is None or w.radius <= 0 or h <= 0:
        return
    if abs(w.radius - h) > HEIGHT_MISMATCH * h:
        given = w.source == option("wheel_radius").split()[0]
        raise JointError(
            f"{src}: wheel {w.joint!r} has radius {w.radius:.4g} m (from {w.source or w.shape}) "
            f"but its centre is {h:.4g} m above the contact plane (more than "
            f"{HEIGHT_MISMATCH:.0%} off): "
            + ("check the value given" if given else f"give it with {option('wheel_radius')}")
        )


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
        # named by a transmission, ros2_control or a drive plugin: an effort limit alone
        # (common on free caster swivels) never makes a steering joint
        s_act = swivel.name in desc.transmissions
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


def fix_hint(desc: UrdfDescription, exc: Exception, found: Sequence[Wheel]) -> str:
    """The option that would make ``nhmf run`` accept a base refused with ``exc``
    (``found``: the candidates of :func:`survey`), or why none would."""
    from .errors import ResourceOutsideError

    if isinstance(exc, UnsupportedBaseError):
        if exc.kind == "virtual-joint":
            return "none: the base moves on joints, not wheels"
        return (
            f"none: a {exc.kind} base is outside the method (rigid wheeled bases with "
            "rolling constraints); "
            f"{role_text('JOINT', 'ROLE')} sets a joint's role if a wheel was misread"
        )
    if isinstance(exc, PackageUriError | ResourceOutsideError):
        return f"{option('package_dirs')} (the folder holding the meshes' packages)"
    if isinstance(exc, NotDifferentialDriveError):
        pair = _coaxial_pair([w for w in found if w.touches] or list(found))
        if pair is not None:
            a, b = pair
            more = f" {option('wheel_radius')}" if a.radius <= 0 or b.radius <= 0 else ""
            return f"{option('wheels').split()[0]} {a.joint},{b.joint}{more}"
        return (
            f"{role_text('JOINT', 'driven')} on each drive wheel (and {role_text('JOINT', 'steered')} on "
            "a car-like base's steering joint)"
        )
    if isinstance(exc, JointError) and "radius" in str(exc):
        return option("wheel_radius")
    return "see the message above"


def _coaxial_pair(found: Sequence[Wheel]) -> tuple[Wheel, Wheel] | None:
    """Two candidates on one axis at one height, the widest apart (left first)."""
    best: tuple[float, Wheel, Wheel] | None = None
    for i, a in enumerate(found):
        for b in found[i + 1 :]:
            ax = np.asarray(a.axis)
            d = np.asarray(b.position) - np.asarray(a.position)
            if not _parallel(ax, np.asarray(b.axis)) or abs(d[2]) > 0.01:
                continue
            along = abs(float(d @ ax))
            off = float(np.linalg.norm(d - (d @ ax) * ax))
            if along > 0 and off < 0.01 * along and (best is None or along > best[0]):
                left, right = (a, b) if float(d @ ax) < 0 else (b, a)
                best = (along, left, right)
    return None if best is None else (best[1], best[2])

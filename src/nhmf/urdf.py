"""Reading and checking URDF files before Pinocchio sees them.

Pinocchio's URDF parser accepts files that make no physical sense (negative masses,
indefinite inertias) and reports structural problems with terse C++ messages.  This
module parses the XML with the standard library (fast; no heavy imports), checks it and
returns a small description of the kinematic tree: links, joints, masses, the root,
actuation evidence and candidate wheels.

One robot, one reading: nhmf and Pinocchio must see the same file, so

- a DOCTYPE or entity declaration is refused (Pinocchio's parser does not expand
  entities; refusing them also closes XXE and entity bombs);
- ``.xacro`` files are expanded with the ``xacro`` package (``pip install 'nhmf[xacro]'``)
  into a URDF beside nothing of the user's (a temporary file), and leftover ``$(...)`` or
  ``${...}`` substitutions in a URDF are named with their element;
- non-finite numbers in origins, axes, limits, shapes and inertias are refused with
  their joint or link before Pinocchio sees them.

Reading is linear in the number of links and joints.

Mesh and texture files are resolved (:meth:`UrdfDescription.resolve_meshes`) only inside
the robot's folders: the URDF's folder (and its parent when the URDF sits in a ``urdf/``,
``robots/``, ``xacro/`` or ``description/`` folder, the ROS layout ``pkg/urdf/robot.urdf``
with ``pkg/meshes/``), the nearest ancestor holding a ``package.xml``, the package
directories given, ``ROS_PACKAGE_PATH`` and example-robot-data's share folder.  Anything
else (``file:///etc/...``, absolute paths, ``..`` that leave those folders, Collada
textures pointing outside) is refused with its path, before it is read.
"""

from __future__ import annotations

import contextvars
import functools
import math
import os
import re
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import (
    NonPhysicalInertiaError,
    PackageUriError,
    ResourceOutsideError,
    RobotFileNotFoundError,
    UrdfParseError,
    UrdfStructureError,
    XacroError,
    option,
)

#: Negative inertia eigenvalues down to this [kg m²] are read as round-off and accepted
#: (tiago's 1 mg antenna links have eigenvalues of −3.5e-8).
INERTIA_TOLERANCE = 1e-6

#: Joint types that move (URDF names).
MOVING_TYPES = ("revolute", "continuous", "prismatic", "floating", "planar")

#: A wheel axis counts as horizontal, a swivel axis as vertical, and two axes as
#: parallel within this angle [deg].  3° admits the camber of published bases (1–2°);
#: the constraints then use the axes' horizontal projections (the camber's effect on
#: the rolling radius, 1 − cos 3° < 0.14 %, is neglected).
AXIS_TOLERANCE_DEG = 3.0
_SIN_TOL = math.sin(math.radians(AXIS_TOLERANCE_DEG))

#: Deepest kinematic chain accepted (links from the root): Pinocchio 4.1's URDF parser
#: recurses once per link and crashed here (segmentation fault) on a 5,000-link chain.
MAX_DEPTH = 1000

#: Folder names that mark the ROS layout ``pkg/urdf/robot.urdf`` (meshes in ``pkg/``).
_DESCRIPTION_FOLDERS = ("urdf", "robots", "xacro", "description", "model", "models")


@dataclass(frozen=True)
class UrdfLink:
    """A URDF ``<link>``: its mass [kg] and inertia about its COM [kg m²], in link frame."""

    name: str
    mass: float
    com: tuple[float, ...]
    inertia: tuple[tuple[float, ...], ...]
    round_shapes: tuple[tuple[str, float, tuple[float, ...], tuple[float, ...], str], ...]
    """(kind, radius [m], axis, centre [m]; in link frame; ``collision`` or ``visual``) of
    every cylinder/sphere collision or visual, collisions first."""
    meshes: tuple[UrdfMesh, ...] = ()
    """Every mesh of the link's visual and collision shapes."""


@dataclass(frozen=True)
class UrdfMesh:
    """A ``<mesh>`` shape: its URI, scale and placement in its link's frame."""

    filename: str
    scale: tuple[float, ...]
    xyz: tuple[float, ...]
    rpy: tuple[float, ...]
    tag: str = "visual"
    """``collision`` or ``visual``."""


@dataclass(frozen=True)
class ShapeRadius:
    r"""One shape of a wheel (its link or a link fixed to it) and the radius it gives.

    .. math::
        r = \max_{p \in \text{shape}} \lVert p - (p \cdot a)\, a \rVert, \qquad
        d = -\min_{p \in \text{shape}} (R_0\, p)_z

    with ``p`` the shape's points relative to the wheel centre [m], ``a`` the joint's unit
    axis and ``R_0`` the wheel link's orientation in the root frame at the standing pose
    (zero configuration): ``r`` is the rolling radius about the axis, ``d`` how far the
    shape reaches below the centre.  A round shape on the axis has ``r = d``; a box
    around a wheel has ``r`` = its corner distance > ``d``.
    """

    source: str
    """``collision cylinder``, ``visual sphere``, ``collision mesh``, ``visual mesh``."""
    link: str
    radius: float
    """``r`` [m]."""
    depth: float
    """``d`` [m]."""
    reach: float | None = None
    """The least of ``d`` and the shape's reach ahead of and behind the axle (horizontal,
    across the axis) [m]: ≈ ``r`` for a wheel, small for a leg hanging below its knee,
    whose ``r`` and ``d`` are both its length.  None: a cylinder or sphere (round)."""


@dataclass(frozen=True)
class UrdfJoint:
    """A URDF ``<joint>`` with its placement in the parent link frame."""

    name: str
    type: str
    parent: str
    child: str
    xyz: tuple[float, ...]
    rpy: tuple[float, ...]
    axis: tuple[float, ...]
    effort: float | None
    lower: float | None = None
    upper: float | None = None
    """``<limit lower/upper>`` [rad or m] of a revolute or prismatic joint."""
    mimic: tuple[str, float, float] | None = None
    """(leader joint, multiplier, offset) of a ``<mimic>``: q = multiplier·q_leader + offset."""
    damping: float = 0.0
    """``<dynamics damping>`` b ≥ 0: viscous joint friction −b q̇ [N m s/rad or N s/m]."""
    friction: float = 0.0
    """``<dynamics friction>`` f ≥ 0: dry joint friction of magnitude f [N m or N]
    (:mod:`nhmf.friction`)."""


@dataclass(frozen=True)
class Wheel:
    """A candidate wheel: a moving joint with a horizontal axis and a round shape."""

    joint: str
    link: str
    radius: float
    """Radius [m] of the round collision (preferred) or visual shape; 0 for a wheel whose
    only shape is a mesh (see ``shape``)."""
    position: tuple[float, ...]
    """Wheel centre in the root-link frame at the zero configuration [m]."""
    axis: tuple[float, ...]
    """Unit spin axis in the root-link frame."""
    effort: float | None
    """``<limit effort>`` [N m], if given."""
    shape: str = "cylinder"
    """Where the radius comes from: ``cylinder``, ``sphere`` or ``mesh`` (radius to be read
    from the mesh file, :func:`mesh_shapes`, or given by the user)."""
    actuated: bool | None = None
    """Actuation evidence (:meth:`UrdfDescription.actuated`): True, False or None (none)."""
    shapes: tuple[ShapeRadius, ...] = ()
    """Every round shape on the axis (and, once read, every mesh) of the wheel's link and
    the links fixed to it."""
    source: str = ""
    """Where ``radius`` comes from, e.g. ``collision cylinder of 'wl_tyre'``,
    ``visual mesh of 'link_left_wheel'`` or ``--wheel-radius``."""
    height: float | None = None
    """Height [m] of the wheel centre above the contact plane at the standing pose
    (:func:`nhmf.bases.candidates`); None where no shape of the robot places the plane."""
    touches: bool | None = None
    """The wheel's shape reaches the contact plane at the standing pose (None: unknown)."""


@dataclass(frozen=True)
class UrdfDescription:
    """What :func:`read_urdf` found in a URDF file."""

    path: Path
    name: str
    links: tuple[UrdfLink, ...]
    joints: tuple[UrdfJoint, ...]
    root: str
    transmissions: frozenset[str] = frozenset()
    """Joints the file says are driven (:func:`_actuated_joints`): ``<transmission>``,
    ``<ros2_control>`` with a command interface, Gazebo drive plugins; with the mimic
    followers of those."""
    coupled: tuple[tuple[tuple[str, ...], tuple[str, ...]], ...] = ()
    """(joints, actuators) of each group of ``<transmission>`` joints that share fewer
    actuators than they have joints (:func:`_coupled_drives`: an underactuated drive, such
    as one motor flexing every joint of a finger); empty where none."""
    source: Path | None = None
    """The file the user gave when it was expanded (a ``.xacro``); ``path`` is the URDF."""
    _by_name: dict[str, UrdfLink] = field(default_factory=dict, repr=False, compare=False)
    _joints: dict[str, UrdfJoint] = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self) -> None:
        self._by_name.update((link.name, link) for link in self.links)
        self._joints.update((j.name, j) for j in self.joints)

    @property
    def origin(self) -> Path:
        """The file the user gave: relative mesh paths and the robot's folders start here."""
        return self.source or self.path

    @property
    def total_mass(self) -> float:
        """Sum of the link masses [kg]."""
        return float(sum(link.mass for link in self.links))

    def link(self, name: str) -> UrdfLink:
        """The link called ``name``."""
        return self._by_name[name]

    def joint(self, name: str) -> UrdfJoint:
        """The joint called ``name`` (KeyError if there is none)."""
        return self._joints[name]

    def actuated(self, joint: str) -> bool | None:
        """Actuation evidence for ``joint``, as the ROS tools read it.

        A mimic follower has its leader's evidence.  Where the file names driven joints
        (:attr:`transmissions`), a joint is actuated exactly when it is named; otherwise when its ``<limit effort>`` is > 0,
        provided some joint of the file has an effort limit.  ``None``: the file gives no
        evidence at all.
        """
        leader = self.joint(joint).mimic
        if leader is not None and leader[0] in self._joints:
            return self.actuated(leader[0])  # a follower is driven with its leader
        if self.transmissions:
            return joint in self.transmissions
        if not self._any_effort:
            return None
        effort = self.joint(joint).effort
        return effort is not None and effort > 0

    @functools.cached_property
    def _children(self) -> tuple[dict[str, list[UrdfJoint]], dict[str, list[UrdfJoint]]]:
        """(fixed, moving) child joints of every link, by parent link name."""
        fixed: dict[str, list[UrdfJoint]] = {}
        moving: dict[str, list[UrdfJoint]] = {}
        for j in self.joints:
            (fixed if j.type == "fixed" else moving).setdefault(j.parent, []).append(j)
        return fixed, moving

    @functools.cached_property
    def parent_joint(self) -> dict[str, UrdfJoint]:
        """The joint above each link, by child link name (the root has none)."""
        return {j.child: j for j in self.joints}

    @functools.cached_property
    def _any_effort(self) -> bool:
        return any(j.effort is not None for j in self.joints)

    def followers(self) -> dict[str, list[UrdfJoint]]:
        """Mimic joints by leader: leader name -> joints that mimic it."""
        out: dict[str, list[UrdfJoint]] = {}
        for j in self.joints:
            if j.mimic is not None:
                out.setdefault(j.mimic[0], []).append(j)
        return out

    def moving_joints(self) -> list[UrdfJoint]:
        """Joints that are not ``fixed`` (in file order)."""
        return [j for j in self.joints if j.type in MOVING_TYPES]

    def link_poses(self) -> dict[str, np.ndarray]:
        """4×4 pose of every link in the root frame at the zero configuration (computed
        once; do not modify the arrays)."""
        return self._poses

    @functools.cached_property
    def _poses(self) -> dict[str, np.ndarray]:
        children: dict[str, list[UrdfJoint]] = {}
        for j in self.joints:
            children.setdefault(j.parent, []).append(j)
        poses = {self.root: np.eye(4)}
        stack = [self.root]
        while stack:
            parent = stack.pop()
            for j in children.get(parent, []):
                poses[j.child] = poses[parent] @ _transform(j.xyz, j.rpy)
                stack.append(j.child)
        return poses

    def check_frame_names(self) -> None:
        """Refuse a link and a joint of one name (:class:`UrdfStructureError`, one line):
        legal URDF, but Pinocchio's ``appendModel``, which puts the robot on nhmf's planar
        base, looks frames up by name alone and fails on it."""
        shared = sorted({j.name for j in self.joints} & set(self._by_name))
        if shared:
            raise UrdfStructureError(
                str(self.origin),
                f"a link and a joint share the name {shared[0]!r}"
                + (f" (and {len(shared) - 1} more)" if len(shared) > 1 else "")
                + ": Pinocchio cannot tell their frames apart when nhmf puts the robot on its "
                "planar base; rename the link or the joint",
            )

    def mesh_uris(self) -> list[str]:
        """Every mesh ``filename`` of the file's visual and collision shapes."""
        return [m.filename for link in self.links for m in link.meshes]

    def allowed_roots(self, package_dirs: Sequence[str | Path] | None = None) -> list[Path]:
        """The folders resources may come from (module docstring), resolved."""
        home = self.origin
        roots = [home.parent]
        if home.parent.name.lower() in _DESCRIPTION_FOLDERS:
            roots.append(home.parent.parent)
        for anc in home.parents:
            if (anc / "package.xml").is_file():
                roots.append(anc)
                break
        roots += [Path(d) for d in search_dirs(package_dirs)]
        out: list[Path] = []
        for r in roots:
            rr = r.resolve()
            if rr not in out and rr != Path(rr.anchor):
                out.append(rr)
        return out

    def resolve_meshes(
        self, package_dirs: Sequence[str | Path] | None = None, *, uris: Sequence[str] | None = None
    ) -> dict[str, Path]:
        """Map every mesh URI (or those of ``uris``) to an existing file inside the robot's
        folders, or raise.

        ``package://NAME/rest`` is looked up as ``<dir>/NAME/rest`` in each of the
        package directories (``package_dirs``, then ``ROS_PACKAGE_PATH``, then
        example-robot-data's share folder, :func:`search_dirs`); relative paths are taken
        from the URDF's folder, then (ROS layout) from the package folder above it.  Collada (``.dae``) files are read for their texture
        images, which must resolve inside the same folders.

        Raises
        ------
        PackageUriError
            A URI that does not resolve to a file.
        ResourceOutsideError
            A mesh or texture outside the robot's folders (:meth:`allowed_roots`).
        """
        dirs = search_dirs(package_dirs)
        roots = self.allowed_roots(package_dirs)
        out: dict[str, Path] = {}
        for uri in self.mesh_uris() if uris is None else uris:
            if uri in out:
                continue
            path = _resolve_uri(uri, [Path(d) for d in dirs], self.origin)
            _confine(path, uri, roots, self.origin)
            if path.suffix.lower() == ".dae":
                for tex in _collada_textures(path, self.origin):
                    tpath = tex if tex.is_absolute() else path.parent / tex
                    _confine(tpath.resolve(), f"texture {str(tex)!r} of {uri}", roots, self.origin)
                    if not tpath.is_file():
                        raise PackageUriError(
                            str(self.origin), f"texture {str(tex)!r} of mesh {uri!r} not found"
                        )
            out[uri] = path
        return out

    def with_resolved_meshes(self, package_dirs: Sequence[str | Path] | None = None) -> Path:
        """A copy of the URDF whose mesh filenames are the absolute files of
        :meth:`resolve_meshes` (checked and confined): what playback hands to Pinocchio,
        whatever the original's ``package://``, relative or xacro paths."""
        files = self.resolve_meshes(package_dirs)
        root = ET.fromstring(self.path.read_bytes())
        for m in root.iter("mesh"):
            if m.get("filename") in files:
                m.set("filename", str(files[m.get("filename", "")]))
        return _private_file(ET.tostring(root, encoding="unicode"), self.path.name)

    def wheels(self, *, tol: float | None = None, meshes: bool = False) -> list[Wheel]:
        """Candidate wheels.

        A wheel is a ``continuous`` or ``revolute`` joint whose axis is horizontal in the
        root frame (within :data:`AXIS_TOLERANCE_DEG`, or ``|z| < tol``) and whose child
        link — or a link fixed to it, such as a tyre on a hub — carries a cylinder coaxial
        with the joint axis or a sphere (collision shapes first, then visual ones); with
        ``meshes`` a joint whose child carries only meshes is a candidate too, with
        ``shape="mesh"`` and radius 0 (:func:`mesh_shapes` reads it).
        """
        tol = _SIN_TOL if tol is None else tol
        poses = self.link_poses()
        fixed_children, moving_children = self._children
        found = []
        for j in self.joints:
            if j.type not in ("continuous", "revolute"):
                continue
            pose = poses[j.child]
            axis_root = pose[:3, :3] @ np.asarray(j.axis)
            if abs(axis_root[2]) >= tol:
                continue
            if not _wheel_or_rollers(j.child, moving_children):
                continue  # a limb: a joint with one or two moving joints below it
            ax = np.asarray(j.axis)
            rot = pose[:3, :3]
            shapes: list[ShapeRadius] = []
            has_mesh = False
            for link, rel in _rigid_links(j.child, fixed_children, self):
                for kind, r, shape_axis, centre, tag in link.round_shapes:
                    c = rel[:3, :3] @ np.asarray(centre) + rel[:3, 3]
                    off_axis = float(np.linalg.norm(c - (c @ ax) * ax))
                    a = rel[:3, :3] @ np.asarray(shape_axis)
                    coaxial = kind == "sphere" or abs(abs(float(a @ ax)) - 1.0) < tol
                    if coaxial and off_axis <= 0.25 * r:
                        depth = r - float((rot @ c)[2])  # its lowest point below the centre
                        shapes.append(ShapeRadius(f"{tag} {kind}", link.name, float(r), depth))
                has_mesh = has_mesh or bool(link.meshes)
            if not shapes and not (meshes and has_mesh):
                continue
            # the shape that reaches lowest is the one on the ground (a tyre over its hub);
            # collisions before visuals where two reach as low (within 0.5 %)
            best = _lowest(shapes)
            found.append(
                Wheel(
                    joint=j.name,
                    link=j.child,
                    radius=best.radius if best else 0.0,
                    position=tuple(float(x) for x in pose[:3, 3]),
                    axis=tuple(float(x) for x in axis_root),
                    effort=j.effort,
                    shape=best.source.split()[-1] if best else "mesh",
                    actuated=self.actuated(j.name),
                    shapes=tuple(shapes),
                    source=f"{best.source} of {best.link!r}" if best else "",
                )
            )
        return found


def search_dirs(package_dirs: Sequence[str | Path] | None = None) -> list[str]:
    """Package directories in search order: ``package_dirs``, ``ROS_PACKAGE_PATH``, then
    example-robot-data's share folder (:func:`nhmf.robots.package_dirs`)."""
    from .robots import package_dirs as default_dirs

    given = [str(d) for d in (package_dirs or [])]
    for d in given:
        if not Path(d).is_dir():
            raise PackageUriError(d, f"package directory {d!r} is not a folder")
    ros = [d for d in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if d]
    return default_dirs(given + [d for d in ros if Path(d).is_dir()])


def _wheel_or_rollers(link: str, moving_children: dict[str, list[UrdfJoint]]) -> bool:
    """A wheel has no moving joint below it, or (omni/mecanum) three or more rollers that
    have none below them; one or two moving joints below it make it a limb."""
    below = []
    stack = [link]
    while stack:
        for j in moving_children.get(stack.pop(), []):
            below.append(j)
            stack.append(j.child)
    if not below:
        return True
    direct = moving_children.get(link, [])
    return len(below) >= 3 and len(direct) == len(below)


def _rigid_links(
    link: str, fixed_children: dict[str, list[UrdfJoint]], desc: UrdfDescription
) -> list[tuple[UrdfLink, np.ndarray]]:
    """``link`` and the links fixed to it, with their 4×4 poses in ``link``'s frame."""
    out, stack = [], [(link, np.eye(4))]
    while stack:
        name, pose = stack.pop()
        out.append((desc.link(name), pose))
        for j in fixed_children.get(name, []):
            stack.append((j.child, pose @ _transform(j.xyz, j.rpy)))
    return out


def _lowest(shapes: Sequence[ShapeRadius]) -> ShapeRadius | None:
    """The shape reaching lowest below the wheel centre (collisions first within 0.5 %)."""
    if not shapes:
        return None
    deepest = max(s.depth for s in shapes)
    return next(s for s in shapes if s.depth >= deepest - 0.005 * abs(deepest))


@functools.lru_cache(maxsize=256)
def _mesh_vertices(path: str, uri: str, urdf: str) -> np.ndarray:
    """The vertices [mesh units] of a mesh file (trimesh, a dependency of nhmf)."""
    import trimesh

    try:
        loaded: Any = trimesh.load(path, force="mesh")
        return np.asarray(loaded.vertices, dtype=np.float64)
    except Exception as exc:  # trimesh raises many kinds on bad files
        raise PackageUriError(urdf, f"cannot read mesh {uri!r} for wheel radius: {exc}") from exc


def mesh_shapes(
    desc: UrdfDescription, wheel: Wheel, package_dirs: Sequence[str | Path] | None = None
) -> list[ShapeRadius]:
    """The :class:`ShapeRadius` of every mesh of a wheel's link and the links fixed to it.

    Reads the mesh files (scaled and placed).  Raises :class:`PackageUriError` when a
    mesh cannot be found or read.
    """
    axis = np.asarray(desc.joint(wheel.joint).axis)
    rot = desc.link_poses()[wheel.link][:3, :3]
    rigid = _rigid_links(wheel.link, desc._children[0], desc)
    files = desc.resolve_meshes(
        package_dirs, uris=[m.filename for lk, _ in rigid for m in lk.meshes]
    )
    out = []
    for link, pose in rigid:
        for m in link.meshes:
            verts = _mesh_vertices(str(files[m.filename]), m.filename, str(desc.origin))
            if verts.size == 0:
                continue
            pts = (pose @ _transform(m.xyz, m.rpy))[:3] @ np.vstack(
                [(verts * np.asarray(m.scale)).T, np.ones(len(verts))]
            )
            radial = pts.T - np.outer(pts.T @ axis, axis)
            up = rot.T @ np.array([0.0, 0.0, 1.0])  # the root's vertical in the wheel frame
            across = np.cross(axis, up)
            norm = float(np.linalg.norm(across))
            depth = -float(np.min(pts.T @ up))
            reach = depth
            if norm > 1e-9:
                ahead = pts.T @ (across / norm)
                reach = min(depth, float(np.max(ahead)), -float(np.min(ahead)))
            out.append(
                ShapeRadius(
                    f"{m.tag} mesh",
                    link.name,
                    float(np.max(np.linalg.norm(radial, axis=1))),
                    depth,
                    reach,
                )
            )
    return out


def _confine(path: Path, what: str, roots: list[Path], urdf: Path) -> None:
    real = Path(os.path.realpath(path))
    if not any(real == r or r in real.parents for r in roots):
        shown = ", ".join(str(r) for r in roots)
        raise ResourceOutsideError(
            str(urdf),
            f"{what} resolves to {real}, outside the robot's folders ({shown}): refused; "
            f"give the folder that holds it with {option('package_dirs')}",
        )


def _collada_textures(dae: Path, urdf: Path) -> list[Path]:
    """The texture images a Collada file names (``library_images``/``init_from``)."""
    try:
        data = dae.read_bytes()
        _refuse_doctype(data, str(dae))
        root = ET.fromstring(data)
    except ET.ParseError as exc:
        raise PackageUriError(str(urdf), f"mesh {dae} is not valid Collada XML: {exc}") from exc
    out = []
    for lib in root.iter():
        if not lib.tag.endswith("library_images"):
            continue
        for e in lib.iter():
            if e.tag.endswith("init_from") and e.text and e.text.strip():
                text = e.text.strip()
                if "://" in text:
                    text = text.split("://", 1)[1] if text.startswith("file://") else text
                out.append(Path(text))
    return out


def _resolve_uri(uri: str, dirs: list[Path], urdf: Path) -> Path:
    if uri.startswith("package://"):
        rest = uri[len("package://") :]
        pkg, _, tail = rest.partition("/")
        if not pkg:
            raise ResourceOutsideError(
                str(urdf), f"mesh {uri!r} names no package (package:///...): refused"
            )
        cands = [d / rest for d in dirs] + [d / tail for d in dirs if d.name == pkg]
        cands += [a / tail for a in urdf.parents if a.name == pkg]
        for c in cands:
            if c.is_file():
                return c.resolve()
        shown = ", ".join(str(d) for d in dirs) or "none"
        raise PackageUriError(
            str(urdf),
            f"cannot resolve {uri!r}: no {rest!r} under the package directories ({shown}); "
            f"give the folder that contains {pkg!r} with {option('package_dirs')} "
            "(or set ROS_PACKAGE_PATH)",
        )
    if "://" in uri and not uri.startswith("file://"):
        raise PackageUriError(str(urdf), f"mesh URI {uri!r}: only package:// and files are read")
    path = Path(uri[len("file://") :] if uri.startswith("file://") else uri)
    if path.is_absolute():
        tried = [path]
    else:  # the URDF's folder, then the package root of the ROS layout (pkg/urdf/x.urdf)
        tried = [urdf.parent / path]
        if urdf.parent.name.lower() in _DESCRIPTION_FOLDERS:
            tried.append(urdf.parent.parent / path)
    for cand in tried:
        if cand.is_file():
            return cand.resolve()
    shown = ", ".join(str(c) for c in tried)
    raise PackageUriError(str(urdf), f"mesh file {uri!r} not found (looked at {shown})")


_DOCTYPE = re.compile(rb"<!\s*(DOCTYPE|ENTITY)", re.IGNORECASE)
_SUBST = re.compile(r"\$[({]")


def _refuse_doctype(data: bytes, src: str) -> None:
    m = _DOCTYPE.search(data)
    if m:
        line = data.count(b"\n", 0, m.start()) + 1
        raise UrdfParseError(
            src,
            f"line {line}: a {m.group(1).decode().upper()} declaration; nhmf refuses DTDs and "
            "entities (Pinocchio's parser does not expand them, so the two would read different "
            "robots): expand them first, e.g. `xmllint --noent FILE`",
        )


def _has_xacro() -> bool:
    import importlib.util

    return importlib.util.find_spec("xacro") is not None


#: ``NAME:=VALUE`` arguments for the ``.xacro`` files read in this context (the command
#: line's ``--xacro-arg``; :func:`read_urdf`'s ``xacro_args`` takes precedence)
XACRO_ARGS: contextvars.ContextVar[dict[str, str] | None] = contextvars.ContextVar(
    "nhmf_xacro_args", default=None
)


def parse_xacro_args(items: Sequence[str]) -> dict[str, str]:
    """``NAME:=VALUE`` texts (``--xacro-arg``, repeatable) as a mapping; refuses a text
    without ``:=`` or a name given twice (:class:`~nhmf.errors.SettingError`, one line)."""
    from .errors import SettingError

    out: dict[str, str] = {}
    for item in items:
        name, sep, value = str(item).partition(":=")
        name = name.strip()
        if not sep or not name:
            raise SettingError(f"{option('xacro_arg')}: expected NAME:=VALUE, got {item!r}")
        if name in out:
            raise SettingError(f"{option('xacro_arg')}: {name!r} given twice")
        out[name] = value
    return out


class _Asked(dict[str, str]):
    """xacro's argument table that remembers which names the file declares (xacro asks
    ``name in table`` for every ``<xacro:arg>``)."""

    def __init__(self, given: dict[str, str]) -> None:
        super().__init__(given)
        self.asked: list[str] = []

    def __contains__(self, key: object) -> bool:
        if isinstance(key, str) and key not in self.asked:
            self.asked.append(key)
        return super().__contains__(key)


def _expand_xacro(p: Path, args: dict[str, str] | None = None) -> Path:
    """Expand a ``.xacro`` file with the ``xacro`` package into a private temporary URDF
    (relative mesh paths stay relative to the original: :attr:`UrdfDescription.origin`),
    with ``args`` (``NAME:=VALUE``) for its ``<xacro:arg>`` declarations; an argument the
    file does not declare is refused."""
    try:
        import xacro
    except ImportError as exc:
        raise XacroError(
            str(p),
            "a xacro file: install the xacro package (pip install 'nhmf[xacro]') or expand it "
            "first (`xacro FILE > robot.urdf`)",
        ) from exc
    table = _Asked(dict(args or {}))
    try:
        doc = xacro.process_file(str(p), mappings=table)
        text = doc.toprettyxml(indent="  ")
    except Exception as exc:  # xacro raises its own and any substitution's errors
        raise XacroError(str(p), f"xacro could not expand it: {exc}") from exc
    unknown = [a for a in table if a not in table.asked]
    if unknown:
        declared = ", ".join(table.asked) or "none"
        raise XacroError(
            str(p),
            f"{option('xacro_arg')} {unknown[0]}: the file declares no such argument "
            f"(<xacro:arg name=...>; declared: {declared})",
        )
    return _private_file(text, p.stem + ".urdf")


_PRIVATE: list[Path] = []


def _private_file(text: str, name: str) -> Path:
    """``text`` in a file of this process's own temporary folder (mode 0700, removed at
    exit; one file per content): what Pinocchio reads for an expanded or rewritten URDF.
    A private folder, so that no other user can plant the file it reads."""
    import atexit
    import hashlib
    import shutil
    import tempfile

    if not _PRIVATE:
        _PRIVATE.append(Path(tempfile.mkdtemp(prefix="nhmf-urdf-")))
        atexit.register(shutil.rmtree, _PRIVATE[0], ignore_errors=True)
    folder = _PRIVATE[0] / hashlib.sha256(text.encode()).hexdigest()[:16]
    out = folder / name
    if not out.is_file():
        from ._files import atomic_write

        folder.mkdir(exist_ok=True)
        atomic_write(out, text)
    return out


def read_urdf(path: str | Path, *, xacro_args: dict[str, str] | None = None) -> UrdfDescription:
    """Parse and check a URDF file (a ``.xacro`` is expanded first, with ``xacro_args``,
    else :data:`XACRO_ARGS`; module docstring).

    Raises
    ------
    RobotFileNotFoundError
        The file does not exist.
    UrdfParseError
        The XML is malformed (the message gives line and column), or declares a DOCTYPE
        or entities.
    XacroError
        A ``.xacro`` without the xacro package, or unexpanded ``$(...)``/``${...}``.
    UrdfStructureError
        No ``<robot>`` root, no links, joints naming missing links, a link with two
        parents, or more than one root link.
    NonPhysicalInertiaError
        Negative or non-finite mass; a rotational inertia that is not symmetric positive
        semi-definite, up to :data:`INERTIA_TOLERANCE` (a link with mass 0 and a zero
        inertia is a massless frame; mass 0 with a positive inertia, common in published
        files, is read as Pinocchio reads it, with a :class:`~nhmf.errors.UrdfWarning`).
    """
    p = Path(path)
    if not p.is_file():
        raise RobotFileNotFoundError(str(path))
    given = p
    args = XACRO_ARGS.get() if xacro_args is None else xacro_args
    if p.suffix.lower() == ".xacro":
        p = _expand_xacro(p, args)
    src = str(given)
    data = p.read_bytes()
    _refuse_doctype(data, src)
    if p == given and _SUBST.search(data.decode("utf-8", "replace")) and _has_xacro():
        p = _expand_xacro(p, args)  # a URDF with leftover substitutions: xacro resolves them
        data = p.read_bytes()
    elif p == given and xacro_args:
        raise XacroError(
            src, f"{option('xacro_arg')} applies to .xacro files; this is a plain URDF"
        )
    try:
        root = ET.fromstring(data)
    except ET.ParseError as exc:
        raise UrdfParseError(src, f"malformed XML: {exc}") from exc
    if root.tag != "robot":
        raise UrdfStructureError(src, f"root element is <{root.tag}>, expected <robot>")
    _refuse_substitutions(root, src)
    links = tuple(_read_link(src, el) for el in root.findall("link"))
    if not links:
        raise UrdfStructureError(src, "the robot has no <link>")
    names = [link.name for link in links]
    name_set = set(names)
    if len(name_set) != len(names):
        seen: set[str] = set()
        dup = {n for n in names if n in seen or seen.add(n)}  # type: ignore[func-returns-value]
        raise UrdfStructureError(src, f"duplicate link names: {sorted(dup)}")
    joints = tuple(_read_joint(src, el) for el in root.findall("joint"))
    joint_names = {j.name for j in joints}
    for j in joints:
        if j.mimic is not None and j.mimic[0] not in joint_names:
            raise UrdfStructureError(src, f"joint {j.name!r} mimics unknown joint {j.mimic[0]!r}")
    parents: dict[str, str] = {}
    for j in joints:
        for end in (j.parent, j.child):
            if end not in name_set:
                raise UrdfStructureError(src, f"joint {j.name!r} names unknown link {end!r}")
        if j.child in parents:
            raise UrdfStructureError(
                src, f"link {j.child!r} has two parent joints ({parents[j.child]!r}, {j.name!r})"
            )
        parents[j.child] = j.name
    roots = [n for n in names if n not in parents]
    if len(roots) != 1:
        raise UrdfStructureError(
            src,
            f"a URDF must have exactly one root link, found {len(roots)}: {roots}"
            + (" (a kinematic loop)" if not roots else ""),
        )
    children: dict[str, list[str]] = {}
    for j in joints:
        children.setdefault(j.parent, []).append(j.child)
    depth = {roots[0]: 0}
    stack = [roots[0]]
    while stack:
        parent = stack.pop()
        for c in children.get(parent, []):
            if c not in depth:
                depth[c] = depth[parent] + 1
                stack.append(c)
    reached = set(depth)
    deepest = max(depth.values())
    if deepest > MAX_DEPTH:
        raise UrdfStructureError(
            src,
            f"a kinematic chain {deepest} links deep (more than {MAX_DEPTH}): Pinocchio's URDF "
            "parser recurses once per link and crashes on chains of a few thousand; merge the "
            "fixed links",
        )
    stray = sorted(name_set - reached)
    if stray:
        raise UrdfStructureError(
            src, f"links not connected to the root {roots[0]!r} (a kinematic loop?): {stray}"
        )
    actuated = _actuated_joints(root) & joint_names
    for j in joints:  # a mimic follower is driven with its leader
        if j.mimic is not None and j.mimic[0] in actuated:
            actuated.add(j.name)
    return UrdfDescription(
        path=p.resolve(),
        name=root.get("name", given.stem),
        links=links,
        joints=joints,
        root=roots[0],
        transmissions=frozenset(actuated),
        coupled=_coupled_drives(root, joint_names),
        source=given.resolve() if given != p else None,
    )


#: Gazebo drive plugins' elements that name driven joints (ROS 1 and ROS 2 spellings)
_PLUGIN_JOINTS = (
    "left_joint", "right_joint", "leftJoint", "rightJoint", "leftFrontJoint",
    "rightFrontJoint", "leftRearJoint", "rightRearJoint", "left_front_joint",
    "right_front_joint", "left_rear_joint", "right_rear_joint",
)  # fmt: skip


def _actuated_joints(root: ET.Element) -> set[str]:
    """Joints the file says are driven: named by a ``<transmission>``, by a
    ``<ros2_control>`` joint with a ``<command_interface>``, or by a Gazebo drive plugin
    (``<left_joint>``, ``<leftFrontJoint>``, …)."""
    out = {j.get("name", "") for el in root.iter("transmission") for j in el.iter("joint")}
    for el in root.iter("ros2_control"):
        for j in el.iter("joint"):
            if j.find("command_interface") is not None:
                out.add(j.get("name", ""))
    for plugin in root.iter("plugin"):
        for tag in _PLUGIN_JOINTS:
            for e in plugin.iter(tag):
                if e.text and e.text.strip():
                    out.add(e.text.strip())
    return out - {""}


def _coupled_drives(
    root: ET.Element, joint_names: set[str]
) -> tuple[tuple[tuple[str, ...], tuple[str, ...]], ...]:
    """The groups of joints that ``<transmission>`` elements tie to fewer actuators than
    joints: the connected parts of the joint–actuator graph (a joint and each
    ``<actuator name>`` of its transmissions) with more joints than actuators, each as
    (joints, actuators) in file order.  A joint of such a group cannot be driven on its
    own (tiago's hand: one motor per finger drives its eight joints); a differential
    drive of two joints by two actuators (a wrist) can, and is not listed."""
    edges: dict[str, set[str]] = {}
    for el in root.iter("transmission"):
        motors = {a.get("name", "") for a in el.iter("actuator")} - {""}
        for j in el.iter("joint"):
            name = j.get("name", "")
            if name in joint_names and motors:
                edges.setdefault(name, set()).update(motors)
    owners: dict[str, list[str]] = {}
    for joint, drives in edges.items():
        for a in drives:
            owners.setdefault(a, []).append(joint)
    seen: set[str] = set()
    out = []
    for start in edges:
        if start in seen:
            continue
        joints: list[str] = []
        acts: set[str] = set()
        stack = [start]
        seen.add(start)
        while stack:
            jn = stack.pop()
            joints.append(jn)
            for a in edges[jn]:
                acts.add(a)
                for k in owners[a]:
                    if k not in seen:
                        seen.add(k)
                        stack.append(k)
        if len(joints) > len(acts):
            order = [n for n in edges if n in set(joints)]
            out.append((tuple(order), tuple(sorted(acts))))
    return tuple(out)


def _refuse_substitutions(root: ET.Element, src: str) -> None:
    """Name the first leftover xacro substitution (``$(...)``, ``${...}``)."""
    for el in root.iter():
        for key, value in el.attrib.items():
            if _SUBST.search(value):
                owner = el.get("name") or el.tag
                raise XacroError(
                    src,
                    f"unexpanded xacro substitution {value!r} in <{el.tag} {key}=...> "
                    f"({owner!r}): expand the file with xacro first (`xacro FILE > robot.urdf`, "
                    "or pip install 'nhmf[xacro]' and give the .xacro file)",
                )


def _num(text: str | None, where: str, src: str, *, finite: bool = True) -> float:
    """One number from an attribute, or a :class:`UrdfStructureError` naming it."""
    try:
        value = float(text)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        raise UrdfStructureError(src, f"{where}: expected a number, got {text!r}") from exc
    if finite and not math.isfinite(value):
        raise UrdfStructureError(src, f"{where}: expected a finite number, got {text!r}")
    return value


def _floats(text: str | None, n: int, default: float, where: str, src: str) -> tuple[float, ...]:
    if text is None:
        return (default,) * n
    try:
        vals = tuple(float(x) for x in text.split())
    except ValueError as exc:
        raise UrdfStructureError(src, f"{where}: expected {n} numbers, got {text!r}") from exc
    if len(vals) != n:
        raise UrdfStructureError(src, f"{where}: expected {n} numbers, got {text!r}")
    if not all(math.isfinite(v) for v in vals):
        raise UrdfStructureError(src, f"{where}: expected {n} finite numbers, got {text!r}")
    return vals


def _origin(el: ET.Element | None, where: str, src: str) -> tuple[tuple[float, ...], ...]:
    if el is None:
        return (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    return (
        _floats(el.get("xyz"), 3, 0.0, where + " origin xyz", src),
        _floats(el.get("rpy"), 3, 0.0, where + " origin rpy", src),
    )


def _read_link(src: str, el: ET.Element) -> UrdfLink:
    name = el.get("name")
    if not name:
        raise UrdfStructureError(src, "a <link> has no name")
    mass, inertia = 0.0, np.zeros((3, 3))
    com: tuple[float, ...] = (0.0, 0.0, 0.0)
    inertial = el.find("inertial")
    if inertial is not None:
        mass_el = inertial.find("mass")
        mass = _num(
            mass_el.get("value", "0") if mass_el is not None else "0",
            f"link {name!r} mass",
            src,
            finite=False,  # non-finite masses and inertias: NonPhysicalInertiaError below
        )
        xyz, rpy = _origin(inertial.find("origin"), f"link {name!r} inertial", src)
        com = xyz
        i_el = inertial.find("inertia")
        if i_el is not None:
            keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
            missing = [k for k in keys if i_el.get(k) is None]
            if missing:  # urdfdom (Pinocchio's parser) then drops the whole <inertial>
                raise UrdfStructureError(
                    src,
                    f"link {name!r} inertia: missing {', '.join(missing)} (the URDF format needs "
                    "all six of ixx, ixy, ixz, iyy, iyz, izz; Pinocchio's parser would drop "
                    "this link's mass)",
                )
            g = {
                k: _num(i_el.get(k), f"link {name!r} inertia {k}", src, finite=False) for k in keys
            }
            local = np.array(
                [
                    [g["ixx"], g["ixy"], g["ixz"]],
                    [g["ixy"], g["iyy"], g["iyz"]],
                    [g["ixz"], g["iyz"], g["izz"]],
                ]
            )
            rot = _rotation(rpy)
            inertia = rot @ local @ rot.T
        _check_inertia(src, name, mass, inertia)
    shapes = []
    meshes: list[UrdfMesh] = []
    for tag in ("collision", "visual"):
        for part in el.findall(tag):
            geom = part.find("geometry")
            if geom is None:
                continue
            xyz, rpy = _origin(part.find("origin"), f"link {name!r} {tag}", src)
            axis = tuple(_rotation(rpy)[:, 2])
            cyl, sph, mesh = geom.find("cylinder"), geom.find("sphere"), geom.find("mesh")
            if mesh is not None and mesh.get("filename"):
                meshes.append(
                    UrdfMesh(
                        filename=mesh.get("filename", ""),
                        scale=_floats(mesh.get("scale"), 3, 1.0, f"link {name!r} mesh scale", src),
                        xyz=xyz,
                        rpy=rpy,
                        tag=tag,
                    )
                )
            if cyl is not None and cyl.get("radius") is not None:
                shapes.append(
                    (
                        "cylinder",
                        _num(cyl.get("radius"), f"link {name!r} cylinder radius", src),
                        axis,
                        xyz,
                        tag,
                    )
                )
            elif sph is not None and sph.get("radius") is not None:
                shapes.append(
                    (
                        "sphere",
                        _num(sph.get("radius"), f"link {name!r} sphere radius", src),
                        axis,
                        xyz,
                        tag,
                    )
                )
    return UrdfLink(
        name=name,
        mass=mass,
        com=com,
        inertia=tuple(tuple(float(x) for x in row) for row in inertia),
        round_shapes=tuple(shapes),
        meshes=tuple(meshes),
    )


def _check_inertia(src: str, link: str, mass: float, inertia: np.ndarray) -> None:
    if not math.isfinite(mass) or not np.all(np.isfinite(inertia)):
        raise NonPhysicalInertiaError(src, link, "mass and inertia must be finite")
    if mass < 0:
        raise NonPhysicalInertiaError(src, link, f"mass must be positive, got {mass}")
    if mass == 0:
        if np.any(inertia != 0):
            import warnings

            from .errors import UrdfWarning

            eig = np.linalg.eigvalsh(inertia)
            if eig[0] < -INERTIA_TOLERANCE:
                raise NonPhysicalInertiaError(
                    src, link, f"mass 0 and an indefinite inertia (eigenvalues {eig.tolist()})"
                )
            warnings.warn(
                f"{src}: link {link!r} has mass 0 but a rotational inertia (eigenvalues "
                f"{np.round(eig, 6).tolist()} kg m²); read as Pinocchio reads it (a massless "
                "body that resists rotation)",
                UrdfWarning,
                stacklevel=4,
            )
        return
    eig = np.linalg.eigvalsh(inertia)
    if eig[0] < -INERTIA_TOLERANCE:
        raise NonPhysicalInertiaError(
            src,
            link,
            f"rotational inertia must be positive semi-definite; eigenvalues {eig.tolist()}",
        )


def _read_joint(src: str, el: ET.Element) -> UrdfJoint:
    name = el.get("name")
    if not name:
        raise UrdfStructureError(src, "a <joint> has no name")
    jtype = el.get("type", "")
    if jtype not in (*MOVING_TYPES, "fixed"):
        raise UrdfStructureError(src, f"joint {name!r} has unknown type {jtype!r}")
    parent, child = el.find("parent"), el.find("child")
    if parent is None or child is None or not parent.get("link") or not child.get("link"):
        raise UrdfStructureError(
            src, f"joint {name!r} needs <parent link=.../> and <child link=.../>"
        )
    xyz, rpy = _origin(el.find("origin"), f"joint {name!r}", src)
    axis_el = el.find("axis")
    axis = np.asarray(
        _floats(
            axis_el.get("xyz") if axis_el is not None else None, 3, 0.0, f"joint {name!r} axis", src
        )
    )
    if axis_el is None:
        axis = np.array([1.0, 0.0, 0.0])
    norm = float(np.linalg.norm(axis))
    if jtype in ("revolute", "continuous", "prismatic") and norm == 0:
        raise UrdfStructureError(src, f"joint {name!r} has a zero axis")
    limit = el.find("limit")
    bounds = {}
    for key in ("effort", "lower", "upper", "velocity"):
        text = limit.get(key) if limit is not None else None
        bounds[key] = _num(text, f"joint {name!r} limit {key}", src) if text else None
    mimic_el = el.find("mimic")
    mimic = None
    if mimic_el is not None:
        leader = mimic_el.get("joint")
        if not leader:
            raise UrdfStructureError(src, f"joint {name!r}: <mimic> needs joint=...")
        mimic = (
            leader,
            _num(mimic_el.get("multiplier", "1"), f"joint {name!r} mimic multiplier", src),
            _num(mimic_el.get("offset", "0"), f"joint {name!r} mimic offset", src),
        )
    dyn = el.find("dynamics")
    coeff = {}
    for key in ("damping", "friction"):
        text = dyn.get(key) if dyn is not None else None
        value = _num(text, f"joint {name!r} dynamics {key}", src) if text else 0.0
        if value < 0:
            raise UrdfStructureError(
                src, f"joint {name!r}: <dynamics {key}> must be >= 0, got {value:g}"
            )
        coeff[key] = value
    return UrdfJoint(
        name=name,
        type=jtype,
        parent=parent.get("link", ""),
        child=child.get("link", ""),
        xyz=xyz,
        rpy=rpy,
        axis=tuple(float(x) for x in (axis / norm if norm else axis)),
        effort=bounds["effort"],
        lower=bounds["lower"] if jtype in ("revolute", "prismatic") else None,
        upper=bounds["upper"] if jtype in ("revolute", "prismatic") else None,
        mimic=mimic,
        damping=coeff["damping"],
        friction=coeff["friction"],
    )


def _rotation(rpy: tuple[float, ...]) -> np.ndarray:
    if not any(rpy):
        return np.eye(3)
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = (
        math.cos(r),
        math.sin(r),
        math.cos(p),
        math.sin(p),
        math.cos(y),
        math.sin(y),
    )
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def _transform(xyz: tuple[float, ...], rpy: tuple[float, ...]) -> np.ndarray:
    t = np.eye(4)
    t[:3, :3] = _rotation(rpy)
    t[:3, 3] = xyz
    return t

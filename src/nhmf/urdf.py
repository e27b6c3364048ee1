"""Reading and checking URDF files before Pinocchio sees them.

Pinocchio's URDF parser accepts files that make no physical sense (negative masses,
indefinite inertias) and reports structural problems with terse C++ messages.  This
module parses the XML with the standard library (fast; no heavy imports), checks it and
returns a small description of the kinematic tree: links, joints, masses, the root and
candidate driven wheels.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import (
    NonPhysicalInertiaError,
    PackageUriError,
    RobotFileNotFoundError,
    UrdfParseError,
    UrdfStructureError,
)

#: Negative inertia eigenvalues down to this [kg m²] are read as round-off and accepted
#: (tiago's 1 mg antenna links have eigenvalues of −3.5e-8).
INERTIA_TOLERANCE = 1e-6

#: Joint types that move (URDF names).
MOVING_TYPES = ("revolute", "continuous", "prismatic", "floating", "planar")


@dataclass(frozen=True)
class UrdfLink:
    """A URDF ``<link>``: its mass [kg] and inertia about its COM [kg m²], in link frame."""

    name: str
    mass: float
    com: tuple[float, ...]
    inertia: tuple[tuple[float, ...], ...]
    round_shapes: tuple[tuple[str, float, tuple[float, ...]], ...]
    """(kind, radius [m], axis in link frame) of every cylinder/sphere collision or visual."""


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


@dataclass(frozen=True)
class Wheel:
    """A candidate driven wheel: a moving joint with a horizontal axis and a round shape."""

    joint: str
    link: str
    radius: float
    """Radius [m] of the round collision (preferred) or visual shape."""
    position: tuple[float, ...]
    """Wheel centre in the root-link frame at the zero configuration [m]."""
    axis: tuple[float, ...]
    """Unit spin axis in the root-link frame."""
    effort: float | None
    """``<limit effort>`` [N m], if given."""


@dataclass(frozen=True)
class UrdfDescription:
    """What :func:`read_urdf` found in a URDF file."""

    path: Path
    name: str
    links: tuple[UrdfLink, ...]
    joints: tuple[UrdfJoint, ...]
    root: str

    @property
    def total_mass(self) -> float:
        """Sum of the link masses [kg]."""
        return float(sum(link.mass for link in self.links))

    def link(self, name: str) -> UrdfLink:
        """The link called ``name``."""
        for link in self.links:
            if link.name == name:
                return link
        raise KeyError(name)

    def moving_joints(self) -> list[UrdfJoint]:
        """Joints that are not ``fixed`` (in file order)."""
        return [j for j in self.joints if j.type in MOVING_TYPES]

    def link_poses(self) -> dict[str, np.ndarray]:
        """4×4 pose of every link in the root frame at the zero configuration."""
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

    def mesh_uris(self) -> list[str]:
        """Every mesh ``filename`` of the file's visual and collision shapes."""
        root = ET.parse(self.path).getroot()
        return [m.get("filename", "") for m in root.iter("mesh") if m.get("filename")]

    def resolve_meshes(self, package_dirs: list[str] | None = None) -> dict[str, Path]:
        """Map every mesh URI to an existing file, or raise :class:`PackageUriError`.

        ``package://NAME/rest`` is looked up as ``<dir>/NAME/rest`` in each of
        ``package_dirs`` (default: :func:`nhmf.robots.package_dirs`, which includes
        example-robot-data's share folder); relative paths are taken from the URDF's folder.
        """
        from .robots import package_dirs as default_dirs

        dirs = [Path(d) for d in (package_dirs if package_dirs is not None else default_dirs())]
        out: dict[str, Path] = {}
        for uri in self.mesh_uris():
            out[uri] = _resolve_uri(uri, dirs, self.path)
        return out

    def wheels(self, *, tol: float = 1e-3) -> list[Wheel]:
        """Candidate driven wheels.

        A wheel is a ``continuous`` or ``revolute`` joint whose axis is horizontal in the
        root frame (|z| < ``tol``) and whose child link carries a cylinder coaxial with the
        joint axis, or a sphere.  Collision shapes are preferred over visual ones.
        """
        poses = self.link_poses()
        found = []
        for j in self.joints:
            if j.type not in ("continuous", "revolute"):
                continue
            pose = poses[j.child]
            axis_root = pose[:3, :3] @ np.asarray(j.axis)
            if abs(axis_root[2]) >= tol:
                continue
            link = self.link(j.child)
            radius = None
            for kind, r, shape_axis in link.round_shapes:
                if kind == "sphere" or abs(abs(float(np.dot(shape_axis, j.axis))) - 1.0) < tol:
                    radius = r
                    break
            if radius is None:
                continue
            found.append(
                Wheel(
                    joint=j.name,
                    link=j.child,
                    radius=float(radius),
                    position=tuple(float(x) for x in pose[:3, 3]),
                    axis=tuple(float(x) for x in axis_root),
                    effort=j.effort,
                )
            )
        return found


def _resolve_uri(uri: str, dirs: list[Path], urdf: Path) -> Path:
    if uri.startswith("package://"):
        rest = uri[len("package://") :]
        for d in dirs:
            if (d / rest).is_file():
                return d / rest
        shown = ", ".join(str(d) for d in dirs) or "none"
        raise PackageUriError(
            str(urdf),
            f"cannot resolve {uri!r}: no {rest!r} under the package directories ({shown}); pass "
            f"package_dirs=[...] (the folder that contains {rest.split('/')[0]!r})",
        )
    path = Path(uri[len("file://") :] if uri.startswith("file://") else uri)
    path = path if path.is_absolute() else urdf.parent / path
    if not path.is_file():
        raise PackageUriError(str(urdf), f"mesh file {uri!r} not found (looked at {path})")
    return path


def read_urdf(path: str | Path) -> UrdfDescription:
    """Parse and check a URDF file.

    Raises
    ------
    RobotFileNotFoundError
        The file does not exist.
    UrdfParseError
        The XML is malformed (the message gives line and column).
    UrdfStructureError
        No ``<robot>`` root, no links, joints naming missing links, a link with two
        parents, or more than one root link.
    NonPhysicalInertiaError
        Negative or non-finite mass; a rotational inertia that is not symmetric positive
        semi-definite, up to :data:`INERTIA_TOLERANCE` (a link with mass 0 and a zero inertia is a
        massless frame and is allowed).
    """
    p = Path(path)
    if not p.is_file():
        raise RobotFileNotFoundError(str(path))
    src = str(p)
    try:
        root = ET.parse(p).getroot()
    except ET.ParseError as exc:
        raise UrdfParseError(src, f"malformed XML: {exc}") from exc
    if root.tag != "robot":
        raise UrdfStructureError(src, f"root element is <{root.tag}>, expected <robot>")
    links = tuple(_read_link(src, el) for el in root.findall("link"))
    if not links:
        raise UrdfStructureError(src, "the robot has no <link>")
    names = [link.name for link in links]
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise UrdfStructureError(src, f"duplicate link names: {sorted(dup)}")
    joints = tuple(_read_joint(src, el) for el in root.findall("joint"))
    parents: dict[str, str] = {}
    for j in joints:
        for end in (j.parent, j.child):
            if end not in names:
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
    reached, stack = {roots[0]}, [roots[0]]
    while stack:
        for c in children.get(stack.pop(), []):
            if c not in reached:
                reached.add(c)
                stack.append(c)
    stray = sorted(set(names) - reached)
    if stray:
        raise UrdfStructureError(
            src, f"links not connected to the root {roots[0]!r} (a kinematic loop?): {stray}"
        )
    return UrdfDescription(
        path=p.resolve(), name=root.get("name", p.stem), links=links, joints=joints, root=roots[0]
    )


def _num(text: str | None, where: str, src: str) -> float:
    """One number from an attribute, or a :class:`UrdfStructureError` naming it."""
    try:
        return float(text)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        raise UrdfStructureError(src, f"{where}: expected a number, got {text!r}") from exc


def _floats(text: str | None, n: int, default: float, where: str, src: str) -> tuple[float, ...]:
    if text is None:
        return (default,) * n
    try:
        vals = tuple(float(x) for x in text.split())
    except ValueError as exc:
        raise UrdfStructureError(src, f"{where}: expected {n} numbers, got {text!r}") from exc
    if len(vals) != n:
        raise UrdfStructureError(src, f"{where}: expected {n} numbers, got {text!r}")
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
        mass = float(
            _floats(mass_el.get("value") if mass_el is not None else "0", 1, 0, name, src)[0]
        )
        xyz, rpy = _origin(inertial.find("origin"), f"link {name!r} inertial", src)
        com = xyz
        i_el = inertial.find("inertia")
        if i_el is not None:
            g = {
                k: _num(i_el.get(k, "0"), f"link {name!r} inertia {k}", src)
                for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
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
    for tag in ("collision", "visual"):
        for part in el.findall(tag):
            geom = part.find("geometry")
            if geom is None:
                continue
            _, rpy = _origin(part.find("origin"), f"link {name!r} {tag}", src)
            axis = tuple(_rotation(rpy)[:, 2])
            cyl, sph = geom.find("cylinder"), geom.find("sphere")
            if cyl is not None and cyl.get("radius") is not None:
                shapes.append(
                    (
                        "cylinder",
                        _num(cyl.get("radius"), f"link {name!r} cylinder radius", src),
                        axis,
                    )
                )
            elif sph is not None and sph.get("radius") is not None:
                shapes.append(
                    ("sphere", _num(sph.get("radius"), f"link {name!r} sphere radius", src), axis)
                )
    return UrdfLink(
        name=name,
        mass=mass,
        com=com,
        inertia=tuple(tuple(float(x) for x in row) for row in inertia),
        round_shapes=tuple(shapes),
    )


def _check_inertia(src: str, link: str, mass: float, inertia: np.ndarray) -> None:
    if not math.isfinite(mass) or not np.all(np.isfinite(inertia)):
        raise NonPhysicalInertiaError(src, link, "mass and inertia must be finite")
    if mass < 0:
        raise NonPhysicalInertiaError(src, link, f"mass must be positive, got {mass}")
    if mass == 0:
        if np.any(inertia != 0):
            raise NonPhysicalInertiaError(
                src, link, "mass is 0 but the inertia is not (a massless link needs zero inertia)"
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
    effort_text = limit.get("effort") if limit is not None else None
    effort = _num(effort_text, f"joint {name!r} limit effort", src) if effort_text else None
    return UrdfJoint(
        name=name,
        type=jtype,
        parent=parent.get("link", ""),
        child=child.get("link", ""),
        xyz=xyz,
        rpy=rpy,
        axis=tuple(float(x) for x in (axis / norm if norm else axis)),
        effort=effort,
    )


def _rotation(rpy: tuple[float, ...]) -> np.ndarray:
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

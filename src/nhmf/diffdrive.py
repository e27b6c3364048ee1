r"""Differential-drive bases from any URDF: wheels found, rolling constraints built.

:func:`detect` reads the URDF (:mod:`nhmf.urdf`) and finds the two driven wheels
(continuous/revolute joints with a horizontal axis and a round collision or visual shape,
not below a moving vertical-axis joint), the passive casters (links or joints named
``caster``: ignored for the constraints, kept for the inertia), the forward direction
(perpendicular to the common wheel axis, REP-103 +x where that is ambiguous only by sign),
the reference point Q (axle middle), the track, the radii and the ``<limit effort>``.

Two models of rolling without slipping, both with J R = 0:

- ``massless`` wheels: the wheel joints are locked (their mass folds into the base),
  q = [x, y, θ] of the root frame, one lateral no-slip row at Q,

  .. math::

      J = [l_x,\ l_y,\ l\cdot(\hat z\times \mathrm{R}(\theta) r_Q)],\qquad
      B = \Big[\tfrac{\sigma_i}{r_i}\,(f_x,\ f_y,\ (\mathrm{R}(\theta)c_i \times f)_z)\Big]_{i=L,R},

  with f, l the forward and left unit vectors in the world, c_i the wheel centres, r_i the
  radii, σ_i = ±1 the sense in which positive joint rotation drives forward; this is how
  eq. (33) arises.
- ``full``: the wheel angles are coordinates, q = [x, y, θ, φ_L, φ_R]; J has the lateral
  row and one rolling row per wheel, f·ṗ_{c_i} − σ_i r_i φ̇_i = 0, and B puts the wheel
  torques on the wheel joints.  For two coaxial wheels the difference of the rolling
  rows is integrable (σ_L r_L φ_L − σ_R r_R φ_R − track·θ is constant): the wheel angles
  are cyclic coordinates, kept outside the chained form, which uses the base only.

Chained form of the unicycle at Q with heading ψ = θ + ψ_b (ψ_b the angle of the forward
axis in the base frame), in two charts:

- ``heading`` (global; needs ψ̇_d ≠ 0): y = (ψ, x_Q sin ψ − y_Q cos ψ,
  x_Q cos ψ + y_Q sin ψ), u = (ψ̇, v − y₂ψ̇) — the paper's eq. (36) for forward = +y;
- ``forward`` (|ψ| < π/2): y = (x_Q, y_Q, tan ψ), u = (ẋ_Q, ψ̇ / cos²ψ).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .chained import ChainedForm
from .constraints import NonholonomicConstraints
from .errors import ChartError, JointError, TrajectoryError, UnsupportedJointError, UrdfError
from .urdf import UrdfDescription, Wheel

WHEEL_MODELS = ("massless", "full")
CHARTS = ("heading", "forward")


class NotDifferentialDriveError(UrdfError):
    """The URDF's wheels do not form a differential drive."""


@dataclass(frozen=True)
class DiffDriveGeometry:
    """What :func:`detect` found (lengths in m, in the root-link frame at q = 0)."""

    left: Wheel
    right: Wheel
    radius: tuple[float, float]
    """(r_L, r_R)."""
    sense: tuple[float, float]
    """σ_i = ±1: positive joint rotation drives forward (+1) or backward (−1)."""
    forward: tuple[float, float]
    """Unit forward axis f_b in the base plane."""
    reference: tuple[float, float]
    """Q, the axle middle, in the base plane."""
    track: float
    effort: tuple[float | None, float | None]
    casters: tuple[str, ...]

    @property
    def heading_offset(self) -> float:
        """ψ_b: the angle of the forward axis in the base frame [rad]."""
        return float(np.arctan2(self.forward[1], self.forward[0]))

    @property
    def wheel_joints(self) -> tuple[str, str]:
        return (self.left.joint, self.right.joint)


def detect(
    desc: UrdfDescription,
    *,
    wheels: tuple[str, str] | None = None,
    radius: float | dict[str, float] | None = None,
    tol: float = 1e-3,
) -> DiffDriveGeometry:
    """Find the differential drive in ``desc`` (see the module docstring).

    ``wheels`` names the two driven wheel joints explicitly; ``radius`` overrides the
    radius from the geometry (one value, or per joint).  Raises
    :class:`NotDifferentialDriveError` (no driven wheel, one wheel, more than two,
    wheels not coaxial), :class:`UnsupportedJointError` (a steerable wheel) or
    :class:`JointError` (zero or missing radius).
    """
    src = str(desc.path)
    joints = {j.name: j for j in desc.joints}
    parent_joint = {j.child: j for j in desc.joints}
    poses = desc.link_poses()
    candidates = _round_wheel_joints(desc, tol)
    casters = tuple(
        sorted(
            {j.name for j in desc.joints if "caster" in j.name.lower()}
            | {name for name, _ in candidates if "caster" in name.lower()}
        )
    )
    driven = []
    for name, wheel in candidates:
        if "caster" in name.lower() or (wheels is not None and name not in wheels):
            continue
        swivel = _moving_vertical_ancestor(joints[name].parent, parent_joint, poses, tol)
        if swivel is not None:
            raise UnsupportedJointError(
                f"{src}: wheel {name!r} is steerable (below the vertical-axis joint {swivel!r}); "
                "steerable wheels are not supported yet"
            )
        driven.append((name, wheel))
    if wheels is not None:
        found = {n for n, _ in candidates}
        for w in wheels:
            if w not in joints:
                raise JointError(f"{src}: no joint {w!r}")
        driven = [(n, w) for n, w in driven if n in wheels] + [
            (w, _bare_wheel(desc, joints[w], poses)) for w in wheels if w not in found
        ]
    if not driven:
        raise NotDifferentialDriveError(
            src,
            "no driven wheels: no continuous/revolute joint with a horizontal axis and a round "
            "(cylinder or sphere) shape; name them with wheels=(left, right)",
        )
    if len(driven) == 1:
        raise NotDifferentialDriveError(
            src, f"only one driven wheel ({driven[0][0]!r}); a differential drive needs two"
        )
    if len(driven) > 2:
        raise NotDifferentialDriveError(
            src,
            f"{len(driven)} driven wheels ({', '.join(n for n, _ in driven)}): a differential drive "
            "has two; name them with wheels=(left, right)",
        )
    (na, wa), (nb, wb) = driven
    a1, a2 = np.array(wa.axis), np.array(wb.axis)
    c1, c2 = np.array(wa.position), np.array(wb.position)
    d = (c1 - c2)[:2]
    axis = a1[:2] / np.linalg.norm(a1[:2])
    offset_across = float(np.linalg.norm(d - (d @ axis) * axis))
    if abs(abs(float(a1 @ a2)) - 1) > tol or offset_across > tol * max(
        1.0, float(np.linalg.norm(d))
    ):
        raise NotDifferentialDriveError(
            src,
            f"wheels {na!r} and {nb!r} are not coaxial (axes {a1.round(4).tolist()}, "
            f"{a2.round(4).tolist()}; centres {c1.round(4).tolist()}, {c2.round(4).tolist()}): "
            "not a differential drive",
        )
    fwd = np.array([axis[1], -axis[0]])  # axis × z in the plane
    if fwd[0] < -tol or (abs(fwd[0]) <= tol and fwd[1] < 0):
        fwd = -fwd
    left_dir = np.array([-fwd[1], fwd[0]])
    (nl, wl), (nr, wr) = (
        ((na, wa), (nb, wb)) if (c1 - c2)[:2] @ left_dir > 0 else ((nb, wb), (na, wa))
    )
    radii = []
    for name, wheel in ((nl, wl), (nr, wr)):
        r = radius.get(name) if isinstance(radius, dict) else radius
        r = wheel.radius if r is None else float(r)
        if not (r > 0 and np.isfinite(r)):
            raise JointError(
                f"{src}: wheel {name!r} has radius {r!r}; give a positive radius (radius=...)"
            )
        radii.append(r)
    senses = []
    for wheel in (wl, wr):
        drive = np.cross(np.array(wheel.axis), [0.0, 0.0, 1.0])[:2]
        senses.append(1.0 if drive @ fwd > 0 else -1.0)
    cl, cr = np.array(wl.position)[:2], np.array(wr.position)[:2]
    return DiffDriveGeometry(
        left=wl,
        right=wr,
        radius=(radii[0], radii[1]),
        sense=(senses[0], senses[1]),
        forward=(float(fwd[0]), float(fwd[1])),
        reference=tuple(float(x) for x in 0.5 * (cl + cr)),  # type: ignore[arg-type]
        track=float(np.linalg.norm(cl - cr)),
        effort=(wl.effort, wr.effort),
        casters=casters,
    )


def _round_wheel_joints(desc: UrdfDescription, tol: float) -> list[tuple[str, Wheel]]:
    return [(w.joint, w) for w in desc.wheels(tol=tol)]


def _bare_wheel(desc: UrdfDescription, joint: Any, poses: dict[str, np.ndarray]) -> Wheel:
    pose = poses[joint.child]
    return Wheel(
        joint=joint.name,
        link=joint.child,
        radius=0.0,
        position=tuple(float(x) for x in pose[:3, 3]),
        axis=tuple(float(x) for x in pose[:3, :3] @ np.asarray(joint.axis)),
        effort=joint.effort,
    )


def _moving_vertical_ancestor(
    link: str, parent_joint: dict[str, Any], poses: dict[str, np.ndarray], tol: float
) -> str | None:
    while link in parent_joint:
        j = parent_joint[link]
        if j.type in ("continuous", "revolute"):
            axis = poses[j.child][:3, :3] @ np.asarray(j.axis)
            if abs(axis[2]) > 1 - tol:
                return str(j.name)
        link = j.parent
    return None


def _rot(th: float) -> np.ndarray:
    c, s = np.cos(th), np.sin(th)
    return np.array([[c, -s], [s, c]])


def _zcross(v: np.ndarray) -> np.ndarray:
    return np.array([-v[1], v[0]])


class DiffDriveConstraints(NonholonomicConstraints):
    """J, R, Ṙ, B of a differential drive (``massless`` n = 3, or ``full`` n = 5).

    v = (forward speed of Q [m/s], yaw rate [rad/s]); τ = (τ_L, τ_R) [N m].
    ``wheel_index`` gives the positions of φ_L, φ_R in q for the full model.
    """

    def __init__(
        self,
        geom: DiffDriveGeometry,
        *,
        wheel_model: str = "massless",
        wheel_index: tuple[int, int] = (3, 4),
    ) -> None:
        if wheel_model not in WHEEL_MODELS:
            raise JointError(
                f"wheel_model must be one of {', '.join(WHEEL_MODELS)}; got {wheel_model!r}"
            )
        self.geom = geom
        self.wheel_model = wheel_model
        self.full = wheel_model == "full"
        self.n = 5 if self.full else 3
        self.m = 3 if self.full else 1
        self.r = 2
        if self.full and (
            len(set(wheel_index)) != 2 or min(wheel_index) < 3 or max(wheel_index) > 4
        ):
            raise JointError(
                f"wheel_index must be two distinct coordinates among 3, 4; got {wheel_index!r}"
            )
        self.wheel_index = wheel_index
        self._fb = np.array(geom.forward)
        self._lb = _zcross(self._fb)
        self._rq = np.array(geom.reference)
        self._c = [np.array(geom.left.position[:2]), np.array(geom.right.position[:2])]
        self._r = np.array(geom.radius)
        self._s = np.array(geom.sense)
        # φ̇_i = σ_i (v + ω f_b·(ẑ × (c_i − r_Q))) / r_i   (constant in θ)
        self._wheel_rows = np.array(
            [
                [
                    self._s[i] / self._r[i],
                    self._s[i] * float(self._fb @ _zcross(self._c[i] - self._rq)) / self._r[i],
                ]
                for i in range(2)
            ]
        )

    def _frames(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        Rt = _rot(q[2])
        return Rt @ self._fb, Rt @ self._lb, Rt

    def J(self, q: np.ndarray) -> np.ndarray:
        f, l, Rt = self._frames(q)
        J = np.zeros((self.m, self.n))
        J[0, :3] = [l[0], l[1], float(l @ _zcross(Rt @ self._rq))]
        if self.full:
            for k, (c, idx) in enumerate(zip(self._c, self.wheel_index, strict=True)):
                J[1 + k, :3] = [f[0], f[1], float(f @ _zcross(Rt @ c))]
                J[1 + k, idx] = -self._s[k] * self._r[k]
        return J

    def R(self, q: np.ndarray) -> np.ndarray:
        f, _, Rt = self._frames(q)
        w = -_zcross(Rt @ self._rq)
        R = np.zeros((self.n, 2))
        R[0] = [f[0], w[0]]
        R[1] = [f[1], w[1]]
        R[2] = [0.0, 1.0]
        if self.full:
            for k, idx in enumerate(self.wheel_index):
                R[idx] = self._wheel_rows[k]
        return R

    def symbolic(self, q: tuple[Any, ...]) -> dict[str, Any]:
        import sympy as sp

        c, s = sp.cos(q[2]), sp.sin(q[2])
        fb, rq = [float(x) for x in self._fb], [float(x) for x in self._rq]
        f = (c * fb[0] - s * fb[1], s * fb[0] + c * fb[1])
        v = (c * rq[0] - s * rq[1], s * rq[0] + c * rq[1])  # Rt @ r_Q; w = −ẑ × v
        R = sp.zeros(self.n, 2)
        R[0, 0], R[0, 1] = f[0], v[1]
        R[1, 0], R[1, 1] = f[1], -v[0]
        R[2, 1] = 1
        if self.full:
            for k, idx in enumerate(self.wheel_index):
                R[idx, 0], R[idx, 1] = (float(x) for x in self._wheel_rows[k])
        lb = [float(x) for x in self._lb]
        lw = (c * lb[0] - s * lb[1], s * lb[0] + c * lb[1])
        J = sp.zeros(self.m, self.n)
        J[0, 0], J[0, 1], J[0, 2] = lw[0], lw[1], lw[0] * (-v[1]) + lw[1] * v[0]
        if self.full:
            for k, idx in enumerate(self.wheel_index):
                cb = [float(x) for x in self._c[k]]
                rc = (c * cb[0] - s * cb[1], s * cb[0] + c * cb[1])
                J[1 + k, 0], J[1 + k, 1] = f[0], f[1]
                J[1 + k, 2] = f[0] * (-rc[1]) + f[1] * rc[0]
                J[1 + k, idx] = -float(self._s[k]) * float(self._r[k])
        return {"R": R, "J": J}

    def Rdot(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        f, _, Rt = self._frames(q)
        om = qdot[2]
        df = _zcross(f) * om
        dw = -_zcross(_zcross(Rt @ self._rq)) * om
        Rd = np.zeros((self.n, 2))
        Rd[0] = [df[0], dw[0]]
        Rd[1] = [df[1], dw[1]]
        return Rd

    def B(self, q: np.ndarray) -> np.ndarray:
        B = np.zeros((self.n, 2))
        if self.full:
            for k, idx in enumerate(self.wheel_index):
                B[idx, k] = 1.0
            return B
        f, _, Rt = self._frames(q)
        for k, c in enumerate(self._c):
            rc = Rt @ c
            B[:3, k] = self._s[k] / self._r[k] * np.array([f[0], f[1], rc[0] * f[1] - rc[1] * f[0]])
        return B


class UnicycleChainedForm(ChainedForm):
    """The unicycle at Q in the ``heading`` or ``forward`` chart (module docstring).

    Works on the base coordinates q[:3]; further coordinates (wheel angles) are cyclic.
    """

    n = 3

    def __init__(self, geom: DiffDriveGeometry, *, chart: str = "heading") -> None:
        if chart not in CHARTS:
            raise JointError(f"chart must be one of {', '.join(CHARTS)}; got {chart!r}")
        self.kind = chart
        self.chart = "all headings (needs psi_dot_d != 0)" if chart == "heading" else "|psi| < pi/2"
        self._psib = geom.heading_offset
        self._rq = np.array(geom.reference)

    def _q_point(self, q: np.ndarray) -> tuple[float, float, float]:
        p = np.asarray(q[:2]) + _rot(q[2]) @ self._rq
        return float(p[0]), float(p[1]), float(q[2] + self._psib)

    def psi(self, q: np.ndarray) -> np.ndarray:
        x, y, ps = self._q_point(q)
        if self.kind == "heading":
            s, c = np.sin(ps), np.cos(ps)
            return np.array([ps, x * s - y * c, x * c + y * s])
        return np.array([x, y, np.tan(ps)])

    def psi_inv(self, y: np.ndarray) -> np.ndarray:
        if self.kind == "heading":
            ps = y[0]
            s, c = np.sin(ps), np.cos(ps)
            x, yy = y[1] * s + y[2] * c, -y[1] * c + y[2] * s
        else:
            x, yy, ps = y[0], y[1], np.arctan(y[2])
        th = ps - self._psib
        p = np.array([x, yy]) - _rot(th) @ self._rq
        return np.array([p[0], p[1], th])

    def omega1(self, q: np.ndarray) -> np.ndarray:
        if self.kind == "heading":
            return np.array([[self.psi(q)[1], 1.0], [1.0, 0.0]])
        c = np.cos(q[2] + self._psib)
        return np.array([[1.0 / c, 0.0], [0.0, c**2]])

    def symbolic(self, q: tuple[Any, ...]) -> dict[str, Any]:
        import sympy as sp

        th = q[2]
        rq = [float(x) for x in self._rq]
        x = q[0] + sp.cos(th) * rq[0] - sp.sin(th) * rq[1]
        y = q[1] + sp.sin(th) * rq[0] + sp.cos(th) * rq[1]
        ps = th + float(self._psib)
        if self.kind == "heading":
            s, c = sp.sin(ps), sp.cos(ps)
            y2 = x * s - y * c
            return {"psi": [ps, y2, x * c + y * s], "Omega1": sp.Matrix([[y2, 1], [1, 0]])}
        c = sp.cos(ps)
        return {
            "psi": [x, y, sp.tan(ps)],
            "Omega1": sp.Matrix([[1 / c, 0], [0, c**2]]),
            "chart": [c],
        }

    def omega1_dot(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        om = qdot[2]
        if self.kind == "heading":  # d/dt y₂ exactly (also off the constraint, q̇ ≠ R v)
            th = q[2]
            ps = th + self._psib
            sth, cth = np.sin(th), np.cos(th)
            rq0, rq1 = self._rq
            xd = qdot[0] + (-sth * rq0 - cth * rq1) * om
            yd = qdot[1] + (cth * rq0 - sth * rq1) * om
            y2dot = xd * np.sin(ps) - yd * np.cos(ps) + self.psi(q)[2] * om
            return np.array([[y2dot, 0.0], [0.0, 0.0]])
        ps = q[2] + self._psib
        c, s = np.cos(ps), np.sin(ps)
        return np.array([[s * om / c**2, 0.0], [0.0, -2 * c * s * om]])

    def check_chart(self, q: np.ndarray, *, t: float | None = None) -> None:
        if self.kind == "forward" and not np.cos(q[2] + self._psib) > 0:
            when = f" at t = {t:.6g} s" if t is not None else ""
            raise ChartError(
                f"state q = {np.round(q, 6).tolist()}{when} leaves the chart |psi| < pi/2 of the 'forward' chained form"
            )

    def desired_from_jet(self, jet: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        raise TrajectoryError(
            "give differential-drive trajectories in flat outputs (nhmf.trajectory.FlatTrajectory)"
        )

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

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from .bases import PASSIVE_NAMES, Classification, NotDifferentialDriveError, _name_hint, classify
from .chained import ChainedForm
from .constraints import NonholonomicConstraints
from .errors import ChartError, JointError, SettingError, TrajectoryError, option, rounded
from .urdf import _SIN_TOL, UrdfDescription, Wheel

__all__ = ["NotDifferentialDriveError"]

WHEEL_MODELS = ("massless", "full")
CHARTS = ("heading", "forward")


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
    """The track the constraints use [m]: the geometric one × ``track_scale``."""
    effort: tuple[float | None, float | None]
    """Torque limit [N m] of each side: the wheel's ``<limit effort>`` (skid-steer: the sum
    over the side's wheels), None if not every wheel of the side has one."""
    casters: tuple[str, ...]
    """Wheel joints that are not driven (casters, passive wheels; ignored by the
    constraints, their inertia kept)."""
    kind: str = "differential"
    """``differential`` or ``skid-steer`` (:mod:`nhmf.bases`)."""
    sides: tuple[tuple[str, ...], tuple[str, ...]] = ((), ())
    """Wheel joints of the left and right side (differential: one each)."""
    track_scale: float = 1.0
    """Effective track / geometric track (ROS's ``wheel_separation_multiplier``)."""
    side_signs: tuple[tuple[float, ...], tuple[float, ...]] = ((), ())
    """+1 where a side's wheel spins with the side's (virtual) wheel, −1 where its axis is
    flipped."""

    @property
    def heading_offset(self) -> float:
        """ψ_b: the angle of the forward axis in the base frame [rad]."""
        return float(np.arctan2(self.forward[1], self.forward[0]))

    @property
    def wheel_joints(self) -> tuple[str, str]:
        """The two driven wheel joints of a differential drive (skid-steer: the first wheel
        of each side; all of them in ``sides``)."""
        return (self.left.joint, self.right.joint)

    @property
    def driven_joints(self) -> tuple[str, ...]:
        """Every driven wheel joint, left side first."""
        return self.sides[0] + self.sides[1] if self.sides[0] else self.wheel_joints

    def joint_torques(self, tau: np.ndarray) -> dict[str, float]:
        """Torque [N m] on each driven joint for side torques ``tau`` = (τ_L, τ_R)."""
        if not self.sides[0]:
            return {self.left.joint: float(tau[0]), self.right.joint: float(tau[1])}
        out = {}
        for side, signs, t in zip(self.sides, self.side_signs, tau, strict=True):
            for j, sgn in zip(side, signs, strict=True):
                out[j] = sgn * float(t) / len(side)
        return out


def detect(
    desc: UrdfDescription,
    *,
    wheels: tuple[str, str] | None = None,
    radius: float | dict[str, float] | None = None,
    track_scale: float = 1.0,
    package_dirs: Any = None,
) -> DiffDriveGeometry:
    """Find the differential drive or skid-steer base in ``desc`` (see :mod:`nhmf.bases`).

    Forward is perpendicular to the common wheel axis, REP-103's +x where only the sign is
    open, unless the joint names say the other way (the wheels named "left" would be on
    the right).

    ``wheels`` names the two driven wheel joints explicitly; ``radius`` overrides the
    radius from the geometry (one value, or per joint).  Raises
    :class:`NotDifferentialDriveError` (no driven wheel, one wheel, wheels not coaxial, a
    car-like base), :class:`~nhmf.errors.UnsupportedBaseError` (a kind the method does not
    apply to) or :class:`JointError` (zero or missing radius).
    """
    cls, _ = classify(desc, wheels=wheels, radius=radius, package_dirs=package_dirs)
    if cls.kind == "car-like":
        raise NotDifferentialDriveError(
            str(desc.origin),
            f"a car-like base (steered wheels {', '.join(cls.joints('steered'))}): build it "
            "with nhmf.carlike.detect (nhmf run does)",
        )
    return geometry(desc, cls, radius=radius, track_scale=track_scale)


def geometry(
    desc: UrdfDescription,
    cls: Classification,
    *,
    radius: float | dict[str, float] | None = None,
    track_scale: float = 1.0,
) -> DiffDriveGeometry:
    """The :class:`DiffDriveGeometry` of a ``differential`` or ``skid-steer`` base."""
    src = str(desc.origin)
    scale = float(track_scale)
    if not (math.isfinite(scale) and scale > 0):
        raise JointError(f"track scale must be a positive number, got {track_scale!r}")
    driven = [r.wheel for r in cls.of("driven")]
    driven = [_with_radius(src, w, radius) for w in driven]
    axis = _common_axis(src, driven)
    fwd = np.array([axis[1], -axis[0]])  # axis × z in the plane
    if fwd[0] < -_SIN_TOL or (abs(fwd[0]) <= _SIN_TOL and fwd[1] < 0):
        fwd = -fwd
    left_dir = np.array([-fwd[1], fwd[0]])
    lateral = np.array([np.asarray(w.position[:2]) @ left_dir for w in driven])
    mid = 0.5 * (lateral.max() + lateral.min())
    left = [w for w, y in zip(driven, lateral, strict=True) if y > mid]
    right = [w for w, y in zip(driven, lateral, strict=True) if y <= mid]
    if _named_other_way(left, right):  # the file's own words settle the sign of forward
        fwd, left_dir, lateral, mid = -fwd, -left_dir, -lateral, -mid
        left, right = right, left
    if cls.kind == "skid-steer" or len(driven) > 2:
        for side, name in ((left, "left"), (right, "right")):
            ys = [np.asarray(w.position[:2]) @ left_dir for w in side]
            if not 2 <= len(side) <= 3 or max(ys) - min(ys) > 1e-3 * max(1.0, abs(mid)) + 1e-3:
                raise NotDifferentialDriveError(
                    src,
                    f"the {name} side's wheels ({', '.join(w.joint for w in side)}) are not "
                    "2-3 wheels on one line: not a skid-steer base; name two wheels with "
                    f"{option('wheels')}",
                )
    elif len(left) != 1 or len(right) != 1:
        raise NotDifferentialDriveError(src, "the two driven wheels are not side by side")
    else:
        _check_coaxial(src, left[0], right[0], axis)
    cl = np.mean([w.position[:2] for w in left], axis=0)
    cr = np.mean([w.position[:2] for w in right], axis=0)
    centre = 0.5 * (cl + cr)
    half = 0.5 * scale * float((cl - cr) @ left_dir)
    wl = _side_wheel(left, centre + half * left_dir, fwd)
    wr = _side_wheel(right, centre - half * left_dir, fwd)
    senses = []
    for wheel in (wl, wr):
        drive = np.cross(np.array(wheel.axis), [0.0, 0.0, 1.0])[:2]
        senses.append(1.0 if drive @ fwd > 0 else -1.0)
    effort = tuple(
        float(sum(w.effort for w in side))  # type: ignore[misc]
        if all(w.effort is not None for w in side)
        else None
        for side in (left, right)
    )
    kind = "skid-steer" if len(driven) > 2 else "differential"
    if kind == "differential" and scale != 1.0:
        raise SettingError(
            f"{src}: {option('track_scale')} applies to skid-steer bases; this is a "
            "differential drive (its track is the wheels' distance)"
        )
    return DiffDriveGeometry(
        left=wl,
        right=wr,
        radius=(wl.radius, wr.radius),
        sense=(senses[0], senses[1]),
        forward=(float(fwd[0]), float(fwd[1])),
        reference=(float(centre[0]), float(centre[1])),
        track=2 * half,
        effort=(effort[0], effort[1]),
        casters=tuple(
            sorted(
                set(cls.joints("caster", "passive"))
                | {j.name for j in desc.joints if _name_hint(j.name, PASSIVE_NAMES)}
            )
        ),
        kind=kind,
        sides=(tuple(w.joint for w in left), tuple(w.joint for w in right)),
        track_scale=scale,
        side_signs=(
            tuple(_sign(w, left[0]) for w in left),
            tuple(_sign(w, right[0]) for w in right),
        ),
    )


def _named_other_way(left: list[Wheel], right: list[Wheel]) -> bool:
    """True when every left wheel is named "right" and every right one "left"."""

    def says(ws: list[Wheel], word: str) -> bool:
        return bool(ws) and all(word in w.joint.lower() for w in ws)

    return says(left, "right") and says(right, "left")


def _sign(w: Wheel, ref: Wheel) -> float:
    return 1.0 if float(np.dot(w.axis, ref.axis)) > 0 else -1.0


def _with_radius(src: str, w: Wheel, radius: float | dict[str, float] | None) -> Wheel:
    r = radius.get(w.joint) if isinstance(radius, dict) else radius
    r = w.radius if r is None else float(r)
    if not (r > 0 and math.isfinite(r)):
        raise JointError(
            f"{src}: wheel {w.joint!r} has radius {r!r}; give a positive radius with "
            f"{option('wheel_radius')}"
        )
    return replace(w, radius=r)


def _common_axis(src: str, driven: list[Wheel]) -> np.ndarray:
    a0 = np.asarray(driven[0].axis)[:2]
    a0 = a0 / np.linalg.norm(a0)
    for w in driven[1:]:
        a = np.asarray(w.axis)[:2] / np.linalg.norm(np.asarray(w.axis)[:2])
        if abs(float(a0[0] * a[1] - a0[1] * a[0])) >= _SIN_TOL:
            raise NotDifferentialDriveError(
                src,
                f"wheels {driven[0].joint!r} and {w.joint!r} are not coaxial (axes "
                f"{np.round(driven[0].axis, 4).tolist()}, {np.round(w.axis, 4).tolist()}): "
                "not a differential drive",
            )
    return a0


def _check_coaxial(src: str, wa: Wheel, wb: Wheel, axis: np.ndarray) -> None:
    c1, c2 = np.array(wa.position), np.array(wb.position)
    d = (c1 - c2)[:2]
    offset_across = float(np.linalg.norm(d - (d @ axis) * axis))
    if offset_across > 1e-3 * max(1.0, float(np.linalg.norm(d))):
        raise NotDifferentialDriveError(
            src,
            f"wheels {wa.joint!r} and {wb.joint!r} are not coaxial (axes "
            f"{np.round(wa.axis, 4).tolist()}, {np.round(wb.axis, 4).tolist()}; centres "
            f"{c1.round(4).tolist()}, {c2.round(4).tolist()}): not a differential drive",
        )


def _side_wheel(side: list[Wheel], centre: np.ndarray, fwd: np.ndarray) -> Wheel:
    """One wheel standing for a side: the wheel itself, or (skid-steer) a virtual wheel at
    the side's effective position with the side's mean radius."""
    w = side[0]
    if len(side) == 1 and np.allclose(w.position[:2], centre):
        return w
    axis = np.mean([np.asarray(s.axis) * _sign(s, w) for s in side], axis=0)
    return replace(
        w,
        radius=float(np.mean([s.radius for s in side])),
        position=(
            float(centre[0]),
            float(centre[1]),
            float(np.mean([s.position[2] for s in side])),
        ),
        axis=tuple(float(x) for x in axis / np.linalg.norm(axis)),
    )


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
        B = sp.zeros(self.n, 2)
        for k in range(2):
            if self.full:
                B[self.wheel_index[k], k] = 1
            else:
                cb = [float(x) for x in self._c[k]]
                rc = (c * cb[0] - s * cb[1], s * cb[0] + c * cb[1])
                g = float(self._s[k]) / float(self._r[k])
                B[0, k], B[1, k], B[2, k] = g * f[0], g * f[1], g * (rc[0] * f[1] - rc[1] * f[0])
        return {"R": R, "J": J, "B": B}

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
        self._rq_xy = (float(self._rq[0]), float(self._rq[1]))

    def _q_point(self, q: np.ndarray) -> tuple[float, float, float]:
        p = np.asarray(q[:2]) + _rot(q[2]) @ self._rq
        return float(p[0]), float(p[1]), float(q[2] + self._psib)

    def psi(self, q: np.ndarray) -> np.ndarray:
        x, y, ps = self._q_point(q)
        if self.kind == "heading":
            s, c = np.sin(ps), np.cos(ps)
            return np.array([ps, x * s - y * c, x * c + y * s])
        return np.array([x, y, np.tan(ps)])

    def _inverse(self, y0: Any, y1: Any, y2: Any, f: Any) -> list[Any]:
        """Ψ⁻¹'s closed form, written once: (x, y, θ) of the base from y = (y0, y1, y2),
        scalars with ``f`` = :mod:`math` (once per step) or arrays with ``f`` = NumPy
        (rows)."""
        if self.kind == "heading":
            ps = y0
            s, c = f.sin(ps), f.cos(ps)
            x, yy = y1 * s + y2 * c, -y1 * c + y2 * s
        else:
            x, yy, ps = y0, y1, f.atan(y2) if f is math else f.arctan(y2)
        th = ps - self._psib
        ct, st = f.cos(th), f.sin(th)
        r0, r1 = self._rq_xy
        return [x - (ct * r0 - st * r1), yy - (st * r0 + ct * r1), th]

    def psi_inv(self, y: np.ndarray) -> np.ndarray:
        y0, y1, y2 = np.asarray(y, dtype=float)[:3].tolist()  # scalars: once per step
        return np.array(self._inverse(y0, y1, y2, math))

    def psi_inv_rows(self, Y: np.ndarray, q_start: np.ndarray | None = None) -> np.ndarray:
        """:meth:`psi_inv`'s closed form over the rows (``q_start`` is not needed)."""
        y0, y1, y2 = self._check_rows(Y).T
        return np.ascontiguousarray(np.stack(self._inverse(y0, y1, y2, np), axis=1))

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
            when = f" at t = {t:.4g} s" if t is not None else ""
            raise ChartError(
                f"state q = {rounded(np.asarray(q).tolist())}{when} leaves the chart |psi| < pi/2 of the 'forward' chained form"
            )

    def desired_from_jet(self, jet: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        raise TrajectoryError(
            "give differential-drive trajectories in flat outputs (nhmf.trajectory.FlatTrajectory)"
        )

r"""Car-like bases from a URDF: steered front wheels, the car's chained form (n = 4).

:func:`detect` takes a ``car-like`` classification (:mod:`nhmf.bases`) — one or two
steered wheels (below vertical-axis steering joints) and two coaxial unsteered wheels —
and reads off the forward direction f_b (from the unsteered axle towards the steered
one), the rear-axle middle r_Q, the wheelbase ℓ, the steering joints, their limits and
the drive wheels.

The model is the bicycle model of the built-in ``car`` system (:mod:`nhmf.systems`) with
the URDF's geometry: q = (x, y, θ, s) with (x, y, θ) the root frame in the world and s
the angle [rad] of the first steering joint (the left one), which stands for the virtual
centre wheel's steering angle φ = σ_s s (σ_s = ±1 the sense of the joint's axis about
+z).  With P = (x, y) + R(θ) r_Q the rear-axle middle and ψ = θ + ψ_b the heading,

.. math::

    \dot P = v\, f(\psi), \qquad \dot\psi = \frac{v \tan\varphi}{\ell}, \qquad \dot s = \omega,

the two constraints (no lateral slip at P and at the front-axle middle) and the chained
form from the flat output P,
Ψ = (P_x, P_y, tan ψ, tan φ / (ℓ cos³ψ)) on the chart |ψ| < π/2, |φ| < π/2.  The other
steering joint is held at 0 in the dynamic model (a mimic follower of the first moves
with it only where it is locked, :func:`nhmf.model.load`): the bicycle model's
simplification; Ackermann's angles are what a real linkage adds on top.

Actuation: τ = (drive torque [N m], split equally over the drive wheels, steering torque
[N m] on the steering joint).  The drive wheels are the unsteered ones unless only the
steered ones are actuated (front-wheel drive); their force acts along each wheel's
rolling direction at its centre.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .bases import Classification, NotDifferentialDriveError, classify
from .errors import JointError, option
from .urdf import _SIN_TOL, UrdfDescription, Wheel


@dataclass(frozen=True)
class CarGeometry:
    """What :func:`detect` found (lengths in m, in the root-link frame at q = 0)."""

    steering: tuple[str, ...]
    """Steering joints, left first; ``steering[0]`` is the coordinate s."""
    steered: tuple[Wheel, ...]
    rear: tuple[Wheel, Wheel]
    """The unsteered wheels, left first."""
    drive: tuple[Wheel, ...]
    front_drive: bool
    forward: tuple[float, float]
    reference: tuple[float, float]
    """r_Q: the rear-axle middle."""
    wheelbase: float
    track: float
    """Rear track [m]."""
    steer_sign: float
    """σ_s: +1 when a positive steering-joint angle turns left."""
    steer_limits: tuple[float, float] | None
    """``<limit lower upper>`` [rad] of the steering joint (in φ), if revolute."""
    effort: tuple[float | None, float | None]
    """(total drive torque, steering torque) limits [N m] from ``<limit effort>``."""
    drive_sense: tuple[float, ...]
    """σ_i = ±1 per drive wheel: positive joint rotation drives forward (+1) or back."""
    casters: tuple[str, ...]
    kind: str = "car-like"

    @property
    def heading_offset(self) -> float:
        """ψ_b [rad]."""
        return float(np.arctan2(self.forward[1], self.forward[0]))

    @property
    def driven_joints(self) -> tuple[str, ...]:
        return (*tuple(w.joint for w in self.drive), self.steering[0])

    @property
    def radius(self) -> tuple[float, ...]:
        return tuple(w.radius for w in self.drive)

    def joint_torques(self, tau: np.ndarray) -> dict[str, float]:
        """Torque [N m] on each driven joint for τ = (drive, steering)."""
        out = {
            w.joint: float(tau[0]) * s / len(self.drive)
            for w, s in zip(self.drive, self.drive_sense, strict=True)
        }
        out[self.steering[0]] = float(tau[1])
        return out


def detect(
    desc: UrdfDescription,
    *,
    radius: float | dict[str, float] | None = None,
    package_dirs: Sequence[str | Path] | None = None,
    classification: Classification | None = None,
) -> CarGeometry:
    """The :class:`CarGeometry` of a car-like URDF base (module docstring)."""
    from .diffdrive import _with_radius

    src = str(desc.origin)
    cls = classification or classify(desc, radius=radius, package_dirs=package_dirs)[0]
    if cls.kind != "car-like":
        raise NotDifferentialDriveError(src, f"not a car-like base (a {cls.kind} base)")
    steered = [_with_radius(src, r.wheel, radius) for r in cls.of("steered")]
    unsteered = cls.of("driven")
    if len(unsteered) < 2:  # front-wheel drive: the rear wheels roll along, unactuated
        unsteered += [r for r in cls.of("passive") if r.swivel is None]
    rear = [_with_radius(src, r.wheel, radius) for r in unsteered]
    if len(rear) != 2 or len(steered) not in (1, 2):
        raise NotDifferentialDriveError(
            src,
            f"a car-like base needs two unsteered wheels on one axle and one or two steered "
            f"wheels; found unsteered {[w.joint for w in rear]}, steered "
            f"{[w.joint for w in steered]}; name two wheels with {option('wheels')} to drive "
            "it as a differential drive",
        )
    a = np.asarray(rear[0].axis)[:2]
    a = a / np.linalg.norm(a)
    b = np.asarray(rear[1].axis)[:2]
    if abs(float(a[0] * b[1] - a[1] * b[0])) / np.linalg.norm(b) >= _SIN_TOL:
        raise NotDifferentialDriveError(
            src, f"the unsteered wheels {rear[0].joint!r}, {rear[1].joint!r} are not coaxial"
        )
    c_rear = 0.5 * (np.asarray(rear[0].position[:2]) + np.asarray(rear[1].position[:2]))
    c_front = np.mean([w.position[:2] for w in steered], axis=0)
    fwd = np.array([a[1], -a[0]])
    if (c_front - c_rear) @ fwd < 0:
        fwd = -fwd
    ell = float((c_front - c_rear) @ fwd)
    across = float(np.linalg.norm((c_front - c_rear) - ell * fwd))
    if ell <= 0 or across > 1e-3 * max(1.0, ell):
        raise NotDifferentialDriveError(
            src,
            f"the steered wheels' middle {np.round(c_front, 4).tolist()} is not straight ahead "
            f"of the rear axle's middle {np.round(c_rear, 4).tolist()}",
        )
    left_dir = np.array([-fwd[1], fwd[0]])
    rear.sort(key=lambda w: -float(np.asarray(w.position[:2]) @ left_dir))
    steered.sort(key=lambda w: -float(np.asarray(w.position[:2]) @ left_dir))
    roles = {r.wheel.joint: r for r in cls.roles}
    steering = tuple(str(roles[w.joint].swivel) for w in steered)
    sj = desc.joint(steering[0])
    poses = desc.link_poses()
    axis_z = float((poses[sj.child][:3, :3] @ np.asarray(sj.axis))[2])
    sign = 1.0 if axis_z > 0 else -1.0
    limits = None
    if sj.type == "revolute" and sj.lower is not None and sj.upper is not None:
        lo, hi = sorted((sign * sj.lower, sign * sj.upper))
        limits = (lo, hi)
    rear_act = any(desc.actuated(w.joint) for w in rear)
    front_act = any(desc.actuated(w.joint) for w in steered)
    front_drive = front_act and not rear_act
    drive = tuple(steered if front_drive else rear)
    senses = []
    for w in drive:
        d = np.cross(np.asarray(w.axis), [0.0, 0.0, 1.0])[:2]
        senses.append(1.0 if d @ fwd > 0 else -1.0)
    efforts = [w.effort for w in drive]
    drive_limit = (
        float(sum(e for e in efforts if e is not None))
        if all(e is not None and e > 0 for e in efforts)
        else None
    )
    steer_limit = sj.effort if sj.effort is not None and sj.effort > 0 else None
    return CarGeometry(
        steering=steering,
        steered=tuple(steered),
        rear=(rear[0], rear[1]),
        drive=drive,
        front_drive=front_drive,
        forward=(float(fwd[0]), float(fwd[1])),
        reference=(float(c_rear[0]), float(c_rear[1])),
        wheelbase=ell,
        track=float(
            (np.asarray(rear[0].position[:2]) - np.asarray(rear[1].position[:2])) @ left_dir
        ),
        steer_sign=sign,
        steer_limits=limits,
        effort=(drive_limit, steer_limit),
        drive_sense=tuple(senses),
        casters=tuple(sorted(cls.joints("caster", "passive"))),
    )


def spec(geom: CarGeometry, name: str) -> Any:
    """The symbolic :class:`nhmf.systems.SystemSpec` of the car (module docstring)."""
    import sympy as sp

    from .systems import SystemSpec

    x, y, th, s = sp.symbols("x y theta s", real=True)
    y1, y2, y3, y4 = sp.symbols("y1:5")
    ell = sp.Float(geom.wheelbase)
    sig = sp.Integer(int(geom.steer_sign))
    psib = sp.Float(geom.heading_offset)
    rq = [sp.Float(v) for v in geom.reference]
    ps = th + psib
    phi = sig * s
    c, si = sp.cos(th), sp.sin(th)
    rot = sp.Matrix([[c, -si], [si, c]])
    Rr = rot * sp.Matrix(rq)
    zr = sp.Matrix([-Rr[1], Rr[0]])  # ẑ × R(θ) r_Q
    f = sp.Matrix([sp.cos(ps), sp.sin(ps)])
    lat = sp.Matrix([-sp.sin(ps), sp.cos(ps)])
    lat_f = sp.Matrix([-sp.sin(ps + phi), sp.cos(ps + phi)])
    k = sp.tan(phi) / ell
    R = sp.Matrix(
        [
            [f[0] - k * zr[0], 0],
            [f[1] - k * zr[1], 0],
            [k, 0],
            [0, 1],
        ]
    )
    J = sp.Matrix(
        [
            [lat[0], lat[1], (lat.T * zr)[0], 0],
            [lat_f[0], lat_f[1], (lat_f.T * zr)[0] + ell * sp.cos(phi), 0],
        ]
    )
    q = sp.Matrix([x, y, th, s])
    col = sp.zeros(4, 1)
    for w, sense in zip(geom.drive, geom.drive_sense, strict=True):
        cw = sp.Matrix([x, y]) + rot * sp.Matrix([sp.Float(v) for v in w.position[:2]])
        head = f if not geom.front_drive else sp.Matrix([sp.cos(ps + phi), sp.sin(ps + phi)])
        col += cw.jacobian(q).T * head * sp.Float(sense / (len(geom.drive) * w.radius))
    B = sp.Matrix.hstack(col, sp.Matrix([0, 0, 0, 1]))
    P = sp.Matrix([x, y]) + Rr
    psi = (P[0], P[1], sp.tan(ps), sp.tan(phi) / (ell * sp.cos(ps) ** 3))
    th_y = sp.atan(y3)
    theta_of_y = th_y - psib
    phi_y = sp.atan(y4 * ell * sp.cos(th_y) ** 3)
    rot_y = sp.Matrix(
        [[sp.cos(theta_of_y), -sp.sin(theta_of_y)], [sp.sin(theta_of_y), sp.cos(theta_of_y)]]
    )
    xy = sp.Matrix([y1, y2]) - rot_y * sp.Matrix(rq)
    return SystemSpec(
        name=name,
        robot=name,
        q=(x, y, th, s),
        J=J,
        R=R,
        B=B,
        psi=psi,
        psi_inv=(xy[0], xy[1], theta_of_y, phi_y / sig),
        chart=((sp.cos(ps), "|psi| < pi/2"), (sp.cos(phi), "|phi| < pi/2")),
        chart_text="|ψ| < π/2, |φ| < π/2",
        params={"wheelbase": geom.wheelbase},
        actuators=(
            f"drive torque over {', '.join(w.joint for w in geom.drive)} [N m]",
            f"{geom.steering[0]} torque [N m]",
        ),
        description=f"car-like base {name}: wheelbase {geom.wheelbase:.4g} m",
        constraint_names=("no side slip, rear axle", "no side slip, front wheels"),
    )


def steering_check(geom: CarGeometry, phi_max: float, *, where: str) -> None:
    """Refuse a trajectory whose steering angle leaves the joint's ``<limit>``."""
    if geom.steer_limits is None:
        return
    lo, hi = geom.steer_limits
    if not (lo < -phi_max and phi_max < hi) and math.isfinite(phi_max):
        raise JointError(
            f"{where} needs steering angles up to {phi_max:.4g} rad, beyond the limits "
            f"[{lo:.4g}, {hi:.4g}] rad of {geom.steering[0]!r}: use a larger "
            "--radius or a slower --speed"
        )

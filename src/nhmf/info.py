"""A readable summary of a loaded model (``nhmf info``)."""

from __future__ import annotations

import numpy as np

from .model import PlanarBaseModel


def describe(model: PlanarBaseModel) -> str:
    """Bodies, joints, masses, locked joints and detected wheels of ``model``, as text."""
    desc = model.description
    lines = [f"robot: {model.name}" + (f"  ({model.source})" if model.source else "")]
    if desc is not None:
        moving = desc.moving_joints()
        lines.append(
            f"URDF: {len(desc.links)} links, {len(desc.joints)} joints "
            f"({len(moving)} moving, {len(model.locked)} locked), root link {desc.root!r}, "
            f"total mass {desc.total_mass:.4g} kg"
        )
    lines.append(
        f"coordinates q (n = {model.n}): "
        + ", ".join(model.coordinate_names)
        + "   [planar base x, y (m), theta (rad), then free joints]"
    )
    lines.append(
        f"Pinocchio: nq = {model.nq}, nv = {model.model.nv}, {len(model.beta)} inertial parameters (beta)"
    )
    lines.append("bodies (after locking; locked links folded into their parent):")
    lines.append(f"  {'body':<28} {'mass [kg]':>10}  {'COM in joint frame [m]':>28}")
    for k, name in enumerate(model.body_names):
        inertia = model.model.inertias[3 + k]
        com = np.asarray(inertia.lever).ravel()
        lines.append(f"  {name:<28} {inertia.mass:>10.4f}  {_vec(com):>28}")
    lines.append(f"  {'total':<28} {float(model.beta[0::10].sum()):>10.4f}")
    if model.locked:
        lines.append(f"locked joints ({len(model.locked)}):")
        for name, value in model.locked.items():
            lines.append(f"  {name} = {value:g}")
    else:
        lines.append("locked joints: none")
    if desc is not None:
        wheels = desc.wheels()
        if wheels:
            lines.append(f"wheels detected ({len(wheels)}):")
            for w in wheels:
                effort = f"{w.effort:g} N m" if w.effort is not None else "none"
                lines.append(
                    f"  {w.joint:<22} link {w.link}, radius {w.radius:g} m, centre {_vec(np.array(w.position))},"
                    f" axis {_vec(np.array(w.axis))}, effort limit {effort}"
                )
        else:
            lines.append(
                "wheels detected: none (no moving joint with a horizontal axis and a round shape)"
            )
        lines.extend(_differential_drive(desc))
    return "\n".join(lines)


def _differential_drive(desc: object) -> list[str]:
    from .diffdrive import detect
    from .errors import NhmfError

    try:
        g = detect(desc)  # type: ignore[arg-type]
    except NhmfError as exc:
        return [f"differential drive: not detected ({exc})"]
    return [
        f"differential drive: left {g.left.joint!r} (r = {g.radius[0]:g} m), right {g.right.joint!r} "
        f"(r = {g.radius[1]:g} m), track {g.track:.4g} m, forward {_vec(np.array(g.forward))}, "
        f"reference point (axle middle) {_vec(np.array(g.reference))}",
        f"  torque limits {list(g.effort)} N m; casters (ignored for the constraints): "
        + (", ".join(g.casters) if g.casters else "none"),
        "  constraints: massless-wheel model 1 (lateral no-slip; q = x, y, theta); full model 3 "
        "(lateral + one rolling row per wheel; q = x, y, theta, phi_L, phi_R; one combination "
        "holonomic)",
    ]


def _vec(v: np.ndarray) -> str:
    return "(" + ", ".join(f"{x:+.4f}" for x in v) + ")"

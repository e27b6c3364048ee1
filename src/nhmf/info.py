"""A readable summary of a loaded model (``nhmf info``)."""

from __future__ import annotations

from typing import Any

import numpy as np

from .model import PlanarBaseModel


def describe(model: PlanarBaseModel, **base: Any) -> str:
    """Bodies, joints, masses, locked joints, the wheels' roles and the base's kind
    (:func:`report` without its exit status)."""
    return report(model, **base)[0]


def report(model: PlanarBaseModel, **base: Any) -> tuple[str, int]:
    """The text of ``nhmf info`` and its exit status: 0 when ``nhmf run`` would accept the
    base, 1 when it would refuse it (the text then names the option that would fix it).

    ``base``: the URDF-base options of :func:`nhmf.run.build_urdf_base` (``wheels``,
    ``roles``, ``wheel_radius``, ``track_scale``, ``package_dirs``)."""
    desc = model.description
    from .robots import spelled

    name = spelled(model.name)  # a built-in's model by the built-in's name (knife-edge)
    lines = [f"robot: {name}" + (f"  ({model.source})" if model.source else "")]
    if desc is not None:
        moving = desc.moving_joints()
        free = len(moving) - len(model.locked)
        lines.append(
            f"URDF: {len(desc.links)} links, {len(desc.joints)} joints ({len(moving)} moving: "
            f"{free} kept as coordinates, {len(model.locked)} locked), root link "
            f"{desc.root!r}, total mass {desc.total_mass:.4g} kg"
        )
    lines.append(
        f"coordinates q (n = {model.n} as loaded here; the n `nhmf run` uses is on the "
        "last line): "
        + ", ".join(model.coordinate_names)
        + "   [planar base x, y (m), theta (rad), then free joints]"
    )
    lines.append(
        f"Pinocchio: nq = {model.nq}, nv = {model.model.nv}, {len(model.beta)} inertial parameters (beta)"
    )
    lines.append("bodies (after locking; locked links folded into their parent):")
    lines.append(
        f"  {'body (link, its joint)':<44} {'mass [kg]':>10}  {'COM in joint frame [m]':>28}"
    )
    child = {j.name: j.child for j in desc.joints} if desc is not None else {}
    for k, name in enumerate(model.body_names):
        inertia = model.model.inertias[3 + k]
        com = np.asarray(inertia.lever).ravel()
        shown = f"{child[name]} ({name})" if name in child else name
        lines.append(f"  {shown:<44} {inertia.mass:>10.4f}  {_vec(com):>28}")
    lines.append(f"  {'total':<44} {float(model.beta[0::10].sum()):>10.4f}")
    if model.locked:
        lines.append(f"locked joints ({len(model.locked)}):")
        for name, value in model.locked.items():
            lines.append(f"  {name} = {value:g}")
    else:
        lines.append("locked joints: none")
    status = 0
    if desc is not None:
        from .friction import joint_dynamics_lines

        base_lines, status = _base(desc, **base)
        lines.extend(base_lines)
        lines.extend(joint_dynamics_lines(desc))
    return "\n".join(lines), status


def wheel_table(desc: Any, roles: Any, notes: dict[str, str] | None = None) -> list[str]:
    """Every candidate wheel as a table: joint, link, radius and where it came from,
    whether it touches the ground (its centre's height above the contact plane), the
    actuation evidence, the role given and why."""
    head = ("joint", "link", "r [m]", "radius from", "ground", "evidence", "role", "why")
    rows = [head]
    for r in roles:
        w = r.wheel
        if w.touches is None:
            ground = "?"
        else:
            ground = ("yes" if w.touches else "no") + (
                f" (h {w.height:.4g})" if w.height is not None else ""
            )
        rows.append(
            (
                w.joint,
                w.link,
                f"{w.radius:.4g}" if w.radius > 0 else "-",
                w.source or ("-" if w.radius <= 0 else w.shape),
                ground,
                evidence(desc, w.joint),
                r.role,
                r.reason,
            )
        )
    widths = [max(len(row[k]) for row in rows) for k in range(len(head) - 1)]
    return [
        "  "
        + "  ".join(c.ljust(wd) for c, wd in zip(row[:-1], widths, strict=True))
        + "  "
        + row[-1]
        for row in rows
    ]


def evidence(desc: Any, joint: str) -> str:
    """The actuation evidence the file gives for ``joint`` (:mod:`nhmf.bases`)."""
    j = desc.joint(joint)
    if j.mimic is not None:
        return f"mimics {j.mimic[0]!r}"
    if joint in desc.transmissions:
        return "transmission/ros2_control/plugin"
    if j.effort is not None and j.effort > 0:
        return f"effort limit {j.effort:g} N m"
    return "none"


def _base(desc: Any, **base: Any) -> tuple[list[str], int]:
    """The base's kind, every wheel's role and the geometry the constraints use; 1 when
    ``nhmf run`` would refuse the base."""
    from .bases import classify, fix_hint, survey
    from .errors import NhmfError

    try:
        cls, _ = classify(
            desc,
            wheels=base.get("wheels"),
            radius=base.get("wheel_radius"),
            package_dirs=base.get("package_dirs"),
            roles=base.get("roles"),
        )
    except NhmfError as exc:
        if base.get("wheels") or base.get("roles"):  # the user's own choice: an error
            raise
        lines = []
        try:
            found, notes = survey(
                desc, radius=base.get("wheel_radius"), package_dirs=base.get("package_dirs")
            )
        except NhmfError:
            found, notes = [], {}
        if found:
            from .bases import WheelRole

            rows = [WheelRole(w, "-", notes.get(w.joint, "touches the ground")) for w in found]
            lines += [f"wheel candidates ({len(found)}):", *wheel_table(desc, rows)]
        lines.append(f"base: not usable ({str(exc).removeprefix(str(desc.origin) + ': ')})")
        lines.append("  fix: " + fix_hint(desc, exc, found))
        return lines, 1
    lines = [f"wheels ({len(cls.roles)}):" if cls.roles else "wheels: none"]
    lines += wheel_table(desc, cls.roles) if cls.roles else []
    try:
        if cls.kind == "car-like":
            from .carlike import detect as car

            g: Any = car(desc, radius=base.get("wheel_radius"), classification=cls)
            lim = g.steer_limits
            lines += [
                f"base: car-like; rear axle middle {_vec(np.array(g.reference))}, forward "
                f"{_vec(np.array(g.forward))}, wheelbase {g.wheelbase:.4g} m, rear track "
                f"{g.track:.4g} m",
                f"  steering joint {g.steering[0]!r} (coordinate s, phi = {g.steer_sign:+g} s"
                + (f", limits [{lim[0]:.4g}, {lim[1]:.4g}] rad" if lim else "")
                + ")"
                + (f"; {g.steering[1]!r} held at 0 (bicycle model)" if len(g.steering) > 1 else ""),
                f"  drive wheels {', '.join(w.joint for w in g.drive)} "
                f"({'front' if g.front_drive else 'rear'} drive, torque split equally); torque "
                f"limits (drive, steering) {list(g.effort)} N m",
                "  constraints: 2 (no lateral slip at the rear and front axle middles); "
                "q = x, y, theta, s; chained form n = 4 (|psi| < pi/2, |phi| < pi/2)",
                f"nhmf run uses n = 4: q = x, y, theta, s ({g.steering[0]}); every other "
                f"moving joint locked (at 0, or --lock)",
            ]
            return lines, 0
        from .diffdrive import geometry

        d = geometry(
            desc, cls, radius=base.get("wheel_radius"), track_scale=base.get("track_scale", 1.0)
        )
    except NhmfError as exc:
        return [*lines, f"base: not usable ({exc})", "  fix: " + fix_hint(desc, exc, [])], 1
    lines.append(
        f"base: {d.kind}; left {', '.join(d.sides[0])} (r = {d.radius[0]:g} m), right "
        f"{', '.join(d.sides[1])} (r = {d.radius[1]:g} m), track {d.track:.4g} m"
        + (f" (geometric x {d.track_scale:g})" if d.track_scale != 1.0 else "")
        + f", forward {_vec(np.array(d.forward))}, reference point {_vec(np.array(d.reference))}"
    )
    lines.append(
        f"  torque limits {list(d.effort)} N m; passive wheels (ignored for the constraints): "
        + (", ".join(d.casters) if d.casters else "none")
    )
    lines += arm_lines(desc, cls)
    if d.kind == "skid-steer":
        lines.append(
            "  skid-steer approximation: the unicycle at the wheel group's centre with the "
            "effective track; each side's torque split equally over its wheels; the lateral "
            "skid forces that let the base turn are neglected (one lateral no-slip row)"
        )
        lines.append("  constraints: 1 (lateral no-slip at the centre); q = x, y, theta")
        lines.append(
            "nhmf run uses n = 3: q = x, y, theta (massless wheels); every other moving joint "
            "locked (at 0, or --lock)"
        )
    else:
        lines.append(
            "  constraints: massless-wheel model 1 (lateral no-slip; q = x, y, theta); full "
            "model 3 (lateral + one rolling row per wheel; q = x, y, theta, phi_L, phi_R; one "
            "combination holonomic)"
        )
        lines.append(
            "nhmf run uses n = 3: q = x, y, theta (massless wheels; with --wheel-model full "
            f"n = 5: x, y, theta, {', '.join(d.wheel_joints)}); every other moving joint "
            "locked (at 0, or --lock)"
        )
    return lines, 0


def arm_lines(desc: Any, classification: Any) -> list[str]:
    """What ``--arm all`` frees (:func:`nhmf.arm.arm_candidates`) and what it leaves out,
    grouped by why."""
    from .arm import arm_candidates

    cands = arm_candidates(desc, classification)
    if not cands:
        return []
    free = [n for n, why in cands if why is None]
    lines = [f"  arm (--arm all): {len(free)} joint(s)" + (": " + ", ".join(free) if free else "")]
    out: dict[str, list[str]] = {}
    for name, why in cands:
        if why is not None:
            out.setdefault(why, []).append(name)
    for why, names in out.items():
        lines.append(f"    left out: {', '.join(names)} ({why})")
    return lines


def _vec(v: np.ndarray) -> str:
    return "(" + ", ".join(f"{x:+.4f}" for x in v) + ")"

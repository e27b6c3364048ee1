"""Named scenarios: any built-in system or URDF mobile base on a trajectory (``nhmf run``).

``simulate(system, trajectory, ...)`` builds a built-in system (:mod:`nhmf.systems`), its
model through the model layer (the URDF in ``robots/``), the controller of eqs.
(15)–(19) for its n, the trajectory (:mod:`nhmf.scenario`), an offset initial state, and
runs the closed loop.  ``simulate_urdf_base(robot, ...)`` does the same on a URDF mobile
base read once into a :class:`nhmf.robot.Robot`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from . import _checks, report, systems
from .baselines import (
    PAPER_PD_GAINS,
    controller_kind_of,
    controller_label,
    make_controller,
    pd_gains,
)
from .conditions import Conditions
from .controller import Gains, resolve_gains
from .errors import SettingError
from .model import load
from .results import coordinate_units
from .robot import Robot, RobotOptions, Setup, read_robot
from .scenario import (
    SCENARIOS,
    SOFT_GAINS,
    TRAJECTORIES,
    URDF_CAR_SCENARIO,
    URDF_EPS,
    URDF_SCENARIO,
    URDF_TRAJECTORIES,
    Scenario,
    check_start,
    horizon,
    make_trajectory,
    moving_start,
    scenario,
    trajectory_label,
    urdf_gains,
)
from .simulate import Actuation, Results, SimOptions, choice
from .simulate import simulate as run_loop
from .switching import SwitchedTrajectory
from .trajectory import PathSamples

__all__ = [
    "SCENARIOS",
    "SOFT_GAINS",
    "TRAJECTORIES",
    "URDF_CAR_SCENARIO",
    "URDF_EPS",
    "URDF_SCENARIO",
    "URDF_TRAJECTORIES",
    "Robot",
    "RobotOptions",
    "Scenario",
    "Setup",
    "build",
    "build_urdf_base",
    "check_start",
    "format_summary",
    "make_trajectory",
    "read_robot",
    "scenario",
    "simulate",
    "simulate_urdf_base",
    "trajectory_label",
    "urdf_gains",
]


def build_urdf_base(
    robot: str | Robot,
    trajectory: str | PathSamples = "circle",
    *,
    wheel_model: str = "massless",
    radius: float | None = None,
    speed: float | None = None,
    t_end: float | None = None,
    wheel_radius: float | Mapping[str, float] | None = None,
    lock: Mapping[str, float] | None = None,
    gains: Gains | Mapping[str, Any] | None = None,
    wheels: tuple[str, str] | None = None,
    track_scale: float = 1.0,
    package_dirs: Sequence[str] | None = None,
    roles: Mapping[str, str] | None = None,
    xacro_args: Mapping[str, str] | None = None,
    joint_friction: str = "model",
    controller: str = "robust",
    arm: Sequence[str] | str = (),
    arm_trajectory: Any = "hold",
) -> Setup:
    """A URDF mobile base on a trajectory: :func:`nhmf.robot.read_robot` (the base's kind,
    geometry, model and constraints; ``wheel_model``, ``wheel_radius``, ``lock``,
    ``wheels``, ``track_scale``, ``package_dirs``, ``roles`` (any joint's role,
    :func:`nhmf.bases.classify`), ``xacro_args``, ``joint_friction``: the driven wheels'
    URDF ``<dynamics>`` in the plant and the controller's model, the plant only, or
    neither, :data:`nhmf.friction.MODES`; ``arm``: free arm joints, :mod:`nhmf.arm`) then
    :meth:`Robot.setup` (chained form, trajectory, controller; ``radius``, ``speed``,
    ``t_end`` (None: a sampled path's last sample, else 40 s), ``gains`` (a mapping
    changes only the gains it names), ``controller``, ``arm_trajectory``)."""
    base = _robot(
        robot,
        wheel_model=wheel_model,
        wheel_radius=wheel_radius,
        lock=lock,
        wheels=wheels,
        track_scale=track_scale,
        package_dirs=package_dirs,
        roles=roles,
        xacro_args=xacro_args,
        joint_friction=joint_friction,
        arm=arm,
    )
    return base.setup(
        trajectory, radius=radius, speed=speed, t_end=t_end, gains=gains, controller=controller,
        arm_trajectory=arm_trajectory,
    )  # fmt: skip


def _robot(robot: str | Robot, **options: Any) -> Robot:
    """``robot`` read with ``options``; a :class:`Robot` already read takes none (its own)."""
    if isinstance(robot, Robot):
        defaults = RobotOptions()
        mine = robot.options
        given = [
            k
            for k, v in options.items()
            if v not in (None, (), [])
            and getattr(RobotOptions(**{k: v}), k) not in (getattr(defaults, k), getattr(mine, k))
        ]
        if given:
            raise SettingError(
                f"the robot {robot.name!r} was read with its own options; drop "
                f"{', '.join(given)} (or read it again with them)"
            )
        return robot
    return read_robot(robot, **options)


def simulate_urdf_base(
    robot: str | Robot,
    trajectory: str | PathSamples = "circle",
    *,
    wheel_model: str = "massless",
    radius: float | None = None,
    speed: float | None = None,
    t_end: float | None = None,
    dt: float = 1e-3,
    integrator: str = "semi-implicit",
    actuation: str = "wheels",
    force_feedback: str = "exact",
    sensor_bandwidth: float = 100.0,
    lambda_d: float | None = None,
    offset: Any = None,
    saturate: bool = True,
    wheel_radius: float | Mapping[str, float] | None = None,
    lock: Mapping[str, float] | None = None,
    gains: Gains | Mapping[str, Any] | None = None,
    plant_beta: Any = None,
    progress: Callable[[float], None] | None = None,
    wheels: tuple[str, str] | None = None,
    track_scale: float = 1.0,
    package_dirs: Sequence[str] | None = None,
    roles: Mapping[str, str] | None = None,
    xacro_args: Mapping[str, str] | None = None,
    joint_friction: str = "model",
    controller: str = "robust",
    on_failure: str = "raise",
    conditions: Conditions | None = None,
    arm: Sequence[str] | str = (),
    arm_trajectory: Any = "hold",
) -> Results:
    """Close the loop on a URDF mobile base (wheel torques by default).

    ``robot``: a name or path, read with the options of :func:`nhmf.robot.read_robot`
    (``wheel_model``, ``wheel_radius``, ``lock``, ``wheels``, ``track_scale``,
    ``package_dirs``, ``roles``, ``xacro_args``), or a :class:`~nhmf.robot.Robot` already read (then those options
    are its own).  The robot starts at q_d(0) + ``offset`` (x, y, θ; car-like: and the
    steering angle), moving with the desired chained velocity.  ``saturate`` clips the
    actuator torques at the URDF's ``<limit effort>`` (when every actuator has one); the
    fraction of saturated samples is reported in ``meta["saturated_fraction"]``.
    ``arm`` leaves those joints free and moves them along ``arm_trajectory`` under the same
    law (:mod:`nhmf.arm`; their torques are τ's last entries, their limits too).

    The defaults are the command line's (``nhmf run ROBOT``): ``t_end`` None is a sampled
    path's last sample, else 40 s; ``gains`` None are :func:`nhmf.scenario.urdf_gains`
    (K_e = 5·D(0), ρ = 0.2‖β‖, ε = max(20, ρ)), and a mapping (``{"k0": 2}``) changes
    only the gains it names; ``controller``: robust, adaptive, computed-torque or pd
    (:func:`nhmf.baselines.make_controller`); ``on_failure``: ``"raise"`` or ``"keep"``
    (:class:`nhmf.simulate.SimOptions`: the results up to a failure, marked failed).
    """
    setup = build_urdf_base(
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
        track_scale=track_scale,
        package_dirs=package_dirs,
        roles=roles,
        xacro_args=xacro_args,
        joint_friction=joint_friction,
        controller=controller,
        arm=arm,
        arm_trajectory=arm_trajectory,
    )
    model = setup.model
    q0, qdot0 = setup.start(offset)
    act = choice(Actuation, actuation, "actuation")
    limits = setup.robot.torque_limits() if saturate and act is Actuation.WHEELS else None
    opts = SimOptions(
        t_end=setup.t_end,
        dt=dt,
        integrator=integrator,
        actuation=act,
        force_feedback=force_feedback,
        sensor_bandwidth=sensor_bandwidth,
        torque_limits=limits,
        on_failure=on_failure,
        conditions=conditions,
    )
    plant = model if plant_beta is None else model.with_parameters(plant_beta)
    return run_loop(
        plant,
        setup.controller,
        setup.trajectory,
        q0=q0,
        qdot0=qdot0,
        lambda_d=0.0 if lambda_d is None else lambda_d,
        options=opts,
        progress=progress,
        meta=setup.meta(),
    )


def build(
    system: str,
    trajectory: str | PathSamples = "circle",
    *,
    radius: float | None = None,
    speed: float | None = None,
    t_end: float | None = None,
    gains: Gains | Mapping[str, Any] | None = None,
    controller: str = "robust",
) -> dict[str, Any]:
    """System, model, controller and trajectory of one scenario (and its horizon
    ``t_end``: None a sampled path's last sample, else the scenario's 30 s); ``gains``
    None: the scenario's (ρ = 0.2‖β₀‖ with a nominal model), a mapping changes only the
    gains it names (:func:`nhmf.controller.resolve_gains`)."""
    sysm = systems.get(system)
    sc = scenario(sysm.name, sysm.constraints.n)
    t_end = horizon(trajectory, t_end, sc)
    model = load(sysm.spec.robot)
    if model.n != sysm.constraints.n:
        raise SettingError(
            f"{sysm.spec.robot} has n = {model.n}, the {system} kinematics n = {sysm.constraints.n}"
        )
    default = sc.gains
    beta0 = model.beta if sc.nominal else None
    if sc.nominal:
        default = replace(default, rho=sc.rho_fraction * float(np.linalg.norm(model.beta)))
    g = resolve_gains(default, gains)
    pd = pd_gains(model) if sc.nominal else PAPER_PD_GAINS
    traj = make_trajectory(
        sysm,
        trajectory,
        radius=sc.radius if radius is None else radius,
        speed=sc.speed if speed is None else speed,
        t_end=t_end,
    )
    # the system's chart, or the one a switched trajectory re-anchors (the trolley's
    # figure-eight: its forward chart, nhmf.switching)
    chained = traj.chained if isinstance(traj, SwitchedTrajectory) else sysm.chained
    ctrl = make_controller(controller, model, sysm.constraints, chained, g, beta0=beta0, pd=pd)
    return {
        "system": sysm,
        "scenario": sc,
        "model": model,
        "controller": ctrl,
        "trajectory": traj,
        "t_end": t_end,
    }


def simulate(
    system: str,
    trajectory: str | PathSamples = "circle",
    *,
    radius: float | None = None,
    speed: float | None = None,
    t_end: float | None = None,
    dt: float = 1e-3,
    integrator: str = "semi-implicit",
    actuation: str = "generalized",
    force_feedback: str = "exact",
    sensor_bandwidth: float = 100.0,
    lambda_d: float | None = None,
    offset: Any = None,
    gains: Gains | Mapping[str, Any] | None = None,
    plant_beta: Any = None,
    progress: Callable[[float], None] | None = None,
    start_moving: bool | None = None,
    controller: str = "robust",
    on_failure: str = "raise",
    conditions: Conditions | None = None,
) -> Results:
    """Run ``system`` on ``trajectory`` from q_d(0) + ``offset``; see the module docstring.

    Except for the trolley (the paper starts at rest), the robot starts moving with the
    desired chained velocity, q̇₀ = R₂(q₀) u_d(0) (``start_moving``: None the scenario's
    choice, True/False to override it); the controller uses the model's β as the nominal
    β₀ with ρ = 0.2‖β₀‖ (see :class:`Scenario`).  ``trajectory``: a name or a sampled path
    (:class:`~nhmf.trajectory.PathSamples`).

    ``plant_beta`` gives the plant other inertial parameters than the controller's model.
    The defaults are the command line's (``nhmf run SYSTEM``): ``t_end`` None is a
    sampled path's last sample, else 30 s; ``gains`` a mapping changes only the gains it
    names; ``controller``: robust, adaptive, computed-torque or pd; ``on_failure``:
    ``"raise"`` or ``"keep"`` (:class:`nhmf.simulate.SimOptions`).
    """
    parts = build(
        system,
        trajectory,
        radius=radius,
        speed=speed,
        t_end=t_end,
        gains=gains,
        controller=controller,
    )
    t_end = parts["t_end"]
    sysm, sc, model, ctrl, traj = (
        parts[k] for k in ("system", "scenario", "model", "controller", "trajectory")
    )
    n = sysm.constraints.n
    off = _checks.vector(sc.offset if offset is None else offset, n, "offset")
    des0 = traj.at(0.0)
    q0 = des0.q + off
    check_start(ctrl.chained, q0, des0)
    moving = sc.start_moving if start_moving is None else bool(start_moving)
    qdot0 = moving_start(sysm.constraints, ctrl.chained, q0, des0) if moving else np.zeros(n)
    plant = model if plant_beta is None else model.with_parameters(plant_beta)
    opts = SimOptions(
        t_end=t_end,
        dt=dt,
        integrator=integrator,
        actuation=actuation,
        force_feedback=force_feedback,
        sensor_bandwidth=sensor_bandwidth,
        on_failure=on_failure,
        conditions=conditions,
    )
    meta = {
        "robot": sysm.spec.robot,
        "system": sysm.name,
        "n": n,
        "controller": controller_label(ctrl, f"n = {n}"),
        "controller_kind": controller_kind_of(ctrl),
        "trajectory": trajectory_label(trajectory),
        "trajectory_parameters": {"radius": radius or sc.radius, "speed": speed or sc.speed},
        "chart": ctrl.chained.chart,
        "coordinates": list(model.coordinate_names),
        "coordinate_units": coordinate_units(model),
        "actuators": list(sysm.spec.actuators),
    }
    return run_loop(
        plant,
        ctrl,
        traj,
        q0=q0,
        qdot0=qdot0,
        lambda_d=sc.lambda_d if lambda_d is None else lambda_d,
        options=opts,
        progress=progress,
        meta=meta,
    )


def format_summary(results: Results) -> str:
    """The table ``nhmf run`` prints."""
    m = results.meta
    text = report.format_summary(results, f"{m['system']} on {m['trajectory']} (n = {m['n']})")
    if "wheels" in m:
        w = m["wheels"]
        kind = w.get("kind", "differential")
        size = (
            f"wheelbase {w['wheelbase']:.4g} m, rear track {w['track']:.4g} m"
            if kind == "car-like"
            else f"track {w['track']:.4g} m"
            + (f" (x {w['track_scale']:g})" if w.get("track_scale", 1.0) != 1.0 else "")
        )
        text += (
            f"\n  {kind} base, driven joints {w['joints']}: radius {w['radius']} m, {size}; "
            f"wheel model {m['wheel_model']}; passive wheels ignored: {len(w['casters'])}"
        )
        if m.get("joint_friction"):
            text += "\n  " + joint_friction_summary(m["joint_friction"])
        final = float(np.linalg.norm(results.q[-1, :2] - results.q_d[-1, :2]))
        text += f"\n  final position error |(x, y) - (x_d, y_d)| = {final:.3e} m"
    if m.get("arm"):
        text += "\n  " + arm_summary(results)
    if m.get("chart_switches"):
        sw = m["chart_switches"]
        jump = (
            max(s["V_after"] / s["V_before"] for s in sw if s["V_before"] > 0)
            if any(s["V_before"] > 0 for s in sw)
            else float("nan")
        )
        text += (
            f"\n  chart switches: {len(sw)} (the forward chart re-anchored along the desired "
            f"heading; V_after / V_before up to {jump:.3g})"
        )
    if "torque_limits" in m:
        text += (
            f"\n  torque limits {m['torque_limits']} N m; saturated "
            f"{[round(100 * f, 2) for f in m['saturated_fraction']]} % of the samples"
        )
    return text


def arm_summary(results: Results) -> str:
    """One line of a run summary on the arm (``meta["arm"]``): its joints, desired motion
    and final and peak joint errors |q_a − q_a,d| [rad, or m for a prismatic joint]."""
    from .arm import limit_excursions

    arm = results.meta["arm"]
    idx = list(arm["index"])
    err = np.abs(results.q[:, idx] - results.q_d[:, idx])
    out = limit_excursions(results)
    past = (
        f"; outside its URDF limits: {len(out)} joint(s), most {out[0][0]} by {out[0][1]:.3g} "
        f"{'m' if arm['type'][arm['joints'].index(out[0][0])] == 'prismatic' else 'rad'} at "
        f"t = {out[0][2]:.3g} s (the plant has no joint stops)"
        if out
        else ""
    )
    return (
        f"arm {', '.join(arm['joints'])} on {arm['trajectory']} (k_arm = {arm['k_arm']:g} 1/s): "
        f"final max |q_a - q_a,d| = {float(err[-1].max()):.3e}, peak {float(err.max()):.3e} "
        f"(rad; m for prismatic joints){past}"
    )


def joint_friction_summary(info: dict[str, Any]) -> str:
    """One line of a run summary on the joints' URDF friction (``meta["joint_friction"]``)."""
    mode = info.get("mode", "none")
    if mode in ("none", "not modelled"):
        what = "no <dynamics> on the driven joints" if mode == "none" else "not modelled here"
        return f"joint friction: {what}"
    coeffs = ", ".join(
        f"{'+'.join(j)} b = {b:g} N m s/rad, f = {f:g} N m"
        for j, b, f in zip(info["joints"], info["damping"], info["friction"], strict=True)
    )
    where = {
        "model": "in the plant and the controller's model",
        "hide": "in the plant only (hidden from the controller)",
        "ignore": "ignored (neither plant nor controller)",
    }[mode]
    return f"joint friction {where}: {coeffs}"

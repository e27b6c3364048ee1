"""Named scenarios: any built-in system on a named trajectory (``nhmf run``).

``simulate(system, trajectory, ...)`` builds the system (:mod:`nhmf.systems`), its model
through the model layer (the URDF in ``robots/``), the controller of eqs. (15)–(19) for
its n, a named trajectory in flat outputs, an offset initial state, and runs the closed
loop.  Trajectories (speed v [m/s] of the first flat output, radius R [m]):

- ``circle`` — trolley: the full circle q_d = [R cos ωt, R sin ωt, ωt], ω = v/R (the
  paper's for R = 2, v = 2).  Systems whose chart is |θ| < π/2 (knife-edge, car,
  tractor-trailer): an arc of the circle x² + (y − R)² = R², x = −vT/2 + vt, which stays
  in the chart when R > vT/2.
- ``lane-change`` — x = vt, y = (h/2)(1 + tanh((x − vT/3)/w)), lane width h = 2 m,
  w = 2 m.  Not for the trolley: its chart y₁ = θ needs θ̇_d ≠ 0 (Assumption A1).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from . import _checks, report, systems
from .controller import Gains, RobustMotionForceController
from .errors import SettingError, TrajectoryError
from .model import load
from .simulate import Actuation, ForceFeedback, Integrator, Results, SimOptions
from .simulate import simulate as run_loop
from .trajectory import FlatTrajectory, Trajectory

TRAJECTORIES = ("circle", "lane-change")


@dataclass(frozen=True)
class Scenario:
    """Defaults of one system for ``nhmf run``."""

    radius: float
    speed: float
    offset: tuple[float, ...]
    """Initial-state offset from q_d(0)."""
    lambda_d: float
    gains: Gains
    nominal: bool = True
    """Use the model's β as the nominal β₀ (Φ₁(β₀ + φ)); ρ = rho_fraction·‖β₀‖."""
    rho_fraction: float = 0.2
    start_moving: bool = True
    """Start with the chained velocity u = u_d(0) (q̇₀ = R₂(q₀) u_d(0)) instead of at rest."""


#: gentle backstepping gains for the n = 3, 4 demos (the paper's 5s whip a car's steering)
SOFT_GAINS = Gains(k0=1.0, k1=1.0, k2=1.0, k3=1.0, k_tail=(1.0,))

SCENARIOS: dict[str, Scenario] = {
    # the paper's setting: no nominal model, rho = 1 bounds |[m, I_o]|, start at rest
    "trolley": Scenario(
        radius=2.0,
        speed=2.0,
        offset=(1.0, 0.0, 0.5),
        lambda_d=10.0,
        gains=Gains(),
        nominal=False,
        start_moving=False,
    ),
    "knife-edge": Scenario(
        radius=25.0, speed=1.0, offset=(0.0, 0.3, 0.1), lambda_d=0.0, gains=SOFT_GAINS
    ),
    "car": Scenario(
        radius=25.0, speed=1.0, offset=(0.0, 0.3, 0.1, 0.0), lambda_d=0.0, gains=SOFT_GAINS
    ),
    "tractor-trailer": Scenario(
        radius=25.0, speed=1.0, offset=(0.0, 0.3, 0.1, 0.0), lambda_d=0.0, gains=SOFT_GAINS
    ),
}


def scenario(name: str, n: int) -> Scenario:
    """The defaults of system ``name``: :data:`SCENARIOS`, else the car's padded to n."""
    if name in SCENARIOS:
        return SCENARIOS[name]
    return Scenario(
        radius=25.0,
        speed=1.0,
        offset=(0.0, 0.3, 0.1) + (0.0,) * (n - 3),
        lambda_d=0.0,
        gains=SOFT_GAINS,
    )


def make_trajectory(
    system: systems.System, name: str, *, radius: float, speed: float, t_end: float
) -> Trajectory:
    """The named trajectory for ``system`` (see the module docstring)."""
    import sympy as sp

    if name not in TRAJECTORIES:
        raise SettingError(
            f"unknown trajectory {name!r}; valid trajectories: {', '.join(TRAJECTORIES)}"
        )
    R = _checks.positive(radius, "radius")
    v = _checks.positive(speed, "speed")
    t = sp.Symbol("t", real=True)
    n = system.chained.n
    if system.name == "trolley":
        if name != "circle":
            raise SettingError(
                "the trolley's chained chart has y1 = theta, so u_d1 = theta_dot_d must stay away from "
                "0 (Assumption A1): only 'circle' is available for it"
            )
        return FlatTrajectory(v / R * t, sp.Float(R), t, n=n, chained=system.chained, name="circle")
    if name == "circle":
        if R <= v * t_end / 2:
            raise TrajectoryError(
                f"an arc of radius {R:g} m at {v:g} m/s over {t_end:g} s leaves the chart "
                f"{system.chained.chart}: need radius > speed * t_end / 2 = {v * t_end / 2:g} m"
            )
        x = -v * t_end / 2 + v * t
        return FlatTrajectory(
            x, R - sp.sqrt(R**2 - x**2), t, n=n, chained=system.chained, name="circle"
        )
    x = v * t
    y = sp.Float(1.0) * (1 + sp.tanh((x - v * t_end / 3) / 2))
    return FlatTrajectory(x, y, t, n=n, chained=system.chained, name="lane-change")


def build(
    system: str,
    trajectory: str = "circle",
    *,
    radius: float | None = None,
    speed: float | None = None,
    t_end: float = 30.0,
    gains: Gains | None = None,
) -> dict[str, Any]:
    """System, model, controller and trajectory of one scenario."""
    sysm = systems.get(system)
    sc = scenario(sysm.name, sysm.constraints.n)
    model = load(sysm.spec.robot)
    if model.n != sysm.constraints.n:
        raise SettingError(
            f"{sysm.spec.robot} has n = {model.n}, the {system} kinematics n = {sysm.constraints.n}"
        )
    g = gains or sc.gains
    beta0 = model.beta if sc.nominal else None
    if sc.nominal and gains is None:
        g = replace(g, rho=sc.rho_fraction * float(np.linalg.norm(model.beta)))
    ctrl = RobustMotionForceController(model, sysm.constraints, sysm.chained, g, beta0=beta0)
    traj = make_trajectory(
        sysm,
        trajectory,
        radius=sc.radius if radius is None else radius,
        speed=sc.speed if speed is None else speed,
        t_end=t_end,
    )
    return {"system": sysm, "scenario": sc, "model": model, "controller": ctrl, "trajectory": traj}


def simulate(
    system: str,
    trajectory: str = "circle",
    *,
    radius: float | None = None,
    speed: float | None = None,
    t_end: float = 30.0,
    dt: float = 1e-3,
    integrator: str = "semi-implicit",
    actuation: str = "generalized",
    force_feedback: str = "exact",
    sensor_bandwidth: float = 100.0,
    lambda_d: float | None = None,
    offset: Any = None,
    gains: Gains | None = None,
    plant_beta: Any = None,
    progress: Callable[[float], None] | None = None,
) -> Results:
    """Run ``system`` on ``trajectory`` from q_d(0) + ``offset``; see the module docstring.

    Except for the trolley (the paper starts at rest), the robot starts moving with the
    desired chained velocity, q̇₀ = R₂(q₀) u_d(0); the controller uses the model's β as
    the nominal β₀ with ρ = 0.2‖β₀‖ (see :class:`Scenario`).

    ``plant_beta`` gives the plant other inertial parameters than the controller's model.
    """
    parts = build(system, trajectory, radius=radius, speed=speed, t_end=t_end, gains=gains)
    sysm, sc, model, ctrl, traj = (
        parts[k] for k in ("system", "scenario", "model", "controller", "trajectory")
    )
    n = sysm.constraints.n
    off = _checks.vector(sc.offset if offset is None else offset, n, "offset")
    des0 = traj.at(0.0)
    q0 = des0.q + off
    sysm.chained.check_chart(q0, t=0.0)
    if sc.start_moving:
        R2 = sysm.constraints.R(q0) @ sysm.chained.omega1(q0)
        qdot0 = R2 @ np.array([des0.ud1[0], des0.ud2[0]])
    else:
        qdot0 = np.zeros(n)
    plant = model if plant_beta is None else model.with_parameters(plant_beta)
    opts = SimOptions(
        t_end=t_end,
        dt=dt,
        integrator=_choice(Integrator, integrator, "integrator"),
        actuation=_choice(Actuation, actuation, "actuation"),
        force_feedback=_choice(ForceFeedback, force_feedback, "force_feedback"),
        sensor_bandwidth=sensor_bandwidth,
    )
    meta = {
        "robot": sysm.spec.robot,
        "system": sysm.name,
        "n": n,
        "controller": f"robust motion/force (Oya, Su & Katoh 2003, eqs. (15)-(19), n = {n})",
        "trajectory": trajectory,
        "trajectory_parameters": {"radius": radius or sc.radius, "speed": speed or sc.speed},
        "chart": sysm.chained.chart,
        "coordinates": list(model.coordinate_names),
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
    return report.format_summary(results, f"{m['system']} on {m['trajectory']} (n = {m['n']})")


def _choice(enum_type: Any, value: Any, name: str) -> Any:
    try:
        return enum_type(value)
    except ValueError:
        valid = ", ".join(e.value for e in enum_type)
        raise SettingError(f"{name} must be one of {valid}; got {value!r}") from None

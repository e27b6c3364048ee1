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

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from . import _checks, report, systems
from .controller import Gains, RobustMotionForceController
from .errors import SettingError, TrajectoryError, option
from .model import load
from .results import coordinate_units
from .simulate import Actuation, Results, SimOptions, choice
from .simulate import simulate as run_loop
from .trajectory import FlatTrajectory, PathSamples, Trajectory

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
    system: systems.System,
    name: str | PathSamples,
    *,
    radius: float,
    speed: float,
    t_end: float,
) -> Trajectory:
    """The named trajectory for ``system`` (see the module docstring), or a sampled path
    (:class:`~nhmf.trajectory.PathSamples`: flat outputs from its spline,
    :meth:`FlatTrajectory.from_samples`; ``radius`` and ``speed`` do not apply)."""
    import sympy as sp

    if isinstance(name, PathSamples):
        return FlatTrajectory.from_samples(name, chained=system.chained, t_end=t_end)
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


#: defaults for URDF differential-drive and skid-steer bases (tiago's: 1 m circle at
#: 0.3 m/s, 0.2 m off)
URDF_SCENARIO = Scenario(radius=1.0, speed=0.3, offset=(0.0, 0.2, 0.0), lambda_d=0.0, gains=Gains())
#: defaults for URDF car-like bases: the built-in car's (25 m arc, 1 m/s, soft gains)
URDF_CAR_SCENARIO = Scenario(
    radius=25.0, speed=1.0, offset=(0.0, 0.2, 0.0, 0.0), lambda_d=0.0, gains=SOFT_GAINS
)
URDF_TRAJECTORIES = {"circle": "heading", "lane-change": "forward"}
#: boundary layer for URDF bases (at least; :func:`urdf_gains`): the full wheel model's
#: regressor is ~10× larger (the wheel rows of R₂ are 1/r), and the paper's ε = 2 makes
#: its robust term chatter at 1 kHz
URDF_EPS = 20.0


def build_urdf_base(
    robot: str,
    trajectory: str | PathSamples = "circle",
    *,
    wheel_model: str = "massless",
    radius: float | None = None,
    speed: float | None = None,
    t_end: float = 60.0,
    wheel_radius: float | dict[str, float] | None = None,
    lock: dict[str, float] | None = None,
    gains: Gains | None = None,
    wheels: tuple[str, str] | None = None,
    track_scale: float = 1.0,
    package_dirs: Sequence[str] | None = None,
    joint_friction: str = "model",
) -> dict[str, Any]:
    """A URDF mobile base: geometry, model, constraints, chained form, controller.

    The base's kind is detected (:mod:`nhmf.bases`): a differential drive or skid-steer
    base (the unicycle at the wheel group's centre, :mod:`nhmf.diffdrive`), or a car-like
    base (:mod:`nhmf.carlike`, n = 4).  ``wheels`` names the two driven wheels of a
    differential drive; ``track_scale`` scales a skid-steer base's effective track;
    ``package_dirs`` are searched for ``package://`` meshes (mesh-only wheels).

    Every moving joint that is not a driven wheel (or, car-like, the steering joint) is
    locked (at ``lock``'s values, else 0); with ``wheel_model="massless"`` the wheels are
    locked too.  The chart follows the trajectory: ``heading`` for the circle, ``forward``
    for the lane change (car-like: |ψ| < π/2, an arc for the circle).  Gains: the paper's
    (car-like: :data:`SOFT_GAINS`), with K_e = 5·D(0) (scaled to the robot's inertia), a
    nominal β₀ = the model's β, ρ = 0.2‖β₀‖ and ε = :data:`URDF_EPS`; ``gains``, when
    given, replace all of these except β₀.

    ``joint_friction`` (:data:`nhmf.friction.MODES`): the driven wheels' URDF
    ``<dynamics damping friction>`` is in the plant (``parts["model"]``) and the
    controller's model (``model``, the default: β₀ and ρ include [b; f]), in the plant
    only (``hide``), or in neither (``ignore``); ``parts["joint_friction"]`` records which.
    """
    from .bases import classify
    from .friction import mode as friction_mode
    from .robots import resolve
    from .urdf import read_urdf

    if not isinstance(trajectory, PathSamples) and trajectory not in URDF_TRAJECTORIES:
        raise SettingError(
            f"unknown trajectory {trajectory!r}; valid: {', '.join(URDF_TRAJECTORIES)}"
        )
    if wheel_model not in ("massless", "full"):
        raise SettingError(f"wheel model must be massless or full; got {wheel_model!r}")
    jf_mode = friction_mode(joint_friction)
    desc = read_urdf(resolve(robot))
    cls, _ = classify(desc, wheels=wheels, radius=wheel_radius, package_dirs=package_dirs)
    if cls.kind == "car-like":
        if wheel_model != "massless":
            raise SettingError(
                f"{desc.name} is a car-like base: only the massless wheel model applies "
                f"(drop {option('wheel_model')} full)"
            )
        parts = _build_car(
            robot, desc, cls, trajectory, radius=radius, speed=speed, t_end=t_end,
            wheel_radius=wheel_radius, lock=lock, gains=gains,
        )  # fmt: skip
        parts["joint_friction"] = _car_friction(desc, parts["geometry"], jf_mode)
        return parts
    from .diffdrive import DiffDriveConstraints, UnicycleChainedForm, geometry

    geom = geometry(desc, cls, radius=wheel_radius, track_scale=track_scale)
    if geom.kind == "skid-steer" and wheel_model == "full":
        raise SettingError(
            f"{desc.name} is a skid-steer base: only the massless wheel model applies (its "
            f"wheels skid when it turns); drop {option('wheel_model')} full"
        )
    _warn_limited_wheels(desc, geom.driven_joints)
    locks = dict(lock or {})
    if wheel_model == "full":
        model = load(robot, keep=list(geom.wheel_joints), lock=locks or None)
        names = model.coordinate_names
        idx = (names.index(geom.left.joint), names.index(geom.right.joint))
    else:
        model = load(robot, keep=[], lock=locks or None)
        idx = (3, 4)
    cons = DiffDriveConstraints(geom, wheel_model=wheel_model, wheel_index=idx)
    bare = model
    model, law_model, jf_meta = with_joint_friction(model, desc, geom, cons, jf_mode)
    sc = URDF_SCENARIO
    R = sc.radius if radius is None else _checks.positive(radius, "radius")
    v = sc.speed if speed is None else _checks.positive(speed, "speed")
    if isinstance(trajectory, PathSamples):
        chained, traj = _sampled_unicycle(geom, trajectory, t_end)
    else:
        chained = UnicycleChainedForm(geom, chart=URDF_TRAJECTORIES[trajectory])
        traj = _unicycle_trajectory(trajectory, chained, R, v, t_end)
    g = gains or urdf_gains(sc, bare)
    basis, beta0 = friction_basis(law_model)
    ctrl = RobustMotionForceController(
        law_model, cons, chained, g, basis=basis, beta0=law_model.beta if basis is None else beta0
    )
    parts = _parts(geom, model, cons, chained, ctrl, traj, sc, R, v, desc)
    parts["joint_friction"] = jf_meta
    return parts


def with_joint_friction(
    model: Any, desc: Any, geom: Any, cons: Any, mode: str
) -> tuple[Any, Any, dict[str, Any]]:
    """(plant model, controller's model, what a run records) of a differential or
    skid-steer base under joint-friction ``mode`` (:data:`nhmf.friction.MODES`): the
    driven wheels' URDF ``<dynamics>`` behind the columns of B (a skid-steer side: the
    sum over its wheels), :func:`nhmf.friction.from_urdf`."""
    from .friction import from_urdf

    columns = (
        [list(side) for side in geom.sides] if geom.sides[0] else [[j] for j in geom.wheel_joints]
    )
    jf = from_urdf(desc, columns, cons)
    if jf is None or mode == "ignore":
        info: dict[str, Any] = {"mode": mode if jf is not None else "none"}
        if jf is not None:
            info.update(jf.describe())
        return model, model, info
    plant = model.with_joint_friction(jf)
    return plant, (plant if mode == "model" else model), {"mode": mode, **jf.describe()}


def friction_basis(model: Any) -> tuple[np.ndarray | None, np.ndarray | None]:
    r"""(basis P, β₀ in it) that give the robust law's ρ a *relative* allowance on the
    joint friction, or (None, None) when ``model`` has none.

    ρ bounds one Euclidean norm of β − β₀, whose inertial entries are kg and kg m² and
    whose friction entries are N m s/rad and N m: with ρ = 0.2‖β‖ a joint with b = 1
    (boxer) would be allowed Δb = 20, and the friction columns of Φ (~|w|²φ̇) then take
    the whole robust term (boxer: peak torque 900 N m instead of 85).  P keeps the
    inertial coordinates and measures friction coefficient c_j in units of c_j/‖β_in‖:

    .. math:: P = \mathrm{diag}(I, c_1/\lVert\beta_{in}\rVert, …),\qquad
              \beta_{P,0} = (\beta_{in}, \lVert\beta_{in}\rVert, …),

    so ρ = 0.2‖β_in‖ (:func:`urdf_gains` of the model without friction) allows each
    c_j an error of 0.2 c_j along its own axis, as the masses' 20 % (a zero coefficient
    gets a zero column: it is known).
    """
    jf = model.joint_friction
    if jf is None:
        return None, None
    beta = model.beta
    k = beta.size - 2 * jf.r
    scale = float(np.linalg.norm(beta[:k]))
    c = jf.coefficients
    P = np.diag(np.concatenate([np.ones(k), c / scale]))
    return P, np.concatenate([beta[:k], np.where(c > 0, scale, 0.0)])


def _car_friction(desc: Any, geom: Any, mode: str) -> dict[str, Any]:
    """A car-like base's joint friction is not modelled: say so when its URDF has some."""
    import warnings

    from .errors import UrdfWarning

    joints = [w.joint for w in geom.drive] + list(geom.steering)
    have = [j for j in joints if desc.joint(j).damping or desc.joint(j).friction]
    if have and mode != "ignore":
        warnings.warn(
            f"the <dynamics> of {', '.join(have)} is not applied on a car-like base (nhmf "
            "models joint friction on differential and skid-steer bases only)",
            UrdfWarning,
            stacklevel=3,
        )
    return {"mode": "not modelled" if have else "none"}


def _parts(
    geom: Any, model: Any, cons: Any, chained: Any, ctrl: Any, traj: Any, sc: Any,
    R: float, v: float, desc: Any,
) -> dict[str, Any]:  # fmt: skip
    """What :func:`build_urdf_base` returns, by name."""
    return {
        "geometry": geom,
        "model": model,
        "constraints": cons,
        "chained": chained,
        "controller": ctrl,
        "trajectory": traj,
        "scenario": sc,
        "radius": R,
        "speed": v,
        "description": desc,
    }


def urdf_gains(sc: Scenario, model: Any) -> Gains:
    """The gains of a URDF base: ``sc.gains`` with K_e = 5·D(0), ρ = ``sc.rho_fraction``·‖β‖
    and the boundary layer ε = max(:data:`URDF_EPS`, ρ), so that the robust term's slope
    ρ/ε stays ≤ 1 however heavy the robot (a 40 t car's ρ is 3·10⁴)."""
    rho = sc.rho_fraction * float(np.linalg.norm(model.beta))
    return replace(sc.gains, K_e=5.0 * model.D(np.zeros(model.n)), rho=rho, eps=max(URDF_EPS, rho))


def _warn_limited_wheels(desc: Any, joints: Sequence[str]) -> None:
    """A driven wheel modelled as ``revolute`` with finite limits turns past them: say so."""
    import warnings

    from .errors import UrdfWarning

    for name in joints:
        j = desc.joint(name)
        if j.type == "revolute" and j.lower is not None and j.upper is not None:
            warnings.warn(
                f"wheel joint {name!r} is revolute with limits [{j.lower:g}, {j.upper:g}] rad; a "
                "rolling wheel turns without bound, so nhmf treats it as continuous (its limits "
                "are ignored)",
                UrdfWarning,
                stacklevel=3,
            )


def _build_car(
    robot: str,
    desc: Any,
    cls: Any,
    trajectory: str | PathSamples,
    *,
    radius: float | None,
    speed: float | None,
    t_end: float,
    wheel_radius: Any,
    lock: dict[str, float] | None,
    gains: Gains | None,
) -> dict[str, Any]:
    from . import carlike

    geom = carlike.detect(desc, radius=wheel_radius, classification=cls)
    _warn_limited_wheels(desc, [w.joint for w in geom.drive])
    model = load(robot, keep=[geom.steering[0]], lock=dict(lock or {}) or None)
    spec = carlike.spec(geom, desc.name)
    system = systems.System(
        spec=spec,
        constraints=systems.SymbolicConstraints(spec),
        chained=systems.SymbolicChainedForm(spec),
    )
    sc = URDF_CAR_SCENARIO
    g = gains or urdf_gains(sc, model)
    ctrl = RobustMotionForceController(
        model, system.constraints, system.chained, g, beta0=model.beta
    )
    R = sc.radius if radius is None else _checks.positive(radius, "radius")
    v = sc.speed if speed is None else _checks.positive(speed, "speed")
    traj = make_trajectory(system, trajectory, radius=R, speed=v, t_end=t_end)
    phi_max = max(
        abs(float(np.asarray(traj.at(t).q)[3]) * geom.steer_sign)
        for t in np.linspace(0.0, t_end, 201)
    )
    carlike.steering_check(
        geom, phi_max, where=f"the {trajectory_label(trajectory)} of {t_end:g} s"
    )
    return _parts(geom, model, system.constraints, system.chained, ctrl, traj, sc, R, v, desc)


def _sampled_unicycle(geom: Any, path: PathSamples, t_end: float) -> tuple[Any, Trajectory]:
    """A sampled path on a differential drive: the ``forward`` chart (y₁ = x) when the path
    keeps moving along ±x, else the ``heading`` chart (y₁ = ψ) when it keeps turning one
    way; neither: the :class:`TrajectoryError` of both."""
    from .diffdrive import UnicycleChainedForm

    failed = []
    for chart in ("forward", "heading"):
        chained = UnicycleChainedForm(geom, chart=chart)
        try:
            return chained, FlatTrajectory.from_samples(path, chained=chained, t_end=t_end)
        except TrajectoryError as exc:
            failed.append(f"{chart} chart: {exc}")
    raise TrajectoryError("; ".join(failed))


def trajectory_label(trajectory: str | PathSamples) -> str:
    """A trajectory's name as results record it (a sampled path: its source)."""
    return trajectory.source if isinstance(trajectory, PathSamples) else trajectory


def _unicycle_trajectory(name: str, chained: Any, R: float, v: float, t_end: float) -> Trajectory:
    import sympy as sp

    t = sp.Symbol("t", real=True)
    if name == "circle":  # heading chart: y_d = (ωt, R, 0), the paper's eq. (39) form
        return FlatTrajectory(v / R * t, sp.Float(R), t, n=3, chained=chained, name="circle")
    x = v * t
    y = sp.Float(1.0) * (1 + sp.tanh((x - v * t_end / 3) / 2))
    return FlatTrajectory(x, y, t, n=3, chained=chained, name="lane-change")


def urdf_start(parts: dict[str, Any], offset: Any = None) -> tuple[np.ndarray, np.ndarray]:
    """(q₀, q̇₀) of a URDF base built by :func:`build_urdf_base`: q_d(0) + ``offset``
    (x, y, θ, and the steering angle of a car-like base; default the scenario's), moving
    with the desired chained velocity."""
    model, cons, chained, traj = (
        parts[k] for k in ("model", "constraints", "chained", "trajectory")
    )
    des0 = traj.at(0.0)
    k = len(des0.q)
    names = "(x, y, theta)" if k == 3 else "(x, y, theta, steering)"
    off = _checks.vector(
        parts["scenario"].offset if offset is None else offset, k, f"offset {names}"
    )
    q0 = np.zeros(model.n)
    q0[:k] = des0.q + off
    chained.check_chart(q0, t=0.0)
    return q0, _moving_start(cons, chained, q0, des0)


def wheel_limits(geom: Any) -> tuple[float, ...] | None:
    """The actuators' ``<limit effort>`` [N m] when every one has a limit > 0, else None
    (differential: per wheel; skid-steer: per side, the sum; car-like: drive, steering)."""
    if all(e is not None and e > 0 for e in geom.effort):
        return tuple(float(e) for e in geom.effort if e is not None)
    return None


def base_meta(geom: Any) -> dict[str, Any]:
    """What a run records of its base's geometry (``meta["wheels"]``)."""
    if geom.kind == "car-like":
        return {
            "kind": geom.kind,
            "joints": list(geom.driven_joints),
            "drive": [w.joint for w in geom.drive],
            "steering": list(geom.steering),
            "radius": [w.radius for w in geom.drive],
            "wheelbase": geom.wheelbase,
            "track": geom.track,
            "steer_limits": list(geom.steer_limits) if geom.steer_limits else None,
            "forward": list(geom.forward),
            "effort": list(geom.effort),
            "casters": list(geom.casters),
        }
    return {
        "kind": geom.kind,
        "joints": list(geom.driven_joints),
        "sides": [list(s) for s in geom.sides],
        "radius": list(geom.radius),
        "track": geom.track,
        "track_scale": geom.track_scale,
        "forward": list(geom.forward),
        "effort": list(geom.effort),
        "casters": list(geom.casters),
    }


def actuator_names(geom: Any) -> list[str]:
    """The names of τ's entries for a URDF base."""
    if geom.kind == "car-like":
        drive = ", ".join(w.joint for w in geom.drive)
        return [f"drive torque over {drive} [N m]", f"{geom.steering[0]} torque [N m]"]
    if geom.kind == "skid-steer":
        return [
            f"{side} side torque, split over {', '.join(joints)} [N m]"
            for side, joints in zip(("left", "right"), geom.sides, strict=True)
        ]
    return [f"{geom.left.joint} torque [N m]", f"{geom.right.joint} torque [N m]"]


def simulate_urdf_base(
    robot: str,
    trajectory: str | PathSamples = "circle",
    *,
    wheel_model: str = "massless",
    radius: float | None = None,
    speed: float | None = None,
    t_end: float = 60.0,
    dt: float = 1e-3,
    integrator: str = "semi-implicit",
    actuation: str = "wheels",
    force_feedback: str = "exact",
    sensor_bandwidth: float = 100.0,
    lambda_d: float | None = None,
    offset: Any = None,
    saturate: bool = True,
    wheel_radius: float | dict[str, float] | None = None,
    lock: dict[str, float] | None = None,
    gains: Gains | None = None,
    plant_beta: Any = None,
    progress: Callable[[float], None] | None = None,
    wheels: tuple[str, str] | None = None,
    track_scale: float = 1.0,
    package_dirs: Sequence[str] | None = None,
    joint_friction: str = "model",
) -> Results:
    """Close the loop on a URDF mobile base (wheel torques by default).

    See :func:`build_urdf_base` for the base's kind and the options it takes.  The robot
    starts at q_d(0) + ``offset`` (x, y, θ; car-like: and the steering angle), moving with
    the desired chained velocity.  ``saturate`` clips the actuator torques at the URDF's
    ``<limit effort>`` (when every actuator has one); the fraction of saturated samples
    is reported in ``meta["saturated_fraction"]``.  ``joint_friction``: see
    :func:`build_urdf_base` (recorded in ``meta["joint_friction"]``).
    """
    parts = build_urdf_base(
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
        joint_friction=joint_friction,
    )
    geom, model, chained, ctrl, traj = (
        parts[k] for k in ("geometry", "model", "chained", "controller", "trajectory")
    )
    n = model.n
    q0, qdot0 = urdf_start(parts, offset)
    act = choice(Actuation, actuation, "actuation")
    limits = wheel_limits(geom) if saturate and act is Actuation.WHEELS else None
    opts = SimOptions(
        t_end=t_end,
        dt=dt,
        integrator=integrator,
        actuation=act,
        force_feedback=force_feedback,
        sensor_bandwidth=sensor_bandwidth,
        torque_limits=limits,
    )
    plant = model if plant_beta is None else model.with_parameters(plant_beta)
    nc = chained.n
    meta = {
        "robot": str(model.source),
        "system": model.name,
        "n": n,
        "controller": f"robust motion/force (Oya, Su & Katoh 2003, eqs. (15)-(19), n = {nc} chain)",
        "trajectory": trajectory_label(trajectory),
        "trajectory_parameters": {"radius": parts["radius"], "speed": parts["speed"]},
        "chart": chained.chart,
        "wheel_model": wheel_model,
        "wheels": base_meta(geom),
        "coordinates": list(model.coordinate_names),
        "coordinate_units": coordinate_units(model),
        "locked": model.locked,
        "actuators": actuator_names(geom),
        "joint_friction": parts["joint_friction"],
    }
    return run_loop(
        plant,
        ctrl,
        traj,
        q0=q0,
        qdot0=qdot0,
        lambda_d=0.0 if lambda_d is None else lambda_d,
        options=opts,
        progress=progress,
        meta=meta,
    )


def build(
    system: str,
    trajectory: str | PathSamples = "circle",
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
    trajectory: str | PathSamples = "circle",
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
    start_moving: bool | None = None,
) -> Results:
    """Run ``system`` on ``trajectory`` from q_d(0) + ``offset``; see the module docstring.

    Except for the trolley (the paper starts at rest), the robot starts moving with the
    desired chained velocity, q̇₀ = R₂(q₀) u_d(0) (``start_moving``: None the scenario's
    choice, True/False to override it); the controller uses the model's β as the nominal
    β₀ with ρ = 0.2‖β₀‖ (see :class:`Scenario`).  ``trajectory``: a name or a sampled path
    (:class:`~nhmf.trajectory.PathSamples`).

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
    moving = sc.start_moving if start_moving is None else bool(start_moving)
    qdot0 = _moving_start(sysm.constraints, sysm.chained, q0, des0) if moving else np.zeros(n)
    plant = model if plant_beta is None else model.with_parameters(plant_beta)
    opts = SimOptions(
        t_end=t_end,
        dt=dt,
        integrator=integrator,
        actuation=actuation,
        force_feedback=force_feedback,
        sensor_bandwidth=sensor_bandwidth,
    )
    meta = {
        "robot": sysm.spec.robot,
        "system": sysm.name,
        "n": n,
        "controller": f"robust motion/force (Oya, Su & Katoh 2003, eqs. (15)-(19), n = {n})",
        "trajectory": trajectory_label(trajectory),
        "trajectory_parameters": {"radius": radius or sc.radius, "speed": speed or sc.speed},
        "chart": sysm.chained.chart,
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


def _moving_start(cons: Any, chained: Any, q0: np.ndarray, des0: Any) -> np.ndarray:
    """q̇₀ = R₂(q₀) u_d(0): start moving with the desired chained velocity."""
    R2 = cons.R(q0) @ chained.omega1(q0)
    return R2 @ np.array([des0.ud1[0], des0.ud2[0]])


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
        if "joint_friction" in m:
            text += "\n  " + joint_friction_summary(m["joint_friction"])
        final = float(np.linalg.norm(results.q[-1, :2] - results.q_d[-1, :2]))
        text += f"\n  final position error |(x, y) - (x_d, y_d)| = {final:.3e} m"
    if "torque_limits" in m:
        text += (
            f"\n  torque limits {m['torque_limits']} N m; saturated "
            f"{[round(100 * f, 2) for f in m['saturated_fraction']]} % of the samples"
        )
    return text


def joint_friction_summary(info: dict[str, Any]) -> str:
    """One line of a run summary on the joints' URDF friction (``meta["joint_friction"]``)."""
    mode = info.get("mode", "none")
    if mode in ("none", "not modelled"):
        return f"joint friction: {'no <dynamics> on the driven joints' if mode == 'none' else 'not modelled on this base'}"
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

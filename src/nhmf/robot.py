"""A robot read from a URDF: one object for every command, plant and playback.

:func:`read_robot` reads a URDF mobile base once — the file is parsed once, its wheels
sorted into roles (:func:`nhmf.bases.classify`), the base's kind and geometry found
(:mod:`nhmf.diffdrive`, :mod:`nhmf.carlike`), the model mounted on the planar base
(:func:`nhmf.model.load`) and the constraints built — and returns a :class:`Robot`.
``nhmf info``, ``nhmf run``, ``nhmf sweep``, the MuJoCo plant and playback all take that
one object, so they agree on what the robot is.

A :class:`Robot` becomes a closed-loop problem with :meth:`Robot.setup`: the chained form
(its chart follows the trajectory), the trajectory, the controller of eqs. (15)–(19)
with the scenario's gains, and the start state (:meth:`Setup.start`).
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import _checks
from .errors import SettingError, TrajectoryError, option, setting
from .scenario import (
    ARM_GAMMA,
    URDF_CAR_SCENARIO,
    URDF_SCENARIO,
    URDF_TRAJECTORIES,
    Scenario,
    arm_gains,
    check_start,
    horizon,
    make_trajectory,
    moving_start,
    switched_figure_eight,
    switched_samples,
    trajectory_label,
    urdf_gains,
)
from .trajectory import FlatTrajectory, PathSamples, Trajectory

#: the wheel models of a URDF base: massless wheels (q = x, y, θ) or wheel angles as
#: coordinates
WHEEL_MODELS = ("massless", "full")


def _pairs(value: Any, what: str) -> tuple[tuple[str, float], ...]:
    """A mapping (or pairs) of joint name -> number, as sorted pairs (hashable)."""
    if value is None:
        return ()
    items = value.items() if isinstance(value, Mapping) else value
    out = []
    for item in items:
        try:
            name, number = item
        except (TypeError, ValueError):
            raise SettingError(f"{what} must map joint names to numbers; got {item!r}") from None
        out.append((str(name), _checks.finite(number, f"{what}[{name!r}]")))
    return tuple(sorted(out))


@dataclass(frozen=True)
class RobotOptions:
    """How a URDF is read into a :class:`Robot` (every option of the command line's
    ``--wheels``, ``--wheel-radius``, ``--track-scale``, ``--package-dir``, ``--lock``,
    ``--wheel-model``).  Validated on construction."""

    wheels: tuple[str, str] | None = None
    """The two driven wheel joints of a differential drive (default: detected)."""
    wheel_radius: float | tuple[tuple[str, float], ...] | None = None
    """Wheel radius [m], one for all or per wheel joint (default: from the shapes)."""
    track_scale: float = 1.0
    """Skid-steer bases: effective track / geometric track."""
    package_dirs: tuple[str, ...] = ()
    """Folders searched for ``package://`` meshes."""
    lock: tuple[tuple[str, float], ...] = ()
    """Values [rad or m] of locked (non-wheel) joints; the others are locked at 0."""
    wheel_model: str = "massless"
    """:data:`WHEEL_MODELS`."""
    roles: tuple[tuple[str, str], ...] = ()
    """Role overrides, joint -> role (:data:`nhmf.bases.ROLES`; :func:`nhmf.bases.classify`)."""
    xacro_args: tuple[tuple[str, str], ...] = ()
    """Values for a ``.xacro`` file's ``<xacro:arg>`` declarations."""
    joint_friction: str = "model"
    """The driven wheels' (and the free arm joints', :mod:`nhmf.arm`) URDF ``<dynamics
    damping friction>`` (:data:`nhmf.friction.MODES`): in the plant and the controller's
    model (``model``), in the plant only, an unmodelled disturbance (``hide``), or in
    neither (``ignore``)."""
    arm: tuple[str, ...] = ()
    """Actuated non-wheel joints left free (``("all",)``: every one), moved under the law
    with the base (:mod:`nhmf.arm`); empty: every non-wheel joint locked."""

    def __post_init__(self) -> None:
        arm = self.arm
        if isinstance(arm, str):
            arm = tuple(a.strip() for a in arm.split(",") if a.strip())
        if not all(isinstance(a, str) and a for a in arm):
            raise SettingError(f"{setting('arm')} names joints (or 'all'); got {self.arm!r}")
        object.__setattr__(self, "arm", tuple(arm))
        if self.wheels is not None:
            names = tuple(str(w) for w in self.wheels)
            if len(names) != 2 or not all(names):
                raise SettingError(
                    f"{setting('wheels')} names two joints, LEFT,RIGHT; got {self.wheels!r}"
                )
            object.__setattr__(self, "wheels", names)
        r = self.wheel_radius
        if isinstance(r, Mapping) or (r is not None and not isinstance(r, (int, float))):
            pairs = _pairs(r, setting("wheel_radius"))
            for name, value in pairs:
                _checks.positive(value, f"{setting('wheel_radius')}[{name!r}]")
            object.__setattr__(self, "wheel_radius", pairs)
        elif r is not None:
            object.__setattr__(self, "wheel_radius", _checks.positive(r, setting("wheel_radius")))
        object.__setattr__(
            self, "track_scale", _checks.positive(self.track_scale, setting("track_scale"))
        )
        object.__setattr__(self, "package_dirs", tuple(str(d) for d in self.package_dirs))
        object.__setattr__(self, "lock", _pairs(self.lock, setting("lock")))
        for name in ("roles", "xacro_args"):
            value = getattr(self, name)
            items = value.items() if isinstance(value, Mapping) else value or ()
            try:
                texts: Any = tuple(sorted((str(k), str(v)) for k, v in items))
            except (TypeError, ValueError):
                raise SettingError(f"{name} must map names to texts; got {value!r}") from None
            object.__setattr__(self, name, texts)
        from .friction import mode as friction_mode

        object.__setattr__(self, "joint_friction", friction_mode(self.joint_friction))
        if self.wheel_model not in WHEEL_MODELS:
            raise SettingError(
                f"wheel model must be one of {', '.join(WHEEL_MODELS)}; got {self.wheel_model!r}"
            )

    @property
    def radius(self) -> float | dict[str, float] | None:
        """``wheel_radius`` as :func:`nhmf.bases.classify` takes it."""
        r = self.wheel_radius
        return dict(r) if isinstance(r, tuple) else r


@dataclass(frozen=True, eq=False)
class Robot:
    """A URDF mobile base as nhmf uses it (module docstring); built by :func:`read_robot`."""

    given: str
    """The robot as the user named it (a path, a robot name or ``PACKAGE:NAME``)."""
    path: Path
    """The URDF file it names."""
    sha256: str
    """The SHA-256 of that file's bytes (a ``config.toml`` checks it on repeat)."""
    description: Any
    """The parsed file (:class:`nhmf.urdf.UrdfDescription`)."""
    classification: Any
    """Every candidate wheel's role and the base's kind (:class:`nhmf.bases.Classification`)."""
    geometry: Any
    """:class:`nhmf.diffdrive.DiffDriveGeometry` or :class:`nhmf.carlike.CarGeometry`."""
    model: Any
    """The plant's dynamic model on the planar base (:class:`nhmf.model.PlanarBaseModel`;
    with the joint friction unless ``joint_friction="ignore"``)."""
    constraints: Any
    """J(q), R(q) of the base's rolling constraints (eqs. (1)–(2))."""
    options: RobotOptions
    system: Any = field(default=None, repr=False)
    """Car-like bases: the symbolic :class:`nhmf.systems.System` (kinematics and chain)."""
    law_model: Any = field(default=None, repr=False)
    """The controller's model: :attr:`model`, or (``joint_friction="hide"``) the model
    without the joint friction (None: :attr:`model`)."""
    friction_info: dict[str, Any] = field(default_factory=dict, repr=False)
    """What a run records of the joint friction (``meta["joint_friction"]``)."""
    arm: tuple[Any, ...] = ()
    """The free arm joints (:class:`nhmf.arm.ArmJoint`, in q's order after the base)."""

    @property
    def name(self) -> str:
        return str(self.description.name)

    @property
    def kind(self) -> str:
        """``differential``, ``skid-steer`` or ``car-like``."""
        return str(self.geometry.kind)

    @property
    def wheel_model(self) -> str:
        return self.options.wheel_model

    @property
    def scenario(self) -> Scenario:
        """The defaults of a run on this base (radius, speed, start offset, gains)."""
        return URDF_CAR_SCENARIO if self.kind == "car-like" else URDF_SCENARIO

    def torque_limits(self) -> tuple[float, ...] | None:
        """The actuators' ``<limit effort>`` [N m] when every one has a limit > 0, else None
        (differential: per wheel; skid-steer: per side, the sum; car-like: drive, steering)."""
        effort = tuple(self.geometry.effort) + tuple(a.effort for a in self.arm)
        if all(e is not None and e > 0 for e in effort):
            return tuple(float(e) for e in effort if e is not None)
        return None

    def actuators(self) -> list[str]:
        """The names of τ's entries."""
        geom = self.geometry
        if geom.kind == "car-like":
            drive = ", ".join(w.joint for w in geom.drive)
            return [f"drive torque over {drive} [N m]", f"{geom.steering[0]} torque [N m]"]
        arm = [
            f"{a.name} {'force [N]' if a.type == 'prismatic' else 'torque [N m]'}" for a in self.arm
        ]
        if geom.kind == "skid-steer":
            return [
                f"{side} side torque, split over {', '.join(joints)} [N m]"
                for side, joints in zip(("left", "right"), geom.sides, strict=True)
            ] + arm
        return [f"{geom.left.joint} torque [N m]", f"{geom.right.joint} torque [N m]", *arm]

    def wheels_meta(self) -> dict[str, Any]:
        """What a run records of the base's geometry (``meta["wheels"]``)."""
        geom = self.geometry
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

    def setup(
        self,
        trajectory: str | PathSamples = "circle",
        *,
        radius: float | None = None,
        speed: float | None = None,
        t_end: float | None = None,
        gains: Any = None,
        controller: str = "robust",
        arm_trajectory: Any = "hold",
    ) -> Setup:
        """The closed-loop problem on this base (module docstring): ``radius`` [m] and
        ``speed`` [m/s] of a named trajectory (default: :attr:`scenario`'s), the horizon
        ``t_end`` [s] (default: a sampled path's last sample, else the scenario's 40 s,
        :func:`nhmf.scenario.horizon`), ``gains`` (default: the scenario's, with K_e =
        5·D(0), a nominal β₀ = the model's β, ρ = 0.2‖β₀‖ and ε = max(20, ρ),
        :func:`nhmf.scenario.urdf_gains`; with an arm :func:`nhmf.scenario.arm_gains`: K_e's
        arm block c_a·D_aa, ρ relative per parameter, and the adaptive law's Γ =
        :data:`nhmf.scenario.ARM_GAMMA`; a mapping changes only the gains it names,
        :func:`nhmf.controller.resolve_gains`) and the ``controller``
        (:func:`nhmf.baselines.make_controller`: robust, adaptive, computed-torque, pd).
        A robot with an arm (:attr:`arm`) follows ``arm_trajectory`` with it (``hold``,
        ``sine``, a CSV path or an :class:`nhmf.arm.ArmMotion`; :mod:`nhmf.arm`), under
        the same controller kind over base and arm (:func:`nhmf.arm.make_arm_controller`).

        A car-like base's desired path is checked on the whole horizon before any work:
        the steering joint's limits, and the chart |ψ| < π/2, |φ| < π/2 of its chained
        form."""
        from .baselines import make_controller, pd_gains
        from .controller import resolve_gains

        motion = None
        if self.arm:
            from .arm import ArmMotion, arm_motion

            motion = (
                arm_trajectory
                if isinstance(arm_trajectory, ArmMotion)
                else arm_motion(arm_trajectory, self.arm)
            )
        elif arm_trajectory != "hold":
            raise SettingError(
                f"{self.name} is read without an arm: {option('arm_trajectory')} needs {option('arm')}"
            )

        if not isinstance(trajectory, PathSamples) and trajectory not in URDF_TRAJECTORIES:
            raise SettingError(
                f"unknown trajectory {trajectory!r}; valid: {', '.join(URDF_TRAJECTORIES)}"
            )
        sc = self.scenario
        R = sc.radius if radius is None else _checks.positive(radius, "radius")
        v = sc.speed if speed is None else _checks.positive(speed, "speed")
        t_end = horizon(trajectory, t_end, sc)
        if self.kind == "car-like":
            from . import carlike

            chained = self.system.chained
            traj = make_trajectory(self.system, trajectory, radius=R, speed=v, t_end=t_end)
            grid = np.linspace(0.0, t_end, 201)
            q_d = [np.asarray(traj.at(t).q, dtype=float) for t in grid]
            phi_max = max(abs(float(q[3]) * self.geometry.steer_sign) for q in q_d)
            where = f"the {trajectory_label(trajectory)} of {t_end:g} s"
            carlike.steering_check(self.geometry, phi_max, where=where)
            _chart_check(chained, grid, q_d, self.model.n, where)
        elif isinstance(trajectory, PathSamples):
            chained, traj = _sampled_unicycle(self.geometry, trajectory, t_end)
        else:
            from .diffdrive import UnicycleChainedForm

            chained = UnicycleChainedForm(self.geometry, chart=URDF_TRAJECTORIES[trajectory])
            if trajectory == "figure-eight":
                traj = switched_figure_eight(chained, self.constraints, R, v, t_end)
            else:
                traj = _unicycle_trajectory(trajectory, chained, R, v, t_end)
        law = self.law_model if self.law_model is not None else self.model
        basis, beta0 = friction_basis(law)
        rigid = law if law.joint_friction is None else law.with_joint_friction(None)
        # ρ from the inertial parameters (friction_basis)
        default = urdf_gains(sc, rigid)
        beta = law.beta if basis is None else beta0
        if motion is not None:
            from .arm import make_arm_controller, relative_basis
            from .switching import arm_trajectory

            basis, beta = relative_basis(law)  # ρ relative per parameter (arm.relative_basis)
            default = arm_gains(sc, rigid, self.arm)  # K_e's arm block, ρ, ε
            traj = arm_trajectory(traj, motion)
            g = resolve_gains(default, gains)
            ctrl = make_arm_controller(
                controller, law, self.constraints, chained, g, basis=basis, beta0=beta,
                pd=pd_gains(rigid), gamma=ARM_GAMMA,
            )  # fmt: skip
        else:
            g = resolve_gains(default, gains)
            ctrl = make_controller(
                controller, law, self.constraints, chained, g, basis=basis, beta0=beta,
                pd=pd_gains(rigid),
            )  # fmt: skip
        return Setup(
            robot=self,
            chained=chained,
            trajectory=traj,
            controller=ctrl,
            t_end=t_end,
            radius=R,
            speed=v,
            label=trajectory_label(trajectory),
        )


@dataclass(frozen=True, eq=False)
class Setup:
    """A :class:`Robot` on a trajectory: chained form, trajectory, controller and start
    (:meth:`Robot.setup`)."""

    robot: Robot
    chained: Any
    """The chained form (eq. (9)) in the chart that holds the trajectory."""
    trajectory: Trajectory
    controller: Any
    """The robust motion/force law of eqs. (15)–(19) with the scenario's gains."""
    radius: float
    """The named trajectory's radius [m]."""
    speed: float
    """The named trajectory's speed [m/s]."""
    label: str
    """The trajectory's name as results record it (a sampled path: its file)."""
    t_end: float = 40.0
    """The horizon [s] the trajectory was built and checked for."""

    @property
    def model(self) -> Any:
        return self.robot.model

    @property
    def constraints(self) -> Any:
        return self.robot.constraints

    @property
    def geometry(self) -> Any:
        return self.robot.geometry

    @property
    def description(self) -> Any:
        return self.robot.description

    @property
    def scenario(self) -> Scenario:
        return self.robot.scenario

    def start(self, offset: Any = None) -> tuple[np.ndarray, np.ndarray]:
        """(q₀, q̇₀): q_d(0) + ``offset`` (x, y, θ, and the steering angle of a car-like
        base; default the scenario's), moving with the desired chained velocity."""
        model, traj = self.robot.model, self.trajectory
        des0: Any = traj.at(0.0)
        k = len(des0.y) if not self.robot.arm else len(des0.q) - len(self.robot.arm)
        names = "(x, y, theta)" if k == 3 else "(x, y, theta, steering)"
        off = _checks.vector(
            self.scenario.offset if offset is None else offset, k, f"offset {names}"
        )
        q0 = np.zeros(model.n)
        q0[:k] = des0.q[:k] + off
        if self.robot.arm:  # the arm on its desired motion (its own error starts at 0)
            cons = self.robot.constraints
            q0[k:] = des0.qa
            check_start(self.chained, q0[:k], des0)
            qdot0 = np.concatenate(
                [moving_start(cons.base, self.chained, q0[:k], des0), des0.qa_dot]
            )
            return q0, qdot0
        check_start(self.chained, q0, des0)
        return q0, moving_start(self.robot.constraints, self.chained, q0, des0)

    def meta(self) -> dict[str, Any]:
        """What a run on this set-up records of it (``Results.meta``)."""
        robot, model = self.robot, self.robot.model
        from .baselines import controller_kind_of, controller_label
        from .results import coordinate_units

        return {
            "robot": str(model.source),
            "robot_given": robot.given,
            "robot_sha256": robot.sha256,
            "system": model.name,
            "n": model.n,
            "controller": controller_label(self.controller, f"n = {self.chained.n} chain"),
            "controller_kind": controller_kind_of(self.controller),
            "trajectory": self.label,
            "trajectory_parameters": {"radius": self.radius, "speed": self.speed},
            "chart": self.chained.chart,
            "wheel_model": robot.wheel_model,
            "wheels": robot.wheels_meta(),
            "coordinates": list(model.coordinate_names),
            "coordinate_units": coordinate_units(model),
            "locked": model.locked,
            "actuators": robot.actuators(),
            "package_dirs": list(robot.options.package_dirs) or None,
            "joint_friction": robot.friction_info,
            **({"arm": self.arm_meta()} if robot.arm else {}),
        }

    def arm_meta(self) -> dict[str, Any]:
        """What a run records of the arm (``meta["arm"]``): its joints, their coordinates
        in q, limits, efforts, reference pose, the desired motion and the gain k_a."""
        robot = self.robot
        motion = self.trajectory.motion  # type: ignore[attr-defined]
        return {
            "joints": [a.name for a in robot.arm],
            "index": [a.index for a in robot.arm],
            "type": [a.type for a in robot.arm],
            "lower": [a.lower for a in robot.arm],
            "upper": [a.upper for a in robot.arm],
            "effort": [a.effort for a in robot.arm],
            "reference": [a.reference for a in robot.arm],
            "trajectory": motion.label,
            "sine_frequency": motion.frequency if motion.kind == "sine" else None,
            "sine_stroke": None if motion.stroke is None else motion.stroke.tolist(),
            "k_arm": self.controller.gains.k_arm,
            # how the run was stepped: nhmf.simulate.simulate replaces it ("compiled: …" or
            # "per-step Python: why"); a plant that does not say keeps this
            "loop": "not recorded by the plant that ran it",
        }


def read_robot(
    robot: str | Path | Robot,
    options: RobotOptions | None = None,
    *,
    wheels: Sequence[str] | None = None,
    wheel_radius: float | Mapping[str, float] | None = None,
    track_scale: float = 1.0,
    package_dirs: Sequence[str] | None = None,
    lock: Mapping[str, float] | None = None,
    wheel_model: str = "massless",
    roles: Mapping[str, str] | None = None,
    xacro_args: Mapping[str, str] | None = None,
    joint_friction: str = "model",
    arm: Sequence[str] | str = (),
) -> Robot:
    """Read the URDF mobile base ``robot`` (a path, a robot name such as ``"tiago"``, or
    ``PACKAGE:NAME``) once into a :class:`Robot` (module docstring).

    The options are those of :class:`RobotOptions` (give either ``options`` or the
    keywords).  Every moving joint that is not a driven wheel (or, car-like, the steering
    joint) or named in ``arm`` (:mod:`nhmf.arm`) is locked (at ``lock``'s values, else 0);
    with ``wheel_model="massless"`` the
    wheels are locked too.  A :class:`Robot` given as ``robot`` is returned as it is.

    Raises
    ------
    RobotFileNotFoundError, UrdfError
        A missing or unreadable file.
    NotDifferentialDriveError, UnsupportedBaseError
        Wheels that do not form a base nhmf can drive (the message says why).
    SettingError
        An option out of its range, or one that does not apply to the base's kind.
    """
    if isinstance(robot, Robot):
        return robot
    if options is None:
        options = RobotOptions(
            wheels=None if wheels is None else tuple(wheels),  # type: ignore[arg-type]
            wheel_radius=wheel_radius,  # type: ignore[arg-type]
            track_scale=track_scale,
            package_dirs=tuple(package_dirs or ()),
            lock=lock,  # type: ignore[arg-type]
            wheel_model=wheel_model,
            roles=roles,  # type: ignore[arg-type]
            xacro_args=xacro_args,  # type: ignore[arg-type]
            joint_friction=joint_friction,
            arm=arm,  # type: ignore[arg-type]
        )
    from .bases import classify
    from .robots import resolve
    from .urdf import read_urdf

    path = resolve(robot)
    desc = read_urdf(path, xacro_args=dict(options.xacro_args) or None)
    sha = hashlib.sha256(Path(path).read_bytes()).hexdigest()
    dirs = list(options.package_dirs) or None
    cls, _ = classify(
        desc,
        wheels=options.wheels,
        radius=options.radius,
        package_dirs=dirs,
        roles=dict(options.roles) or None,
    )
    read = _car if cls.kind == "car-like" else _diffdrive
    return read(
        given=str(robot),
        path=Path(path),
        sha256=sha,
        description=desc,
        classification=cls,
        options=options,
    )


def _car(
    *, given: str, path: Path, sha256: str, description: Any, classification: Any,
    options: RobotOptions,
) -> Robot:  # fmt: skip
    """A car-like base (:mod:`nhmf.carlike`, n = 4: x, y, θ and the steering angle)."""
    from . import carlike, systems
    from .model import load

    desc = description
    if options.arm:
        raise SettingError(
            f"{desc.name} is a car-like base: {option('arm')} applies to differential and "
            "skid-steer bases"
        )
    if options.wheel_model != "massless":
        raise SettingError(
            f"{desc.name} is a car-like base: only the massless wheel model applies "
            f"(drop {option('wheel_model')} full)"
        )
    geom = carlike.detect(desc, radius=options.radius, classification=classification)
    _warn_limited_wheels(desc, [w.joint for w in geom.drive])
    model = load(desc, keep=[geom.steering[0]], lock=dict(options.lock) or None)
    spec = carlike.spec(geom, desc.name)
    system = systems.System(
        spec=spec,
        constraints=systems.SymbolicConstraints(spec),
        chained=systems.SymbolicChainedForm(spec),
    )
    return Robot(
        given=given, path=path, sha256=sha256, description=desc,
        classification=classification, geometry=geom, model=model,
        constraints=system.constraints, options=options, system=system,
        friction_info=_car_friction(desc, geom, options.joint_friction),
    )  # fmt: skip


def _diffdrive(
    *, given: str, path: Path, sha256: str, description: Any, classification: Any,
    options: RobotOptions,
) -> Robot:  # fmt: skip
    """A differential-drive or skid-steer base (:mod:`nhmf.diffdrive`, the unicycle)."""
    from .diffdrive import DiffDriveConstraints, geometry
    from .model import load

    desc = description
    geom = geometry(desc, classification, radius=options.radius, track_scale=options.track_scale)
    if geom.kind == "skid-steer" and options.wheel_model == "full":
        raise SettingError(
            f"{desc.name} is a skid-steer base: only the massless wheel model applies (its "
            f"wheels skid when it turns); drop {option('wheel_model')} full"
        )
    _warn_limited_wheels(desc, geom.driven_joints)
    locks = dict(options.lock) or None
    if options.arm:
        return _with_arm(
            given=given, path=path, sha256=sha256, description=desc,
            classification=classification, options=options, geom=geom, locks=locks,
        )  # fmt: skip
    if options.wheel_model == "full":
        model = load(desc, keep=list(geom.wheel_joints), lock=locks)
        names = model.coordinate_names
        idx = (names.index(geom.left.joint), names.index(geom.right.joint))
    else:
        model = load(desc, keep=[], lock=locks)
        idx = (3, 4)
    cons = DiffDriveConstraints(geom, wheel_model=options.wheel_model, wheel_index=idx)
    plant, law, info = with_joint_friction(model, desc, geom, cons, options.joint_friction)
    return Robot(
        given=given, path=path, sha256=sha256, description=desc,
        classification=classification, geometry=geom, model=plant, constraints=cons,
        options=options, law_model=law, friction_info=info,
    )  # fmt: skip


def _with_arm(
    *, given: str, path: Path, sha256: str, description: Any, classification: Any,
    options: RobotOptions, geom: Any, locks: dict[str, float] | None,
) -> Robot:  # fmt: skip
    """A differential or skid-steer base carrying free arm joints (:mod:`nhmf.arm`):
    q = (x, y, θ, the arm joints), the massless wheel model."""
    from .arm import ArmConstraints, arm_joint_names, arm_joints, friction_columns
    from .diffdrive import DiffDriveConstraints
    from .model import load

    desc = description
    names = arm_joint_names(desc, classification, options.arm)
    if options.wheel_model != "massless":
        raise SettingError(
            f"{option('arm')} takes the massless wheel model (drop {option('wheel_model')} full)"
        )
    clash = sorted(set(names) & set(locks or {}))
    if clash:
        raise SettingError(f"joint {clash[0]!r} is both an arm joint and locked; drop one")
    model = load(desc, keep=names, lock=locks)
    joints = arm_joints(desc, names, model.coordinate_names)
    if [a.index for a in joints] != list(range(3, model.n)):  # pragma: no cover - load's order
        raise SettingError(f"the arm's coordinates are not q[3:] of {model.coordinate_names}")
    cons = ArmConstraints(DiffDriveConstraints(geom), len(joints))
    arm_columns, transmission = friction_columns(desc, cons, joints)
    plant, law, info = with_joint_friction(
        model, desc, geom, cons, options.joint_friction, transmission=transmission,
        extra_columns=arm_columns,
    )  # fmt: skip
    return Robot(
        given=given, path=path, sha256=sha256, description=desc,
        classification=classification, geometry=geom, model=plant, constraints=cons,
        options=options, law_model=law, friction_info=info, arm=joints,
    )  # fmt: skip


def with_joint_friction(
    model: Any, desc: Any, geom: Any, cons: Any, mode: str, *, transmission: Any = None,
    extra_columns: Sequence[Sequence[str]] = (),
) -> tuple[Any, Any, dict[str, Any]]:  # fmt: skip
    """(plant model, controller's model, what a run records) of a differential or
    skid-steer base under joint-friction ``mode`` (:data:`nhmf.friction.MODES`): the
    driven wheels' URDF ``<dynamics>`` behind the columns of B (a skid-steer side: the
    sum over its wheels), then ``extra_columns``' (the free arm joints',
    :func:`nhmf.arm.friction_columns`), :func:`nhmf.friction.from_urdf`."""
    from .friction import ARM_SIGN_VELOCITY, SIGN_VELOCITY, from_urdf

    columns = (
        [list(side) for side in geom.sides] if geom.sides[0] else [[j] for j in geom.wheel_joints]
    )
    columns += [list(c) for c in extra_columns]
    # an arm's light joints need the plant's implicit step (nhmf.friction, "Stiff joints")
    jf = from_urdf(
        desc, columns, cons if transmission is None else transmission,
        velocity=ARM_SIGN_VELOCITY if extra_columns else SIGN_VELOCITY,
        implicit=bool(extra_columns), dry_rate="reference" if extra_columns else "measured",
    )  # fmt: skip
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

    so ρ = 0.2‖β_in‖ (:func:`nhmf.scenario.urdf_gains` of the model without friction)
    allows each c_j an error of 0.2 c_j along its own axis, as the masses' 20 % (a zero
    coefficient gets a zero column: it is known).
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
            stacklevel=4,
        )
    return {"mode": "not modelled" if have else "none"}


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
                stacklevel=4,
            )


def _chart_check(chained: Any, grid: Any, q_d: Sequence[np.ndarray], n: int, where: str) -> None:
    """Refuse, with the first time, a desired path that leaves the chart of ``chained``
    (q_d padded with zeros to the model's n coordinates, as :meth:`Setup.start` does)."""
    from .errors import ChartError

    for t, q in zip(grid, q_d, strict=True):
        full = np.zeros(n)
        full[: len(q)] = q
        try:
            chained.check_chart(full)
        except ChartError:
            raise ChartError(
                f"{where} leaves the chart of the chained form ({chained.chart}) at t = "
                f"{t:.4g} s (q_d = {np.round(q, 4).tolist()}): use a larger --radius, a "
                "slower --speed, a shorter --t-end or another trajectory"
            ) from None


def _sampled_unicycle(geom: Any, path: PathSamples, t_end: float) -> tuple[Any, Trajectory]:
    """A sampled path on a differential drive: the ``forward`` chart (y₁ = x) when the path
    keeps moving along ±x, else the ``heading`` chart (y₁ = ψ) when it keeps turning one
    way, else the forward chart re-anchored along the path (:mod:`nhmf.switching`), which
    holds any path that keeps moving forward; one that stops or reverses is refused at
    its first such time, with the place."""
    from .diffdrive import UnicycleChainedForm

    for chart in ("forward", "heading"):
        chained = UnicycleChainedForm(geom, chart=chart)
        try:
            return chained, FlatTrajectory.from_samples(path, chained=chained, t_end=t_end)
        except TrajectoryError:
            pass
    chained = UnicycleChainedForm(geom, chart="forward")
    return chained, switched_samples(path, chained, t_end)


def _unicycle_trajectory(name: str, chained: Any, R: float, v: float, t_end: float) -> Trajectory:
    import sympy as sp

    t = sp.Symbol("t", real=True)
    if name == "circle":  # heading chart: y_d = (ωt, R, 0), the paper's eq. (39) form
        return FlatTrajectory(v / R * t, sp.Float(R), t, n=3, chained=chained, name="circle")
    x = v * t
    y = sp.Float(1.0) * (1 + sp.tanh((x - v * t_end / 3) / 2))
    return FlatTrajectory(x, y, t, n=3, chained=chained, name="lane-change")

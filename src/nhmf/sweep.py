r"""Robustness sweeps: N sampled plants × every controller, on local processes or Dask.

A sweep draws N inertial parameter sets (seeded) in :class:`nhmf.uncertainty.ParameterRanges`,
and runs each with every controller of :class:`ControllerKind` on the same trajectory,
initial state and force loop, recording :class:`nhmf.metrics.Metrics`.  Runs are
independent: the same seed gives the same rows whether they run in this process, on a
local process pool, or on a Dask cluster (only the wall time differs).

Systems (:data:`SYSTEMS`):

- ``paper`` — Sec. IV: the trolley on the circle, λ_d = 10, generalized forces; the
  paper's ρ = 1 without a nominal model; ranges m ∈ [0.05, 0.7] kg and I_o ∈ [0.05, 0.7]
  kg m², the box ρ = 1 covers (the bound is 0.7√2 ≈ 0.99).  ``trajectory="exciting"``
  varies speed and radius (y_d1 = t − (0.5/0.7) cos 0.7t, y_d2 = 2 + 0.3 sin 1.3t) so
  that the adaptive law can identify [m, I_o].
  ``trolley`` is the same sweep (the trolley's ``nhmf run`` set-up is the paper's).
- the other built-in systems of :mod:`nhmf.systems` (``knife-edge``, ``car``,
  ``tractor-trailer``, ``tractor-2-trailers``, ``tractor-3-trailers``, ``chain-3`` …
  ``chain-8``): the ``nhmf run`` set-up (its trajectory, offset, gains, λ_d and
  generalized forces), every body of its URDF scaled by a factor in ``scale`` (default
  [0.7, 1.3]); ρ is the guaranteed bound on ‖β − β₀‖ over that box, β₀ the URDF's β.
- any URDF differential drive (``diffdrive``, ``tiago``, a path): the ``nhmf run`` set-up
  (1 m circle, wheel torques saturated at the URDF's efforts), every body's parameters
  scaled by a factor in [0.7, 1.3]; ρ is the guaranteed bound on ‖β − β₀‖ over that box.

Controllers: ``robust`` (eqs. (15)–(19)), ``adaptive`` (Remark 4, β̂(0) = β₀, projected on
the β box), ``computed-torque`` and ``kinematic-pd`` (:mod:`nhmf.baselines`).
"""

from __future__ import annotations

import csv
import functools
import io
import itertools
import json
import math
import operator
import os
import sys
import time
import warnings
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import BrokenExecutor, CancelledError
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from . import _checks, _files
from .baselines import (
    ALL_CONTROLLERS,
    PAPER_PD_GAINS,
    ControllerKind,
    controller_kind,
    pd_gains,
)
from .errors import (
    MissingExtraError,
    ResumeMismatchError,
    SchedulerError,
    SettingError,
    SimulationDivergedError,
    SweepInterrupted,
)
from .metrics import COLUMNS, CONVERGED_TOL, SETTLE_TOL, Metrics, compute
from .robots import BUILTIN_SYSTEMS
from .simulate import Integrator, choice

#: systems a sweep knows besides URDF bases: the paper's, and every built-in system
#: (:data:`nhmf.robots.BUILTIN_SYSTEMS`, a list that imports nothing heavy)
SYSTEMS = ("paper", *BUILTIN_SYSTEMS)
#: systems whose sweep is the paper's (Sec. IV ranges, no nominal model)
PAPER_SYSTEMS = ("paper", "trolley")
PAPER_TRAJECTORIES = ("circle", "exciting")
#: per-body scale range of URDF bases
DEFAULT_SCALE = (0.7, 1.3)


@dataclass(frozen=True)
class SweepSpec:
    """What to sweep (hashable and picklable: workers rebuild the problem from it).

    ``rho``: the robust law's ρ (None: the paper's 1 for ``paper``, the ranges' guaranteed
    bound otherwise; a smaller value than the bound warns :class:`RhoBoundWarning`);
    ``gamma``: Γ of the adaptive law (scalar, > 0); ``scale``: (lower, upper) per-body
    scale range of URDF bases (None: 0.7, 1.3; not for ``paper``, whose ranges are the
    paper's); ``controllers``: names or one comma-separated string; tolerances as in
    :func:`nhmf.metrics.compute`.
    """

    system: str = "paper"
    samples: int = 20
    seed: int = 0
    controllers: tuple[str, ...] = ALL_CONTROLLERS
    trajectory: str = "circle"
    t_end: float | None = None
    """Horizon [s]; None: 10 for ``paper``, 30 for URDF bases (they settle more slowly)."""
    dt: float = 1e-3
    integrator: str = "semi-implicit"
    rho: float | None = None
    gamma: float | None = None
    """Γ of the adaptive law (None: 1, or :data:`nhmf.scenario.ARM_GAMMA` with an arm)."""
    scale: tuple[float, float] | None = None
    wheels: tuple[str, str] | None = None
    """URDF bases: the two driven wheels (:func:`nhmf.run.build_urdf_base`)."""
    wheel_radius: float | None = None
    track_scale: float = 1.0
    package_dirs: tuple[str, ...] = ()
    roles: tuple[tuple[str, str], ...] = ()
    """URDF bases: role overrides, (joint, role) pairs (:func:`nhmf.bases.classify`)."""
    xacro_args: tuple[tuple[str, str], ...] = ()
    """URDF bases: values for a ``.xacro`` file's ``<xacro:arg>`` declarations."""
    settle_tol: float = SETTLE_TOL
    converged_tol: float = CONVERGED_TOL
    plant: str = "nhmf"
    """``nhmf`` (nhmf's plant, sampled inertial parameters) or ``mujoco`` (MuJoCo's contact
    physics with the URDF's parameters: the samples are ``samples`` friction coefficients
    spaced geometrically over ``friction``, :mod:`nhmf.plants.mujoco`)."""
    friction: tuple[float, float] = (0.05, 1.5)
    """``plant="mujoco"``: the (lowest, highest) wheel–ground friction coefficient."""
    gains: tuple[tuple[str, Any], ...] = ()
    """Gains changed by name, (name, value) pairs (``(("k0", 2.0),)``, ``--gain k0=2``);
    the others keep the system's own (:func:`nhmf.controller.resolve_gains`); ρ is
    :attr:`rho`."""
    offset: tuple[float, ...] | None = None
    """The start off the path, q(0) = q_d(0) + offset (x [m], y [m], θ [rad], …; None:
    the system's own, as ``nhmf run``)."""
    conditions: tuple[tuple[str, Any], ...] = ()
    """A loop like a robot's for every run: :class:`nhmf.conditions.Conditions` keywords
    as (name, value) pairs (its ``seed`` is the sweep's)."""
    sweep_condition: str | None = None
    """Sweep one loop condition (one of :data:`SWEEPABLE`) instead of the plant's
    parameters: the samples are ``sweep_values`` on the nominal plant."""
    sweep_values: tuple[float, ...] = ()
    """The swept condition's values (``samples`` becomes their number)."""
    arm: tuple[str, ...] = ()
    """URDF bases: free arm joints moved along :attr:`arm_trajectory` under the same law
    (:mod:`nhmf.arm`; ``("all",)``: every actuated non-wheel joint); their bodies are
    scaled with the base's, and the robust law's ρ is the bound in
    :func:`nhmf.arm.relative_basis`'s coordinates."""
    arm_trajectory: str = "hold"
    """With :attr:`arm`: ``hold``, ``sine`` or a CSV file (:func:`nhmf.arm.arm_motion`)."""
    payload: float = 0.0
    """With :attr:`arm`: the largest unknown payload [kg], a point mass drawn in
    [0, payload] at the centre of mass of the last arm joint's body (the hand, with what
    is locked below it), which the controllers' model does not have
    (:class:`nhmf.uncertainty.Payload`); 0: none."""

    def __post_init__(self) -> None:
        self._check_conditions()
        self._check_arm()
        if not isinstance(self.system, str) or not self.system:
            raise SettingError(f"system must be a name or a URDF path, got {self.system!r}")
        if isinstance(self.samples, bool) or not isinstance(self.samples, int) or self.samples < 1:
            raise SettingError(f"samples must be an integer >= 1, got {self.samples!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise SettingError(f"seed must be an integer >= 0, got {self.seed!r}")
        raw = self.controllers
        kinds = tuple(raw.split(",")) if isinstance(raw, str) else tuple(raw)
        if not kinds:
            raise SettingError(
                f"controllers must not be empty; valid: {', '.join(ALL_CONTROLLERS)}"
            )
        kinds = tuple(controller_kind(k).value for k in kinds)
        if len(set(kinds)) != len(kinds):
            raise SettingError(f"controllers repeat an entry: {list(kinds)}")
        object.__setattr__(self, "controllers", kinds)
        paper = self.system in PAPER_SYSTEMS
        if not isinstance(self.trajectory, str) or not self.trajectory:
            raise SettingError(f"trajectory must be a name or a CSV file, got {self.trajectory!r}")
        t_end = self.t_end
        if _is_csv(self.trajectory):  # read (and checked) before any work
            path = Path(self.trajectory).expanduser().resolve()
            object.__setattr__(self, "trajectory", str(path))
            if t_end is None:  # as nhmf run: to the path's last sample
                t_end = _path_samples(str(path)).duration
        t_end = (10.0 if paper else 30.0) if t_end is None else t_end
        object.__setattr__(self, "t_end", _checks.positive(t_end, "t_end"))
        object.__setattr__(self, "dt", _checks.positive(self.dt, "dt"))
        object.__setattr__(
            self, "integrator", choice(Integrator, self.integrator, "integrator").value
        )
        if self.rho is not None:
            object.__setattr__(self, "rho", _checks.positive(self.rho, "rho", allow_zero=True))
        if self.gamma is None:
            from .scenario import ARM_GAMMA

            object.__setattr__(self, "gamma", ARM_GAMMA if self.arm else 1.0)
        object.__setattr__(self, "gamma", _checks.positive(self.gamma, "gamma"))
        if self.scale is not None:
            if paper:
                raise SettingError(
                    f"scale applies to URDF bases and the other built-in systems, not to "
                    f"{self.system!r}: the paper's sweep samples m and I_o in its ranges"
                )
            if isinstance(self.scale, (str, bytes)) or len(tuple(self.scale)) != 2:
                raise SettingError(f"scale must be a (lower, upper) pair, got {self.scale!r}")
            lo, hi = (_checks.positive(x, "scale") for x in self.scale)
            if lo > hi:
                raise SettingError(f"scale: lower {lo:g} > upper {hi:g}")
            object.__setattr__(self, "scale", (lo, hi))
        if self.wheels is not None:
            if isinstance(self.wheels, str) or len(tuple(self.wheels)) != 2:
                raise SettingError(f"wheels must be two joint names, got {self.wheels!r}")
            object.__setattr__(self, "wheels", tuple(str(w) for w in self.wheels))
        if self.wheel_radius is not None:
            object.__setattr__(
                self, "wheel_radius", _checks.positive(self.wheel_radius, "wheel_radius")
            )
        object.__setattr__(self, "track_scale", _checks.positive(self.track_scale, "track_scale"))
        if isinstance(self.package_dirs, str):
            raise SettingError(
                f"package_dirs must be a sequence of folders, got {self.package_dirs!r}"
            )
        object.__setattr__(self, "package_dirs", tuple(str(d) for d in self.package_dirs))
        for name in ("roles", "xacro_args"):  # pairs (a config gives lists of two)
            value = getattr(self, name)
            items = value.items() if isinstance(value, dict) else value
            try:
                pairs = tuple(sorted((str(k), str(v)) for k, v in items))
            except (TypeError, ValueError):
                raise SettingError(f"{name} must be (name, value) pairs, got {value!r}") from None
            object.__setattr__(self, name, pairs)
        object.__setattr__(self, "settle_tol", _checks.positive(self.settle_tol, "settle_tol"))
        object.__setattr__(
            self, "converged_tol", _checks.positive(self.converged_tol, "converged_tol")
        )
        from .plants import PLANTS

        if self.plant not in PLANTS:
            raise SettingError(f"plant must be one of {', '.join(PLANTS)}; got {self.plant!r}")
        if isinstance(self.friction, (str, bytes)) or len(tuple(self.friction)) != 2:
            raise SettingError(f"friction must be a (lowest, highest) pair, got {self.friction!r}")
        lo_mu, hi_mu = (_checks.positive(x, "friction") for x in self.friction)
        if lo_mu > hi_mu:
            raise SettingError(f"friction: lowest {lo_mu:g} > highest {hi_mu:g}")
        object.__setattr__(self, "friction", (lo_mu, hi_mu))
        if self.plant == "mujoco":
            from .plants.mujoco import MujocoSettings, substeps

            if paper or self.system in BUILTIN_SYSTEMS:
                raise SettingError(
                    "plant='mujoco' sweeps URDF differential drives (e.g. tiago, diffdrive); "
                    f"the {self.system!r} sweep samples its bodies on nhmf's plant"
                )
            if self.scale is not None:
                raise SettingError(
                    "scale applies to plant='nhmf'; on MuJoCo the URDF's parameters are the "
                    "plant's and the friction coefficient is swept"
                )
            for mu in (lo_mu, hi_mu):
                substeps(self.dt, MujocoSettings(friction=mu))
        object.__setattr__(self, "gains", _gain_pairs(self.gains))
        if self.offset is not None:
            if isinstance(self.offset, (str, bytes)) or not hasattr(self.offset, "__len__"):
                raise SettingError(f"offset must be a sequence of numbers, got {self.offset!r}")
            off = _checks.vector(self.offset, len(self.offset), "offset")
            object.__setattr__(self, "offset", tuple(float(x) for x in off))
        if paper and self.trajectory not in PAPER_TRAJECTORIES and not _is_csv(self.trajectory):
            raise SettingError(
                f"trajectory for {self.system!r} must be one of {', '.join(PAPER_TRAJECTORIES)}, "
                f"or a CSV file (t,x,y[,theta]); got {self.trajectory!r}"
            )
        self.check_conditions()

    def _check_arm(self) -> None:
        """``arm``, ``arm_trajectory`` and ``payload`` (one line each, before any work; the
        joints themselves are checked when the robot is read)."""
        arm = self.arm
        if isinstance(arm, str):
            arm = tuple(a.strip() for a in arm.split(",") if a.strip())
        if isinstance(arm, list):
            arm = tuple(arm)
        if not isinstance(arm, tuple) or not all(isinstance(a, str) and a for a in arm):
            raise SettingError(f"arm names joints (or 'all'); got {self.arm!r}")
        object.__setattr__(self, "arm", arm)
        if not isinstance(self.arm_trajectory, str) or not self.arm_trajectory:
            raise SettingError(
                f"arm_trajectory must be hold, sine or a CSV file, got {self.arm_trajectory!r}"
            )
        if isinstance(self.payload, bool):
            raise SettingError(f"payload must be a mass in kg, got {self.payload!r}")
        object.__setattr__(
            self, "payload", _checks.positive(self.payload, "payload [kg]", allow_zero=True)
        )
        if not arm:
            if self.arm_trajectory != "hold" or self.payload > 0:
                given = "arm_trajectory" if self.arm_trajectory != "hold" else "payload"
                raise SettingError(f"{given} needs an arm (arm=JOINT,... ; --arm)")
            return
        if self.system in PAPER_SYSTEMS or self.system in BUILTIN_SYSTEMS:
            raise SettingError(
                f"arm applies to URDF bases (e.g. tiago), not to the built-in {self.system!r}"
            )
        if self.plant != "nhmf":
            raise SettingError("an arm sweeps on plant='nhmf' (nhmf's plant) only")
        from .arm import ARM_TRAJECTORIES

        text = self.arm_trajectory
        if text not in ARM_TRAJECTORIES:
            path = Path(text).expanduser()
            if not path.is_file():
                raise SettingError(
                    f"arm_trajectory must be one of {', '.join(ARM_TRAJECTORIES)} or a CSV file "
                    f"that exists; got {text!r}"
                )
            object.__setattr__(self, "arm_trajectory", str(path.resolve()))

    @property
    def adaptation_gain(self) -> float:
        """The resolved Γ of the adaptive law (× I)."""
        return float(self.gamma)  # type: ignore[arg-type]  # set in __post_init__

    @property
    def horizon(self) -> float:
        """The resolved horizon t_end [s]."""
        return float(self.t_end)  # type: ignore[arg-type]  # set in __post_init__

    @property
    def gain_changes(self) -> dict[str, Any] | None:
        """:attr:`gains` as a mapping (None: none changed)."""
        return dict(self.gains) or None

    # -------------------------------------------- a loop like a robot's (issue #26)
    def _check_conditions(self) -> None:
        """``conditions``, ``sweep_condition`` and ``sweep_values`` checked (each value's
        schedule against dt and t_end too: one line, before any work)."""
        value = self.conditions
        items = value.items() if isinstance(value, dict) else value
        try:
            pairs = tuple(sorted((str(k), v) for k, v in items))
        except (TypeError, ValueError):
            raise SettingError(f"conditions must be (name, value) pairs, got {value!r}") from None
        object.__setattr__(self, "conditions", pairs)  # (MuJoCo's too: every friction's run)
        if isinstance(self.sweep_values, list):  # (a config.toml gives a list)
            object.__setattr__(self, "sweep_values", tuple(self.sweep_values))
        name = self.sweep_condition
        if name is None:
            if self.sweep_values:
                raise SettingError("sweep_values need a sweep_condition")
            return
        if name not in SWEEPABLE:
            raise SettingError(
                f"sweep_condition must be one of {', '.join(SWEEPABLE)}; got {name!r}"
            )
        if isinstance(self.sweep_values, (str, bytes)) or not len(tuple(self.sweep_values)):
            raise SettingError(
                f"sweep_values must be one or more numbers, got {self.sweep_values!r}"
            )
        values = tuple(_checks.finite(v, name) for v in self.sweep_values)
        object.__setattr__(self, "sweep_values", values)
        object.__setattr__(self, "samples", len(values))
        if self.plant != "nhmf":
            raise SettingError("sweep_condition runs on plant='nhmf' (nhmf's plant) only")

    def loop_conditions(self, drawn: dict[str, Any] | None = None) -> Any:
        """The :class:`~nhmf.conditions.Conditions` of one run (the swept value from
        ``drawn``), or None: the ideal loop."""
        from .conditions import Conditions, Disturbance

        kw: dict[str, Any] = dict(self.conditions)
        name = self.sweep_condition
        if name is not None and drawn is not None and name in drawn:
            x = drawn[name]
            if name == "disturbance":
                base = kw.get("disturbance")
                base = Disturbance.parse(base) if isinstance(base, str) else base
                kind = "const" if base is None else base.kind
                freq = None if base is None else base.frequency
                kw["disturbance"] = Disturbance(kind, x, freq) if x > 0 else None
            elif name in ("control_delay", "encoder_ticks"):
                kw[name] = int(x) if name == "control_delay" or x > 0 else None
            else:
                kw[name] = x
        if not kw:
            return None
        cond = Conditions(**kw, seed=self.seed)
        return None if cond.ideal(self.dt) else cond

    def check_conditions(self) -> None:
        """Every run's conditions against dt and t_end (raises the first misfit)."""
        name = self.sweep_condition
        for v in self.sweep_values if name else (None,):
            cond = self.loop_conditions(None if v is None or name is None else {name: v})
            if cond is not None:
                cond.schedule(self.dt, self.horizon)


def _frozen_value(value: Any) -> Any:
    """A gain's value as a hashable one (a matrix: a tuple of rows)."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, (list, tuple)):
        return tuple(_frozen_value(v) for v in value)
    return value


def _gain_pairs(value: Any) -> tuple[tuple[str, Any], ...]:
    """The sweep's gain changes as sorted (name, value) pairs, checked as
    :meth:`nhmf.controller.Gains.replace` checks them (ρ: the sweep's own ``rho``)."""
    from .controller import Gains

    items = value.items() if isinstance(value, dict) else value
    try:
        pairs = {str(k): _frozen_value(v) for k, v in items}
    except (TypeError, ValueError):
        raise SettingError(f"gains must be (name, value) pairs, got {value!r}") from None
    if "rho" in pairs:
        raise SettingError("a sweep's rho is its own setting: give rho (--rho), not a gain")
    Gains().replace(**pairs)  # names (did-you-mean) and values, before any work
    return tuple(sorted(pairs.items()))


#: the loop conditions a sweep can sweep (``sweep_condition``): Conditions fields, with
#: ``disturbance`` its bound (the kind from ``conditions``, else const) and
#: ``control_delay`` in controller samples
SWEEPABLE = (
    "control_rate",
    "control_delay",
    "encoder_ticks",
    "state_noise",
    "force_noise",
    "disturbance",
)


@dataclass(frozen=True, eq=False)
class Problem:
    """The built pieces of a sweep: nominal model, kinematics, trajectory, ranges, gains."""

    model: Any
    constraints: Any
    chained: Any
    trajectory: Any
    ranges: Any
    gains: Any
    q0: np.ndarray
    qdot0: np.ndarray
    lambda_d: float
    basis: np.ndarray | None
    beta0: np.ndarray | None
    """Nominal β₀ of the robust law in the controller's coordinates (None: the paper's)."""
    rho: float
    rho_bound: float
    actuation: str = "generalized"
    torque_limits: tuple[float, ...] | None = None
    pd_gains: tuple[Any, Any] = PAPER_PD_GAINS
    gamma: float = 1.0
    """Γ of the adaptive law (× I)."""
    base_basis: np.ndarray | None = None
    """Base-parameter basis of the plant (for the adaptive estimate's error)."""
    meta: dict[str, Any] = field(default_factory=dict)
    setup: Any = None
    """URDF bases: the :class:`nhmf.robot.Setup` the problem was built from (the robot
    every plant of the sweep, nhmf's or MuJoCo's, is built on)."""
    arm_index: tuple[int, ...] = ()
    """The free arm joints' coordinates in q (empty: no arm)."""


def build_problem(spec: SweepSpec) -> Problem:
    """Build the problem of ``spec`` (see the module docstring for the systems)."""
    from .uncertainty import base_parameter_basis, check_rho

    if spec.system in PAPER_SYSTEMS:
        prob = _paper_problem(spec)
    elif spec.system in BUILTIN_SYSTEMS:
        prob = _builtin_problem(spec)
    else:
        prob = _urdf_problem(spec)
    check_rho(prob.rho, prob.rho_bound)
    base = base_parameter_basis(prob.model, constraints=prob.constraints)
    return replace(prob, base_basis=base)


def _paper_problem(spec: SweepSpec) -> Problem:
    import sympy as sp

    from . import paper
    from .controller import Gains
    from .trajectory import FlatTrajectory
    from .uncertainty import BodyRange, ParameterRanges

    parts = paper.build()
    model = parts["model"]
    P = paper.paper_basis(model)
    ranges = ParameterRanges(
        model,
        (
            BodyRange(
                model.body_names[0],
                mass=(0.05, 0.7),
                # I_xx = I_yy = 0.35 (unseen in the plane) keeps every sample physical:
                # I_xx + I_yy >= I_zz up to the box's I_zz = 0.7
                inertia=((0.35, 0.35, 0.05), (0.35, 0.35, 0.7)),
            ),
        ),
    )
    traj = parts["trajectory"]
    q0 = np.array(paper.Q0)
    if _is_csv(spec.trajectory):  # the trolley's chart y1 = theta: the path must keep turning
        traj = FlatTrajectory.from_samples(
            _path_samples(spec.trajectory), chained=parts["chained"], t_end=spec.horizon
        )
        q0 = np.asarray(traj.at(0.0).q, dtype=float) + np.array(paper.OFFSET)
    elif spec.trajectory == "exciting":
        t = sp.Symbol("t")
        traj = FlatTrajectory(
            t - 0.5 / 0.7 * sp.cos(0.7 * t),
            2 + 0.3 * sp.sin(1.3 * t),
            t,
            n=3,
            chained=parts["chained"],
            name="exciting",
        )
    if spec.offset is not None:
        q0 = np.asarray(traj.at(0.0).q, dtype=float) + _checks.vector(
            spec.offset, 3, "offset (x, y, theta)"
        )
    parts["chained"].check_chart(q0, t=0.0)
    bound = ranges.rho(basis=P)
    rho = 1.0 if spec.rho is None else spec.rho
    return Problem(
        model=model,
        constraints=parts["constraints"],
        chained=parts["chained"],
        trajectory=traj,
        ranges=ranges,
        gains=Gains(rho=rho).replace(**dict(spec.gains)),
        q0=q0,
        qdot0=np.zeros(3),
        lambda_d=paper.LAMBDA_D,
        basis=P,
        beta0=None,
        rho=rho,
        rho_bound=bound,
        gamma=spec.adaptation_gain,
        meta={"robot": "trolley", "setting": "Sec. IV (no nominal model, rho bounds |[m, I_o]|)"},
    )


def _is_csv(trajectory: str) -> bool:
    """Whether a sweep's ``trajectory`` names a CSV file (as ``nhmf run --trajectory``)."""
    return trajectory.lower().endswith(".csv") or Path(trajectory).is_file()


def _path_samples(path: str) -> Any:
    """The sampled path of a CSV trajectory (:meth:`nhmf.trajectory.PathSamples.read_csv`;
    ``t, x, y[, theta]``: a sweep has no ``--speed`` for x, y waypoints)."""
    from .trajectory import PathSamples

    return PathSamples.read_csv(path)


def _trajectory(spec: SweepSpec, names: Sequence[str]) -> Any:
    """``spec.trajectory`` for :mod:`nhmf.run`: one of ``names``, or the sampled path of a
    CSV file; else one line naming both."""
    if _is_csv(spec.trajectory):
        return _path_samples(spec.trajectory)
    if spec.trajectory not in names:
        raise SettingError(
            f"trajectory for {spec.system!r} must be one of {', '.join(names)}, or a CSV file "
            f"(t,x,y[,theta]); got {spec.trajectory!r}"
        )
    return spec.trajectory


def _builtin_problem(spec: SweepSpec) -> Problem:
    """A built-in system (not the trolley) as ``nhmf run`` sets it up, its URDF's bodies
    scaled within ``spec.scale``."""
    from . import run
    from .uncertainty import ParameterRanges

    parts = run.build(
        spec.system,
        _trajectory(spec, run.TRAJECTORIES),
        t_end=spec.horizon,
        gains=spec.gain_changes,
    )
    sysm, sc, model, traj = (parts[k] for k in ("system", "scenario", "model", "trajectory"))
    ranges = ParameterRanges.scaled(model, *(spec.scale or DEFAULT_SCALE))
    bound = ranges.rho(beta0=model.beta)
    rho = bound if spec.rho is None else spec.rho
    n = sysm.constraints.n
    des0 = traj.at(0.0)
    q0 = des0.q + _checks.vector(sc.offset if spec.offset is None else spec.offset, n, "offset")
    run.check_start(sysm.chained, q0, des0)
    qdot0 = (
        run.moving_start(sysm.constraints, sysm.chained, q0, des0)
        if sc.start_moving
        else np.zeros(n)
    )
    return Problem(
        model=model,
        constraints=sysm.constraints,
        chained=sysm.chained,
        trajectory=traj,
        ranges=ranges,
        gains=replace(parts["controller"].gains, rho=rho),
        q0=q0,
        qdot0=qdot0,
        lambda_d=sc.lambda_d,
        basis=None,
        beta0=model.beta,
        rho=rho,
        rho_bound=bound,
        actuation="generalized",
        pd_gains=pd_gains(model),
        gamma=spec.adaptation_gain,
        meta={"robot": sysm.spec.robot, "setting": f"nhmf run {spec.system}, bodies scaled"},
    )


def urdf_setup(spec: SweepSpec) -> Any:
    """The URDF base of ``spec`` on its trajectory (:func:`nhmf.run.build_urdf_base`: the
    same base, trajectory and horizon for every plant a sweep runs on)."""
    from . import run

    return run.build_urdf_base(
        spec.system,
        _trajectory(spec, tuple(run.URDF_TRAJECTORIES)),
        t_end=spec.horizon,
        wheels=spec.wheels,
        wheel_radius=spec.wheel_radius,
        track_scale=spec.track_scale,
        package_dirs=list(spec.package_dirs) or None,
        roles=dict(spec.roles) or None,
        xacro_args=dict(spec.xacro_args) or None,
        gains=spec.gain_changes,
        arm=spec.arm,
        arm_trajectory=spec.arm_trajectory,
    )


def _urdf_problem(spec: SweepSpec) -> Problem:
    from .errors import RobotFileNotFoundError
    from .uncertainty import ParameterRanges

    try:
        setup = urdf_setup(spec)
    except RobotFileNotFoundError as exc:  # an unknown name: say what a sweep accepts
        raise SettingError(
            f"cannot sweep {spec.system!r}: {exc}. A sweep takes one of "
            f"{', '.join(SYSTEMS)} or a URDF mobile base (e.g. diffdrive, tiago)"
        ) from exc
    model = setup.model
    basis, beta0 = None, model.beta
    payload = None
    if spec.arm:  # the law's own basis (nhmf.arm.relative_basis); the payload on the hand
        basis, beta0 = setup.controller.basis, setup.controller.beta0
        if spec.payload > 0:
            payload = arm_payload(model, setup.robot.arm, spec.payload)
    ranges = ParameterRanges.scaled(model, *(spec.scale or DEFAULT_SCALE), payload=payload)
    if spec.arm:  # ρ bounds ‖(β − β₀)/s‖: the box in the basis' units
        s = np.diag(setup.controller.basis)
        lo, hi = ranges.box()
        from .uncertainty import rho_bound

        bound = rho_bound(in_basis(lo, s), in_basis(hi, s), beta0=beta0)
    else:
        bound = ranges.rho(beta0=model.beta)
    rho = bound if spec.rho is None else spec.rho
    q0, qdot0 = setup.start(spec.offset)
    limits = setup.robot.torque_limits()
    return Problem(
        model=model,
        constraints=setup.constraints,
        chained=setup.chained,
        trajectory=setup.trajectory,
        ranges=ranges,
        gains=replace(setup.controller.gains, rho=rho),
        q0=q0,
        qdot0=qdot0,
        lambda_d=0.0,
        basis=basis,
        beta0=beta0,
        rho=rho,
        rho_bound=bound,
        actuation="wheels",
        torque_limits=limits,
        pd_gains=pd_gains(model),
        gamma=spec.adaptation_gain,
        meta={
            "robot": str(model.source),
            "wheel_torque_limits": limits,
            **({"arm": setup.arm_meta()} if spec.arm else {}),
        },
        setup=setup,
        arm_index=tuple(a.index for a in setup.robot.arm),
    )


def arm_payload(model: Any, arm: Sequence[Any], mass: float) -> Any:
    """The :class:`~nhmf.uncertainty.Payload` of a sweep with an arm: [0, ``mass``] kg at
    the nominal centre of mass of the last arm joint's body (in q's order: the hand, with
    the bodies locked below it)."""
    from .uncertainty import Payload, nominal_com

    last = max(arm, key=lambda a: a.index).name
    point = nominal_com(model, model.body_names.index(last))
    return Payload(last, mass=(0.0, mass), point=tuple(point))


def in_basis(beta: Any, s: np.ndarray) -> np.ndarray:
    """β/s in :func:`nhmf.arm.relative_basis`' units, 0 where s = 0 (a joint friction
    coefficient that is 0: a zero column of P, the coordinate known to be 0)."""
    b = np.asarray(beta, dtype=float)
    return np.divide(b, s, out=np.zeros_like(b), where=s > 0)


def make_controller(prob: Problem, kind: str | ControllerKind) -> Any:
    """The controller ``kind`` for ``prob`` (all share the simulator's interface;
    :func:`nhmf.baselines.make_controller`, the adaptive estimate projected on the
    ranges' box)."""
    from .baselines import make_controller as make
    from .uncertainty import box_in_basis

    if prob.arm_index:
        from .arm import make_arm_controller as make  # type: ignore[assignment]
    box = None
    if controller_kind(kind) is ControllerKind.ADAPTIVE:
        lo, hi = prob.ranges.box()
        if prob.arm_index:  # β = Pθ with P = diag(s) ≥ 0 (nhmf.arm.relative_basis)
            s = np.diag(prob.basis)  # type: ignore[arg-type]
            lo, hi = in_basis(lo, s), in_basis(hi, s)
        elif prob.basis is not None:  # the smallest box holding Pᵀβ (P need not select)
            lo, hi = box_in_basis(lo, hi, prob.basis)
        box = (lo, hi)
    return make(
        kind,
        prob.model,
        prob.constraints,
        prob.chained,
        prob.gains,
        basis=prob.basis,
        beta0=prob.beta0,
        pd=prob.pd_gains,
        gamma=prob.gamma,
        box=box,
    )


@functools.lru_cache(maxsize=4)
def _cached_problem(spec: SweepSpec) -> Problem:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the driver already warned
        return build_problem(spec)


def iter_samples(spec: SweepSpec) -> Iterator[tuple[np.ndarray, dict[str, float]]]:
    """The ``spec.samples`` parameter sets (β, drawn physical values), seeded by
    ``spec.seed``, drawn one at a time (a huge sweep never holds them all)."""
    prob = _cached_problem(spec)
    if spec.plant == "mujoco":  # the URDF's parameters, the friction swept
        for mu in np.geomspace(*spec.friction, spec.samples):
            yield prob.model.beta.copy(), {"friction": float(mu)}
        return
    if spec.sweep_condition is not None:  # the nominal plant, the condition swept
        for x in spec.sweep_values:
            yield prob.model.beta.copy(), {spec.sweep_condition: x}
        return
    rng = np.random.default_rng(spec.seed)
    for _ in range(spec.samples):
        yield prob.ranges.sample(rng)


def samples(spec: SweepSpec) -> list[tuple[np.ndarray, dict[str, float]]]:
    """:func:`iter_samples` as a list."""
    return list(iter_samples(spec))


def run_one(
    spec: SweepSpec,
    index: int,
    kind: str,
    beta: Sequence[float],
    drawn: Any = None,
    *,
    max_memory: float | None = None,
) -> dict[str, Any]:
    """Run sample ``index`` (plant parameters ``beta``) with controller ``kind``; one row.

    A run that fails numerically (diverges, overflows, leaves the chart, a singular
    solve) is a row with ``converged`` False and the reason in ``error``, not an
    exception; the warnings a run raised are listed by category in ``warnings``.
    ``drawn`` (the sample's physical values) is copied into the row; ``max_memory``:
    the run's memory budget [bytes] (None: the default, see :class:`SimOptions`).
    """
    from numpy.linalg import LinAlgError

    from .errors import ChartError, NonFiniteError
    from .simulate import SimOptions, simulate

    prob = _cached_problem(spec)
    plant = prob.model.with_parameters(np.asarray(beta, dtype=float))
    ctrl = make_controller(prob, kind)
    opts = SimOptions(
        t_end=spec.horizon,
        dt=spec.dt,
        integrator=spec.integrator,
        actuation=prob.actuation,
        torque_limits=prob.torque_limits,
        a1_threshold=0.0,
        max_memory=max_memory,
        conditions=spec.loop_conditions(drawn),
    )
    t0 = time.perf_counter()
    error = ""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            if spec.plant == "mujoco":
                from .plants.mujoco import sweep_run

                res = sweep_run(
                    spec, prob, ctrl, float((drawn or {})["friction"]), conditions=opts.conditions
                )
            else:
                res = simulate(
                    plant,
                    ctrl,
                    prob.trajectory,
                    q0=prob.q0,
                    qdot0=prob.qdot0,
                    lambda_d=prob.lambda_d,
                    options=opts,
                )
            met, arm = _metrics(spec, prob, res)
            est_error = _estimate_error(prob, res, plant.beta)
        except SimulationDivergedError as exc:
            met, est_error = Metrics.failed(time.perf_counter() - t0), float("nan")
            arm = {"arm_final_error": float("nan")} if prob.arm_index else {}
            error = str(exc)  # "simulation diverged at t = …", the state rounded
        except (ArithmeticError, LinAlgError, NonFiniteError, ChartError) as exc:
            met, est_error = Metrics.failed(time.perf_counter() - t0), float("nan")
            arm = {"arm_final_error": float("nan")} if prob.arm_index else {}
            error = f"{type(exc).__name__}: {exc}"
    return {
        "sample": index,
        "controller": kind,
        **(drawn or {}),
        **met.as_dict(),
        **arm,
        "beta_hat_error": est_error,
        "warnings": ";".join(sorted({type(w.message).__name__ for w in caught})),
        "error": error,
    }


def _metrics(spec: SweepSpec, prob: Problem, res: Any) -> tuple[Metrics, dict[str, float]]:
    """The run's :class:`~nhmf.metrics.Metrics`; with an arm those of the base's
    coordinates (the arm's desired values masked) and the arm's final joint error
    (:func:`nhmf.arm.final_error`; a run converges when both are within
    ``converged_tol``)."""
    tols = {"settle_tol": spec.settle_tol, "converged_tol": spec.converged_tol}
    if not prob.arm_index:
        return compute(res, **tols), {}
    from .arm import final_error

    idx = list(prob.arm_index)
    q_d = res.q_d.copy()
    q_d[:, idx] = np.nan
    met = compute(replace(res, q_d=q_d), **tols)
    arm_err = final_error(res, idx)
    if not math.isfinite(arm_err) or arm_err > spec.converged_tol:
        met = replace(met, converged=False)
    return met, {"arm_final_error": arm_err}


def _estimate_error(prob: Problem, res: Any, beta: np.ndarray) -> float:
    """‖P_Bᵀ(β̂(T) − β)‖ / ‖P_Bᵀβ‖ in base parameters (NaN without adaptation)."""
    if res.beta_hat.shape[1] == 0 or prob.base_basis is None:
        return float("nan")
    est = res.beta_hat[-1] if prob.basis is None else prob.basis @ res.beta_hat[-1]
    PB = prob.base_basis
    return float(np.linalg.norm(PB.T @ (est - beta)) / np.linalg.norm(PB.T @ beta))


ProgressFn = Callable[[int, int], None]

#: the settings file next to a partial CSV (``sweep.partial.csv`` → ``sweep.partial.json``)
SETTINGS_SUFFIX = ".json"


def spec_dict(spec: SweepSpec) -> dict[str, Any]:
    """The settings of ``spec`` as plain JSON values (what ``sweep.json`` and the partial
    settings file record, and what a resumed sweep must match)."""
    return json.loads(_files.dumps({**spec.__dict__, "controllers": list(spec.controllers)}))


def finished_rows(spec: SweepSpec, folder: str | Path) -> list[dict[str, Any]]:
    """The finished runs of an earlier sweep of ``spec`` in ``folder``: the rows of
    ``sweep.partial.csv`` (an interrupted sweep; settings in ``sweep.partial.json``) or
    of ``sweep.csv`` (a finished one; settings in ``sweep.json``).  A torn last line (a
    killed sweep) is dropped.  Raises :class:`ResumeMismatchError` if the folder's
    sweep had other settings, :class:`SettingError` if it holds no sweep."""
    folder = Path(folder)
    for table, settings in (
        ("sweep.partial.csv", "sweep.partial.json"),
        ("sweep.csv", "sweep.json"),
    ):
        if (folder / table).is_file() and (folder / settings).is_file():
            break
    else:
        raise SettingError(f"{folder} holds no sweep to resume (no sweep.partial.csv)")
    try:
        stored = json.loads((folder / settings).read_bytes())["spec"]
        text = (folder / table).read_bytes().decode()
    except RecursionError:
        raise SettingError(
            f"cannot read the sweep in {folder}: {settings} nests too deeply"
        ) from None
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise SettingError(f"cannot read the sweep in {folder}: {exc}") from None
    given = spec_dict(spec)
    # settings added since (gains, offset, arm, …): absent in an older sweep's file means unset
    unset: tuple[Any, ...] = ([], None, "hold", 0.0)
    differ = {
        k: (stored.get(k), v)
        for k, v in given.items()
        if stored.get(k) != v and not (k not in stored and v in unset)
    }
    if differ:
        raise ResumeMismatchError(str(folder), differ)
    if not text.endswith("\n"):  # killed while writing a row
        text = text[: text.rfind("\n") + 1]
    order = {k: j for j, k in enumerate(spec.controllers)}
    rows: dict[tuple[int, str], dict[str, Any]] = {}
    for raw in csv.DictReader(io.StringIO(text)):
        row = _parse_row(raw)
        if row is not None and row["controller"] in order and 0 <= row["sample"] < spec.samples:
            if _unfinished(row):  # metrics that are not numbers, and no error: run it again
                continue
            rows.setdefault((row["sample"], row["controller"]), row)
    _check_drawn(spec, folder, rows.values())
    return _sorted(spec, list(rows.values()))


#: the metrics every finished run has as numbers (a row without them and without an
#: error is torn or edited, and runs again on --resume)
_FINITE_METRICS = ("final_error", "rms_error", "peak_tau", "rms_tau")


def _unfinished(row: dict[str, Any]) -> bool:
    return not row.get("error") and not all(
        math.isfinite(row.get(k, math.nan)) for k in _FINITE_METRICS
    )


def _check_drawn(spec: SweepSpec, folder: Path, rows: Any) -> None:
    """Each kept row's drawn parameters, drawn again from ``spec``'s seed: a row whose
    values differ (a sweep mixed from two seeds or ranges) is refused in one line."""
    rows = list(rows)
    if not rows:
        return
    drawn = [d for _, d in iter_samples(spec)]
    for row in rows:
        want = drawn[row["sample"]]
        for key, value in want.items():
            got = row.get(key)
            if got is None or not math.isclose(got, value, rel_tol=1e-12, abs_tol=0.0):
                raise SettingError(
                    f"--resume {folder}: its row of sample {row['sample']} "
                    f"({row['controller']}) has {key} = {got!r}, but seed {spec.seed} draws "
                    f"{value!r} there: the rows are of another sweep; start again with --force"
                )


def _parse_row(raw: dict[str | Any, Any]) -> dict[str, Any] | None:
    """A row of ``sweep.csv`` back as :func:`run_one` made it (None if it is not one)."""
    if None in raw or None in raw.values():  # too many or too few fields
        return None
    try:
        row: dict[str, Any] = {}
        for k, v in raw.items():
            if k == "sample":
                row[k] = int(v)
            elif k in ("controller", "warnings", "error"):
                row[k] = v
            elif k == "converged":
                if v not in ("True", "False"):
                    return None
                row[k] = v == "True"
            else:
                row[k] = float(v)
    except ValueError:
        return None
    return row


class _Stopped(KeyboardInterrupt):
    """SIGTERM, raised in the main thread like a Ctrl-C."""


def run_sweep(
    spec: SweepSpec,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: ProgressFn | None = None,
    connect_timeout: float = 5.0,
    partial: str | Path | None = None,
    finished: Sequence[dict[str, Any]] = (),
    max_memory: float | None = None,
    oversubscribe: bool = False,
    hold_signals: bool = False,
) -> list[dict[str, Any]]:
    """Every (sample, controller) run of ``spec``; rows sorted by sample then controller.

    ``workers``: local processes (1: in this process; None: the CPU count; more than the
    CPUs this process may use: that many, with a :class:`~nhmf.errors.PerformanceWarning`,
    unless ``oversubscribe``); ``hold_signals`` (the ``nhmf`` command): after a stop by a
    signal, the handler that ends the process at once on the next one stays installed
    when this returns (no gap in which a second Ctrl-C would raise in the caller's
    clean-up); ``scheduler``:
    the address of a Dask distributed scheduler instead (``workers`` must then be None).
    Samples are drawn as they are needed and at most a few runs per worker are queued at
    a time.  ``progress(done, total)`` is called after each finished run.

    ``finished``: rows of an earlier, interrupted sweep of the same spec
    (:func:`finished_rows`): only the missing cells run, and the result is what an
    uninterrupted sweep gives (except the wall times).  ``partial``, if given, is a CSV
    file rewritten at once with the ``finished`` rows, to which each finished row is
    appended (so a killed sweep loses nothing), with the settings next to it
    (``.json``); the caller removes both after success.

    Ctrl-C (KeyboardInterrupt) and, in the main thread, SIGTERM stop the sweep promptly:
    queued runs are cancelled, worker processes terminated (they also exit when this
    process dies), and :class:`SweepInterrupted` carries every finished row; a second
    Ctrl-C or SIGTERM while stopping exits the process at once (status 130).  Raises
    :class:`SchedulerError` before running or writing anything if the scheduler does not
    answer as a Dask scheduler within ``connect_timeout`` [s], and
    :class:`MemoryBudgetError` if one run's samples would exceed ``max_memory`` [bytes]
    (None: the default budget of :class:`~nhmf.simulate.SimOptions`).
    """
    if scheduler is not None and workers is not None:
        raise SettingError("give either workers (local processes) or scheduler (Dask), not both")
    if workers is not None:
        try:
            count = operator.index(workers)
        except TypeError:
            count = 0
        if isinstance(workers, bool) or count < 1:
            raise SettingError(f"workers must be an integer >= 1, got {workers!r}")
        if count > _cpus() and not oversubscribe:
            from .errors import PerformanceWarning, option

            warnings.warn(
                f"{count} workers for {_cpus()} CPUs: using {_cpus()} (more processes only "
                f"compete for them; {option('oversubscribe')} to insist)",
                PerformanceWarning,
                stacklevel=2,
            )
            workers = _cpus()
    from .simulate import SimOptions, check_memory
    from .uncertainty import check_rho

    check_memory(SimOptions(t_end=spec.horizon, dt=spec.dt, max_memory=max_memory))
    one = functools.partial(run_one, max_memory=max_memory) if max_memory else run_one
    prob = _cached_problem(spec)  # validate before anything starts
    check_rho(prob.rho, prob.rho_bound)
    total = spec.samples * len(spec.controllers)
    rows: list[dict[str, Any]] = list(finished)
    skip = {(r["sample"], r["controller"]) for r in rows}
    first = next(iter_samples(spec))
    fields = _header(parameter_columns([first[1], *rows[:1]]))

    def tasks() -> Any:  # drawn lazily, in the seeded order (skipped cells still draw)
        for i, (beta, drawn) in enumerate(iter_samples(spec)):
            for kind in spec.controllers:
                if (i, kind) not in skip:
                    yield (i, kind, beta.tolist(), drawn)

    todo = total - len(skip)
    client = _connect(scheduler, connect_timeout) if scheduler is not None else None
    log = None
    if partial is not None:
        path = Path(partial)
        path.parent.mkdir(parents=True, exist_ok=True)
        _files.atomic_write(
            path.with_suffix(SETTINGS_SUFFIX),
            _files.dumps({"spec": spec_dict(spec), "columns": fields}, indent=2),
        )
        _files.atomic_write(path, _csv_text(fields, _sorted(spec, rows)))
        log = path.open("a", newline="")
        writer = csv.DictWriter(log, fieldnames=fields, lineterminator="\n")

    def done(row: dict[str, Any]) -> None:
        rows.append(row)
        if log is not None:
            writer.writerow({k: _fmt(row.get(k, "")) for k in fields})
            log.flush()
        if progress is not None:
            progress(len(rows), total)

    stop: tuple[type[BaseException], ...] = (KeyboardInterrupt, BrokenExecutor)
    pool: list[Any] = []  # the local process pool, once started
    signals = _Signals()
    try:
        if client is not None:
            from distributed import KilledWorker

            stop = (*stop, KilledWorker, CancelledError)
            _run_dask(client, spec, tasks(), done, one)
        elif (workers or _cpus()) == 1 or todo <= 1:
            for task in tasks():
                done(one(spec, *task))
        elif todo:
            _run_processes(spec, tasks(), min(workers or _cpus(), todo), done, pool, one)
    except stop as exc:
        signals.stopping()
        if pool:
            _terminate(pool[0])
        reason = (
            "SIGTERM"
            if isinstance(exc, _Stopped)
            else "Ctrl-C"
            if isinstance(exc, KeyboardInterrupt)
            else f"{type(exc).__name__}: {exc}"
        )
        raise SweepInterrupted(_sorted(spec, rows), total, reason) from exc
    except BaseException:  # any other failure: no worker is left running either
        signals.stopping()
        if pool:
            _terminate(pool[0])
        raise
    finally:
        signals.restore(keep_if_stopped=hold_signals)
        if client is not None:
            client.close(timeout=2)
        if log is not None:
            log.close()
    return _sorted(spec, rows)


class _Signals:
    """In the main thread, while a sweep runs: the first Ctrl-C raises KeyboardInterrupt
    and SIGTERM :class:`_Stopped`; once stopping (:meth:`stopping`, or after that first
    signal), another one ends the process at once (exit status 130 / 143; its workers die
    with it and the partial CSV is already flushed).  :meth:`restore` puts the caller's
    handlers back.  The switch happens inside the handler: no second signal can slip
    between the first one and the clean-up."""

    def __init__(self) -> None:
        import signal
        import threading

        self._stop = False
        self._old: dict[int, Any] = {}
        if threading.current_thread() is threading.main_thread():
            self._old = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
            for s in self._old:
                signal.signal(s, self._handle)

    def _handle(self, signum: int, frame: Any) -> None:
        import signal

        if self._stop:
            os.write(2, b"\nnhmf: stopped at once; the finished runs are kept\n")
            os._exit(130 if signum == signal.SIGINT else 143)
        self._stop = True
        raise _Stopped("SIGTERM") if signum == signal.SIGTERM else KeyboardInterrupt

    def stopping(self) -> None:
        self._stop = True

    def restore(self, *, keep_if_stopped: bool = False) -> None:
        """Put the caller's handlers back (with ``keep_if_stopped``, not after a signal
        stopped the sweep: the next one then ends the process at once)."""
        import signal

        if keep_if_stopped and self._stop:
            return
        for s, handler in self._old.items():
            signal.signal(s, handler if handler is not None else signal.SIG_DFL)


def _sorted(spec: SweepSpec, rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The rows sorted by sample, then by the spec's controller order."""
    order = {k: j for j, k in enumerate(spec.controllers)}
    return sorted(rows, key=lambda r: (r["sample"], order[r["controller"]]))


def _cpus() -> int:
    return max(
        1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    )


#: runs queued per worker at a time (bounded memory for huge sweeps)
QUEUE_PER_WORKER = 4


def _worker_init(parent: int) -> None:
    """Each worker process: Ctrl-C is the parent's to handle (the terminal sends it to the
    whole group), SIGTERM ends it, and it exits when the parent is gone (PR_SET_PDEATHSIG
    on Linux, and a watchdog thread everywhere)."""
    import signal
    import threading

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, signal.SIGKILL, 0, 0, 0)  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent:  # the parent died before the line above
        os._exit(1)

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="nhmf-parent-watch").start()


def _terminate(pool: Any) -> None:
    """Cancel the pool's queued runs and end its worker processes now (SIGTERM, then
    SIGKILL after 2 s), without waiting for the running ones."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        if p.is_alive():
            p.terminate()
    deadline = time.monotonic() + 2.0
    for p in procs:
        p.join(max(0.0, deadline - time.monotonic()))
        if p.is_alive():
            p.kill()
            p.join(1.0)


def _run_processes(
    spec: SweepSpec,
    tasks: Any,
    workers: int,
    done: Callable[[dict], None],
    started: list[Any],
    one: Callable[..., dict[str, Any]] = run_one,
) -> None:
    import multiprocessing as mp
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    # fork where there is one: no re-import of the caller's __main__ (scripts without a
    # main guard work) and no second start-up of Pinocchio and the compiled laws
    method = "fork" if "fork" in mp.get_all_start_methods() else "spawn"
    pool = ProcessPoolExecutor(
        max_workers=workers,
        mp_context=mp.get_context(method),
        initializer=_worker_init,
        initargs=(os.getpid(),),
    )
    started.append(pool)  # the caller terminates it on Ctrl-C or an error
    todo = iter(tasks)
    running: set[Any] = set()
    for task in itertools.islice(todo, QUEUE_PER_WORKER * workers):
        running.add(pool.submit(one, spec, *task))
    while running:
        ready, running = wait(running, return_when=FIRST_COMPLETED)
        for fut in ready:
            done(fut.result())
            nxt = next(todo, None)
            if nxt is not None:
                running.add(pool.submit(one, spec, *nxt))
    pool.shutdown(wait=True)


def _connect(address: str, timeout: float) -> Any:
    """A Dask client of the scheduler at ``address``, after a handshake bounded by
    ``timeout`` that checks it is one: anything else (refused, silent, not Dask, garbage
    that would ask for exabytes) is a :class:`SchedulerError`."""
    try:
        from distributed import Client
    except ImportError as exc:
        raise MissingExtraError("distributed", "cluster") from exc
    timeout = _checks.positive(timeout, "connect_timeout")
    try:
        kind = _identity(address, timeout)
    except Exception as exc:  # every failure of a foreign service
        raise SchedulerError(address, f"{type(exc).__name__}: {exc}") from None
    if kind != "Scheduler":
        raise SchedulerError(address, f"it answers as {kind!r}, not as a Dask scheduler")
    try:
        return Client(address, timeout=f"{timeout}s")
    except Exception as exc:
        raise SchedulerError(address, f"{type(exc).__name__}: {exc}") from None


def _identity(address: str, timeout: float) -> str:
    """The ``type`` of what answers Dask's ``identity`` at ``address`` (every step bounded
    by ``timeout``)."""
    import asyncio

    from distributed.comm import connect

    async def ask() -> Any:
        comm = await asyncio.wait_for(connect(address, timeout=timeout), timeout)
        try:
            await asyncio.wait_for(comm.write({"op": "identity", "reply": True}), timeout)
            return await asyncio.wait_for(comm.read(), timeout)
        finally:
            comm.abort()

    reply = asyncio.run(ask())
    return str(reply.get("type")) if isinstance(reply, dict) else type(reply).__name__


def _run_dask(
    client: Any,
    spec: SweepSpec,
    tasks: Any,
    done: Callable[[dict], None],
    one: Callable[..., dict[str, Any]] = run_one,
) -> None:
    from distributed import as_completed

    threads = max(1, sum(client.nthreads().values()))
    todo = iter(tasks)
    first = [
        client.submit(one, spec, *t, pure=False)
        for t in itertools.islice(todo, QUEUE_PER_WORKER * threads)
    ]
    queue = as_completed(first)
    try:
        for fut in queue:
            done(fut.result())
            nxt = next(todo, None)
            if nxt is not None:
                queue.add(client.submit(one, spec, *nxt, pure=False))
    except BaseException:
        client.cancel([*queue.futures, *first], force=True)
        raise


# ---------------------------------------------------------------------- outputs
def parameter_columns(rows: Sequence[dict[str, Any]]) -> list[str]:
    """The drawn-parameter columns of ``rows`` (in first-seen order)."""
    fixed = {"sample", "controller", "error", "warnings", "beta_hat_error", *COLUMNS}
    fixed.add("arm_final_error")
    cols: list[str] = []
    for r in rows:
        cols += [k for k in r if k not in fixed and k not in cols]
    return cols


def _header(params: list[str], arm: bool = False) -> list[str]:
    return [
        "sample",
        "controller",
        *params,
        *COLUMNS,
        *(["arm_final_error"] if arm else []),
        "beta_hat_error",
        "warnings",
        "error",
    ]


def to_csv(rows: Sequence[dict[str, Any]]) -> str:
    """``sweep.csv``: sample, controller, parameters, metrics, converged, the adaptive
    estimate's relative error in base parameters (NaN for the others), the warnings'
    categories, the error message of a failed run."""
    arm = bool(rows) and all("arm_final_error" in r for r in rows)
    return _csv_text(_header(parameter_columns(rows), arm), rows)


def _csv_text(header: list[str], rows: Sequence[dict[str, Any]]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=header, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: _fmt(r.get(k, "")) for k in header})
    return buf.getvalue()


def _fmt(x: Any) -> Any:
    if isinstance(x, float):
        return "nan" if math.isnan(x) else repr(x)
    return x


def summarize(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """One line per controller: runs, converged, and medians / worst cases of the metrics."""
    out = []
    for kind in dict.fromkeys(r["controller"] for r in rows):
        rs = [r for r in rows if r["controller"] == kind]

        def col(name: str, rs: list[dict[str, Any]] = rs) -> np.ndarray:
            return np.array([r[name] for r in rs], dtype=float)

        def med(name: str) -> float:
            x = col(name)
            x = x[np.isfinite(x)]
            return float(np.median(x)) if x.size else float("nan")

        def worst(name: str) -> float:
            x = col(name)
            return float(np.max(x)) if np.all(np.isfinite(x)) else float("inf")

        out.append(
            {
                "controller": kind,
                "runs": len(rs),
                "converged": int(sum(bool(r["converged"]) for r in rs)),
                "final_error_median": med("final_error"),
                "final_error_max": worst("final_error"),
                "settling_time_median": med("settling_time"),
                "rms_error_median": med("rms_error"),
                "rms_force_error_median": med("rms_force_error"),
                "peak_tau_max": worst("peak_tau"),
                "rms_tau_median": med("rms_tau"),
                "chattering_median": med("chattering"),
                "wall_time_median": med("wall_time"),
                "beta_hat_error_median": med("beta_hat_error"),
                **(
                    {
                        "arm_final_error_median": med("arm_final_error"),
                        "arm_final_error_max": worst("arm_final_error"),
                    }
                    if all("arm_final_error" in r for r in rs)
                    else {}
                ),
            }
        )
    return out


def format_table(summary: Sequence[dict[str, Any]]) -> str:
    """The comparison table (Markdown): a worst case over runs that diverged is
    "diverged", a median over no finite value "n/a" (never ``inf`` or ``nan``)."""
    arm = bool(summary) and all("arm_final_error_median" in s for s in summary)
    head = (
        "| controller | converged | final error median / max | "
        + ("arm final error median / max | " if arm else "")
        + "settling time [s] | RMS error | "
        "RMS force error [N] | peak τ | RMS τ | chattering TV/s | wall [s] |\n"
        "|---|---|---|" + ("---|" if arm else "") + "---|---|---|---|---|---|---|\n"
    )
    from .report import number as f

    def arm_cell(s: dict[str, Any]) -> str:
        if not arm:
            return ""
        return f"{f(s['arm_final_error_median'], '.2e')} / {f(s['arm_final_error_max'], '.2e')} | "

    lines = [
        f"| {s['controller']} | {s['converged']}/{s['runs']} | "
        f"{f(s['final_error_median'], '.2e')} / {f(s['final_error_max'], '.2e')} | "
        + arm_cell(s)
        + f"{f(s['settling_time_median'])} | {f(s['rms_error_median'])} | "
        f"{f(s['rms_force_error_median'])} | {f(s['peak_tau_max'])} | {f(s['rms_tau_median'])} | "
        f"{f(s['chattering_median'])} | {f(s['wall_time_median'], '.2f')} |"
        for s in summary
    ]
    return head + "\n".join(lines) + "\n"


def write_outputs(
    spec: SweepSpec,
    rows: Sequence[dict[str, Any]],
    out: str | Path,
    *,
    figures: bool = True,
    formats: tuple[str, ...] = ("png",),
) -> list[Path]:
    """Write ``sweep.csv``, ``sweep.json`` (spec, ranges, ρ, summary), ``summary.md`` and
    (with ``figures``) the error-versus-parameter figure ``sweep_error`` in each of
    ``formats`` (PNG by default, SVG on request, as for every command) into ``out``;
    each file atomically."""
    if figures:
        from .plots import check_formats

        check_formats(formats)
    prob = _cached_problem(spec)
    summary = summarize(rows)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    info = {
        "spec": spec_dict(spec),
        "ranges": prob.ranges.describe(),
        "rho": prob.rho,
        "rho_bound": prob.rho_bound,
        "summary": summary,
        **prob.meta,
    }
    title = f"{spec.system} sweep: {spec.samples} parameter sets (seed {spec.seed})"
    if spec.sweep_condition is not None:
        title = f"{spec.system}: {spec.sweep_condition} swept on the nominal plant"
    stepping = spec.integrator
    if spec.plant == "mujoco":  # the samples are friction coefficients on MuJoCo's plant
        lo, hi = spec.friction
        title = f"{spec.system} on MuJoCo: {spec.samples} friction coefficients {lo:g}-{hi:g}"
        stepping = "MuJoCo's plant, the URDF's parameters"
    written = [
        _atomic(out / "sweep.csv", to_csv(rows)),
        _atomic(out / "sweep.json", _files.dumps(info, indent=2, default=str)),
        _atomic(
            out / "summary.md",
            f"# {title}\n\nρ = {prob.rho:.4g} (guaranteed bound over the ranges: "
            f"{prob.rho_bound:.4g}); {spec.t_end:g} s at dt = {spec.dt:g} s ({stepping}).\n\n"
            + format_table(summary),
        ),
    ]
    if spec.sweep_condition is not None:
        written.append(_atomic(out / "conditions.md", condition_table(spec.sweep_condition, rows)))
    if figures:
        written += _figure(rows, out, title, formats)
        if spec.sweep_condition is not None:
            written += _condition_figure(spec.sweep_condition, rows, out, title, formats)
    return written


def _cell(row: dict[str, Any]) -> str:
    if row.get("error"):
        return "diverged"
    mark = "" if row["converged"] else " (not converged)"
    return f"{row['final_error']:.2e} / {row['peak_tau']:.3g}{mark}"


def condition_table(name: str, rows: Sequence[dict[str, Any]]) -> str:
    """The Markdown table of a condition sweep: one line per swept value, one column per
    controller, each cell final error ‖q − q_d‖_∞ [m, rad] / peak |τ| (or diverged)."""
    kinds = list(dict.fromkeys(r["controller"] for r in rows))
    values = list(dict.fromkeys(r[name] for r in rows))
    head = f"| {name} | " + " | ".join(kinds) + " |\n|---|" + "---|" * len(kinds) + "\n"
    lines = []
    for v in values:
        cells = []
        for k in kinds:
            rs = [r for r in rows if r["controller"] == k and r[name] == v]
            cells.append(_cell(rs[0]) if rs else "")
        lines.append(f"| {v:g} | " + " | ".join(cells) + " |")
    note = "\ncells: final error max|q - q_d| (m, rad) / peak |tau| (N, N m)\n"
    return head + "\n".join(lines) + "\n" + note


def _condition_figure(
    name: str, rows: Sequence[dict[str, Any]], out: Path, title: str, formats: tuple[str, ...]
) -> list[Path]:
    """``sweep_NAME.FMT``: final error and peak |τ| against the swept condition, per
    controller; a diverged run is an ✕ on the top edge."""
    from .plots import _figure, save_figure

    fig = _figure((9.0, 3.6))
    axes = fig.subplots(1, 2)
    for k in dict.fromkeys(r["controller"] for r in rows):
        rs = sorted((r for r in rows if r["controller"] == k), key=lambda r: r[name])
        ok = [r for r in rs if not r.get("error")]
        bad = [r[name] for r in rs if r.get("error")]
        (line,) = axes[0].plot(
            [r[name] for r in ok], [max(r["final_error"], 1e-16) for r in ok], "o-", label=k
        )
        axes[1].plot(
            [r[name] for r in ok], [r["peak_tau"] for r in ok], "o-", color=line.get_color()
        )
        for ax in axes:
            if bad:
                ax.plot(bad, [1.0] * len(bad), "x", color=line.get_color(), ms=9,
                        transform=ax.get_xaxis_transform(), clip_on=False)  # fmt: skip
    axes[0].set_yscale("log")
    axes[0].set_ylabel(r"final error $\|q - q_d\|_\infty$ [m, rad]")
    axes[1].set_ylabel(r"peak $|\tau|$ [N, N m]")
    for ax in axes:
        ax.set_xlabel(name.replace("_", " ") + " (x on top: diverged)")
        ax.grid(True, alpha=0.3)
        if name in ("control_rate", "state_noise", "force_noise", "encoder_ticks"):
            ax.set_xscale("log")
    axes[0].legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, out / f"sweep_{name}", formats=formats)


def _atomic(path: Path, text: str) -> Path:
    return _files.atomic_write(path, text)


def _figure(
    rows: Sequence[dict[str, Any]], out: Path, title: str, formats: tuple[str, ...]
) -> list[Path]:
    """``sweep_error.FMT`` (:func:`nhmf.plots.sweep_figure`) in each of ``formats``."""
    from .plots import save_figure, sweep_figure

    params = sorted(parameter_columns(rows), key=lambda p: p != "payload.mass")  # it first
    fig = sweep_figure(rows, params, title=title)
    written = save_figure(fig, out / "sweep_error", formats=formats)
    if rows and all("arm_final_error" in r for r in rows):  # the arm's, beside the base's
        fig = sweep_figure(
            rows,
            params,
            title=f"{title}: the arm",
            metric="arm_final_error",
            ylabel=r"arm's final error $\max_j |q_{a,j} - q_{a,d,j}|$ [rad; m prismatic]",
        )
        written += save_figure(fig, out / "sweep_arm_error", formats=formats)
    return written


def progress_bar(stream: Any = None) -> ProgressFn:
    """A ``progress(done, total)`` printing a bar with the ETA (a line per 10 % off a tty)."""
    stream = stream or sys.stderr
    t0 = time.perf_counter()
    tty = hasattr(stream, "isatty") and stream.isatty()
    last = [-1]

    def show(done: int, total: int) -> None:
        frac = done / total
        elapsed = time.perf_counter() - t0
        eta = elapsed / frac - elapsed if frac > 0 else float("nan")
        text = f"sweep [{'#' * int(30 * frac):<30}] {done}/{total} runs, {elapsed:.0f} s, ETA {eta:.0f} s"
        if tty:
            print("\r" + text, end="\n" if done == total else "", file=stream, flush=True)
        elif int(10 * frac) > last[0]:
            last[0] = int(10 * frac)
            print(text, file=stream, flush=True)

    return show

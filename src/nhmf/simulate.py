r"""The constrained closed loop: plant (1)–(2), a controller, and the constraint force λ.

The plant is integrated in reduced coordinates (q, v), q̇ = R(q) v, so J q̇ = 0 holds to
round-off by construction.  Each evaluation solves

.. math::

    R^T D R\,\dot v = R^T (F - C\dot q - G - D\dot R v), \qquad
    J^T\lambda = D\ddot q + C\dot q + G - F ,

with the plant's own D, C, G (which may differ from the controller's model), and its
joints' friction F(q, q̇) (:mod:`nhmf.friction`) added to C q̇ + G when it has one.

Force feedback: λ_c = λ_d − K_λ(λ − λ_d) uses the λ of the same instant, which depends on
the applied force.  ``ForceFeedback.EXACT`` solves that affine loop exactly each
evaluation, giving λ = λ_d + (I + K_λ)⁻¹ λ_free (λ_free: the force the motion part alone
needs).  ``ForceFeedback.SENSOR`` feeds back a force sensor with first-order bandwidth ω
[rad/s], λ̇_f = ω(λ − λ_f); with explicit steps of h it is stable only if
h ω (1 + K_λ) < 2.  (Feeding back a one-step-old λ with K_λ = 10 diverges.)

Actuation: ``GENERALIZED`` applies the n-vector F = B₂τ of (15) as is (what the paper's
proof assumes); ``WHEELS`` applies F = B τ with Rᵀ B τ = Rᵀ F exactly (the motion rows)
and the constraint part in least squares; the rank of J B on the remaining freedom says
which constraint directions the actuators reach (for the trolley: none).

A loop like a robot's: ``SimOptions(conditions=...)`` (:mod:`nhmf.conditions`) ticks the
controller at its own rate on the measured state (encoders, noise), holds and delays its
command and adds a disturbance to the plant, on the per-step path and in the compiled
loop alike (semi-implicit Euler); off, or at the plant's rate, the loop is today's.

Speed: with generalized forces and the exact force loop, constraints that describe
themselves symbolically (``symbolic()`` with R and J) are stepped by code generated in
:mod:`nhmf.fused` around the plant's CRBA and ``nonLinearEffects`` (same algebra; the
numeric path is kept for everything else).
"""

from __future__ import annotations

import contextlib
import contextvars
import enum
import math
import time
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from . import _checks
from .conditions import Conditions
from .constraints import force_reachability
from .controller import RobustMotionForceController, sensor_rate
from .errors import (
    AssumptionWarning,
    ChartError,
    ForceNotControllableWarning,
    MemoryBudgetError,
    NhmfError,
    NonFiniteError,
    SettingError,
    ShapeError,
    SimulationDivergedError,
    TrajectoryError,
)
from .model import PlanarBaseModel
from .results import Results
from .sampling import StepSamples
from .trajectory import Trajectory


class Integrator(str, enum.Enum):
    """Time stepping of the closed loop."""

    SEMI_IMPLICIT = "semi-implicit"
    """Symplectic Euler: v⁺ = v + h v̇, q⁺ = q + h R(q) v⁺ (first order in h)."""
    RK4 = "rk4"
    """Classical fourth-order Runge–Kutta on (q, v, η, λ_f), for accuracy studies."""


class Actuation(str, enum.Enum):
    """How the controller's generalized force reaches the plant."""

    GENERALIZED = "generalized"
    WHEELS = "wheels"


class ForceFeedback(str, enum.Enum):
    """How the measured λ enters λ_c."""

    EXACT = "exact"
    SENSOR = "sensor"


def choice(enum_type: Any, value: Any, name: str) -> Any:
    """``enum_type(value)``, or a :class:`SettingError` listing the valid choices."""
    try:
        return enum_type(value)
    except ValueError:
        valid = ", ".join(e.value for e in enum_type)
        raise SettingError(f"{name} must be one of {valid}; got {value!r}") from None


#: default memory budget of one run's recorded samples [bytes] (see :func:`memory_estimate`)
DEFAULT_MAX_MEMORY = 4e9
_BUDGET: contextvars.ContextVar[float] = contextvars.ContextVar(
    "nhmf_memory_budget", default=DEFAULT_MAX_MEMORY
)


@contextlib.contextmanager
def memory_budget(max_bytes: float) -> Iterator[float]:
    """Within the block, runs whose ``SimOptions.max_memory`` is None use ``max_bytes``
    (> 0) as their memory budget (how ``nhmf --max-memory`` reaches every command)."""
    token = _BUDGET.set(_checks.positive(max_bytes, "max_memory"))
    try:
        yield _BUDGET.get()
    finally:
        _BUDGET.reset(token)


def memory_estimate(steps: int, floats_per_sample: int) -> float:
    """Bytes a run of ``steps`` steps records with ``floats_per_sample`` numbers per
    sample: 2.5 kB of Python objects per sample plus 60 B per number (measured peaks are
    3.9 kB for the paper's n = 3 and 6.0 kB for n = 8; the estimate is a little above)."""
    return (steps + 1) * (2500.0 + 60.0 * floats_per_sample)


def _floats_per_sample(n: int, m: int, inputs: int, params: int) -> int:
    # t, q, q_d, qdot, y, y_d (n each), u, u_d, z (2 each), eta, tau, lambda, lambda_d,
    # V, V1, beta_hat
    return 1 + 5 * n + 6 + 1 + inputs + 2 * m + 2 + params


def check_memory(
    options: SimOptions, *, n: int = 3, m: int = 1, inputs: int | None = None, params: int = 0
) -> float:
    """The :func:`memory_estimate` of a run with ``options`` (n coordinates, m constraints,
    ``inputs`` actuators (default n), ``params`` estimated parameters), or
    :class:`~nhmf.errors.MemoryBudgetError` above its budget (``options.max_memory``,
    else the current :func:`memory_budget`, by default :data:`DEFAULT_MAX_MEMORY`)."""
    steps = math.ceil(options.t_end / options.dt - 1e-9)
    need = memory_estimate(steps, _floats_per_sample(n, m, n if inputs is None else inputs, params))
    budget = _BUDGET.get() if options.max_memory is None else options.max_memory
    if need > budget:
        raise MemoryBudgetError(steps, need, budget)
    return need


#: what a run that fails on the way does (:attr:`SimOptions.on_failure`)
ON_FAILURE = ("raise", "keep")


@dataclass(frozen=True)
class SimOptions:
    """Options of :func:`simulate` (all keyword-only, validated)."""

    t_end: float = 20.0
    dt: float = 1e-3
    integrator: Integrator | str = Integrator.SEMI_IMPLICIT
    """An :class:`Integrator` or its name; stored as the enum."""
    actuation: Actuation | str = Actuation.GENERALIZED
    """An :class:`Actuation` or its name; stored as the enum."""
    force_feedback: ForceFeedback | str = ForceFeedback.EXACT
    """A :class:`ForceFeedback` or its name; stored as the enum."""
    sensor_bandwidth: float = 100.0
    """ω [rad/s] of the force sensor (``ForceFeedback.SENSOR`` only)."""
    a1_threshold: float = 1e-3
    """Warn (Assumption A1) when |u_d1| falls below this."""
    torque_limits: tuple[float, ...] | None = None
    """|τ_i| ≤ limit_i [N m] (``Actuation.WHEELS`` only): torques are saturated there."""
    max_memory: float | None = None
    """Memory budget of the recorded samples [bytes] (None: the current
    :func:`memory_budget`, by default :data:`DEFAULT_MAX_MEMORY` = 4 GB); a run whose
    :func:`memory_estimate` exceeds it is refused before it starts."""
    on_failure: str = "raise"
    """What a run that fails on the way does (it diverges: :class:`SimulationDivergedError`;
    or leaves the chart: :class:`ChartError`): ``"raise"`` the error (nothing returned),
    or ``"keep"``: return the results up to the failure (its last finite samples), with
    ``meta["status"] = "failed"`` and ``meta["failure"] = {"t", "kind", "message"}``
    (:attr:`Results.failure`).  Errors before the run (bad input) always raise."""
    conditions: Conditions | None = None
    """A loop like a robot's (:mod:`nhmf.conditions`: controller rate, delay, encoders,
    noise, disturbance); None or :meth:`~nhmf.conditions.Conditions.ideal`: today's loop."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "t_end", _checks.positive(self.t_end, "t_end"))
        object.__setattr__(self, "dt", _checks.positive(self.dt, "dt"))
        if self.dt > self.t_end:
            raise SettingError(f"dt = {self.dt} must not exceed t_end = {self.t_end}")
        for name, enum_type in (
            ("integrator", Integrator),
            ("actuation", Actuation),
            ("force_feedback", ForceFeedback),
        ):
            object.__setattr__(self, name, choice(enum_type, getattr(self, name), name))
        object.__setattr__(
            self, "sensor_bandwidth", _checks.positive(self.sensor_bandwidth, "sensor_bandwidth")
        )
        object.__setattr__(
            self,
            "a1_threshold",
            _checks.positive(self.a1_threshold, "a1_threshold", allow_zero=True),
        )
        if self.max_memory is not None:
            object.__setattr__(self, "max_memory", _checks.positive(self.max_memory, "max_memory"))
        if self.on_failure not in ON_FAILURE:
            raise SettingError(
                f"on_failure must be one of {', '.join(ON_FAILURE)}; got {self.on_failure!r}"
            )
        self._check_conditions()

    def _check_conditions(self) -> None:
        """The conditions' own checks against dt and t_end (one line, before any work)."""
        c = self.conditions
        if c is None:
            return
        if not isinstance(c, Conditions):
            raise SettingError(f"conditions must be an nhmf.conditions.Conditions, got {c!r}")
        c.schedule(self.dt, self.t_end)  # a rate, a delay that do not fit: raised here
        if not c.ideal(self.dt) and self.integrator is not Integrator.SEMI_IMPLICIT:
            raise SettingError(
                "robot-like loop conditions (control rate, delay, sensors, disturbance) run "
                f"with integrator semi-implicit only; got {Integrator(self.integrator).value}"
            )

    def sampled(self) -> bool:
        """True when :attr:`conditions` differ from the ideal loop."""
        return self.conditions is not None and not self.conditions.ideal(self.dt)


def simulate(
    plant: PlanarBaseModel,
    controller: RobustMotionForceController,
    trajectory: Trajectory,
    *,
    q0: Any,
    qdot0: Any = None,
    eta0: float = 0.0,
    lambda_d: Any = 0.0,
    options: SimOptions | None = None,
    progress: Callable[[float], None] | None = None,
    meta: dict[str, Any] | None = None,
    beta_hat0: Any = None,
) -> Results:
    """Run the closed loop from (q0, q̇0, η0) and return :class:`Results`.

    ``plant`` supplies the true D, C, G; ``controller`` its own model and constraints
    (the constraints are the plant's too: the kinematics are known, Remark 2).
    ``lambda_d`` is a constant desired constraint force (m-vector or scalar) [N].
    ``progress``, if given, is called with the fraction done (0…1) now and then.

    Every failure is one of these :class:`~nhmf.errors.NhmfError` subclasses, whatever the
    integrator and the path (compiled, generated or numeric):

    - before the run: :class:`SettingError`, :class:`ShapeError`, :class:`NonFiniteError`
      for bad arguments; :class:`MemoryBudgetError` if the recorded samples would exceed
      the memory budget (``options.max_memory``, :func:`memory_budget`);
      :class:`TrajectoryError` for a trajectory that violates eq. (11) or whose samples
      lack what the law needs (``Desired.ud1``/``ud2`` too short, not numbers, not
      finite); :class:`ChartError` for a start outside the chart;
    - during the run: :class:`SimulationDivergedError` (with the time and the last finite
      state) if the state, τ or λ stops being finite or the arithmetic overflows (huge
      gains, a too long step); :class:`ChartError` if the state leaves the chart;
      :class:`TrajectoryError` for a malformed sample of the trajectory.

    A returned state is always finite.  ``q_d`` is NaN where the trajectory gives no
    configuration (``Desired.q is None``).  ``beta_hat0`` starts the adaptive law's
    estimate there (default ``controller.initial_beta_hat()``).  A trajectory run chart by
    chart (:class:`~nhmf.switching.SwitchedTrajectory`: it has ``simulate_segments``) runs
    segment by segment, each in its re-anchored chart
    (:func:`nhmf.switching.simulate_switched`).
    """
    segments = getattr(trajectory, "simulate_segments", None)
    if segments is not None:
        if beta_hat0 is not None:
            raise SettingError("beta_hat0 applies to one chart's run, not to a switched trajectory")
        return segments(
            plant, controller, q0=q0, qdot0=qdot0, eta0=eta0, lambda_d=lambda_d,
            options=options, progress=progress, meta=meta,
        )  # fmt: skip
    opts = options or SimOptions()
    cons = controller.constraints
    n, m, p = cons.n, cons.m, cons.p
    if plant.n != n:
        raise SettingError(f"plant has n = {plant.n} coordinates, the controller n = {n}")
    q = _checks.vector(q0, n, "q0")
    qd0 = np.zeros(n) if qdot0 is None else _checks.vector(qdot0, n, "qdot0")
    v = cons.check_feasible(q, qd0, t=0.0)
    q0_checked = q.copy()
    eta = float(_checks.vector([eta0], 1, "eta0")[0])
    lam_arr = np.asarray(lambda_d, dtype=float)
    if lam_arr.size not in (1, m):
        raise ShapeError("lambda_d", (m,), lam_arr.shape)
    lam_d = _checks.vector(np.broadcast_to(lam_arr.ravel(), (m,)), m, "lambda_d")
    K = controller.K_lambda
    IK = np.eye(m) + K
    wheels = opts.actuation is Actuation.WHEELS
    sensor = opts.force_feedback is ForceFeedback.SENSOR
    omega = opts.sensor_bandwidth
    limits = None
    if opts.torque_limits is not None:
        if not wheels:
            raise SettingError("torque_limits apply to actuation='wheels' only")
        limits = _checks.vector(opts.torque_limits, cons.r, "torque_limits")
        if np.any(limits <= 0):
            raise SettingError(f"torque_limits must be > 0, got {limits.tolist()}")

    adaptive = getattr(controller, "adaptation", None) is not None
    check_memory(
        opts,
        n=n,
        m=m,
        inputs=cons.r if wheels else n,
        params=controller.n_params if adaptive else 0,
    )
    reach = force_reachability(cons.J(q), cons.R(q), cons.B(q))
    if wheels and reach["motion_rank"] < p:
        raise SettingError(
            f"the wheels cannot produce every feasible motion: rank(Rᵀ B) = {reach['motion_rank']} < p = {p}"
        )
    controllable = (not wheels) or reach["reachable"] == m
    if not controllable and np.any(lam_d != 0):  # only about a force that was asked for
        asked = ", ".join(f"{x:g}" for x in lam_d)
        warnings.warn(
            f"with wheel actuation, once the torques produce the motion they reach "
            f"{reach['reachable']} of the {m} constraint-force direction(s): λ is fixed by "
            f"the motion and cannot track λ_d = [{asked}] N",
            ForceNotControllableWarning,
            stacklevel=2,
        )
    desired = StepSamples(trajectory, dt=opts.dt, steps=math.ceil(opts.t_end / opts.dt - 1e-9))
    _check_trajectory(desired, cons, opts)

    pm, pd = plant.model, plant.data
    crba, nle = pin.crba, pin.nonLinearEffects
    solve = _checks.solve_small
    no_aux_dot = np.zeros(m)
    K_IK = K @ np.linalg.inv(IK)
    last_R: list[np.ndarray] = []  # R(q) of the last evaluation, reused by the step
    last_cmd: list[Any] = []  # the command of the last evaluation (the sampled loop's)
    friction = plant.joint_friction
    from . import accel

    tick = accel.law_tick(controller)  # the law's tick, fast where it can be

    def evaluate(
        t: float,
        q: np.ndarray,
        v: np.ndarray,
        eta: float,
        aux: np.ndarray,
        measured: tuple[np.ndarray, np.ndarray] | None = None,
        lam_noise: np.ndarray | None = None,
        held: tuple[np.ndarray, np.ndarray, Any] | None = None,
    ):
        # aux = (force-sensor state λ_f (m), adaptive estimate β̂ (l, may be empty)).
        # nhmf.conditions' sampled loop only: ``measured`` (q̂, q̂̇) is what the tick sees;
        # ``lam_noise`` the force sensor's noise; ``held`` = (F applied [the held command
        # (wheels: B τ) plus the disturbance], the held τ or F to record, the last tick's
        # command): the plant under that force, λ_c = 0, no tick
        lam_f, beta_hat = aux[:m], aux[m:]
        R = cons.R(q)
        last_R[:] = [R]
        qdot = R @ v
        des = desired(t)
        if held is not None:
            cmd = held[2]
        elif measured is None:
            cmd = tick(t, q, qdot, eta, des, beta_hat if adaptive else None)
        else:
            cmd = tick(t, measured[0], measured[1], eta, des, beta_hat if adaptive else None)
        last_cmd[:] = [cmd]
        q_pin = plant.q_pin_unchecked(q)  # q is a checked float vector (the loop's own)
        D = crba(pm, pd, q_pin)
        D = D + D.T
        D *= 0.5
        h = nle(pm, pd, q_pin, qdot)
        Kh = None  # h K of an implicit friction (nhmf.friction, "Stiff joints")
        if friction is not None:  # the joints' friction F(q, q̇) (nhmf.friction)
            h = h + friction.force(q, qdot)
            if friction.implicit:
                Kh = opts.dt * friction.damper(q, qdot)
        J = cons.J(q)
        Rd = cons.Rdot(q, qdot)
        Fm = cmd.F_motion if held is None else held[0]
        Rdv = Rd @ v
        bias = h + D @ Rdv
        Rt = R.T
        RtD = Rt @ D
        M = RtD @ R if Kh is None else Rt @ (D + Kh) @ R
        vdot = solve(M, Rt @ (Fm - bias))
        qddot = R @ vdot + Rdv
        h0 = h  # (the friction at the step's start)
        if Kh is not None:  # the friction at the step's end, K (q̇ + h q̈)
            h = h0 + Kh @ qddot
        JJt = J @ J.T
        lam_free = solve(JJt, J @ (D @ qddot + h - Fm))
        lam_seen = lam_free if lam_noise is None else lam_free + lam_noise
        if held is not None:  # the applied force as it is: λ = λ_free of it
            out_tau = held[1]
            lam = lam_free
        elif wheels:
            B = cons.B(q)
            S = solve(JJt, J)
            if sensor:
                target = S @ Fm - (IK @ lam_d - K @ lam_f)
            else:
                target = S @ Fm - lam_d + solve(IK, K @ lam_seen)
            tau = wheel_torques(R.T @ B, R.T @ Fm, S @ B, target)
            if limits is not None:
                tau = np.clip(tau, -limits, limits)
            F = B @ tau
            out_tau = tau
            if limits is not None:  # saturated torques change the motion too
                vdot = solve(M, Rt @ (F - bias))
                qddot = R @ vdot + Rdv
                if Kh is not None:
                    h = h0 + Kh @ qddot
            lam = solve(JJt, J @ (D @ qddot + h - F))
        else:
            if sensor:
                lam_c = IK @ lam_d - K @ lam_f
            else:  # λ = λ_d + (I + K)⁻¹ λ_free, λ_c = (I + K) λ_d − K λ = λ_d − K (I + K)⁻¹ λ_free
                lam_c = lam_d - K_IK @ lam_seen
            F = Fm - J.T @ lam_c
            out_tau = F
            # J F = J Fm − J Jᵀ λ_c and q̈ does not depend on λ_c (Rᵀ Jᵀ = 0), so the
            # constraint force of the applied F is λ_free + λ_c
            lam = lam_free + lam_c
        if sensor:
            lam_f_dot = sensor_rate(lam if lam_noise is None else lam + lam_noise, lam_f, omega)
        else:
            lam_f_dot = no_aux_dot
        V = lyapunov(cmd, D)
        rec = _record(q, qdot, eta, des, cmd, out_tau, lam, V, beta_hat)
        if adaptive:
            return qdot, vdot, cmd.eta_dot, np.concatenate([lam_f_dot, cmd.beta_hat_dot]), rec
        return qdot, vdot, cmd.eta_dot, lam_f_dot, rec

    fplant = _fused_plant(cons)
    if fplant is not None and wheels and fplant.wdyn is None:
        fplant = None  # no generated wheel-actuated step (not two actuators)
    sampled = opts.sampled()
    sampled_plant = fplant  # the sampled loop's compiled plant (its own C loop, or none)
    loop_plant = fplant  # the compiled loop's
    arm_motion = getattr(trajectory, "motion", None) if getattr(cons, "n_arm", 0) else None
    arm_t0 = float(getattr(trajectory, "t0", 0.0))  # a switched path's segment: the arm's clock
    loop_note = None  # why an arm's run is not on the compiled loop (meta["arm"]["loop"])
    if fplant is not None and fplant.p != 2:
        # a base with an arm (nhmf.arm): its generated plant is the compiled loop's; the
        # per-step path evaluates numerically (the arm's tick is the reference path)
        fplant = None
        if arm_motion is None or not hasattr(trajectory, "base"):
            loop_plant = sampled_plant = None
            loop_note = "the trajectory is not an nhmf.arm.ArmTrajectory"
        elif not accel.compiled_friction(plant, sampled=sampled):
            loop_plant = sampled_plant = None
            loop_note = (
                "the arm joints' friction on the sampled loop (nhmf.friction: an implicit "
                "plant step; the compiled sampled loop's is explicit)"
            )
    # an arm's compiled loop reads the base's samples (vectorised) and the arm's, row by row
    base_samples = None
    if arm_motion is not None and loop_plant is not None:
        base_samples = StepSamples(trajectory.base, dt=opts.dt, steps=desired.steps)  # type: ignore[attr-defined]
    if sampled:  # nhmf.conditions' loop: no per-step generated plant (numeric evaluate)
        fplant = None
        # (with wheels the compiled loop has two actuators, Rᵀ B square: τ = (RᵀB)⁻¹RᵀF
        # whatever the λ target, so the exact loop's λ noise changes nothing, as per step)
    if fplant is not None:  # the same step through the generated (compiled) plant
        step = accel.PlantStep(
            fplant,
            _native_plant(fplant),
            plant=plant,
            tick=tick,
            desired=desired,
            reference=evaluate,
            record=_record,
            last_R=last_R,
            wheels=wheels,
            sensor=sensor,
            adaptive=adaptive,
            omega=omega,
            tau_max=limits,
            lambda_d=lam_d,
            K=K,
        )
        evaluate = step.evaluate  # type: ignore[assignment]  # (no sampled-loop arguments)

        def semi_implicit_step(q: np.ndarray, v: np.ndarray, vdot: np.ndarray):
            return step.advance(q, v, vdot, dt)

    else:

        def semi_implicit_step(q: np.ndarray, v: np.ndarray, vdot: np.ndarray):
            v_new = v + dt * vdot
            return q + dt * (last_R[0] @ v_new), v_new

    dt = opts.dt
    steps = math.ceil(opts.t_end / dt - 1e-9)
    records: list[tuple] = []
    semi_implicit = opts.integrator is Integrator.SEMI_IMPLICIT
    moving_aux = sensor or adaptive  # else the aux state (λ_f = λ_d) stays constant
    if adaptive and beta_hat0 is not None:
        start = controller.project(_checks.vector(beta_hat0, controller.n_params, "beta_hat0"))
    else:
        start = controller.initial_beta_hat() if adaptive else np.zeros(0)
    lam_f = np.concatenate([lam_d, start])
    t = 0.0
    next_report = 0.0
    wall, cpu = time.perf_counter(), time.process_time()
    # the compiled loop runs the steps it can (all of them, normally); the per-step
    # path below takes over from the first step it leaves (and reports what it must)
    loop = None
    if loop_plant is not None or (sampled and sampled_plant is not None):
        # semi-implicit Euler or Runge–Kutta (the stages' samples); or the sampled loop
        loop = accel.closed_loop(
            plant,
            controller,
            loop_plant if not sampled else sampled_plant,
            dt=dt,
            wheels=wheels,
            sensor=sensor,
            omega=omega,
            tau_max=limits,
            lambda_d=lam_d,
            K=K,
        )
    k_start, rec = 0, None
    if sampled and loop is not None:  # the compiled sampled loop, or None: it left
        assert opts.conditions is not None
        rec = _compiled_sampled(
            loop,
            opts.conditions,
            desired if base_samples is None else base_samples,
            state0=(q, v, eta, lam_f),
            plant=plant,
            steps=steps,
            dt=dt,
            m=m,
            t_end=opts.t_end,
            progress=progress,
            arm=None if base_samples is None else (arm_motion, n - cons.n_arm, arm_t0),  # type: ignore[attr-defined]
        )
        if rec is not None:
            k_start = steps + 1
        else:
            loop = None
    if loop is not None and not sampled:
        rec = np.empty((steps + 1, loop.width))
        state = loop.state(q, v, eta, lam_f)
        samples = desired if base_samples is None else base_samples
        size = samples.block_size
        every = max(1, math.ceil((steps + 1) / 50))  # progress reports, as below
        if progress is not None:
            progress(0.0)
        while k_start <= steps:
            b = k_start // size
            rows, q_d = samples.block(b)
            chunk = rows[k_start - b * size :][:every]
            stages = None if semi_implicit else samples.stages(b)[k_start - b * size :][:every]
            if base_samples is not None:
                chunk, stages, q_d = _arm_samples(
                    arm_motion,
                    chunk,
                    stages,
                    q_d,
                    k_start,
                    b * size,
                    dt,
                    n - cons.n_arm,  # type: ignore[attr-defined]
                    t0=arm_t0,
                )
            done = loop.run(state, chunk, rec, k_start, steps, stages)
            _record_q_d(rec, q_d, k_start - b * size, k_start, done, n)
            k_start += done
            if progress is not None:
                progress(min(k_start, steps) / max(steps, 1))
            if done < len(chunk):
                break
        q, v, eta, lam_f = loop.split(state)
        t = min(k_start, steps) * dt
    failure: Exception | None = None
    failure_t = t
    try:
        if sampled and loop is None:  # the per-step sampled loop (nhmf.conditions)
            assert opts.conditions is not None
            _sampled_loop(
                opts.conditions,
                records,
                evaluate,
                last_R=last_R,
                last_cmd=last_cmd,
                cons=cons,
                mask=_rotational(plant),
                q=q,
                v=v,
                eta=eta,
                aux=lam_f,
                steps=steps,
                dt=dt,
                m=m,
                wheels=wheels,
                sensor=sensor,
                omega=omega,
                project=controller.project if adaptive else None,
                progress=progress,
                t_end=opts.t_end,
            )
            k_start = steps + 1  # (the loop below has nothing left to do)
        for k in range(k_start, steps + 1):
            t = k * dt
            qdot, vdot, eta_dot, lam_f_dot, row = evaluate(t, q, v, eta, lam_f)
            records.append(row)
            if k == steps:
                break
            if semi_implicit:
                q_new, v_new = semi_implicit_step(q, v, vdot)
                eta_new = eta + dt * eta_dot
                lam_f_new = lam_f + dt * lam_f_dot if moving_aux else lam_f
            else:
                k1 = (qdot, vdot, eta_dot, lam_f_dot)

                k2 = _rk_stage(evaluate, 0.5, dt, t, q, v, eta, lam_f, k1)
                k3 = _rk_stage(evaluate, 0.5, dt, t, q, v, eta, lam_f, k2)
                k4 = _rk_stage(evaluate, 1.0, dt, t, q, v, eta, lam_f, k3)
                inc = [
                    (a + 2 * b + 2 * c + d) / 6 for a, b, c, d in zip(k1, k2, k3, k4, strict=True)
                ]
                q_new = q + dt * inc[0]
                v_new = v + dt * inc[1]
                eta_new = eta + dt * float(inc[2])
                lam_f_new = lam_f + dt * inc[3]
            # one sum is non-finite iff some entry is (or on overflow: then the list below
            # finds nothing and the step goes on)
            total = (
                sum(q_new.tolist())
                + sum(v_new.tolist())
                + eta_new
                + sum(lam_f_new.tolist())
                + sum(row[9].tolist())
                + sum(row[10].tolist())
            )
            bad = (
                []
                if math.isfinite(total)
                else [
                    name
                    for name, x in (
                        ("q", q_new),
                        ("v", v_new),
                        ("eta", eta_new),
                        ("force-sensor state or beta_hat", lam_f_new),
                        ("tau", row[9]),
                        ("lambda", row[10]),
                    )
                    if not np.all(np.isfinite(x))
                ]
            )
            if bad:
                raise _diverged(t + dt, t, q, v, eta, f"non-finite {', '.join(bad)}", row[10])
            if adaptive:  # projection of β̂ onto the adaptation box
                lam_f_new[m:] = controller.project(lam_f_new[m:])
            q, v, eta, lam_f = q_new, v_new, eta_new, lam_f_new
            if progress is not None and t >= next_report:
                progress(t / opts.t_end)
                next_report += opts.t_end / 50
    except NonFiniteError as exc:  # e.g. an RK4 stage state that is no longer finite
        for tt in (t, t + 0.5 * dt, t + dt):  # unless the trajectory gave a non-finite sample
            _check_desired(trajectory.at(tt), tt)
        failure = _diverged(t, t, q, v, eta, str(exc))
        failure.__cause__ = exc
    except SimulationDivergedError as exc:  # the run fails at time exc.t
        failure = exc
    except ChartError as exc:  # the state leaves the chart at time t
        failure, failure_t = ChartError(f"{exc}; {chart_hint()}"), t
        failure.__cause__ = exc
    except (NhmfError, KeyboardInterrupt):
        raise  # documented errors (a TrajectoryError, ...) as they are
    except (ArithmeticError, np.linalg.LinAlgError) as exc:  # overflow, a singular solve
        failure = _diverged(t, t, q, v, eta, f"{type(exc).__name__}: {exc}")
        failure.__cause__ = exc
    except (IndexError, TypeError, ValueError, KeyError, AttributeError):
        # a sample of the trajectory the law cannot use (the grid check missed it), or a bug
        for tt in (t, t + 0.5 * dt, t + dt):
            _check_desired(trajectory.at(tt), tt)
        raise
    if failure is not None:
        failure_t = getattr(failure, "t", failure_t)
        if opts.on_failure != "keep" or k_start + len(records) == 0:
            raise failure
    elif progress is not None:
        progress(1.0)
    arr = _columns(records, loop, rec, k_start)
    if failure is not None:  # the samples up to the last one whose state, τ, λ are finite
        cols = [np.asarray(arr[i]).reshape(len(arr[i]), -1) for i in (0, 2, 9, 10)]
        good = np.all([np.isfinite(r).all(axis=1) for r in cols], axis=0)
        keep = len(good) if good.all() else int(np.argmin(good))
        if keep == 0:
            raise failure
        arr = [a[:keep] for a in arr]
    total = len(arr[0])
    info = {
        "actuation": Actuation(opts.actuation).value,
        "integrator": Integrator(opts.integrator).value,
        "force_feedback": ForceFeedback(opts.force_feedback).value,
        "dt": dt,
        "t_end": opts.t_end,
        "gains": controller.gains.as_dict(),
        "reachability": reach,
        "lambda_axis_body": lambda_axis_body(cons, q0_checked),
        "lambda_controllable": controllable,
        "constraint_names": cons.names,
        "chained_units": controller.chained.units(),
        "adaptive": adaptive,
        "wall_time_s": time.perf_counter() - wall,
        "cpu_time_s": time.process_time() - cpu,
        "compiled_loop": k_start if loop is not None else 0,
        **(meta or {}),
    }
    if "arm" in info:  # how an arm's run was stepped (nhmf.arm)
        info["arm"] = {**info["arm"], "loop": _arm_loop_note(loop, k_start, steps, loop_note)}
    info["status"] = "ok" if failure is None else "failed"
    if failure is not None:
        info["failure"] = {
            "t": float(failure_t),
            "kind": type(failure).__name__,
            "message": str(failure),
        }
    if sampled:
        from .conditions import robust_bound

        assert opts.conditions is not None
        info["conditions"] = opts.conditions.as_meta()
        bound = robust_bound(controller, plant, opts.conditions)
        if bound is not None:
            info["robust_bound"] = bound
    if sensor:
        info["sensor_bandwidth"] = omega
    if limits is not None:
        at_limit = np.abs(arr[9]) >= limits * (1 - 1e-12)
        info["torque_limits"] = limits.tolist()
        info["saturated_fraction"] = at_limit.mean(axis=0).tolist()
    return Results(
        t=np.arange(total) * dt,
        q=arr[0],
        q_d=arr[1],
        qdot=arr[2],
        y=arr[3],
        y_d=arr[4],
        u=arr[5],
        u_d=arr[6],
        z=arr[7],
        eta=arr[8],
        tau=arr[9],
        lambda_=arr[10],
        lambda_d=np.tile(lam_d, (total, 1)),
        V=arr[11],
        V1=arr[12],
        beta_hat=arr[13].reshape(total, -1),
        meta=info,
    )


def chart_hint() -> str:
    """What to try when the state leaves the chart during a run."""
    from .errors import try_instead

    return try_instead(
        ("dt", "a smaller {}"),
        ("speed", "a slower {}"),
        (None, "a start nearer the path"),
        (None, "another chart"),
        ("trajectory", "another trajectory"),
    )


def _rotational(plant: Any) -> np.ndarray:
    """The rotational coordinates of ``plant`` (:func:`nhmf.conditions.rotational`)."""
    from .conditions import rotational

    return rotational(plant)


def _compiled_sampled(
    loop: Any,
    cond: Conditions,
    desired: StepSamples,
    *,
    state0: tuple[np.ndarray, np.ndarray, float, np.ndarray],
    plant: Any,
    steps: int,
    dt: float,
    m: int,
    t_end: float,
    progress: Callable[[float], None] | None,
    arm: tuple[Any, int, float] | None = None,
) -> np.ndarray | None:
    """The record of :func:`_sampled_loop`'s run through the compiled loop
    (:meth:`nhmf.accel.ClosedLoop.run_sampled`, the same draws), or None where it stops
    early (a non-finite value, a point outside the chart): then the per-step sampled
    loop runs the whole horizon again and says what happened.  ``arm``: (the arm's
    motion, n_b) of a base with an arm (``desired`` is then the base's samples)."""
    from .conditions import draws

    sched = cond.schedule(dt, t_end)
    n = state0[0].size
    dr = draws(cond, steps=steps, dt=dt, n=n, m=m)
    plan = np.concatenate(
        [
            [sched.every, sched.delay, sched.slots, sched.tick_size, sched.filter_gain],
            [sched.period],
            _rotational(plant).astype(float),
        ]
    )
    memory = loop.sampled_state(sched.slots)
    rec = np.empty((steps + 1, loop.width))
    state = loop.state(*state0)
    size = desired.block_size
    every = max(1, math.ceil((steps + 1) / 50))
    k = 0
    if progress is not None:
        progress(0.0)
    while k <= steps:
        b = k // size
        rows, q_d = desired.block(b)
        chunk = rows[k - b * size :][:every]
        if arm is not None:
            chunk, _, q_d = _arm_samples(
                arm[0], chunk, None, q_d, k, b * size, dt, arm[1], t0=arm[2]
            )
        done = loop.run_sampled(state, chunk, rec, k, steps, plan, memory, dr)
        _record_q_d(rec, q_d, k - b * size, k, done, n)
        k += done
        if progress is not None:
            progress(min(k, steps) / max(steps, 1))
        if done < len(chunk):
            return None
    return rec


def _sampled_loop(
    cond: Conditions,
    records: list[tuple],
    evaluate: Callable[..., tuple],
    *,
    last_R: list[Any],
    last_cmd: list[Any],
    cons: Any,
    mask: np.ndarray,
    q: np.ndarray,
    v: np.ndarray,
    eta: float,
    aux: np.ndarray,
    steps: int,
    dt: float,
    m: int,
    wheels: bool,
    sensor: bool,
    omega: float,
    project: Callable[[np.ndarray], np.ndarray] | None,
    progress: Callable[[float], None] | None,
    t_end: float,
) -> None:
    """The per-step sampled loop of :mod:`nhmf.conditions` (semi-implicit Euler): the
    records of steps 0 … ``steps``, appended to ``records`` as they are made (a run that
    fails on the way keeps those before the failure).

    At a tick (k ≡ 0 mod k_c) the controller's command is computed from the measured
    state (:func:`nhmf.conditions.measure`) and the force sensor's λ (+ noise) and put in
    the ring of commands in flight; every step the plant moves under the newest command
    that has arrived (k ≥ tick + d; none yet: zero), plus the disturbance.  η and β̂
    advance by T_c times the tick's rates at the end of each controller period.
    """
    from .conditions import draws, measure

    sched = cond.schedule(dt, t_end)
    n = q.size
    dr = draws(cond, steps=steps, dt=dt, n=n, m=m)
    kc, d, slots = sched.every, sched.delay, sched.slots
    ring: list[np.ndarray | None] = [None] * slots
    memory = None
    cmd: Any = None
    eta_rate, aux_rate = 0.0, np.zeros(aux.size - m)
    zero = None
    next_report = 0.0
    t = 0.0
    try:
        for k in range(steps + 1):
            t = k * dt
            noise = None if dr.force is None else dr.force[k]
            if k % kc == 0:  # a tick: the command from what the sensors say
                qdot_true = cons.R(q) @ v
                qm, qdm, memory = measure(q, qdot_true, k, sched, mask, dr.state, memory)
                _, _, eta_rate, rate, rec = evaluate(t, q, v, eta, aux, (qm, qdm), noise)
                cmd = last_cmd[0]
                aux_rate = rate[m:]
                ring[(k // kc) % slots] = np.array(rec[9], dtype=float)
                if zero is None:
                    zero = np.zeros_like(ring[(k // kc) % slots])
            arrived = (k - d) // kc if k >= d else -1
            held = ring[arrived % slots] if arrived >= 0 else zero
            assert held is not None
            F = cons.B(q) @ held if wheels else held
            if dr.disturbance is not None:
                F = F + dr.disturbance[k]
            _, vdot, _, lam_f_dot, rec = evaluate(t, q, v, eta, aux, None, noise, (F, held, cmd))
            records.append(rec)
            if k == steps:
                break
            v_new = v + dt * vdot
            q_new = q + dt * (last_R[0] @ v_new)
            aux_new = aux.copy()
            if sensor:
                aux_new[:m] = aux[:m] + dt * lam_f_dot[:m]
            eta_new = eta
            if (k + 1) % kc == 0:  # the end of a controller period: its states advance
                eta_new = eta + sched.period * eta_rate
                if aux_rate.size:
                    aux_new[m:] = aux[m:] + sched.period * aux_rate
                    if project is not None:
                        aux_new[m:] = project(aux_new[m:])
            if not (
                np.all(np.isfinite(q_new))
                and np.all(np.isfinite(v_new))
                and math.isfinite(eta_new)
                and np.all(np.isfinite(aux_new))
                and np.all(np.isfinite(rec[9]))
                and np.all(np.isfinite(rec[10]))
            ):
                raise _diverged(t + dt, t, q, v, eta, "non-finite state, tau or lambda", rec[10])
            q, v, eta, aux = q_new, v_new, eta_new, aux_new
            if progress is not None and t >= next_report:
                progress(t / t_end)
                next_report += t_end / 50
    except (NhmfError, KeyboardInterrupt):
        raise
    except (ArithmeticError, np.linalg.LinAlgError) as exc:
        raise _diverged(t, t, q, v, eta, f"{type(exc).__name__}: {exc}") from exc


def _diverged(
    t_fail: float, t: float, q: Any, v: Any, eta: float, why: str, lam: Any = None
) -> SimulationDivergedError:
    """The divergence at ``t_fail`` with the last finite state (t, q, v, η[, λ]): one
    form for every loop's message."""
    state: dict[str, Any] = {"t": t, "q": q.tolist(), "v": v.tolist(), "eta": eta}
    if lam is not None:
        state["lambda"] = np.asarray(lam).tolist()
    return SimulationDivergedError(t_fail, state, why)


def _columns(
    records: list[tuple], loop: Any, rec: np.ndarray | None, k_loop: int
) -> list[np.ndarray]:
    """The arrays of :class:`Results` (in :func:`_record`'s order): the compiled loop's
    first ``k_loop`` rows of ``rec``, then the per-step ``records``."""
    py = [np.array(c, dtype=float) for c in zip(*records, strict=True)] if records else []
    if loop is None or rec is None or k_loop == 0:
        return py
    cols = [np.ascontiguousarray(c[:k_loop]) for c in loop.columns(rec)]
    if not py:
        return cols
    return [
        np.concatenate([a, b.reshape(len(b), *a.shape[1:])]) for a, b in zip(cols, py, strict=True)
    ]


def _arm_samples(
    motion: Any, chunk: np.ndarray, stages: np.ndarray | None, q_d: np.ndarray | None,
    k0: int, b0: int, dt: float, n_base: int, *, t0: float = 0.0,
) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:  # fmt: skip
    """The compiled loop's rows of steps k0 … (its block starting at step b0) for a base
    with an arm: the base's rows with the arm's (:func:`nhmf.accel.arm_rows`) appended, at
    the step times (the per-step path's t = k dt, on the arm's clock t0 + t: a switched
    path's segment starts at the world's t0) and the Runge–Kutta stages' (t + dt/2,
    t + dt); q_d the base's with the arm's q_a,d (None: unknown)."""
    from .accel import arm_rows

    ks = np.arange(k0, k0 + len(chunk))
    t = t0 + ks * dt
    arm = arm_rows(motion, t)
    rows = np.ascontiguousarray(np.hstack([chunk, arm]))
    if stages is not None:
        half, end = arm_rows(motion, t + 0.5 * dt), arm_rows(motion, t + 1.0 * dt)
        stages = np.ascontiguousarray(
            np.concatenate([stages, np.stack([half, end], axis=1)], axis=2)
        )
    if q_d is not None:
        na = arm.shape[1] // 3
        full = np.full((q_d.shape[0], n_base + na), np.nan)
        full[:, : min(n_base, q_d.shape[1])] = q_d[:, :n_base]
        i0 = k0 - b0
        full[i0 : i0 + len(chunk), n_base:] = arm[:, :na]
        q_d = full
    return rows, stages, q_d


def _arm_loop_note(loop: Any, k_loop: int, steps: int, why: str | None) -> str:
    """``meta["arm"]["loop"]``: how a run with an arm was stepped."""
    if loop is not None and k_loop > steps:
        return "compiled: the closed loop in C (nhmf.accel.closed_loop)"
    if loop is not None:
        return f"compiled to step {k_loop}, then per-step Python (a step the loop left)"
    if why is None:
        why = "no compiled loop for this law, plant or integrator (nhmf.accel.closed_loop)"
    return f"per-step Python: {why}"


def _record_q_d(
    rec: np.ndarray, q_d: np.ndarray | None, i0: int, k0: int, count: int, n_q: int
) -> None:
    """q_d of the compiled loop's record rows k0 … k0 + count − 1 (block rows i0 …), as
    :func:`desired_q` pads it."""
    if count <= 0:
        return
    target = rec[k0 : k0 + count, n_q : 2 * n_q]
    if q_d is None:
        target[:] = np.nan
        return
    w = min(q_d.shape[1], n_q)
    target[:, :w] = q_d[i0 : i0 + count, :w]
    target[:, w:] = rec[k0 : k0 + count, w:n_q]  # cyclic coordinates: the actual values


def _fused_plant(cons: Any) -> Any:
    """nhmf.fused's generated plant step for ``cons``, or None (numeric path)."""
    from . import fused

    return fused.build_plant(cons)


def _native_plant(fplant: Any) -> Any:
    """nhmf.native's compiled version of ``fplant``, or None (the generated Python runs)."""
    from . import native

    return native.load_plant(fplant)


def constrained_dynamics(
    plant: PlanarBaseModel, cons: Any, q: np.ndarray, v: np.ndarray, F: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(v̇, λ) of the plant (1)–(2) under the generalized force F at (q, v), q̇ = R v."""
    R, Rd = cons.R(q), cons.Rdot(q, cons.R(q) @ v)
    qdot = R @ v
    D, h = plant.D(q), plant.nle(q, qdot) + plant.friction_force(q, qdot)
    vdot = np.linalg.solve(R.T @ D @ R, R.T @ (F - h - D @ (Rd @ v)))
    J = cons.J(q)
    lam = np.linalg.solve(J @ J.T, J @ (D @ (R @ vdot + Rd @ v) + h - F))
    return vdot, lam


def lyapunov(cmd: Any, D: np.ndarray) -> float:
    """V of eq. (24) at a command: V₁ (25) + ½ xᵀ D x with x = R₂(u − z) [J]."""
    x = cmd.R2 @ (cmd.u - cmd.z)
    return cmd.V1 + 0.5 * float(x @ (D @ x))


def lambda_axis_body(cons: Any, q: np.ndarray) -> list[float]:
    """The first constraint row's planar (x, y) direction in the base frame at ``q``: the
    unit vector of J(q)'s first row's (x, y) columns rotated into the base frame by −θ
    (``meta["lambda_axis_body"]`` of every plant's results, used to draw λ); (1, 0) for
    a row without (x, y) part."""
    row = cons.J(q)[0, :2]
    c, s = np.cos(q[2]), np.sin(q[2])
    body = np.array([c * row[0] + s * row[1], -s * row[0] + c * row[1]])
    norm = float(np.linalg.norm(body))
    return (body / norm).tolist() if norm > 0 else [1.0, 0.0]


def _record(
    q: np.ndarray,
    qdot: np.ndarray,
    eta: float,
    des: Any,
    cmd: Any,
    tau: np.ndarray,
    lam: np.ndarray,
    V: float,
    beta_hat: np.ndarray,
) -> tuple:
    """One sample of :class:`Results`, in the order of its arrays (see the end of simulate)."""
    return (
        q,
        desired_q(des.q, q),
        qdot,
        cmd.y,
        des.y,
        cmd.u,
        (des.ud1[0], des.ud2[0]),
        cmd.z,
        eta,
        tau,
        lam,
        V,
        cmd.V1,
        beta_hat,
    )


def desired_q(q_d: np.ndarray | None, q: np.ndarray) -> np.ndarray:
    """The record's q_d at a step: the desired configuration ``q_d`` (None: unknown, all
    NaN) padded to q's length with the actual values of ``q``'s coordinates outside the
    chained form (cyclic wheel angles), as every plant records it."""
    if q_d is None:
        return np.full(q.size, np.nan)
    if q_d.size < q.size:
        return np.concatenate([q_d, q[q_d.size :]])
    return q_d


def _rk_stage(
    evaluate: Callable[..., tuple],
    c: float,
    dt: float,
    t: float,
    q: np.ndarray,
    v: np.ndarray,
    eta: float,
    lam_f: np.ndarray,
    k: tuple,
) -> tuple:
    """One Runge–Kutta stage: the derivatives at the state advanced by c·dt·k."""
    out = evaluate(
        t + c * dt, q + c * dt * k[0], v + c * dt * k[1], eta + c * dt * k[2], lam_f + c * dt * k[3]
    )
    return out[:4]


def wheel_torques(A: np.ndarray, b: np.ndarray, SB: np.ndarray, target: np.ndarray) -> np.ndarray:
    """The wheel torques τ [N m] with A τ = b exactly and ‖SB τ − target‖ least, via A's
    null space: with A = RᵀB and b = RᵀF the motion part of eq. (15)'s force F reaches
    the plant exactly (every plant maps F to wheel torques so).

    A square A of full rank (two wheels, two motion rows) has no null space: τ = A⁻¹b,
    solved directly when |det A| is clearly away from 0 (else the SVD decides the rank).
    """
    if A.shape == (2, 2):
        (a, c), (d, e) = A.tolist()
        fro = math.sqrt(a * a + c * c + d * d + e * e)
        if abs(a * e - c * d) > 1e-12 * max(1.0, fro) * fro:  # ⇒ σ_min > 1e-12 max(1, σ_max)
            return _checks.solve2(A, b)
    tau_p, *_ = np.linalg.lstsq(A, b, rcond=None)
    _, sv, vt = np.linalg.svd(A)
    rank = int(np.sum(sv > 1e-12 * max(1.0, sv.max(initial=0.0))))
    N = vt[rank:].T
    if N.size == 0:
        return tau_p
    w, *_ = np.linalg.lstsq(SB @ N, target - SB @ tau_p, rcond=None)
    return tau_p + N @ w


def _check_trajectory(desired: StepSamples, cons: Any, opts: SimOptions) -> None:
    """Check eq. (11) on the horizon (when q_d is known) and warn if A1 fails.

    ``desired`` is the trajectory's sampler (:class:`~nhmf.sampling.StepSamples`), asked at
    up to 2001 step times (their rows checked as arrays when it is vectorised; eq. (11)
    at every tenth of them and the last).  Raises :class:`TrajectoryError` naming the
    first time where a sample is unusable or q̇_d ≠ R(q_d) v_d; warns :class:`AssumptionWarning` with the first time where
    |u_d1| < ``opts.a1_threshold``.
    """
    dt = opts.dt
    steps = math.ceil(opts.t_end / dt - 1e-9)
    grid = np.unique(np.linspace(0, steps, min(2001, steps + 1)).round()).astype(int)
    warned = opts.a1_threshold == 0
    n = desired.n
    feasible = desired(0.0).qdot is not None  # q_d and q̇_d given: eq. (11) is checkable
    size = desired.block_size
    for b in np.unique(grid // size):
        ks = grid[grid // size == b]
        rows = desired.rows(int(b))
        if rows is not None:
            sel = rows[ks - b * size]
            bad = ~np.isfinite(sel).all(axis=1)
            for k in ks[bad][:1]:  # the sample's own error, from the trajectory
                _check_desired(desired(float(k * dt)), float(k * dt))
            ud1 = sel[:, n]
        else:
            ud1 = np.empty(len(ks))
            for i, k in enumerate(ks):
                des = desired(float(k * dt))
                _check_desired(des, float(k * dt))
                ud1[i] = float(des.ud1[0])
        if feasible:  # (each Python call ~0.1 ms: every tenth grid time, ≤ 201 of them)
            for k in ks[np.isin(ks, grid[::10]) | (ks == grid[-1])]:
                des = desired(float(k * dt))
                if des.q is not None and des.qdot is not None:
                    cons.check_feasible(des.q, des.qdot, t=float(k * dt))
        small = np.flatnonzero(np.abs(ud1) < opts.a1_threshold)
        if not warned and small.size:
            t = float(ks[small[0]] * dt)
            warnings.warn(
                f"Assumption A1 fails: |u_d1| = {abs(ud1[small[0]]):.3g} < {opts.a1_threshold:g} at t = {t:.4g} s; "
                "the chained-form law needs lim inf |u_d1| > 0",
                AssumptionWarning,
                stacklevel=3,
            )
            warned = True


def _check_desired(des: Any, t: float) -> None:
    """:class:`TrajectoryError` unless the sample ``des`` at ``t`` has 1-D finite ``y``
    and ``ud1`` (≥ 1 entry) and ``ud2`` (≥ 2 entries); their lengths against the law are
    the controller's to check."""
    for name, least in (("y", 1), ("ud1", 1), ("ud2", 2)):
        value = getattr(des, name, None)
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            arr = None
        if arr is None or arr.ndim != 1 or arr.size < least:
            got = type(value).__name__ if arr is None else f"shape {arr.shape}"
            raise TrajectoryError(
                f"the trajectory's des.{name} at t = {t:.6g} s must be at least {least} "
                f"number{'s' if least > 1 else ''}, got {got}"
            )
        if not np.all(np.isfinite(arr)):
            raise TrajectoryError(
                f"the trajectory's des.{name} at t = {t:.6g} s must be finite, got {arr.tolist()}"
            )

"""nhmf's closed loop on the MuJoCo plant: :func:`close_loop` (per step in Python, or
:mod:`nhmf.plants.mujoco.compiled`'s C loop driving MuJoCo's ``mj_step`` itself),
:func:`simulate_mujoco` (a robot by name) and :func:`sweep_run` (one run of a sweep)."""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ... import _checks
from ...errors import SettingError
from .build import MujocoPlant, _mujoco_warnings, plant_for_base, plant_for_trolley
from .settings import MujocoSettings, _import_mujoco, substeps


@dataclass
class _Series:
    slip: list[Any] = field(default_factory=list)
    normal: list[float] = field(default_factory=list)
    contacts: list[int] = field(default_factory=list)


def _reach(cons: Any, q0: np.ndarray) -> dict[str, Any]:
    from ...constraints import force_reachability

    return force_reachability(cons.J(q0), cons.R(q0), cons.B(q0))


def close_loop(
    plant: MujocoPlant,
    controller: Any,
    trajectory: Any,
    *,
    model: Any,
    q0: np.ndarray,
    qdot0: np.ndarray,
    t_end: float,
    dt: float = 1e-3,
    lambda_d: float = 0.0,
    torque_limits: Sequence[float] | None = None,
    joint_torques: Callable[[np.ndarray], Sequence[float]] | None = None,
    progress: Callable[[float], None] | None = None,
    meta: dict[str, Any] | None = None,
    compiled: bool = True,
    conditions: Any = None,
) -> Any:
    """nhmf's loop on ``plant`` (see the module docstring); returns
    :class:`~nhmf.simulate.Results` with λ measured from the contacts and
    ``meta["mujoco"]`` holding the settings, the slip velocities and the normal force.

    ``model`` is nhmf's model of the plant (for V and nhmf's λ), ``joint_torques`` maps
    the loop's τ to the MuJoCo motors (default: in order), ``torque_limits`` clips τ.
    ``compiled``: run the steps in C where the law and MuJoCo allow
    (:mod:`nhmf.plants.mujoco.compiled`; ``meta["compiled_loop"]`` counts them), else
    (False, or what C leaves) step MuJoCo from Python — the same results to round-off.

    ``conditions``: a loop like a robot's (:mod:`nhmf.conditions`: controller rate and
    hold, delay, encoders, state noise; force noise on the recorded λ, which the wheel
    torques do not use; a disturbance d(t) on nhmf's coordinates, held in MuJoCo's
    ``qfrc_applied`` over each step by :meth:`MujocoPlant.apply_force`), in C as in
    Python; a run the C loop cannot finish under them runs again, whole, in Python (one
    :class:`~nhmf.errors.PerformanceWarning`).
    """
    from ...switching import SwitchedTrajectory

    if isinstance(trajectory, SwitchedTrajectory):
        raise SettingError(
            f"the MuJoCo plant does not switch charts yet: the {trajectory.name!r} path needs "
            "chart switching; run it on nhmf's own plant (drop --plant mujoco)"
        )
    t_end = _checks.positive(t_end, "t_end")
    dt = _checks.positive(dt, "dt")
    if conditions is not None and conditions.ideal(dt):
        conditions = None
    if conditions is not None:
        conditions.schedule(dt, t_end)
    sub = substeps(dt, plant.settings)
    cons = controller.constraints
    n = cons.n
    q0 = _checks.vector(q0, n, "q0")
    qdot0 = _checks.vector(qdot0, n, "qdot0")
    limits = None if torque_limits is None else _checks.vector(torque_limits, cons.r, "limits")
    plant.lateral_sign = 1.0
    qf0 = np.concatenate([q0[:3], np.zeros(2)])
    plant.lateral_sign = 1.0 if cons.J(q0)[0, :2] @ plant.J(qf0)[0, :2] >= 0 else -1.0
    with _mujoco_warnings(plant._mj) as said:  # not MUJOCO_LOG.TXT in the user's folder
        return _close_loop(
            plant, controller, trajectory, model=model, q0=q0, qdot0=qdot0, t_end=t_end,
            dt=dt, sub=sub, lambda_d=lambda_d, limits=limits, joint_torques=joint_torques,
            progress=progress, meta=meta, said=said, compiled=compiled, conditions=conditions,
        )  # fmt: skip


def _close_loop(
    plant: MujocoPlant,
    controller: Any,
    trajectory: Any,
    *,
    model: Any,
    q0: np.ndarray,
    qdot0: np.ndarray,
    t_end: float,
    dt: float,
    sub: int,
    lambda_d: float,
    limits: np.ndarray | None,
    joint_torques: Callable[[np.ndarray], Sequence[float]] | None,
    progress: Callable[[float], None] | None,
    meta: dict[str, Any] | None,
    said: list[str],
    compiled: bool,
    conditions: Any = None,
) -> Any:
    from ...simulate import (
        Results,
        desired_q,
        lambda_axis_body,
    )

    cons = controller.constraints
    m = cons.m
    K = controller.K_lambda
    IK = np.eye(m) + K
    lam_d = np.full(m, float(lambda_d))
    adaptive = getattr(controller, "adaptation", None) is not None
    beta_hat = controller.initial_beta_hat() if adaptive else None
    plant.reset(q0, qdot0)
    eta = 0.0
    steps = math.ceil(t_end / dt - 1e-9)
    rec: dict[str, list[Any]] = {k: [] for k in Results.__dataclass_fields__ if k != "meta"}
    series = _Series()
    to_joints = joint_torques or (lambda tau: tau.tolist())
    wall = time.perf_counter()
    next_report = 0.0
    lam_meas = np.zeros(m)
    # nhmf.conditions' sampled loop (as nhmf.simulate's): ticks every kc steps on the
    # measured state, a ring of the commands in flight, η and β̂ at the period's end
    kc, delay, memory, draws_, mask, sched = 1, 0, None, None, None, None
    ring: list[np.ndarray | None] = []
    if conditions is not None:
        from ...conditions import draws, rotational

        sched = conditions.schedule(dt, t_end)
        kc, delay = sched.every, sched.delay
        ring = [None] * sched.slots
        draws_ = draws(conditions, steps=steps, dt=dt, n=cons.n, m=m)
        mask = rotational(model)
    k_start, loop, crec = 0, None, None
    arm_note = None  # how the run with an arm was stepped (meta["arm"]["loop"])
    if plant.n_arm:  # the arm's motors saturate in MuJoCo: τ records what they apply
        limits = _arm_clip(plant, limits)
        arm_note = _arm_decline(controller, trajectory, compiled, joint_torques)
    if compiled and joint_torques is None and (not plant.n_arm or arm_note is None):
        from .compiled import compiled_loop

        loop = compiled_loop(plant, controller, model, dt=dt, sub=sub, limits=limits)
        if loop is None and plant.n_arm:
            arm_note = ARM_LOOP_PYTHON.format(
                reason="the C loop declined the law, the plant or this MuJoCo"
            )
    if loop is not None:
        if sched is not None and mask is not None:
            loop.sample(sched, mask, draws_, steps)
        k_start, eta, beta_hat, crec, mrec = _run_compiled(
            loop, plant, trajectory, dt=dt, steps=steps, eta=eta, beta_hat=beta_hat,
            progress=progress,
        )  # fmt: skip
        if sched is not None and k_start <= steps:  # the sampled state stays in C: redo
            from ...errors import PerformanceWarning

            warnings.warn(
                f"the MuJoCo loop in C left step {k_start} under the loop conditions: the "
                "Python loop runs the whole run again",
                PerformanceWarning,
                stacklevel=3,
            )
            if plant.n_arm:
                arm_note = ARM_LOOP_PYTHON.format(
                    reason=f"the C loop left step {k_start} under the loop conditions"
                )
            plant.reset(q0, qdot0)
            k_start, loop, crec, eta = 0, None, None, 0.0
            beta_hat = controller.initial_beta_hat() if adaptive else None
            next_report = 0.0
        else:
            series.slip = mrec[:k_start, :3].tolist()
            series.normal = mrec[:k_start, 3].tolist()
            series.contacts = mrec[:k_start, 4].astype(int).tolist()
            next_report = k_start * dt
    from ... import accel

    tick = accel.law_tick(controller)  # the law's tick, fast where it can be
    held_cmd: Any = None
    for k in range(k_start, steps + 1):
        t = k * dt
        q, qdot, qf, qdf = plant.state()
        des = trajectory.at(t)
        if sched is None:
            cmd = tick(t, q, qdot, eta, des, beta_hat)
            tau = _wheel_tau(cons, model, cmd, q, qdot, lam_d, K, IK, limits)
        else:
            from ...conditions import measure

            if k % kc == 0:
                assert draws_ is not None and mask is not None
                qm, qdm, memory = measure(q, qdot, k, sched, mask, draws_.state, memory)
                held_cmd = tick(t, qm, qdm, eta, des, beta_hat)
                ring[(k // kc) % len(ring)] = _wheel_tau(
                    cons, model, held_cmd, qm, qdm, lam_d, K, IK, limits
                )
            cmd = held_cmd
            arrived = (k - delay) // kc if k >= delay else -1
            got = ring[arrived % len(ring)] if arrived >= 0 else None
            tau = np.zeros(cons.r) if got is None else got
        D = model.D(q)
        x = cmd.R2 @ (cmd.u - cmd.z)
        V = cmd.V1 + 0.5 * float(x @ (D @ x))
        Jf = plant.J(qf)
        if k < steps:
            if draws_ is not None and draws_.disturbance is not None:
                plant.apply_force(draws_.disturbance[k])  # not part of the recorded τ
            meas = plant.step(list(to_joints(tau)), sub, Jf)
            lam_meas = meas.lam
            series.normal.append(meas.normal)
            series.contacts.append(meas.contacts)
        else:
            lam_meas = plant.contact_forces(plant.directions(Jf))[0]
            series.normal.append(series.normal[-1] if series.normal else 0.0)
            series.contacts.append(series.contacts[-1] if series.contacts else 0)
        if draws_ is not None and draws_.force is not None:  # the force sensor's noise
            lam_meas = np.concatenate([lam_meas[:m] + draws_.force[k], lam_meas[m:]])
        series.slip.append((Jf @ qdf).tolist())
        for name, value in (
            ("t", t),
            ("q", q),
            ("q_d", desired_q(des.q, q)),
            ("qdot", qdot),
            ("y", cmd.y),
            ("y_d", des.y),
            ("u", cmd.u),
            ("u_d", (des.ud1[0], des.ud2[0])),
            ("z", cmd.z),
            ("eta", eta),
            ("tau", tau),
            ("lambda_", lam_meas[:m]),
            ("lambda_d", lam_d),
            ("V", V),
            ("V1", cmd.V1),
            ("beta_hat", beta_hat if adaptive else np.zeros(0)),
        ):
            rec[name].append(value)
        if not (math.isfinite(float(np.sum(q))) and math.isfinite(float(np.sum(tau)))):
            from ...errors import SimulationDivergedError

            raise SimulationDivergedError(
                t, {"t": t, "q": q.tolist(), "qdot": qdot.tolist()}, "non-finite state on MuJoCo"
            )
        if (k + 1) % kc == 0:  # (every step in the ideal loop)
            eta += kc * dt * cmd.eta_dot if kc > 1 else dt * cmd.eta_dot
            if adaptive:
                step = kc * dt if kc > 1 else dt
                beta_hat = controller.project(beta_hat + step * cmd.beta_hat_dot)
        if progress is not None and t >= next_report:
            progress(t / t_end)
            next_report += t_end / 50
    if draws_ is not None and draws_.disturbance is not None:
        plant.apply_force(None)
    if progress is not None:
        progress(1.0)
    arr = _arrays(rec, loop, crec, k_start, steps, dt, lam_d)
    info: dict[str, Any] = {
        "actuation": "wheels",
        "integrator": f"mujoco {plant.settings.integrator}",
        "dt": dt,
        "t_end": t_end,
        "gains": controller.gains.as_dict(),
        "adaptive": adaptive,
        "reachability": _reach(cons, q0),
        "lambda_axis_body": lambda_axis_body(cons, q0),
        "lambda_controllable": False,
        "constraint_names": cons.names,
        "chained_units": controller.chained.units(),
        "wall_time_s": time.perf_counter() - wall,
        "compiled_loop": k_start,
        **(meta or {}),
    }
    if limits is not None and np.all(np.isfinite(limits)):
        at_limit = np.abs(arr["tau"]) >= limits * (1 - 1e-12)
        info["torque_limits"] = limits.tolist()
        info["saturated_fraction"] = at_limit.mean(axis=0).tolist()
    if plant.n_arm:
        if arm_note is None:
            arm_note = ARM_LOOP_C if k_start > steps else ARM_LOOP_LEFT.format(k=k_start)
        info["arm"] = {**info.get("arm", {}), "loop": arm_note}
    if conditions is not None:
        info["conditions"] = conditions.as_meta()
    info["plant"] = "mujoco"
    info["mujoco"] = {
        "version": plant._mj.__version__,
        "settings": plant.settings.as_dict(),
        "base_joint": plant.base,
        "substeps": sub,
        "converted_meshes": sorted(plant.converted_meshes),
        "repaired_inertias": plant.repaired_inertias,
        "slip": series.slip,
        "slip_rows": ["lateral at Q", *(f"longitudinal {w.joint}" for w in plant.wheels)],
        "normal_force": series.normal,
        "wheel_contacts": series.contacts,
        "warnings": said,
    }
    return Results(**arr, meta=info)


#: how the MuJoCo loop ran a robot with an arm (``meta["arm"]["loop"]``): in C, ...
ARM_LOOP_C = (
    "compiled on MuJoCo: csrc/mjloop.c steps MuJoCo from C with the arm's compiled tick, "
    "its wheel and arm motors"
)
#: ... in C and then, from step k on, in Python (a step the C loop left), ...
ARM_LOOP_LEFT = "compiled on MuJoCo up to step {k}, then per-step Python (a step the C loop left)"
#: ... or in Python, with the reason
ARM_LOOP_PYTHON = "per-step Python on MuJoCo: {reason}"


def _arm_decline(
    controller: Any, trajectory: Any, compiled: bool, joint_torques: Any
) -> str | None:
    """Why a run with an arm cannot be the C loop's (``meta["arm"]["loop"]``), or None: it
    may be (:func:`~nhmf.plants.mujoco.compiled.compiled_loop` decides the rest)."""
    if not compiled:
        return ARM_LOOP_PYTHON.format(reason="the compiled loop was not asked for")
    if joint_torques is not None:
        return ARM_LOOP_PYTHON.format(reason="a joint_torques map the C loop does not apply")
    if getattr(trajectory, "motion", None) is None or not hasattr(trajectory, "base"):
        return ARM_LOOP_PYTHON.format(reason="the trajectory is not an nhmf.arm.ArmTrajectory")
    from .compiled import law_tick_or_why

    got = law_tick_or_why(controller)
    return ARM_LOOP_PYTHON.format(reason=got) if isinstance(got, str) else None


def _arm_clip(plant: MujocoPlant, limits: np.ndarray | None) -> np.ndarray | None:
    """The loop's clip of τ = (wheels, arm) on a plant with an arm: ``limits`` (the URDF
    efforts of every actuator, or None) with the arm's entries at most its motors' force
    limits (MuJoCo's ``actuator_forcerange``), the wheels' unclipped where ``limits`` is
    None; None if nothing clips."""
    arm = plant.arm_limits()
    if limits is None:
        if not np.any(np.isfinite(arm)):
            return None
        limits = np.concatenate([np.full(plant.n_wheels, math.inf), arm])
    out = np.array(limits, dtype=float)
    out[plant.n_wheels :] = np.minimum(out[plant.n_wheels :], arm)
    return out


def _wheel_tau(
    cons: Any,
    model: Any,
    cmd: Any,
    q: np.ndarray,
    qdot: np.ndarray,
    lam_d: np.ndarray,
    K: np.ndarray,
    IK: np.ndarray,
    limits: np.ndarray | None,
) -> np.ndarray:
    """The wheel torques of ``cmd`` at (q, q̇) (what the loop applies to the motors)."""
    from ...simulate import constrained_dynamics, wheel_torques

    R = cons.R(q)
    B = cons.B(q)
    Fm = cmd.F_motion
    RtB = R.T @ B
    if RtB.shape[0] == RtB.shape[1]:  # two wheels: τ = (Rᵀ B)⁻¹ Rᵀ F, nothing to choose
        tau = wheel_torques(RtB, R.T @ Fm, RtB, np.zeros(RtB.shape[1]))
    else:  # as nhmf's plant: the constraint part in least squares (exact force loop)
        J = cons.J(q)
        S = _checks.solve_small(J @ J.T, J)
        v = np.linalg.lstsq(R, qdot, rcond=None)[0]
        _, lam_free = constrained_dynamics(model, cons, q, v, Fm)
        target = S @ Fm - lam_d + _checks.solve_small(IK, K @ lam_free)
        tau = wheel_torques(RtB, R.T @ Fm, S @ B, target)
    if limits is not None:
        tau = np.clip(tau, -limits, limits)
    return tau


def _run_compiled(
    loop: Any,
    plant: MujocoPlant,
    trajectory: Any,
    *,
    dt: float,
    steps: int,
    eta: float,
    beta_hat: np.ndarray | None,
    progress: Callable[[float], None] | None,
) -> tuple[int, float, np.ndarray | None, np.ndarray, np.ndarray]:
    """Steps 0 … of the loop in C (:class:`~nhmf.plants.mujoco.compiled.CompiledLoop`),
    in chunks of a 50th of the run (progress reports between them), until the last or
    the first it leaves to Python: (steps done, η, β̂, record, MuJoCo record)."""
    from ...sampling import StepSamples
    from .compiled import MREC_WIDTH

    arm = getattr(loop, "n_arm", 0)
    # with an arm: the base's samples (vectorised) and the arm's rows appended
    desired = StepSamples(trajectory.base if arm else trajectory, dt=dt, steps=steps)
    rec = np.empty((steps + 1, loop.width))
    mrec = np.empty((steps + 1, MREC_WIDTH))
    aux = np.zeros(0) if beta_hat is None else np.asarray(beta_hat, dtype=float)
    state = np.concatenate([[eta, plant.yaw], aux])
    size = desired.block_size
    every = max(1, math.ceil((steps + 1) / 50))
    if progress is not None:
        progress(0.0)
    k = 0
    while k <= steps:
        b = k // size
        rows, q_d = desired.block(b)
        chunk = rows[k - b * size :][:every]
        i0 = k - b * size
        if arm:
            chunk, q_d, i0 = _arm_rows(trajectory.motion, chunk, q_d, i0, k, dt)
        done = loop.run(state, chunk, rec, mrec, k, steps)
        loop.fill_q_d(rec, q_d, i0, k, done)
        k += done
        if progress is not None:
            progress(min(k, steps) / max(steps, 1))
        if done < len(chunk):
            break
    plant.yaw = float(state[1])
    return k, float(state[0]), None if beta_hat is None else state[2:].copy(), rec, mrec


def _arm_rows(
    motion: Any, chunk: np.ndarray, q_d: np.ndarray | None, i0: int, k0: int, dt: float
) -> tuple[np.ndarray, np.ndarray | None, int]:
    """The C loop's rows of steps k0 … for a base with an arm: the base's ``chunk`` with
    the arm's (:func:`nhmf.accel.arm_rows`, at t = k dt) appended, and q_d as the Python
    loop's (the base's q_d, then q_a,d: :class:`nhmf.arm.ArmTrajectory`), from row 0."""
    from ...accel import arm_rows

    t = np.arange(k0, k0 + len(chunk)) * dt
    arm = arm_rows(motion, t)
    rows = np.ascontiguousarray(np.hstack([chunk, arm]))
    if q_d is not None:
        na = arm.shape[1] // 3
        q_d = np.hstack([q_d[i0 : i0 + len(chunk)], arm[:, :na]])
    return rows, q_d, 0


def _arrays(
    rec: dict[str, list[Any]],
    loop: Any,
    crec: np.ndarray | None,
    k_loop: int,
    steps: int,
    dt: float,
    lam_d: np.ndarray,
) -> dict[str, np.ndarray]:
    """The arrays of :class:`~nhmf.simulate.Results`: the C loop's first ``k_loop`` rows
    of ``crec``, then the Python loop's ``rec``."""
    arr = {k: np.array(v, dtype=float) for k, v in rec.items()}
    if loop is not None and crec is not None and k_loop > 0:
        names = "q q_d qdot y y_d u u_d z eta tau lambda_ V V1 beta_hat".split()
        cols = dict(zip(names, loop.columns(crec[:k_loop]), strict=True))
        cols["t"] = np.arange(k_loop) * dt
        cols["lambda_d"] = np.tile(lam_d, (k_loop, 1))
        for name, c in cols.items():
            py, c = arr[name], np.ascontiguousarray(c)
            if rec[name]:  # the Python loop took over from step k_loop
                c = np.concatenate([c, py.reshape(len(rec[name]), *c.shape[1:])])
            arr[name] = c
    arr["beta_hat"] = arr["beta_hat"].reshape(steps + 1, -1)
    return arr


def series(results: Any) -> dict[str, np.ndarray]:
    """The MuJoCo run's extra series as arrays: ``slip`` (N×3: lateral at Q, then the
    longitudinal slip of each wheel [m/s]), ``normal_force`` (N, [N])."""
    mjm = results.meta.get("mujoco")
    if not isinstance(mjm, dict):
        raise SettingError("these results are not from the MuJoCo plant (no meta['mujoco'])")
    return {k: np.asarray(mjm[k], dtype=float) for k in ("slip", "normal_force")}


def simulate_mujoco(
    robot: str,
    trajectory: str = "circle",
    *,
    settings: MujocoSettings | None = None,
    wheel_model: str = "massless",
    radius: float | None = None,
    speed: float | None = None,
    t_end: float = 60.0,
    dt: float = 1e-3,
    lambda_d: float | None = None,
    offset: Any = None,
    saturate: bool = True,
    wheel_radius: float | dict[str, float] | None = None,
    lock: dict[str, float] | None = None,
    gains: Any = None,
    progress: Callable[[float], None] | None = None,
    wheels: tuple[str, str] | None = None,
    package_dirs: Sequence[str] | None = None,
    controller: Any = None,
    joint_friction: str = "model",
    roles: Any = None,
    xacro_args: Any = None,
    conditions: Any = None,
    arm: Sequence[str] | str = (),
    arm_trajectory: Any = "hold",
) -> Any:
    """:func:`nhmf.run.simulate_urdf_base` (same options, same start, same controller)
    on the MuJoCo plant; ``robot="trolley"`` runs the paper's Sec. IV setting
    (:func:`nhmf.run.simulate`'s, with wheel torques).  ``controller`` replaces the
    default robust law (a sweep's adaptive law or baselines); ``conditions``: a loop
    like a robot's (:func:`close_loop`); ``arm``, ``arm_trajectory``: free arm joints
    and their desired motion (:mod:`nhmf.arm`), free and motor-driven in MuJoCo too
    (:class:`~nhmf.plants.mujoco.build.MujocoPlant`; in C where the law allows,
    ``meta["arm"]["loop"]`` says which loop ran)."""
    settings = settings or MujocoSettings()
    if not isinstance(settings, MujocoSettings):
        raise TypeError(f"settings must be a MujocoSettings, got {type(settings).__name__}")
    _import_mujoco()  # before any work
    substeps(dt, settings)
    if str(robot) == "trolley":
        if arm or arm_trajectory != "hold":
            raise SettingError("the trolley has no arm: drop arm and arm_trajectory")
        return _simulate_trolley(
            trajectory, settings=settings, radius=radius, speed=speed, t_end=t_end, dt=dt,
            lambda_d=lambda_d, offset=offset, gains=gains, progress=progress,
            controller=controller, conditions=conditions,
        )  # fmt: skip
    from ... import run

    setup = run.build_urdf_base(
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
        package_dirs=package_dirs,
        joint_friction=joint_friction,
        roles=roles,
        xacro_args=xacro_args,
        arm=arm,
        arm_trajectory=arm_trajectory,
    )
    plant = plant_for_base(setup, settings)
    q0, qdot0 = setup.start(offset)
    ctrl = controller or setup.controller
    limits = setup.robot.torque_limits() if saturate else None
    meta = setup.meta()
    meta["joint_friction"] = {
        **meta["joint_friction"],
        "mujoco": {j: list(bf) for j, bf in plant.joint_dynamics().items()},
    }
    return close_loop(
        plant,
        ctrl,
        setup.trajectory,
        model=setup.model,
        q0=q0,
        qdot0=qdot0,
        t_end=t_end,
        dt=dt,
        lambda_d=0.0 if lambda_d is None else lambda_d,
        torque_limits=limits,
        progress=progress,
        meta=meta,
        conditions=conditions,
    )


def _simulate_trolley(
    trajectory: str,
    *,
    settings: MujocoSettings,
    radius: float | None,
    speed: float | None,
    t_end: float,
    dt: float,
    lambda_d: float | None,
    offset: Any,
    gains: Any,
    progress: Callable[[float], None] | None,
    controller: Any,
    conditions: Any = None,
) -> Any:
    from ... import run

    parts = run.build("trolley", trajectory, radius=radius, speed=speed, t_end=t_end, gains=gains)
    sysm, sc, model, traj = (parts[k] for k in ("system", "scenario", "model", "trajectory"))
    off = _checks.vector(sc.offset if offset is None else offset, 3, "offset")
    q0 = traj.at(0.0).q + off
    sysm.chained.check_chart(q0, t=0.0)
    plant = plant_for_trolley(settings)
    meta = {
        "robot": sysm.spec.robot,
        "system": sysm.name,
        "n": 3,
        "controller": "robust motion/force (Oya, Su & Katoh 2003, eqs. (15)-(19), n = 3)",
        "trajectory": trajectory,
        "trajectory_parameters": {"radius": radius or sc.radius, "speed": speed or sc.speed},
        "chart": sysm.chained.chart,
        "coordinates": list(model.coordinate_names),
        "actuators": list(sysm.spec.actuators),
    }
    return close_loop(
        plant,
        controller or parts["controller"],
        traj,
        model=model,
        q0=q0,
        qdot0=np.zeros(3),
        t_end=t_end,
        dt=dt,
        lambda_d=sc.lambda_d if lambda_d is None else lambda_d,
        progress=progress,
        meta=meta,
        conditions=conditions,
    )


# -- sweeps -----------------------------------------------------------------------------


def sweep_run(
    spec: Any, prob: Any, controller: Any, friction: float, *, conditions: Any = None
) -> Any:
    """One run of a ``plant="mujoco"`` sweep (:func:`nhmf.sweep.run_one`): ``controller``
    on the MuJoCo plant of the sweep's base (``prob.setup``) with wheel–ground friction
    ``friction``, from the sweep's start, with its torque limits, under the sweep's loop
    ``conditions`` (:mod:`nhmf.conditions`; None: the ideal loop)."""
    plant = plant_for_base(prob.setup, MujocoSettings(friction=friction))
    return close_loop(
        plant,
        controller,
        prob.trajectory,
        model=prob.model,
        q0=prob.q0,
        qdot0=prob.qdot0,
        t_end=spec.horizon,
        dt=spec.dt,
        lambda_d=prob.lambda_d,
        torque_limits=prob.torque_limits,
        meta={"friction": friction},
        conditions=conditions,
    )

"""The accelerator (nhmf.accel): the compiled closed loop against the per-step path.

The per-step path of :func:`nhmf.simulate.simulate` (itself tested against the numeric
reference in test_simulate.py and test_reference.py) is the reference here: every variant
the compiled loop takes must give the same results to round-off, and every step it
cannot take (divergence, a bad sample) must end as the per-step path ends.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from conftest import compiled_paths
from nhmf import accel, errors, native, paper
from nhmf.accel import fast_tick
from nhmf.baselines import ComputedTorqueController, KinematicPDController
from nhmf.conditions import Conditions
from nhmf.controller import Adaptation, Gains, RobustMotionForceController
from nhmf.simulate import SimOptions, simulate
from nhmf.trajectory import Desired, Trajectory

FIELDS = ("q", "q_d", "qdot", "y", "y_d", "u", "u_d", "z", "eta", "tau", "lambda_", "V", "V1")

needs_compiler = compiled_paths(
    native.enabled() and native.compiler() is not None, "no compiled loop here"
)


def _paper_controller(parts, kind):
    model, cons, ch = parts["model"], parts["constraints"], parts["chained"]
    basis = paper.paper_basis(model)
    if kind == "adaptive":
        box = Adaptation(gamma=5.0, lower=[0.5, 0.1], upper=[0.9, 0.35])
        return RobustMotionForceController(model, cons, ch, Gains(), basis=basis, adaptation=box)
    if kind == "computed-torque":
        return ComputedTorqueController(model, cons, ch, Gains(), basis=basis)
    if kind == "pd":
        return KinematicPDController(model, cons, ch, Gains(), K_p=30.0, K_d=2.0)
    return parts["controller"]


VARIANTS = {
    "robust": ("robust", {}),
    "wheels-saturated": ("robust", {"actuation": "wheels", "torque_limits": (20.0, 20.0)}),
    "sensor": ("robust", {"force_feedback": "sensor", "sensor_bandwidth": 50.0}),
    "adaptive-box": ("adaptive", {}),
    "computed-torque": ("computed-torque", {}),
    "pd": ("pd", {}),
    "pd-wheels": ("pd", {"actuation": "wheels"}),
}


def _both(monkeypatch, plant, ctrl, traj, **kw):
    """(compiled loop's results, per-step results, whether the loop ran)."""
    built = []
    real = accel.closed_loop

    def spy(*a, **k):
        loop = real(*a, **k)
        built.append(loop)
        return loop

    monkeypatch.setattr(accel, "closed_loop", spy)
    fast = simulate(plant, ctrl, traj, **kw)
    monkeypatch.setattr(accel, "closed_loop", lambda *a, **k: None)
    slow = simulate(plant, ctrl, traj, **kw)
    return fast, slow, bool(built) and built[-1] is not None


def _assert_same(fast, slow, rtol=1e-11):
    for name in (*FIELDS, "beta_hat"):
        a, b = getattr(fast, name), getattr(slow, name)
        assert a.shape == b.shape, name
        if a.size:
            scale = 1.0 + float(np.nanmax(np.abs(b)))
            assert float(np.nanmax(np.abs(a - b))) <= rtol * scale, name
            assert np.array_equal(np.isnan(a), np.isnan(b)), name


@needs_compiler
@pytest.mark.parametrize("integrator", ["semi-implicit", "rk4"])
@pytest.mark.parametrize("variant", list(VARIANTS))
def test_compiled_loop_equals_the_per_step_path(monkeypatch, variant, integrator):
    kind, opts = VARIANTS[variant]
    parts = paper.build(paper.PaperSetup(plant_m=0.7, plant_I_o=0.3))  # plant ≠ model
    ctrl = _paper_controller(parts, kind)
    fast, slow, ran = _both(
        monkeypatch,
        parts["plant"],
        ctrl,
        parts["trajectory"],
        q0=paper.Q0,
        lambda_d=10.0 if opts.get("actuation") != "wheels" else 0.0,
        options=SimOptions(t_end=0.6, integrator=integrator, **opts),
    )
    assert ran
    assert fast.meta["compiled_loop"] == len(fast.t) and slow.meta["compiled_loop"] == 0
    _assert_same(fast, slow)
    if "torque_limits" in opts:  # the limits were reached: the clipped branch ran
        assert max(fast.meta["saturated_fraction"]) > 0


#: nhmf.conditions' sampled loops the compiled loop runs too (issue #26)
SAMPLED = {
    "everything": Conditions(
        control_rate=500.0,
        control_delay=1,
        encoder_ticks=1024,
        velocity_cutoff=40.0,
        state_noise=1e-4,
        force_noise=0.05,
        disturbance="sine:0.3@1.5",
        seed=5,
    ),
    "100Hz-1ms-random": Conditions(
        control_rate=100.0, control_delay_s=2e-3, encoder_ticks=4096, disturbance="random:0.5"
    ),
}


@needs_compiler
@pytest.mark.parametrize("sampled", list(SAMPLED))
@pytest.mark.parametrize("variant", list(VARIANTS))
def test_compiled_sampled_loop_equals_the_per_step_path(monkeypatch, variant, sampled):
    kind, opts = VARIANTS[variant]
    cond = SAMPLED[sampled]
    if "sensor" in variant:  # (the sampled sensor loop with K_λ = 10 needs a fast rate)
        cond = dataclasses.replace(cond, control_rate=1000.0)
    parts = paper.build(paper.PaperSetup(plant_m=0.7, plant_I_o=0.3))  # plant ≠ model
    ctrl = _paper_controller(parts, kind)
    fast, slow, ran = _both(
        monkeypatch,
        parts["plant"],
        ctrl,
        parts["trajectory"],
        q0=paper.Q0,
        lambda_d=10.0 if opts.get("actuation") != "wheels" else 0.0,
        options=SimOptions(t_end=0.6, conditions=cond, **opts),
    )
    assert ran
    assert fast.meta["compiled_loop"] == len(fast.t) and slow.meta["compiled_loop"] == 0
    assert fast.meta["conditions"] == cond.as_meta()
    _assert_same(fast, slow, rtol=1e-9)


@needs_compiler
@pytest.mark.parametrize("noisy", [False, True])
def test_compiled_sampled_loop_on_tiago(monkeypatch, noisy):
    from nhmf import run

    parts = run.build_urdf_base("tiago", "circle", wheel_model="massless", t_end=0.5)
    q0, qdot0 = parts.start()
    cond = Conditions(control_rate=100.0, encoder_ticks=4096, control_delay_s=1e-3)
    if noisy:
        cond = dataclasses.replace(
            cond, state_noise=1e-4, force_noise=0.1, disturbance="random:0.2", seed=2
        )
    opts = SimOptions(
        t_end=0.5,
        actuation="wheels",
        torque_limits=parts.robot.torque_limits(),
        conditions=cond,
    )
    fast, slow, ran = _both(
        monkeypatch,
        parts.model,
        parts.controller,
        parts.trajectory,
        q0=q0,
        qdot0=qdot0,
        options=opts,
    )
    assert ran and fast.meta["compiled_loop"] == len(fast.t)
    _assert_same(fast, slow, rtol=1e-9)
    k = np.arange(len(fast.t))
    held = fast.tau[np.maximum(k - (k - 1) % 10, 0)]  # the tick's command from step 10 j + 1
    assert np.array_equal(fast.tau[1:], held[1:]) and not np.any(fast.tau[0])


@needs_compiler
@pytest.mark.parametrize(
    "name, wheel_model, integrator",
    [
        ("tiago", "full", "semi-implicit"),
        ("tiago", "massless", "semi-implicit"),
        ("tiago", "full", "rk4"),
    ],
    ids=["full", "massless", "full-rk4"],
)
def test_compiled_loop_on_a_urdf_base(monkeypatch, name, wheel_model, integrator):
    from nhmf import run

    parts = run.build_urdf_base(name, "circle", wheel_model=wheel_model, t_end=0.4)
    q0, qdot0 = parts.start()
    opts = SimOptions(
        t_end=0.4,
        actuation="wheels",
        torque_limits=parts.robot.torque_limits(),
        integrator=integrator,
    )
    fast, slow, ran = _both(
        monkeypatch,
        parts.model,
        parts.controller,
        parts.trajectory,
        q0=q0,
        qdot0=qdot0,
        options=opts,
    )
    assert ran and fast.meta["compiled_loop"] == len(fast.t)
    _assert_same(fast, slow, rtol=1e-10)


@needs_compiler
@pytest.mark.parametrize(
    "system, integrator",
    [("chain-5", "semi-implicit"), ("tractor-2-trailers", "semi-implicit"), ("chain-5", "rk4")],
)
def test_compiled_loop_on_the_systems(monkeypatch, system, integrator):
    from nhmf import run

    parts = run.build(system, "circle", t_end=0.3)
    traj = parts["trajectory"]
    des0 = traj.at(0.0)
    q0 = des0.q + np.asarray(parts["scenario"].offset)
    qdot0 = run.moving_start(parts["system"].constraints, parts["system"].chained, q0, des0)
    fast, slow, ran = _both(
        monkeypatch,
        parts["model"],
        parts["controller"],
        traj,
        q0=q0,
        qdot0=qdot0,
        options=SimOptions(t_end=0.3, integrator=integrator),
    )
    assert ran and fast.meta["compiled_loop"] == len(fast.t)
    _assert_same(fast, slow, rtol=1e-10)


@needs_compiler
@pytest.mark.parametrize("seed", range(3))
def test_the_loops_D_and_h_are_pinocchios(seed):
    """D and h of the recursion = Pinocchio's crba and nonLinearEffects (tiago with its
    wheels as moving bodies: revolute joints off the base)."""
    from nhmf import fused, run

    parts = run.build_urdf_base("tiago", "circle", wheel_model="full", t_end=1.0)
    plant, ctrl = parts.model, parts.controller
    module = native.load_loop(fast_tick(ctrl).fused, fused.build_plant(ctrl.constraints))
    assert module is not None
    mdl = native.tree(plant.model, 3)
    rng = np.random.default_rng(seed)
    n = plant.n
    q, qd = rng.normal(size=(2, n))
    out = np.empty(n * n + n)
    assert module.dh(q, qd, mdl, np.ascontiguousarray(plant.beta), out) == 0
    q_pin, _ = plant.to_pinocchio(q)
    data = plant.model.createData()
    D = pin.crba(plant.model, data, q_pin)
    D = np.triu(D) + np.triu(D, 1).T
    h = pin.nonLinearEffects(plant.model, data, q_pin, qd)
    np.testing.assert_allclose(out[: n * n].reshape(n, n), D, atol=1e-12 * (1 + abs(D).max()))
    np.testing.assert_allclose(out[n * n :], h, atol=1e-12 * (1 + abs(h).max()))
    assert module.dh(q, qd, mdl, np.ascontiguousarray(plant.beta)[:-1], out) == 1  # wrong size


@needs_compiler
@pytest.mark.parametrize("integrator", ["semi-implicit", "rk4"])
def test_divergence_ends_as_on_the_per_step_path(monkeypatch, integrator):
    """Gains far too high for the step: both paths stop with the same error, at the same
    step, with the same last state."""
    parts = paper.build()
    ctrl = RobustMotionForceController(
        parts["model"],
        parts["constraints"],
        parts["chained"],
        Gains(K_e=1e7),
        basis=paper.paper_basis(parts["model"]),
    )
    kw = {"q0": paper.Q0, "options": SimOptions(t_end=2.0, dt=1e-2, integrator=integrator)}
    got = []
    for loop in (accel.closed_loop, lambda *a, **k: None):
        monkeypatch.setattr(accel, "closed_loop", loop)
        with pytest.raises(errors.SimulationDivergedError) as exc:
            simulate(parts["plant"], ctrl, parts["trajectory"], **kw)
        got.append(exc.value)
    assert got[0].t == got[1].t and str(got[0]) == str(got[1])
    assert repr(got[0].last_state) == repr(got[1].last_state)  # (NaN != NaN)


class _BadAt(Trajectory):
    """The paper's circle with a NaN sample from t = 0.25 s on."""

    def __init__(self, inner):
        self.inner, self.n = inner, inner.n

    def at(self, t):
        d = self.inner.at(t)
        if t >= 0.25:
            return dataclasses.replace(d, ud1=np.full_like(d.ud1, np.nan))
        return Desired(y=d.y, ud1=d.ud1, ud2=d.ud2, q=d.q, qdot=d.qdot)


@needs_compiler
@pytest.mark.parametrize("integrator", ["semi-implicit", "rk4"])
def test_a_bad_sample_mid_run_is_reported_by_the_per_step_path(monkeypatch, integrator):
    parts = paper.build()
    traj = _BadAt(parts["trajectory"])
    monkeypatch.setattr("nhmf.simulate._check_trajectory", lambda *a, **k: None)
    with pytest.raises(errors.TrajectoryError, match="t = 0.25"):
        simulate(
            parts["plant"],
            parts["controller"],
            traj,
            q0=paper.Q0,
            options=SimOptions(t_end=0.5, integrator=integrator),
        )


def test_no_compiled_loop_for_a_replaced_tick(monkeypatch):
    parts = paper.build()
    real = accel.closed_loop

    class Own(RobustMotionForceController):
        def tick(self, *a, **k):
            return super().tick(*a, **k)

    own = Own(parts["model"], parts["constraints"], parts["chained"], Gains())
    fplant = __import__("nhmf.fused", fromlist=["build_plant"]).build_plant(parts["constraints"])
    kw = dict(dt=1e-3, wheels=False, sensor=False, omega=1.0, tau_max=None)
    assert real(parts["plant"], own, fplant, lambda_d=np.zeros(1), K=np.eye(1), **kw) is None


@needs_compiler
def test_the_tractor_with_three_trailers_is_compiled(monkeypatch):
    """Its kinematics (~20 000 sympy operations, fused.MAX_KINEMATICS_OPS) are generated
    and compiled: every step on the compiled loop, equal to the numeric reference path
    (the objects' methods, no generated code) to round-off."""
    from nhmf import run

    parts = run.build("tractor-3-trailers", "circle", t_end=0.2)
    des0 = parts["trajectory"].at(0.0)
    q0 = des0.q + np.asarray(parts["scenario"].offset)
    sysm, ctrl = parts["system"], parts["controller"]
    qdot0 = run.moving_start(sysm.constraints, sysm.chained, q0, des0)
    args = (parts["model"], ctrl, parts["trajectory"])
    kw = {"q0": q0, "qdot0": qdot0, "options": SimOptions(t_end=0.2)}
    with monkeypatch.context() as m:
        object.__setattr__(ctrl, accel._CACHE, (None,))  # its own tick only
        m.setattr("nhmf.simulate._fused_plant", lambda cons: None)
        slow = simulate(*args, **kw)
    del ctrl.__dict__[accel._CACHE]  # now with its accelerator
    fast = simulate(*args, **kw)
    assert slow.meta["compiled_loop"] == 0
    assert fast.meta["compiled_loop"] == len(fast.t) == 201
    _assert_same(fast, slow, rtol=1e-9)


# ------------------------------------------------------------------ a base with an arm
TIAGO_ARM = ("torso_lift_joint", *(f"arm_{i}_joint" for i in range(1, 8)))
STRETCH = "stretch_urdf:stretch_description_SE3_eoa_wrist_dw3_tool_sg3"
STRETCH_ARM = ("joint_lift", "joint_arm_l3", "joint_arm_l2", "joint_arm_l1", "joint_arm_l0")


def _arm_setup(robot, arm, t_end, controller="robust", arm_trajectory="sine", joint_friction=None):
    """``robot`` with ``arm`` free; tiago without its arm's URDF friction unless
    ``joint_friction`` says (test_an_arms_joint_friction_on_the_compiled_loop has it)."""
    from nhmf import run

    if joint_friction is None:
        joint_friction = "ignore" if robot == "tiago" else "model"
    return run.build_urdf_base(
        robot, "circle", t_end=t_end, arm=arm, arm_trajectory=arm_trajectory,
        controller=controller, joint_friction=joint_friction,
    )  # fmt: skip


def _arm_both(monkeypatch, parts, t_end, **kw):
    q0, qdot0 = parts.start()
    opts = SimOptions(
        t_end=t_end, actuation="wheels", torque_limits=parts.robot.torque_limits(), **kw
    )
    return _both(
        monkeypatch, parts.model, parts.controller, parts.trajectory, q0=q0, qdot0=qdot0,
        options=opts, meta=parts.meta(),
    )  # fmt: skip


@needs_compiler
@pytest.mark.parametrize(
    "robot, controller, integrator, t_end",
    [
        ("tiago", "robust", "semi-implicit", 1.0),
        ("tiago", "robust", "rk4", 0.2),
        ("tiago", "adaptive", "semi-implicit", 0.3),
        ("tiago", "computed-torque", "semi-implicit", 0.3),
        ("tiago", "pd", "semi-implicit", 0.3),
        ("stretch", "robust", "semi-implicit", 0.5),
    ],
)
def test_compiled_loop_with_an_arm_equals_the_per_step_path(
    monkeypatch, robot, controller, integrator, t_end
):
    """A base with an arm (nhmf.arm) on the compiled loop: the arm's kinematic loop, its
    desired motion in the rows, p = 2 + n_a velocities, per-joint torque limits — the
    per-step (Python, numeric) path's results to round-off, and meta says which ran."""
    name, arm = ("tiago", TIAGO_ARM) if robot == "tiago" else (STRETCH, STRETCH_ARM)
    parts = _arm_setup(name, arm, t_end, controller)
    fast, slow, ran = _arm_both(monkeypatch, parts, t_end, integrator=integrator)
    assert ran and fast.meta["compiled_loop"] == len(fast.t)
    assert fast.meta["arm"]["loop"].startswith("compiled")
    assert slow.meta["arm"]["loop"].startswith("per-step")
    assert fast.u.shape[1] == 2 + len(arm) and fast.tau.shape[1] == 2 + len(arm)
    _assert_same(fast, slow, rtol=1e-9)


@needs_compiler
@pytest.mark.parametrize(
    "mode, controller, integrator, t_end",
    [
        ("model", "robust", "semi-implicit", 1.0),
        ("hide", "robust", "semi-implicit", 1.0),
        ("model", "robust", "rk4", 0.2),
        ("model", "adaptive", "semi-implicit", 0.3),
        ("model", "computed-torque", "semi-implicit", 0.3),
    ],
)
def test_an_arms_joint_friction_on_the_compiled_loop(
    monkeypatch, mode, controller, integrator, t_end
):
    """tiago's torso and seven arm joints with their URDF <dynamics> (nhmf.friction: the
    law's dry part on v_r, k_fric; the plant's lagged damper h K, k_damp, in the loop's
    implicit step): the compiled loop is the per-step path to round-off."""
    parts = _arm_setup("tiago", TIAGO_ARM, t_end, controller, joint_friction=mode)
    jf = parts.model.joint_friction
    assert jf is not None and jf.implicit and jf.r == 2 + len(TIAGO_ARM)
    assert (parts.controller.model.joint_friction is not None) == (mode == "model")
    fast, slow, ran = _arm_both(monkeypatch, parts, t_end, integrator=integrator)
    assert ran and fast.meta["compiled_loop"] == len(fast.t)
    assert fast.meta["arm"]["loop"].startswith("compiled")
    assert slow.meta["arm"]["loop"].startswith("per-step")
    assert fast.meta["status"] == slow.meta["status"] == "ok"
    _assert_same(fast, slow, rtol=1e-9)


@needs_compiler
def test_an_arms_implicit_friction_through_the_wheels_on_the_compiled_loop(monkeypatch):
    """The lagged damper with friction on the wheels' columns too (tiago's wheels have
    none): K's base block is not zero (w_k of a wheel involves x, y, θ) — the compiled
    loop is still the per-step path.  (h K Ṙv, which the loop's first pass subtracts,
    stays 0 here: w_kᵀṘv = 0, a wheel's rate is a column of v for a differential base.)"""
    parts = _arm_setup("tiago", TIAGO_ARM, 0.5, joint_friction="hide")
    jf = parts.model.joint_friction
    c = jf.coefficients.copy()
    c[[0, 1]], c[[jf.r, jf.r + 1]] = 2.0, 1.0  # b, f of both wheels
    plant = parts.model.with_joint_friction(jf.with_coefficients(c))
    q0, qdot0 = parts.start()
    opts = SimOptions(t_end=0.5, actuation="wheels", torque_limits=parts.robot.torque_limits())
    fast, slow, ran = _both(
        monkeypatch, plant, parts.controller, parts.trajectory, q0=q0, qdot0=qdot0,
        options=opts, meta=parts.meta(),
    )  # fmt: skip
    assert ran and fast.meta["compiled_loop"] == len(fast.t)
    assert fast.meta["status"] == slow.meta["status"] == "ok"
    _assert_same(fast, slow, rtol=1e-9)


@needs_compiler
def test_an_arms_joint_friction_on_the_sampled_loop_takes_the_per_step_path(monkeypatch):
    """nhmf.conditions' compiled sampled loop steps the plant explicitly: with an arm's
    implicit friction it declines, the per-step sampled loop runs and meta says why."""
    parts = _arm_setup("tiago", TIAGO_ARM, 0.05, joint_friction="model")
    cond = Conditions(control_rate=500.0)
    fast, _, ran = _arm_both(monkeypatch, parts, 0.05, conditions=cond)
    assert not ran and fast.meta["compiled_loop"] == 0 and fast.meta["status"] == "ok"
    assert fast.meta["arm"]["loop"].startswith("per-step Python: the arm joints' friction on")


@needs_compiler
def test_an_arm_follows_a_csv_motion_on_the_compiled_loop(monkeypatch, tmp_path):
    """A CSV arm motion (a spline, held after its end) reaches the loop as sine does."""
    parts0 = _arm_setup(STRETCH, STRETCH_ARM, 0.3)
    ref = np.array([a.reference for a in parts0.robot.arm])
    t = np.array([0.0, 0.1, 0.2])
    rows = [ref + np.array([0.0, 0.01, 0.0, 0.0, 0.01])[: len(ref)] * k for k in range(3)]
    path = tmp_path / "arm.csv"
    names = [a.name for a in parts0.robot.arm]
    path.write_text(
        "t," + ",".join(names) + "\n"
        + "".join(f"{tt:g}," + ",".join(f"{x:.6f}" for x in r) + "\n" for tt, r in zip(t, rows, strict=True))
    )  # fmt: skip
    parts = _arm_setup(STRETCH, STRETCH_ARM, 0.3, arm_trajectory=str(path))
    fast, slow, ran = _arm_both(monkeypatch, parts, 0.3)
    assert ran and fast.meta["compiled_loop"] == len(fast.t)
    _assert_same(fast, slow, rtol=1e-9)
    idx = fast.meta["arm"]["index"]
    assert np.ptp(fast.q_d[:, idx], axis=0).max() > 0  # the arm's desired motion moved


@needs_compiler
@pytest.mark.parametrize("noisy", [False, True])
def test_compiled_sampled_loop_with_an_arm(monkeypatch, noisy):
    """nhmf.conditions' loop (control rate, encoders, delay; noise and a disturbance) with
    tiago's arm: the compiled sampled loop is the per-step sampled loop to round-off."""
    parts = _arm_setup("tiago", TIAGO_ARM, 0.3)
    cond = Conditions(control_rate=100.0, encoder_ticks=4096, control_delay_s=1e-3)
    if noisy:
        cond = dataclasses.replace(
            cond, state_noise=1e-4, force_noise=0.1, disturbance="random:0.2", seed=2
        )
    fast, slow, ran = _arm_both(monkeypatch, parts, 0.3, conditions=cond)
    assert ran and fast.meta["compiled_loop"] == len(fast.t)
    assert fast.meta["arm"]["loop"].startswith("compiled")
    _assert_same(fast, slow, rtol=1e-9)


@needs_compiler
@pytest.mark.parametrize("robot", ["tiago", "stretch"])
def test_the_arm_loops_regressor_and_plant_are_pinocchios(robot):
    """On the 11- (tiago) and 8-coordinate (Stretch) models with the arm free, prismatic
    joints among them: the recursion's Φβ = D a + C v + G, Φᵀr and the loop's D, h
    (plant_D's columns) against Pinocchio at seeded states."""
    from nhmf import fused

    name, arm = ("tiago", TIAGO_ARM) if robot == "tiago" else (STRETCH, STRETCH_ARM)
    parts = _arm_setup(name, arm, 1.0)
    plant, ctrl = parts.model, parts.controller
    fast = fast_tick(ctrl)
    assert fast is not None and fast.tree is not None and fast.loop_only
    module = native.load_loop(fast.fused, fused.build_plant(ctrl.constraints))
    assert module is not None
    kinds = [plant.model.joints[j].shortname() for j in range(1, plant.model.njoints)]
    assert any("P" in k for k in kinds[3:])  # a prismatic arm joint (torso or lift)
    tree = native.load_tree()
    mdl = native.tree(plant.model, 3)
    pmdl = native.tree(plant.model, 3)
    jf = plant.joint_friction  # (Stretch's wheels: their [b; f] are not the tree's)
    beta = np.ascontiguousarray(plant.beta[: plant.beta.size - (0 if jf is None else 2 * jf.r)])
    data = plant.model.createData()
    n = plant.n
    rng = np.random.default_rng(27)
    for _ in range(3):
        q, qd, vr, ar, r = rng.normal(size=(5, n))
        q_pin, _ = plant.to_pinocchio(q)
        D = pin.crba(plant.model, data, q_pin)
        D = np.triu(D) + np.triu(D, 1).T
        C = pin.computeCoriolisMatrix(plant.model, data, q_pin, qd)
        G = pin.computeGeneralizedGravity(plant.model, data, q_pin)
        h = pin.nonLinearEffects(plant.model, data, q_pin, qd)
        out = np.empty(beta.size + n)
        assert tree.products(q, qd, vr, ar, r, beta, mdl, out) == 0
        ref = D @ ar + C @ vr + G
        np.testing.assert_allclose(out[-n:], ref, rtol=0, atol=1e-11 * (1 + abs(ref).max()))
        Phi = np.empty((n, beta.size))
        assert tree.regressor(q, qd, vr, ar, mdl, Phi) == 0
        np.testing.assert_allclose(out[:-n], Phi.T @ r, rtol=0, atol=1e-11 * (1 + abs(Phi).max()))
        dh = np.empty(n * n + n)
        assert module.dh(q, qd, pmdl, beta, dh) == 0
        np.testing.assert_allclose(
            dh[: n * n].reshape(n, n), D, rtol=0, atol=1e-12 * (1 + abs(D).max())
        )
        np.testing.assert_allclose(dh[n * n :], h, rtol=0, atol=1e-12 * (1 + abs(h).max()))

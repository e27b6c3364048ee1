"""Mobile manipulators (nhmf.arm): the enlarged model's identities, the arm's desired
motion, the law's V̇ identity over base and arm, the coupling, and bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from conftest import check_V_jumps
from nhmf import arm as na
from nhmf import errors, switching
from nhmf.cli import main
from nhmf.robot import read_robot

ARM = ["torso_lift_joint", "arm_1_joint", "arm_2_joint", "arm_3_joint", "arm_4_joint"]
WRIST = ["arm_5_joint", "arm_6_joint", "arm_7_joint"]


@pytest.fixture(scope="module")
def tiago_arm():
    return read_robot("tiago", arm=ARM + WRIST)


@pytest.fixture(scope="module")
def sine_setup(tiago_arm):
    return tiago_arm.setup("circle", t_end=30.0, arm_trajectory="sine")


def _state(robot, rng):
    """A random state near the circle's start: q (base in its chart, arm inside its
    limits) and a feasible q̇ = R(q) ν."""
    n = robot.model.n
    q = np.zeros(n)
    q[:3] = [3.0 + rng.normal(0, 0.1), rng.normal(0, 0.1), np.pi / 2 + rng.normal(0, 0.2)]
    for a in robot.arm:
        q[a.index] = rng.uniform(a.lower, a.upper)
    nu = rng.normal(size=robot.constraints.p)
    return q, robot.constraints.R(q) @ nu


# ------------------------------------------------------------------ the enlarged model
def test_reading_keeps_the_arm_free_and_locks_the_rest(tiago_arm):
    names = tiago_arm.model.coordinate_names
    assert names[:3] == ("x", "y", "theta") and set(names[3:]) == set(ARM + WRIST)
    assert [a.index for a in tiago_arm.arm] == list(range(3, len(names)))
    assert "head_1_joint" in tiago_arm.model.locked and "arm_1_joint" not in tiago_arm.model.locked
    cons = tiago_arm.constraints
    assert (cons.n, cons.m, cons.r, cons.p) == (11, 1, 10, 10)
    limits = tiago_arm.torque_limits()
    assert limits[:2] == (6.0, 6.0) and limits[2:] == tuple(a.effort for a in tiago_arm.arm)


def test_J_R_is_zero_and_R_B_have_the_arm_identity(tiago_arm, rng):
    cons = tiago_arm.constraints
    for _ in range(10):
        q, qdot = _state(tiago_arm, rng)
        J, R, B = cons.J(q), cons.R(q), cons.B(q)
        np.testing.assert_allclose(J @ R, 0.0, atol=1e-14)
        np.testing.assert_array_equal(J[:, 3:], 0.0)
        np.testing.assert_array_equal(R[3:, 2:], np.eye(8))
        np.testing.assert_array_equal(B[3:, 2:], np.eye(8))
        np.testing.assert_allclose(J @ qdot, 0.0, atol=1e-13)
        np.testing.assert_allclose(R @ cons.velocities(q, qdot), qdot, atol=1e-13)
        h = 1e-6  # Ṙ is dR/dt along q̇
        fd = (cons.R(q + h * qdot) - cons.R(q - h * qdot)) / (2 * h)
        np.testing.assert_allclose(cons.Rdot(q, qdot), fd, atol=1e-8)


def test_property_1_and_skew_on_the_enlarged_model(tiago_arm, rng):
    """Φβ = D a + C v + G and Ḋ − 2C skew, with the arm's bodies moving (the rigid model;
    with the arm's joint friction: test_property_1_with_the_arms_friction)."""
    m = tiago_arm.model.with_joint_friction(None)
    for _ in range(5):
        q, qdot = _state(tiago_arm, rng)
        v, a = rng.normal(size=m.n), rng.normal(size=m.n)
        lhs = m.Phi(q, qdot, v, a) @ m.beta
        rhs = m.D(q) @ a + m.C(q, qdot) @ v + m.G(q)
        np.testing.assert_allclose(lhs, rhs, atol=1e-9 * max(1.0, np.abs(rhs).max()))
        np.testing.assert_allclose(m.C(q, qdot) @ qdot, m.nle(q, qdot) - m.G(q), atol=1e-9)
        h = 1e-6
        Ddot = (m.D(q + h * qdot) - m.D(q - h * qdot)) / (2 * h)
        S = Ddot - 2 * m.C(q, qdot)
        np.testing.assert_allclose(S, -S.T, atol=1e-6 * max(1.0, np.abs(Ddot).max()))


# ------------------------------------------------------------------ the desired motion
def test_sine_starts_at_rest_at_the_reference_and_stays_inside_the_limits(tiago_arm):
    motion = na.ArmMotion(tiago_arm.arm, "sine")
    q0, v0, _ = motion.jet(0.0)
    np.testing.assert_array_equal(q0, [a.reference for a in tiago_arm.arm])
    np.testing.assert_array_equal(v0, 0.0)
    assert np.all(motion.stroke != 0)
    ts = np.linspace(0.0, 1.0 / na.SINE_FREQUENCY, 401)
    for t in ts:
        q, _, _ = motion.jet(float(t))
        assert all(a.inside(float(x), tol=0.0) for a, x in zip(tiago_arm.arm, q, strict=True))
    h = 1e-5  # q̇ and q̈ are the derivatives of q
    for t in (0.3, 2.7, 6.1):
        qp, vp, _ = motion.jet(t + h)
        qm, vm, _ = motion.jet(t - h)
        _, v, acc = motion.jet(t)
        np.testing.assert_allclose((qp - qm) / (2 * h), v, atol=1e-8)
        np.testing.assert_allclose((vp - vm) / (2 * h), acc, atol=1e-8)


def test_a_csv_of_the_sine_gives_the_sine(tiago_arm, tmp_path):
    motion = na.ArmMotion(tiago_arm.arm, "sine")
    ts = np.arange(0.0, 10.0 + 1e-9, 0.05)
    rows = np.array([motion.jet(float(t))[0] for t in ts])
    order = list(reversed(tiago_arm.arm))  # any column order
    path = tmp_path / "arm.csv"
    lines = ["t," + ",".join(a.name for a in order)]
    k = {a.name: i for i, a in enumerate(tiago_arm.arm)}
    lines += [
        f"{t:.6f}," + ",".join(f"{rows[i, k[a.name]]:.12g}" for a in order)
        for i, t in enumerate(ts)
    ]
    path.write_text("\n".join(lines) + "\n")
    csv_motion = na.arm_motion(str(path), tiago_arm.arm)
    for t in (0.0, 1.234, 5.5, 9.9):
        np.testing.assert_allclose(csv_motion.jet(t)[0], motion.jet(t)[0], atol=2e-6)
        np.testing.assert_allclose(csv_motion.jet(t)[1], motion.jet(t)[1], atol=2e-4)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("t,arm_1_joint\n0,0\n1,0.1\n", "must have the columns"),
        ("t,{all}\n0,{zeros}\n1,{bad}\n", "leaves its limits"),
        ("t,{all}\n1,{zeros}\n2,{zeros}\n", "start at 0"),
        ("t,{all}\n0,{zeros}\n", "at least two"),
    ],
)
def test_bad_arm_csvs_are_one_line(tiago_arm, tmp_path, text, match):
    names = [a.name for a in tiago_arm.arm]
    bad = ["5.0"] + ["0"] * (len(names) - 1)  # torso_lift_joint = 5 m > 0.35
    path = tmp_path / "arm.csv"
    path.write_text(
        text.format(all=",".join(names), zeros=",".join(["0"] * len(names)), bad=",".join(bad))
    )
    with pytest.raises(errors.TrajectoryError, match=match) as info:
        na.arm_motion(str(path), tiago_arm.arm)
    assert "\n" not in str(info.value)


# ------------------------------------------------------------------ the law: V̇ identity
def test_V_identity_over_base_and_arm(sine_setup, rng):
    """Along any feasible q̇: V̇₁ + d/dt ½e_aᵀe_a = −k₂u_d1²s₂² − k₃s₃² − k₀η² − k_a e_aᵀe_a
    + ũᵀΛ with ũ = u − z and Λ = (Λ_b, e_a) over the whole robot (nhmf.arm's docstring)."""
    ctrl, traj, robot = sine_setup.controller, sine_setup.trajectory, sine_setup.robot
    g, h = ctrl.gains, 1e-6
    for _ in range(10):
        t = float(rng.uniform(1.0, 20.0))
        q, qdot = _state(robot, rng)
        eta = float(rng.normal())
        cs, b = ctrl.kinematic_loop(t, q, qdot, eta, traj.at(t))
        Vs = [
            ctrl.kinematic_loop(t + d, q + d * qdot, qdot, eta + d * b["eta_dot"], traj.at(t + d))[
                1
            ]["V1"]
            for d in (h, -h)
        ]
        s, ud1 = b["s"], traj.at(t).ud1[0]
        e_a = b["e_arm"]
        expected = (
            -g.k2 * ud1**2 * s[1] ** 2
            - g.k3 * s[2] ** 2
            - g.k0 * eta**2
            - g.k_arm * float(e_a @ e_a)
            + float((cs["u"] - b["z"]) @ b["Lambda"])
        )
        got = (Vs[0] - Vs[1]) / (2 * h)
        assert abs(got - expected) < 1e-6 * max(1.0, abs(expected))
        np.testing.assert_allclose(cs["R2"] @ cs["u"], qdot, atol=1e-12)  # q̇ = R₂ u


def test_the_arms_z_dot_is_the_derivative_of_z(sine_setup, rng):
    """ż_a = d/dt (q̇_a,d − k_a e_a) along q̇ (what Φ₁'s R₂ż + Ṙ₂z needs)."""
    ctrl, traj, robot = sine_setup.controller, sine_setup.trajectory, sine_setup.robot
    h, nb = 1e-6, 3
    for _ in range(5):
        t = float(rng.uniform(1.0, 20.0))
        q, qdot = _state(robot, rng)
        _, b = ctrl.kinematic_loop(t, q, qdot, 0.0, traj.at(t))
        zp = ctrl.kinematic_loop(t + h, q + h * qdot, qdot, 0.0, traj.at(t + h))[1]["z"]
        zm = ctrl.kinematic_loop(t - h, q - h * qdot, qdot, 0.0, traj.at(t - h))[1]["z"]
        # the arm's z at fixed q̇_a: its derivative is ż_a exactly (z_a has no q̇ in it)
        np.testing.assert_allclose((zp - zm)[2:] / (2 * h), b["z_dot"][2:], atol=1e-6)
        assert b["z"].shape == (2 + robot.model.n - nb,)


# ------------------------------------------------------------------ closed loop, coupling
def _run(robot, motion, *, t_end, ctrl_cls=None, saturate=False, offset=None):
    from nhmf.simulate import SimOptions
    from nhmf.simulate import simulate as run_loop

    setup = robot.setup("circle", t_end=t_end, arm_trajectory=motion)
    ctrl = setup.controller
    if ctrl_cls is not None:
        ctrl = ctrl_cls(
            ctrl.model, ctrl.constraints, ctrl.chained, ctrl.gains, basis=ctrl.basis,
            beta0=ctrl.beta0,
        )  # fmt: skip
    q0, qdot0 = setup.start(offset)
    limits = robot.torque_limits() if saturate else None
    opts = SimOptions(t_end=t_end, dt=1e-3, actuation="wheels", torque_limits=limits)
    return run_loop(
        robot.model, ctrl, setup.trajectory, q0=q0, qdot0=qdot0, options=opts, meta=setup.meta()
    )


class _BaseIgnoresTheArm(na.ArmMotionForceController):
    """Test-only mutation: Φ₁'s base rows as if the arm stood still (no q̇_a, z_a, ż_a)."""

    def regressor(self, q, qdot, z, z_dot, R2, R2_dot):
        full = super().regressor(q, qdot, z, z_dot, R2, R2_dot)
        still = lambda x: np.concatenate([x[: self.n_base], np.zeros(self.n_arm)])  # noqa: E731
        v_r, a_r = R2 @ z, R2 @ z_dot + R2_dot @ z
        base = self.model.Phi(q, still(qdot), still(v_r), still(a_r))
        base = base if self.basis is None else base @ self.basis
        return np.vstack([base[: self.n_base], full[self.n_base :]])


@pytest.fixture(scope="module")
def coupling_runs():
    robot = read_robot("tiago", arm=["torso_lift_joint", "arm_1_joint", "arm_2_joint"])
    fast = na.ArmMotion(robot.arm, "sine", frequency=0.5)
    still = np.zeros(3)  # the base starts on its path: what it does is the arm's doing
    return {
        "robot": robot,
        "hold": _run(robot, "hold", t_end=4.0, offset=still),
        "sine": _run(robot, fast, t_end=4.0, offset=still),
        "mutant": _run(robot, fast, t_end=4.0, ctrl_cls=_BaseIgnoresTheArm, offset=still),
    }


def test_the_arm_tracks_its_motion_and_records_its_errors_and_torques(coupling_runs):
    r = coupling_runs["sine"]
    idx = r.meta["arm"]["index"]
    err = np.abs(r.q[:, idx] - r.q_d[:, idx])
    assert err[0].max() == 0.0 and err[-1].max() < 1e-3
    assert np.ptp(r.q_d[:, idx], axis=0).min() > 0.05  # the arm did move
    assert r.tau.shape[1] == 2 + len(idx)  # wheel torques, then the arm's


def test_the_arm_moving_changes_the_base_torques_and_lambda(coupling_runs):
    hold, sine = coupling_runs["hold"], coupling_runs["sine"]
    np.testing.assert_allclose(hold.q_d[:, :3], sine.q_d[:, :3], atol=1e-12)  # one base path
    late = hold.t > 1.0
    d_tau = np.abs(hold.tau[late, :2] - sine.tau[late, :2]).max()
    d_lam = np.abs(hold.lambda_[late] - sine.lambda_[late]).max()
    assert d_tau > 0.1 and d_lam > 0.5


def test_a_base_law_that_ignores_the_arm_is_visibly_worse(coupling_runs):
    sine, mutant = coupling_runs["sine"], coupling_runs["mutant"]

    def base_err(r):
        return np.linalg.norm(r.q[:, :2] - r.q_d[:, :2], axis=1).max()

    print(
        f"base error: law {base_err(sine):.3e} m, base law ignoring the arm {base_err(mutant):.3e} m"
    )
    assert base_err(mutant) > 10 * base_err(sine)


# ------------------------------------------------------------------ the arm's joint friction
#: tiago's URDF <dynamics> of the free joints: (damping, friction) [N s/m or N m s/rad, N or N m]
TIAGO_DYNAMICS = {"torso_lift_joint": (1000.0, 0.0), **{j: (1.0, 1.0) for j in ARM[1:] + WRIST}}


def test_the_arms_friction_force_by_virtual_work(tiago_arm, rng):
    """An arm joint's column of B is a unit vector: its friction −b q̇_j − f sgn_ε(q̇_j)
    acts on its own coordinate alone, and the force does the joints' virtual work
    q̇ᵀF = Σ_k τ_k φ̇_k with φ̇ = Bᵀq̇ (the wheels' and the arm's)."""
    from nhmf.friction import sgn

    model, cons = tiago_arm.model, tiago_arm.constraints
    jf = model.joint_friction
    assert jf.joints[2:] == tuple((a.name,) for a in tiago_arm.arm) and jf.implicit
    eps = jf.velocity
    for _ in range(5):
        q, qdot = _state(tiago_arm, rng)
        qdot[3:] *= rng.choice([0.03, 0.3, 3.0])  # near, at and far beyond ε
        got = model.friction_force(q, qdot)
        want = np.zeros(model.n)
        for a in tiago_arm.arm:
            b, f = TIAGO_DYNAMICS[a.name]
            x = qdot[a.index]
            want[a.index] = b * x + f * x / np.sqrt(x * x + eps * eps)
        np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-13)
        rates = cons.B(q).T @ qdot
        torques = np.array(jf.damping) * rates + np.array(jf.friction) * sgn(rates, eps)
        assert float(qdot @ got) == pytest.approx(float(torques @ rates), rel=1e-12)
        # the lagged damper the plant integrates: F = K q̇, K symmetric ⪰ 0
        K = jf.damper(q, qdot)
        np.testing.assert_allclose(K @ qdot, got, rtol=1e-12, atol=1e-12)
        np.testing.assert_array_equal(K, K.T)
        assert np.linalg.eigvalsh(K).min() >= -1e-12


def test_property_1_with_the_arms_friction(tiago_arm, rng):
    """Φβ = D a + C v + G + F(q̇, v) with the arm's columns: b_j v_j + f_j sgn_ε(v_j) on
    each arm coordinate (the reference rate's sign, nhmf.friction "Breaking loose"; the
    wheels' columns are zero: tiago's wheels have none)."""
    from nhmf.friction import sgn

    model = tiago_arm.model
    eps = model.joint_friction.velocity
    assert model.joint_friction.dry_rate == "reference"
    names = model.parameter_names
    assert names[-18:-10] == tuple(f"{a.name}.damping" for a in tiago_arm.arm)
    for _ in range(5):
        q, qdot = _state(tiago_arm, rng)
        v, a = rng.normal(size=(2, model.n))
        F = np.zeros(model.n)
        for arm in tiago_arm.arm:
            b, f = TIAGO_DYNAMICS[arm.name]
            F[arm.index] = b * v[arm.index] + f * sgn(v[arm.index], eps)
        rhs = model.D(q) @ a + model.C(q, qdot) @ v + model.G(q) + F
        lhs = model.Phi(q, qdot, v, a) @ model.beta
        np.testing.assert_allclose(lhs, rhs, rtol=1e-10, atol=1e-10 * np.abs(rhs).max())


def test_the_modes_put_the_arms_friction_where_they_say():
    """model: plant and law; hide: the plant only; ignore: neither (as the wheels')."""
    got = {}
    for mode in ("model", "hide", "ignore"):
        robot = read_robot("tiago", arm=ARM[:2], joint_friction=mode)
        law = robot.setup("circle", t_end=5.0, arm_trajectory="sine").controller.model
        got[mode] = (robot.model.joint_friction, law.joint_friction, robot.friction_info)
    assert got["model"][0] is not None and got["model"][1] is got["model"][0]
    assert got["hide"][0] is not None and got["hide"][1] is None
    assert got["ignore"][0] is None and got["ignore"][1] is None
    assert got["ignore"][2]["damping"] == [0.0, 0.0, 1000.0, 1.0]
    assert [i["mode"] for i in (g[2] for g in got.values())] == ["model", "hide", "ignore"]


def test_hide_is_the_plant_only_force(rng):
    """hide's plant differs from ignore's by the arm's friction alone, (RᵀDR) Δv̇ = −RᵀF,
    and its law is ignore's (the same controller output at any state)."""
    from nhmf.simulate import constrained_dynamics

    hide = read_robot("tiago", arm=ARM[:2], joint_friction="hide")
    ignore = read_robot("tiago", arm=ARM[:2], joint_friction="ignore")
    cons = hide.constraints
    ch = hide.setup("circle", t_end=5.0, arm_trajectory="sine").controller
    ci = ignore.setup("circle", t_end=5.0, arm_trajectory="sine").controller
    traj = hide.setup("circle", t_end=5.0, arm_trajectory="sine").trajectory
    for _ in range(3):
        q, qdot = _state(hide, rng)
        v = cons.velocities(q, qdot)
        Fm = rng.normal(size=cons.n)
        a1, _ = constrained_dynamics(hide.model, cons, q, v, Fm)
        a0, _ = constrained_dynamics(ignore.model, cons, q, v, Fm)
        R = cons.R(q)
        F = hide.model.friction_force(q, qdot)
        assert np.abs(F[3:]).min() > 0
        np.testing.assert_allclose(
            R.T @ hide.model.D(q) @ R @ (a1 - a0), -R.T @ F, rtol=1e-9, atol=1e-9
        )
        t = float(rng.uniform(0.5, 4.0))
        c1 = ch.tick(t, q, qdot, 0.1, traj.at(t))
        c0 = ci.tick(t, q, qdot, 0.1, traj.at(t))
        np.testing.assert_array_equal(c1.F_motion, c0.F_motion)


def test_the_plant_steps_the_arms_friction_implicitly():
    """The plant's step solves Rᵀ(D + hK)R v̇ = Rᵀ(F − C q̇ − G − K q̇ − DṘv) with the
    lagged damper K (nhmf.friction, "Stiff joints"): checked on the recorded first step
    (q̇₁ = R(q₁)v₁, v₁ = v₀ + h v̇₀); an explicit step of the same plant diverges."""
    from dataclasses import replace

    from nhmf.simulate import SimOptions
    from nhmf.simulate import simulate as run_loop

    robot = read_robot("tiago", arm=ARM + WRIST, joint_friction="hide")
    setup = robot.setup("circle", t_end=0.2, arm_trajectory="sine")
    cons, plant, h = robot.constraints, robot.model, 1e-3
    q0, qdot0 = setup.start(None)

    def go(model, t_end):
        opts = SimOptions(t_end=t_end, dt=h, actuation="wheels")
        return run_loop(
            model, setup.controller, setup.trajectory, q0=q0, qdot0=qdot0, options=opts,
            meta=setup.meta(),
        )  # fmt: skip

    r = go(plant, 0.2)
    assert r.meta["status"] == "ok" and np.all(np.isfinite(r.qdot))
    # (the compiled loop's implicit step, k_damp; tests/test_accel.py pairs it with the
    # per-step path's)
    assert r.meta["arm"]["loop"].startswith("compiled")
    q, qd = r.q[0], r.qdot[0]
    v0, v1 = cons.velocities(q, qd), cons.velocities(r.q[1], r.qdot[1])
    R, K = cons.R(q), h * plant.joint_friction.damper(q, qd)
    D = plant.D(q)
    rhs = R.T @ (
        cons.B(q) @ r.tau[0] - plant.nle(q, qd) - plant.friction_force(q, qd)
        - D @ cons.Rdot(q, qd) @ v0
    )  # fmt: skip
    lhs = R.T @ (D + K) @ R @ ((v1 - v0) / h)
    np.testing.assert_allclose(lhs, rhs, rtol=1e-7, atol=1e-7 * np.abs(rhs).max())
    # λ of the same step (an arm's K has no base rows, J K = 0: its friction leaves λ alone)
    np.testing.assert_array_equal(cons.J(q) @ K, 0.0)
    qdd = R @ ((v1 - v0) / h) + cons.Rdot(q, qd) @ v0
    J = cons.J(q)
    force = D @ qdd + plant.nle(q, qd) + plant.friction_force(q, qd) + K @ qdd
    lam = np.linalg.solve(J @ J.T, J @ (force - cons.B(q) @ r.tau[0]))
    np.testing.assert_allclose(r.lambda_[0], lam, rtol=1e-6)
    explicit = plant.with_joint_friction(replace(plant.joint_friction, implicit=False))
    # sgn_ε does not ring (a ringing rate changes sign every step): from rest each arm
    # rate changes sign at most 3 times in the 200 steps
    flips = (np.sign(r.qdot[1:, 3:]) * np.sign(r.qdot[:-1, 3:]) < 0).sum(axis=0)
    assert flips.max() <= 3
    with pytest.raises(errors.SimulationDivergedError):
        go(explicit, 0.2)


# ------------------------------------------------------------------ bad input, one line
@pytest.mark.parametrize(
    ("arm", "match"),
    [
        (["wheel_left_joint"], "is a wheel"),
        (["arm_1_jiont"], "did you mean 'arm_1_joint'"),
        (["arm_1_joint", "arm_1_joint"], "distinct"),
        (["all", "arm_1_joint"], "stands alone"),
    ],
)
def test_bad_arm_joints_are_one_line(arm, match):
    with pytest.raises(errors.NhmfError, match=match) as info:
        read_robot("tiago", arm=arm)
    assert "\n" not in str(info.value)


@pytest.mark.filterwarnings("ignore::nhmf.errors.UrdfWarning")
def test_a_passive_joint_is_refused():
    with pytest.raises(errors.JointError, match="passive") as info:
        read_robot(
            "stretch_urdf:stretch_description_SE3_eoa_wrist_dw3_tool_sg3",
            arm=["joint_gripper_finger_left"],
        )
    assert "\n" not in str(info.value)


def test_arm_all_frees_every_actuated_non_wheel_joint():
    robot = read_robot("tiago_no_hand", arm="all")
    names = {a.name for a in robot.arm}
    assert {"torso_lift_joint", "arm_7_joint", "head_1_joint"} <= names
    assert not names & {"wheel_left_joint", "wheel_right_joint"}


def test_arm_on_a_builtin_system_is_one_line_before_any_work(tmp_path, capsys, monkeypatch):
    from nhmf import run

    def fail(*_a, **_kw):
        raise AssertionError("simulated although the command line was wrong")

    monkeypatch.setattr(run, "simulate", fail)
    assert main(["run", "trolley", "--arm", "arm_1_joint", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert "--arm" in err and "URDF bases only" in err and len(err.splitlines()) == 1


def test_arm_trajectory_without_arm_is_refused(tmp_path):
    with pytest.raises(errors.SettingError, match="needs arm="):
        read_robot("tiago").setup("circle", arm_trajectory="sine")


def test_without_arm_the_law_and_robot_are_todays(rng):
    """No arm: the base-only controller class and q = (x, y, θ) (results unchanged:
    tests/test_accel.py, test_run.py, test_robot.py compare them)."""
    from nhmf.controller import RobustMotionForceController

    robot = read_robot("tiago")
    setup = robot.setup("circle", t_end=5.0)
    assert type(setup.controller) is RobustMotionForceController and robot.arm == ()
    assert robot.model.n == 3 and "arm" not in setup.meta()


def test_the_baselines_get_the_arm(sine_setup, rng):
    """Computed torque = the law with ρ = 0; kinematic + PD = K_p R₂(z − u) + K_d R₂ż
    over the whole robot (its arm rows: K_p(z_a − q̇_a) + K_d ż_a for scalar gains)."""
    from dataclasses import replace

    c, traj, robot = sine_setup.controller, sine_setup.trajectory, sine_setup.robot
    args = (c.model, c.constraints, c.chained)
    ct = na.ArmComputedTorqueController(*args, c.gains, basis=c.basis, beta0=c.beta0)
    law0 = na.ArmMotionForceController(
        *args, replace(c.gains, rho=0.0), basis=c.basis, beta0=c.beta0
    )
    pd = na.ArmKinematicPDController(*args, c.gains, K_p=20.0, K_d=1.0)
    for _ in range(3):
        t = float(rng.uniform(1.0, 20.0))
        q, qdot = _state(robot, rng)
        des = traj.at(t)
        np.testing.assert_allclose(
            ct.tick(t, q, qdot, 0.1, des).F_motion, law0.tick(t, q, qdot, 0.1, des).F_motion
        )
        cmd = pd.tick(t, q, qdot, 0.1, des)
        nb = 3
        want = 20.0 * (cmd.z[2:] - qdot[nb:]) + 1.0 * cmd.z_dot[2:]
        np.testing.assert_allclose(cmd.F_motion[nb:], want, atol=1e-12)
        assert cmd.z.shape == (2 + len(robot.arm),)
    with pytest.raises(TypeError, match="ArmConstraints"):
        na.ArmComputedTorqueController(c.model, c.constraints.base, c.chained, c.gains)


def test_nhmf_run_with_an_arm_records_it_and_repeats_from_its_config(tmp_path, capsys):
    from nhmf.results import Results

    out = tmp_path / "run"
    argv = ["run", "tiago", "--arm", "torso_lift_joint,arm_1_joint", "--arm-trajectory", "sine"]
    assert main([*argv, "--t-end", "0.2", "--no-figures", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "arm torso_lift_joint, arm_1_joint on sine" in text
    first = Results.read(out / "run")
    assert first.meta["arm"]["joints"] == ["torso_lift_joint", "arm_1_joint"]
    assert first.meta["actuators"][2:] == ["torso_lift_joint force [N]", "arm_1_joint torque [N m]"]
    assert first.q.shape[1] == 5 and first.tau.shape[1] == 4
    again = tmp_path / "again"
    assert (
        main(["run", "--config", str(out / "config.toml"), "--no-figures", "--out", str(again)])
        == 0
    )
    second = Results.read(again / "run")
    np.testing.assert_array_equal(first.q, second.q)
    np.testing.assert_array_equal(first.tau, second.tau)


def test_nhmf_run_refuses_what_mujoco_cannot_take_with_an_arm_before_any_work(
    tmp_path, capsys, monkeypatch
):
    """MuJoCo moves an arm (tests/test_plants_mujoco.py); a baseline controller there is
    refused in one line before the robot is read."""
    from nhmf import robot

    def fail(*_a, **_kw):
        raise AssertionError("read the robot although the command line was wrong")

    monkeypatch.setattr(robot, "read_robot", fail)
    argv = ["run", "tiago", "--arm", "arm_1_joint", "--plant", "mujoco", "--controller", "pd"]
    assert main([*argv, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert "--plant mujoco runs the robust law" in err and len(err.splitlines()) == 1


def test_a_run_with_an_arm_draws_its_joint_errors(coupling_runs, tmp_path):
    from nhmf import plots

    r = coupling_runs["sine"]
    fig = plots.fig_arm_errors(r)
    ax = fig.axes[0]
    assert ax.get_yscale() == "log" and len(ax.lines) == len(r.meta["arm"]["joints"])
    assert ax.lines[0].get_label() == "torso_lift_joint [m]"
    names = [p.name for p in plots.write_figures(r, tmp_path)]
    assert names[-1] == "arm_errors.png" and len(names) == len(plots.FIGURES) + 1


@pytest.mark.parametrize(
    ("kind", "cls"),
    [
        ("robust", "ArmMotionForceController"),
        ("adaptive", "ArmMotionForceController"),
        ("computed-torque", "ArmComputedTorqueController"),
        ("kinematic-pd", "ArmKinematicPDController"),
    ],
)
def test_every_controller_kind_takes_the_arm(tiago_arm, kind, cls):
    ctrl = tiago_arm.setup("circle", t_end=5.0, controller=kind, arm_trajectory="sine").controller
    assert type(ctrl).__name__ == cls and ctrl.n_arm == len(tiago_arm.arm)
    assert (ctrl.adaptation is not None) == (kind == "adaptive")


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["--arm", "arm_1_joint", "--arm-trajectory", "wave"], "hold, sine or a CSV file"),
        (["--arm-trajectory", "sine"], "needs --arm"),
    ],
)
def test_a_bad_arm_trajectory_is_one_line_before_the_robot_is_read(
    tmp_path, capsys, monkeypatch, argv, match
):
    from nhmf import robot

    def fail(*_a, **_kw):
        raise AssertionError("read the robot although the command line was wrong")

    monkeypatch.setattr(robot, "read_robot", fail)
    assert main(["run", "tiago", *argv, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert match in err and len(err.splitlines()) == 1


# ------------------------------------------------------------------ held-out robots
HELD = Path(__file__).resolve().parent / "data" / "held_arm.urdf"  # what held-out robots broke


def test_arm_all_takes_the_actuated_joints_and_leaves_what_cannot_be_driven():
    """tests/data/held_arm.urdf: ``all`` keeps the prismatic lift, the continuous yaw
    without limits, the revolute pitch (across the fixed joints between arm links) and the
    gripper; it leaves the suspension and the caster swivel (they carry wheels), the wrist
    with effort 0, the mimic twin, the three finger joints on one motor (tiago's hand) and
    the camera pan no transmission names (tiago_dual's casters and suspension)."""
    with pytest.warns(errors.UrdfWarning, match="'gripper_twin_joint' is held at 0"):
        robot = read_robot(str(HELD), arm="all")  # the mimic twin of a free joint: said
    assert [a.name for a in robot.arm] == [
        "arm_lift_joint", "arm_yaw_joint", "arm_pitch_joint", "gripper_joint",
    ]  # fmt: skip
    assert [a.type for a in robot.arm] == ["prismatic", "continuous", "revolute", "prismatic"]
    yaw = robot.arm[1]
    assert (yaw.lower, yaw.upper, yaw.reference) == (None, None, 0.0)
    assert robot.model.coordinate_names == ("x", "y", "theta", *(a.name for a in robot.arm))
    for j in ("suspension_joint", "caster_swivel_joint", "camera_pan_joint", "finger_1_joint"):
        assert j in robot.model.locked


def test_the_coupled_drives_are_read_from_the_transmissions():
    from nhmf.urdf import read_urdf

    desc = read_urdf(HELD)
    assert desc.coupled == (
        (("finger_1_joint", "finger_2_joint", "finger_3_joint"), ("hand_motor",)),
    )


@pytest.mark.parametrize(
    ("joint", "match"),
    [
        ("suspension_joint", "carries the wheel 'wheel_left_joint'"),
        ("caster_swivel_joint", "carries the wheel 'caster_wheel_joint'"),
        ("wrist_joint", r"passive \(its <limit effort> is 0\)"),
        ("finger_2_joint", "shares the actuator hand_motor with 2 other joints"),
        ("gripper_twin_joint", "mimics 'gripper_joint'"),
        ("camera_pan_joint", "no <transmission>, <ros2_control> or drive plugin"),
        ("caster_wheel_joint", r"is a wheel of held_arm \(caster\)"),
        ("arm_mount_joint", "not a moving joint.*did you mean"),
    ],
)
def test_a_joint_that_cannot_be_driven_is_one_line_that_says_what_to_do(joint, match):
    with pytest.raises(errors.JointError, match=match) as info:
        read_robot(str(HELD), arm=[joint])
    text = str(info.value)
    assert "\n" not in text
    if "passive" in text or "carries" in text:
        assert "leave it out of" in text


@pytest.mark.filterwarnings("ignore::nhmf.errors.UrdfWarning")
def test_arm_joints_in_any_order_and_on_two_branches_run(rng):
    """Named in reverse order, on the arm and on the gripper: q keeps the model's order;
    the sine of the continuous yaw (no limits) has its full stroke; a short run tracks."""
    names = ["gripper_joint", "arm_yaw_joint", "arm_lift_joint"]
    robot = read_robot(str(HELD), arm=names)
    assert [a.name for a in robot.arm] == names[::-1]
    motion = na.ArmMotion(robot.arm, "sine")
    assert motion.stroke[1] == na.SINE_MAX_STROKE["continuous"]
    r = _run(robot, "sine", t_end=2.0, offset=np.zeros(3))
    idx = r.meta["arm"]["index"]
    assert np.abs(r.q[:, idx] - r.q_d[:, idx]).max() < 5e-3
    assert np.linalg.norm(r.q[-1, :2] - r.q_d[-1, :2]) < 1e-3


@pytest.mark.filterwarnings("ignore::nhmf.errors.UrdfWarning")
def test_tiago_all_leaves_the_hand_out():
    """tiago's Hey5 hand: 36 joints on three motors (transmissions with one actuator for
    six to 22 joints); ``all`` was 46 joints and ran for minutes, it is the torso, arm and head."""
    robot = read_robot("tiago", arm="all")
    names = [a.name for a in robot.arm]
    assert len(names) == 10 and names[0] == "torso_lift_joint" and names[-1] == "head_2_joint"
    assert not [n for n in names if n.startswith("hand_")]
    with pytest.raises(errors.JointError, match="shares the actuator hand_index_motor"):
        read_robot("tiago", arm=["hand_index_flex_1_joint"])


# ------------------------------------------------------------------ switched paths
def _dT(n, a):
    T = np.eye(n)
    T[:2, :2] = [[np.cos(a), np.sin(a)], [-np.sin(a), np.cos(a)]]
    return T


def test_rotating_the_world_moves_the_base_only_and_leaves_the_arm_robot_invariant(tiago_arm, rng):
    """T_α acts on (x, y, θ) and leaves the arm's joints alone: D(Tq) = dT D dTᵀ,
    C(Tq, dT q̇) = dT C dTᵀ, G(Tq) = dT G, J(Tq) = J dTᵀ, R(Tq) = dT R, B(Tq) = dT B over
    base and arm, and the plant gives the same ν̇ and λ (what chart switching rests on:
    nhmf.switching.ArmSwitchedTrajectory)."""
    from nhmf import switching
    from nhmf.simulate import constrained_dynamics

    model, cons = tiago_arm.model, tiago_arm.constraints
    n = cons.n
    for _ in range(5):
        q, qdot = _state(tiago_arm, rng)
        v = cons.velocities(q, qdot)
        F = rng.normal(size=n)
        a = float(rng.uniform(-4.0, 4.0))
        T, qr, qdr = _dT(n, a), switching.rotate(q, a), switching.rotate_velocity(qdot, a)
        np.testing.assert_array_equal(qr[3:], q[3:])  # the arm's coordinates are relative
        np.testing.assert_allclose(qdr, T @ qdot, atol=1e-14)
        np.testing.assert_allclose(model.D(qr), T @ model.D(q) @ T.T, atol=1e-11)
        np.testing.assert_allclose(model.C(qr, qdr), T @ model.C(q, qdot) @ T.T, atol=1e-11)
        np.testing.assert_allclose(model.G(qr), T @ model.G(q), atol=1e-11)
        np.testing.assert_allclose(cons.J(qr), cons.J(q) @ T.T, atol=1e-13)
        np.testing.assert_allclose(cons.R(qr), T @ cons.R(q), atol=1e-13)
        np.testing.assert_allclose(cons.B(qr), T @ cons.B(q), atol=1e-13)
        vdot, lam = constrained_dynamics(model, cons, q, v, F)
        vdot_r, lam_r = constrained_dynamics(model, cons, qr, v, T @ F)
        np.testing.assert_allclose(vdot_r, vdot, rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(lam_r, lam, rtol=1e-10, atol=1e-10)
    assert switching.planar_symmetry_error(cons) < 1e-12


def test_a_switched_arm_path_keeps_the_arms_clock_in_every_segment(tiago_arm):
    """The figure-eight with the arm: the base's plan, and in each segment (its t = 0 is
    the world's t0) the base's rotated path with the arm's motion at t0 + t."""
    from nhmf import switching

    setup = tiago_arm.setup("figure-eight", t_end=20.0, arm_trajectory="sine")
    traj = setup.trajectory
    assert isinstance(traj, switching.ArmSwitchedTrajectory)
    assert isinstance(traj, switching.SwitchedTrajectory)
    assert traj.plan(1e-3) == traj.base.plan(1e-3) and len(traj.switches) >= 5
    for t0, alpha in traj.switches[1:4]:
        seg, base = traj.segment(alpha, t0), traj.base.segment(alpha, t0)
        for t in (0.0, 0.37, 1.0):
            got, want = seg.at(t), base.at(t)
            qa, qa_dot, qa_ddot = traj.motion.jet(t0 + t)
            np.testing.assert_array_equal(got.y, want.y)
            np.testing.assert_array_equal(got.q[:3], want.q)
            np.testing.assert_array_equal(got.qa, qa)
            np.testing.assert_array_equal(got.q[3:], qa)
            np.testing.assert_array_equal(got.qa_dot, qa_dot)
            np.testing.assert_array_equal(got.qa_ddot, qa_ddot)
            assert got.alpha == want.alpha == alpha
        world = traj.at(t0 + 0.2)  # the world's sample: q_d in the world, the same arm
        np.testing.assert_allclose(world.q[3:], traj.motion.jet(t0 + 0.2)[0])
    q0, qdot0 = setup.start()
    assert q0.shape == qdot0.shape == (tiago_arm.model.n,)


@pytest.fixture(scope="module")
def switched_arm_run():
    from nhmf import run

    robot = read_robot("tiago", arm=["torso_lift_joint", "arm_1_joint", "arm_2_joint"])
    r = run.simulate_urdf_base(robot, "figure-eight", t_end=9.0, arm_trajectory="sine")
    return robot, r


def test_the_arm_on_the_figure_eight_is_tracked_through_every_switch(switched_arm_run):
    _, r = switched_arm_run
    sw = r.meta["chart_switches"]
    idx = r.meta["arm"]["index"]
    e = np.linalg.norm(r.q[:, :2] - r.q_d[:, :2], axis=1)
    ea = np.abs(r.q[:, idx] - r.q_d[:, idx]).max(axis=1)
    assert len(sw) >= 3 and e[0] == pytest.approx(0.2) and ea[0] == 0.0
    assert e[-1] < 3e-4 and ea[-1] < 4e-5  # 2.5e-4 m and 2.6e-5 (rad, m) at 9 s
    assert np.ptp(r.q_d[:, idx], axis=0).min() > 0.05  # the arm did move
    for s in sw:  # the state does not move at a switch: both errors are continuous
        k = round(s["t"] / 1e-3)
        assert abs(e[k] - e[k - 1]) < 5e-5 and abs(ea[k] - ea[k - 1]) < 2e-6  # one step
        # the arm's desired motion runs on the world's clock through the switch (each
        # segment's loop samples it at the segment's t0 + t, not from its own t = 0)
        assert np.abs(r.q_d[k, idx] - r.q_d[k - 1, idx]).max() < 1e-3
        assert abs(r.q[k, 2] - s["alpha"]) < np.pi / 3 + 0.05


def test_the_V_jump_with_the_arm_is_the_chart_change_and_bounded(switched_arm_run):
    """As for the base (tests/test_switching.py): V_after is V of the same state in the
    new chart, V_before in the old, and V_after ≤ c·V_before with c the chart change's
    local constant (nhmf.switching.jump_constant over base and arm)."""
    robot, r = switched_arm_run
    setup = robot.setup("figure-eight", t_end=9.0, arm_trajectory="sine")
    assert check_V_jumps(r, setup, strict_jump=True) >= 1


def test_a_csv_path_that_turns_past_the_threshold_takes_the_arm(tiago_arm):
    """examples/rounded_square.csv turns through ±2π: the re-anchored chart with the arm
    (it was refused: 'an arm runs on one chart')."""
    from nhmf.trajectory import PathSamples

    path = PathSamples.read_csv(
        Path(__file__).resolve().parents[1] / "examples" / "rounded_square.csv"
    )
    setup = tiago_arm.setup(path, arm_trajectory="sine")
    assert isinstance(setup.trajectory, switching.ArmSwitchedTrajectory)
    assert len(setup.trajectory.switches) >= 8
    q0, _ = setup.start()
    np.testing.assert_array_equal(q0[3:], setup.trajectory.at(0.0).qa)


def test_nhmf_info_says_what_arm_all_frees_and_why_it_leaves_the_rest(capsys):
    assert main(["info", str(HELD)]) == 0
    out = capsys.readouterr().out
    assert (
        "  arm (--arm all): 4 joint(s): arm_lift_joint, arm_yaw_joint, arm_pitch_joint, "
        "gripper_joint\n" in out
    )
    assert "    left out: finger_1_joint, finger_2_joint, finger_3_joint (it shares the " in out
    assert "    left out: suspension_joint (carries the wheel 'wheel_left_joint')\n" in out


def test_the_diagonal_basis_scales_the_regressor_to_the_product_bit_for_bit(sine_setup, rng):
    """Φ₁P with the arm's diagonal P (relative_basis) is a column scaling: the same numbers
    as the dense product (the per-step path does not pay for an l×l product)."""
    ctrl, robot = sine_setup.controller, sine_setup.robot
    assert ctrl._basis_diag is not None
    for _ in range(3):
        q, qdot = _state(robot, rng)
        z, z_dot = rng.normal(size=(2, robot.constraints.p))
        R2, R2_dot = robot.constraints.R(q), rng.normal(size=(robot.model.n, robot.constraints.p))
        got = ctrl.regressor(q, qdot, z, z_dot, R2, R2_dot)
        want = robot.model.Phi(q, qdot, R2 @ z, R2 @ z_dot + R2_dot @ z) @ ctrl.basis
        np.testing.assert_array_equal(got, want)


def test_a_drive_is_coupled_exactly_when_it_has_fewer_actuators_than_joints():
    """The boundary: two joints on one motor are coupled; two on two motors (a wrist's
    differential, each transmission naming both) are not; a simple transmission is not."""
    import xml.etree.ElementTree as ET

    from nhmf.urdf import _coupled_drives

    def trans(joints, motors):
        js = "".join(f'<joint name="{j}"/>' for j in joints)
        ms = "".join(f'<actuator name="{m}"/>' for m in motors)
        return f"<transmission>{js}{ms}</transmission>"

    root = ET.fromstring(
        "<robot>"
        + trans(["a1"], ["m"]) + trans(["a2"], ["m"])  # one motor, two joints
        + trans(["w1", "w2"], ["ma", "mb"])  # a differential wrist
        + trans(["s"], ["ms"])
        + "</robot>"
    )  # fmt: skip
    assert _coupled_drives(root, {"a1", "a2", "w1", "w2", "s"}) == ((("a1", "a2"), ("m",)),)


def test_a_joint_carried_past_its_limits_is_said_in_the_summary():
    """nhmf's plant has no joint stops: a joint more than 1e-3 outside its URDF limits is
    named (worst first, with when); one inside, one 5e-4 past (a motion that ends at its
    limit, tracked) and a continuous joint are not."""
    from types import SimpleNamespace

    from nhmf.run import arm_summary

    t = np.linspace(0.0, 1.0, 11)
    q = np.zeros((11, 7))
    q[:, 3] = 0.5  # inside [0, 1]
    q[2, 4] = 1.05  # 0.05 past its upper limit at t = 0.2
    q[7, 5] = -0.0005  # 5e-4 below its lower limit: within the tolerance
    q[:, 6] = 40.0  # continuous
    q[5, 3] = -0.2  # 0.2 below at t = 0.5: the worst
    arm = {
        "joints": ["a", "b", "c", "d"], "index": [3, 4, 5, 6],
        "type": ["prismatic", "revolute", "revolute", "continuous"],
        "lower": [0.0, 0.0, 0.0, None], "upper": [1.0, 1.0, 1.0, None],
        "trajectory": "sine", "k_arm": 2.0,
    }  # fmt: skip
    res = SimpleNamespace(meta={"arm": arm}, q=q, q_d=q, t=t)
    got = na.limit_excursions(res)
    assert [g[0] for g in got] == ["a", "b"]
    np.testing.assert_allclose([g[1] for g in got], [0.2, 0.05])
    assert [g[2] for g in got] == [0.5, pytest.approx(0.2)]
    line = arm_summary(res)
    assert "\n" not in line
    assert line.endswith(
        "; outside its URDF limits: 2 joint(s), most a by 0.2 m at t = 0.5 s (the plant has "
        "no joint stops)"
    )


# ------------------------------------------------------------------ a wrong arm model
def test_the_arms_default_gains_scale_K_e_with_the_arms_inertia(sine_setup):
    """nhmf.scenario.arm_gains: K_e = blockdiag(5·D_bb, c_a·D_aa) at (0, 0, 0, q_ref), so
    that D_aa⁻¹K_aa = c_a·I (every arm direction gets the ũ-rate c_a, not only the heavy
    ones); ρ a 20 % allowance in the relative basis; ε = max(20, ρ); Γ of the adaptive
    law ARM_GAMMA."""
    from nhmf.scenario import ARM_GAMMA, URDF_ARM_RATE, URDF_EPS

    robot, g = sine_setup.robot, sine_setup.controller.gains
    m, nb = robot.model, robot.constraints.n_base
    q = np.zeros(m.n)
    for a in robot.arm:
        q[a.index] = a.reference
    D, K = m.D(q), g.K_e_matrix(m.n)
    np.testing.assert_allclose(K[:nb, :nb], 5.0 * D[:nb, :nb], rtol=1e-12)
    np.testing.assert_array_equal(K[:nb, nb:], 0.0)
    rate = np.linalg.eigvals(np.linalg.solve(D[nb:, nb:], K[nb:, nb:])).real
    np.testing.assert_allclose(rate, URDF_ARM_RATE, rtol=1e-9)
    assert np.linalg.eigvalsh(K).min() > 0
    rigid = m.with_joint_friction(None)  # ρ from the inertial parameters (the arm's friction
    rho = 0.2 * float(np.linalg.norm(na.relative_basis(rigid)[1]))  # gets 0.2 c_j per axis)
    assert g.rho == pytest.approx(rho, rel=1e-12) and g.eps == max(URDF_EPS, rho)
    adaptive = robot.setup("circle", t_end=30.0, arm_trajectory="sine", controller="adaptive")
    np.testing.assert_allclose(adaptive.controller.Gamma, ARM_GAMMA * np.eye(m.beta.size))


def _heavier_arm(robot, factor):
    """The plant's β with every arm body's ten parameters × ``factor``."""
    beta = robot.model.beta.copy()
    names = {a.name for a in robot.arm}
    for k, body in enumerate(robot.model.body_names):
        if body in names:
            beta[10 * k : 10 * k + 10] *= factor
    return beta


def test_a_20_percent_heavier_arm_is_tracked_with_the_arms_defaults():
    """The arm's bodies 20 % heavier than the law's model: with K_e = 5·D and k_a = 2 (the
    defaults before nhmf.scenario.arm_gains) the arm's error sits at ~0.1 rad; with the
    arm's own K_e block and k_a it is more than ten times smaller (6 s, the arm on sine)."""
    from dataclasses import replace

    from nhmf.run import simulate_urdf_base

    robot = read_robot("tiago", arm=ARM)
    beta = _heavier_arm(robot, 1.2)
    g = robot.setup("circle", t_end=6.0, arm_trajectory="sine").controller.gains
    before = replace(g, K_e=5.0 * robot.model.D(np.zeros(robot.model.n)), k_arm=2.0)
    errs = {}
    for name, gains in (("defaults", None), ("before", before)):
        r = simulate_urdf_base(
            robot, "circle", t_end=6.0, arm_trajectory="sine", plant_beta=beta, gains=gains
        )
        idx = r.meta["arm"]["index"]
        late = r.t > 3.0
        errs[name] = float(np.abs(r.q[late][:, idx] - r.q_d[late][:, idx]).max())
    print(errs)
    assert errs["defaults"] < 0.1 * errs["before"]

"""Mobile manipulators (nhmf.arm): the enlarged model's identities, the arm's desired
motion, the law's V̇ identity over base and arm, the coupling, and bad input."""

from __future__ import annotations

import numpy as np
import pytest

from nhmf import arm as na
from nhmf import errors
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
    """Φβ = D a + C v + G and Ḋ − 2C skew, with the arm's bodies moving."""
    m = tiago_arm.model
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


def test_nhmf_run_refuses_an_arm_on_mujoco_before_any_work(tmp_path, capsys):
    argv = [
        "run",
        "tiago",
        "--arm",
        "arm_1_joint",
        "--plant",
        "mujoco",
        "--out",
        str(tmp_path / "o"),
    ]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert "--plant mujoco does not move an arm" in err and len(err.splitlines()) == 1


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
    rho = 0.2 * float(np.linalg.norm(na.relative_basis(m)[1]))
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

"""Model layer: Properties 1–2 and the Pinocchio cross-checks, over seeded random states."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from conftest import random_state
from nhmf import model as nm

N_STATES = 8


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)) / max(1.0, float(np.max(np.abs(b)))))


def test_D_symmetric_positive_definite(robot, rng):
    for _ in range(N_STATES):
        q, _ = random_state(robot, rng)
        D = robot.D(q)
        assert D.shape == (robot.n, robot.n)
        np.testing.assert_allclose(D, D.T, atol=1e-14)
        assert np.linalg.eigvalsh(D)[0] > 0


def test_Ddot_minus_2C_is_skew(robot, rng):
    """Property 2, with Ḋ by central differences along pin.integrate on the manifold."""
    h = 1e-6
    for _ in range(N_STATES):
        q, qd = random_state(robot, rng)
        q_pin, v = robot.to_pinocchio(q, qd)
        Dp = pin.crba(robot.model, robot.data, pin.integrate(robot.model, q_pin, v * h)).copy()
        Dm = pin.crba(robot.model, robot.data, pin.integrate(robot.model, q_pin, -v * h)).copy()
        Ddot = (Dp - Dm) / (2 * h)
        Ddot = 0.5 * (Ddot + Ddot.T)
        N = Ddot - 2 * robot.C(q, qd)
        scale = max(1.0, float(np.abs(Ddot).max()))
        assert np.abs(N + N.T).max() / scale < 1e-7


def test_C_qdot_is_rnea_minus_gravity(robot, rng):
    for _ in range(N_STATES):
        q, qd = random_state(robot, rng)
        q_pin, v = robot.to_pinocchio(q, qd)
        rnea = pin.rnea(robot.model, robot.data, q_pin, v, np.zeros(robot.n))
        g = pin.rnea(robot.model, robot.data, q_pin, np.zeros(robot.n), np.zeros(robot.n))
        assert _rel(robot.C(q, qd) @ qd, rnea - g) < 1e-12
        np.testing.assert_allclose(robot.G(q), g, atol=1e-12)
        np.testing.assert_allclose(robot.nle(q, qd), rnea, atol=1e-12)


def test_C_is_christoffel(robot, rng):
    """C(q, a) b = C(q, b) a: the form that the polarization regressor reproduces."""
    q, a = random_state(robot, rng)
    b = rng.normal(size=robot.n)
    assert _rel(robot.C(q, a) @ b, robot.C(q, b) @ a) < 1e-12


def test_regressor_property_1(robot, rng):
    """Φ(q, q̇, v_r, a_r) β = D a_r + C(q, q̇) v_r + G for random v_r ≠ q̇."""
    beta = robot.beta
    for _ in range(N_STATES):
        q, qd = random_state(robot, rng)
        vr, ar = rng.normal(size=robot.n), rng.normal(size=robot.n)
        lhs = robot.Phi(q, qd, vr, ar) @ beta
        rhs = robot.D(q) @ ar + robot.C(q, qd) @ vr + robot.G(q)
        assert _rel(lhs, rhs) < 1e-9
        # with v_r = q̇ it is Pinocchio's inverse dynamics
        assert _rel(robot.Phi(q, qd, qd, ar) @ beta, robot.rnea(q, qd, ar)) < 1e-9


def test_regressor_cross_checks_pinocchio_rnea(robot, rng):
    q, qd = random_state(robot, rng)
    a = rng.normal(size=robot.n)
    q_pin, v = robot.to_pinocchio(q, qd)
    Y = pin.computeJointTorqueRegressor(robot.model, robot.data, q_pin, v, a)
    full = np.concatenate(
        [
            np.asarray(robot.model.inertias[j].toDynamicParameters()).ravel()
            for j in range(1, robot.model.njoints)
        ]
    )
    assert _rel(Y @ full, robot.rnea(q, qd, a)) < 1e-10
    assert len(robot.parameter_names) == robot.beta.size


def test_with_parameters_changes_the_plant(robot, rng):
    beta2 = robot.beta.copy()
    beta2[0] *= 2.0  # base mass doubled, first moment kept: COM moves towards the frame
    plant = robot.with_parameters(beta2)
    np.testing.assert_allclose(plant.beta, beta2, atol=1e-12)
    q, qd = random_state(robot, rng)
    vr, ar = rng.normal(size=robot.n), rng.normal(size=robot.n)
    lhs = robot.Phi(q, qd, vr, ar) @ beta2  # the regressor is the same function
    rhs = plant.D(q) @ ar + plant.C(q, qd) @ vr + plant.G(q)
    assert _rel(lhs, rhs) < 1e-9
    assert plant.data is not robot.data


# --------------------------------------------------------------------------- trolley
def test_trolley_is_eq_33(trolley, rng):
    m, I_o = 0.5, 0.5
    for _ in range(N_STATES):
        q, qd = random_state(trolley, rng)
        np.testing.assert_array_equal(trolley.D(q), np.diag([m, m, I_o]))
        # Pinocchio's Coriolis pass leaves ~1e-17 of round-off on the θθ entry
        np.testing.assert_allclose(trolley.C(q, qd), np.zeros((3, 3)), rtol=0, atol=1e-15)
        np.testing.assert_array_equal(trolley.G(q), np.zeros(3))


def test_trolley_regressor_reduces_to_paper_beta(trolley, rng):
    """β_paper = [m, I_o] = β[[0, 9]]; Φ_paper = Φ[:, [0, 9]] = [[a_x, 0], [a_y, 0], [0, a_θ]].

    All other columns multiply parameters that are zero for the trolley (first moments,
    products of inertia) or do not act in planar motion (I_xx, I_yy).
    """
    beta = trolley.beta
    assert beta[0] == 0.5 and beta[9] == 0.5
    others = np.setdiff1d(np.arange(beta.size), [0, 4, 6, 9])
    np.testing.assert_array_equal(beta[others], 0.0)
    for _ in range(N_STATES):
        q, qd = random_state(trolley, rng)
        vr, ar = rng.normal(size=3), rng.normal(size=3)
        Phi = trolley.Phi(q, qd, vr, ar)
        np.testing.assert_allclose(Phi[:, [0, 9]], [[ar[0], 0], [ar[1], 0], [0, ar[2]]], atol=1e-12)
        np.testing.assert_allclose(Phi[:, [4, 6]], 0.0, atol=1e-12)


# --------------------------------------------------------------------------- coordinates
def test_pinocchio_round_trip(robot, rng):
    for _ in range(N_STATES):
        q, qd = random_state(robot, rng)
        q_pin, v = robot.to_pinocchio(q, qd)
        assert q_pin.shape == (robot.nq,)
        q2, qd2 = robot.from_pinocchio(q_pin, v)
        # base θ, revolute and prismatic joints are exact; continuous-joint angles wrap
        wrap = np.array([c.kind == "angle" for c in robot.coordinates])
        np.testing.assert_allclose(q2[~wrap], q[~wrap], atol=1e-14)
        np.testing.assert_allclose(np.angle(np.exp(1j * (q2[wrap] - q[wrap]))), 0.0, atol=1e-12)
        assert np.all(np.abs(q2[wrap]) <= np.pi)
        np.testing.assert_array_equal(qd2, qd)
        q_pin2, _ = robot.to_pinocchio(q2)
        np.testing.assert_allclose(q_pin2, q_pin, atol=1e-14)


def test_planar_round_trip_and_kinematics(robot, rng):
    """The planar-root layout describes the same motion: placements and velocities agree."""
    planar = robot.planar_model()
    pdata = planar.createData()
    frame = robot.description.root if robot.description else "base_link"
    for _ in range(4):
        q, qd = random_state(robot, rng)
        qp, vp = robot.to_planar(q, qd)
        q2, qd2 = robot.from_planar(qp, vp)
        np.testing.assert_allclose(np.angle(np.exp(1j * (q2 - q))), 0.0, atol=1e-12)
        assert -np.pi < q2[2] <= np.pi
        np.testing.assert_allclose(qd2, qd, atol=1e-12)
        q_pin, v = robot.to_pinocchio(q, qd)
        for mdl, dat, qq, vv in ((robot.model, robot.data, q_pin, v), (planar, pdata, qp, vp)):
            pin.forwardKinematics(mdl, dat, qq, vv)
            pin.updateFramePlacements(mdl, dat)
        fa, fb = robot.model.getFrameId(frame), planar.getFrameId(frame)
        np.testing.assert_allclose(
            robot.data.oMf[fa].homogeneous, pdata.oMf[fb].homogeneous, atol=1e-12
        )
        va = pin.getFrameVelocity(robot.model, robot.data, fa, pin.LOCAL_WORLD_ALIGNED).vector
        vb = pin.getFrameVelocity(planar, pdata, fb, pin.LOCAL_WORLD_ALIGNED).vector
        np.testing.assert_allclose(va, vb, atol=1e-12)


# --------------------------------------------------------------------------- locking
def test_locking_folds_mass_into_the_base():
    free = nm.load("tiago")
    based = nm.load("tiago", base_only=True)
    assert based.coordinate_names == ("x", "y", "theta", "wheel_left_joint", "wheel_right_joint")
    assert np.isclose(based.beta[0::10].sum(), free.beta[0::10].sum())
    assert "arm_1_joint" in based.locked and "wheel_left_joint" not in based.locked


def test_lock_at_values_changes_the_inertia():
    a = nm.load("tiago", keep=["wheel_left_joint", "wheel_right_joint"])
    b = nm.load("tiago", keep=["wheel_left_joint", "wheel_right_joint"], lock={"arm_1_joint": 1.2})
    assert b.locked["arm_1_joint"] == 1.2
    q = np.zeros(5)
    assert not np.allclose(a.D(q), b.D(q))
    assert np.isclose(a.D(q)[0, 0], b.D(q)[0, 0])  # same total mass


def test_explicit_lock_list():
    m = nm.load("diffdrive", lock=["wheel_left_joint"])
    assert m.coordinate_names == ("x", "y", "theta", "wheel_right_joint")


def test_two_pass_phi_is_the_four_pass_polarization(robot, rng):
    """The two-pass Φ of _phi equals the textbook four-pass polarization (round-off)."""
    for _ in range(3):
        q, qd = random_state(robot, rng)
        vr, ar = rng.normal(size=robot.n), rng.normal(size=robot.n)
        q_pin, v = robot.to_pinocchio(q, qd)
        fast = robot._phi(q_pin, v, vr, ar)
        ref = robot._phi_reference(q_pin, v, vr, ar)
        np.testing.assert_allclose(fast, ref, rtol=1e-10, atol=1e-10 * (1 + np.abs(ref).max()))
        np.testing.assert_array_equal(robot.q_pin_unchecked(q), q_pin)

"""The law (14)–(19), n = 3: eq. (27), eq. (20), ż, Property 4, Φ₁ of Sec. IV, gains."""

from __future__ import annotations

import numpy as np
import pytest

from nhmf import errors, paper
from nhmf.accel import law_tick
from nhmf.chained import TrolleyChainedForm
from nhmf.constraints import TrolleyConstraints
from nhmf.controller import Gains, RobustMotionForceController, box, sensor_rate
from nhmf.trajectory import Desired

GAINS = Gains(k0=1.3, k1=2.1, k2=0.7, k3=3.2)


@pytest.fixture
def ctrl(trolley):
    return RobustMotionForceController(
        trolley, TrolleyConstraints(), TrolleyChainedForm(), GAINS, basis=paper.paper_basis(trolley)
    )


def _random_case(rng):
    y = rng.normal(size=3)
    eta = float(rng.normal())
    des = Desired(
        y=rng.normal(size=3), ud1=rng.normal(size=3) + np.array([1.5, 0, 0]), ud2=rng.normal(size=2)
    )
    return y, eta, des


def _advance(y, eta, des, u, eta_dot, dt):
    """(y, η, desired) moved by dt along the chained dynamics (9), (12) and their derivatives."""
    yd = des.y + dt * np.array([des.ud1[0], des.ud1[0] * des.y[2], des.ud2[0]])
    ud1 = des.ud1 + dt * np.append(des.ud1[1:], 0.0)
    ud2 = des.ud2 + dt * np.array([des.ud2[1], 0.0])
    y2 = y + dt * np.array([u[0], u[0] * y[2], u[1]])
    return y2, eta + dt * eta_dot, Desired(y=yd, ud1=ud1, ud2=ud2)


def _moved(ctrl, y, eta, des, u, eta_dot, dt):
    """The backstepping quantities after moving (y, η, desired) by dt with input u."""
    y2, eta2, des2 = _advance(y, eta, des, u, eta_dot, dt)
    return ctrl.backstepping(y2, u, eta2, des2)


def test_V1_identity_eq_27(ctrl, rng):
    """V̇₁ = −k₂u_d1²s₂² − k₃s₃² − k₀η² + ũᵀΛ at random states with random ũ."""
    g, h = GAINS, 1e-6
    for _ in range(20):
        y, eta, des = _random_case(rng)
        b = ctrl.backstepping(y, np.zeros(2), eta, des)
        ut = rng.normal(size=2)
        u = b["z"] + ut
        b = ctrl.backstepping(y, u, eta, des)
        Vp = _moved(ctrl, y, eta, des, u, b["eta_dot"], h)["V1"]
        Vm = _moved(ctrl, y, eta, des, u, b["eta_dot"], -h)["V1"]
        s = b["s"]
        expected = (
            -g.k2 * des.ud1[0] ** 2 * s[1] ** 2
            - g.k3 * s[2] ** 2
            - g.k0 * eta**2
            + ut @ b["Lambda"]
        )
        assert abs((Vp - Vm) / (2 * h) - expected) < 1e-6 * max(1.0, abs(expected))


def test_s_dynamics_eq_20_and_z_dot(ctrl, rng):
    """ṡ of (20) (with erratum 1) and the ż the regressor uses equal finite differences."""
    g, h = GAINS, 1e-6
    for _ in range(20):
        y, eta, des = _random_case(rng)
        z = ctrl.backstepping(y, np.zeros(2), eta, des)["z"]
        ut = rng.normal(size=2)
        u = z + ut
        b = ctrl.backstepping(y, u, eta, des)
        plus = _moved(ctrl, y, eta, des, u, b["eta_dot"], h)
        minus = _moved(ctrl, y, eta, des, u, b["eta_dot"], -h)
        s_dot_fd = (plus["s"] - minus["s"]) / (2 * h)
        s, ud1, w = b["s"], des.ud1[0], eta + ut[0]
        s_dot_20 = np.array(
            [
                w,
                s[2] * ud1 - g.k2 * s[1] * ud1**2 + w * y[2],
                -g.k3 * s[2] - s[1] * ud1 + ut[1] + w * g.k2 * ud1 * y[2],
            ]
        )
        np.testing.assert_allclose(s_dot_fd, s_dot_20, rtol=1e-6, atol=1e-6)
        z_dot_fd = (plus["z"] - minus["z"]) / (2 * h)
        np.testing.assert_allclose(b["z_dot"], z_dot_fd, rtol=1e-6, atol=1e-6)


def test_property_4_skew(trolley, rng):
    """Ḋ₃ − 2R₂ᵀC₂ is skew, D₃ = R₂ᵀDR₂, C₂ = DṘ₂ + CR₂ (also with an off-centre COM)."""
    beta = trolley.beta.copy()
    beta[1:3] = [0.2, -0.1]  # first moments: COM off Q, so C ≠ 0
    beta[9] += 0.5 * (0.2**2 + 0.1**2) / 0.5
    for model in (trolley, trolley.with_parameters(beta)):
        ctrl = RobustMotionForceController(model, TrolleyConstraints(), TrolleyChainedForm(), GAINS)
        h = 1e-6
        for _ in range(10):
            q, u = rng.normal(size=3) * 2, rng.normal(size=2)
            cs = ctrl.chained_state(q, np.zeros(3))
            qd = cs["R2"] @ u
            cs = ctrl.chained_state(q, qd)

            def D3(qq, ctrl=ctrl, model=model):
                R2 = ctrl.chained_state(qq, np.zeros(3))["R2"]
                return R2.T @ model.D(qq) @ R2

            D3dot = (D3(q + h * qd) - D3(q - h * qd)) / (2 * h)
            C2 = model.D(q) @ cs["R2_dot"] + model.C(q, qd) @ cs["R2"]
            N = D3dot - 2 * cs["R2"].T @ C2
            assert np.abs(N + N.T).max() < 1e-6 * max(1.0, np.abs(D3dot).max())


def test_regressor_is_the_papers_phi1(ctrl, rng):
    """Φ₁ through the model layer equals the matrix printed in Sec. IV (β = [m, I_o])."""
    for _ in range(10):
        q = rng.normal(size=3) * 2
        u = rng.normal(size=2)
        cs = ctrl.chained_state(q, np.zeros(3))
        qd = cs["R2"] @ u
        cs = ctrl.chained_state(q, qd)
        z, zd = rng.normal(size=2), rng.normal(size=2)
        Phi1 = ctrl.regressor(q, qd, z, zd, cs["R2"], cs["R2_dot"])
        y = cs["y"]
        y1d, y2d = u[0], u[0] * y[2]
        s, c = np.sin(y[0]), np.cos(y[0])
        paper_phi = np.array(
            [
                [
                    -y[1] * zd[0] * s
                    - zd[1] * s
                    - y[1] * y1d * z[0] * c
                    - y2d * z[0] * s
                    - y1d * z[1] * c,
                    0,
                ],
                [
                    y[1] * zd[0] * c
                    + zd[1] * c
                    - y[1] * y1d * z[0] * s
                    + y2d * z[0] * c
                    - y1d * z[1] * s,
                    0,
                ],
                [0, zd[0]],
            ]
        )
        np.testing.assert_allclose(Phi1, paper_phi, atol=1e-12)


def test_tick_is_eq_15(ctrl, trolley, rng):
    """F = Φ₁φ − K_e R₂ũ − R₂(R₂ᵀR₂)⁻¹Λ with φ of (16) and the boundary layer."""
    q = np.array([3.0, 0.2, 0.5])
    qd = ctrl.chained_state(q, np.zeros(3))["R2"] @ np.array([0.3, -0.4])
    des = Desired(y=np.array([0.1, 2.0, 0.0]), ud1=np.array([1.0, 0, 0]), ud2=np.zeros(2))
    cmd = ctrl.tick(0.0, q, qd, 0.2, des)
    R2, ut = cmd.R2, cmd.u - cmd.z
    Phi1 = ctrl.regressor(q, qd, cmd.z, cmd.z_dot, R2, ctrl.chained_state(q, qd)["R2_dot"])
    w = Phi1.T @ R2 @ ut
    phi = -GAINS.rho * w / (np.linalg.norm(w) + GAINS.eps)
    F = Phi1 @ phi - 5.0 * R2 @ ut - R2 @ np.linalg.solve(R2.T @ R2, cmd.Lambda)
    np.testing.assert_allclose(cmd.F_motion, F, atol=1e-12)
    assert np.linalg.norm(phi) < GAINS.rho


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"k0": 0.0}, "k0 must be > 0"),
        ({"k2": -1.0}, "k2 must be > 0"),
        ({"rho": -0.5}, "rho must be >= 0"),
        ({"eps": -1.0}, "eps must be >= 0"),
        ({"K_lambda": -1.0}, "K_lambda must be >= 0"),
        ({"K_e": 0.0}, "K_e must be > 0"),
        ({"K_e": [[1.0, 0], [0, -1.0]]}, "K_e must be positive definite"),
        ({"K_e": [[1.0, 2.0], [0, 1.0]]}, "K_e must be symmetric"),
        ({"k1": float("nan")}, "k1 must be finite"),
        ({"k3": "fast"}, "k3 must be a number"),
    ],
)
def test_bad_gains(kwargs, match):
    with pytest.raises(errors.NhmfError, match=match):
        Gains(**kwargs)


def test_gains_are_frozen_and_sized():
    g = Gains()
    with pytest.raises(AttributeError):
        g.k0 = 1.0  # type: ignore[misc]
    np.testing.assert_array_equal(g.K_e_matrix(3), 5 * np.eye(3))
    with pytest.raises(errors.ShapeError):
        Gains(K_e=np.eye(2)).K_e_matrix(3)


def test_controller_rejects_bad_wiring(trolley):
    with pytest.raises(TypeError, match="Gains"):
        RobustMotionForceController(trolley, TrolleyConstraints(), TrolleyChainedForm(), {"k0": 1})  # type: ignore[arg-type]
    with pytest.raises(errors.ShapeError, match="basis"):
        RobustMotionForceController(
            trolley, TrolleyConstraints(), TrolleyChainedForm(), Gains(), basis=np.ones((3, 2))
        )


def test_gains_copy_the_callers_matrix():
    K = 2.0 * np.eye(3)
    g = Gains(K_e=K)
    assert K.flags.writeable
    K[0, 0] = 100.0
    assert g.K_e_matrix(3)[0, 0] == 2.0


@pytest.mark.parametrize("K_e", [[[1.0, 2.0], [3.0]], "stiff", [[1.0, "a"], [0.0, 1.0]]])
def test_a_gain_that_is_not_a_matrix_of_numbers_is_one_line(K_e):
    with pytest.raises(errors.SettingError, match="K_e must be a number or a square matrix") as e:
        Gains(K_e=K_e)
    assert "\n" not in str(e.value)


def test_box_and_sensor_rate(rng):
    """The adaptation box is the entrywise projection onto [lower, upper] (each value
    inside, the nearest face outside, open sides ±∞), and the sensor's filter relaxes λ_f
    to λ at rate ω: λ_f(t) = λ + (λ_f(0) − λ) e^{−ωt} solves it."""
    import sympy as sp

    lo, hi = np.array([-1.0, 0.5, -np.inf]), np.array([2.0, 0.75, 0.0])
    for _ in range(20):
        b = rng.normal(scale=3.0, size=3)
        got = box(b, lo, hi)
        want = [lo[i] if b[i] < lo[i] else hi[i] if b[i] > hi[i] else b[i] for i in range(3)]
        np.testing.assert_array_equal(got, want)
    x, a, c = sp.symbols("x a c")
    sym = box(x, a, c, minimum=sp.Min, maximum=sp.Max)
    assert [float(sym.subs({x: v, a: -1, c: 2})) for v in (-3, 0.5, 4)] == [-1.0, 0.5, 2.0]
    lam, lam0, omega = rng.normal(size=2), rng.normal(size=2), 7.0
    t = sp.Symbol("t")
    for i in range(2):
        lam_f = lam[i] + (lam0[i] - lam[i]) * sp.exp(-omega * t)
        assert sp.simplify(sp.diff(lam_f, t) - sensor_rate(lam[i], lam_f, omega)) == 0
    np.testing.assert_array_equal(sensor_rate(lam, lam, omega), 0.0)


def _law_by_hand(ctrl, q, qd, eta, des):
    """F of eq. (15) with θ = β₀ + φ, written out here from its parts (Φ₁, R₂, ũ, Λ), not
    through the controller's own assembly (``_assemble``, the compiled ``law_theta``)."""
    cs = ctrl.chained_state(q, qd)
    b = ctrl.backstepping(cs["y"], cs["u"], eta, des)
    R2, ut = cs["R2"], cs["u"] - b["z"]
    Phi1 = ctrl.regressor(q, qd, b["z"], b["z_dot"], R2, cs["R2_dot"])
    w = Phi1.T @ R2 @ ut
    phi = -ctrl.gains.rho * w / (np.linalg.norm(w) + ctrl.gains.eps)
    K_e = ctrl.gains.K_e_matrix(ctrl.constraints.n)
    rest = -K_e @ R2 @ ut - R2 @ np.linalg.solve(R2.T @ R2, b["Lambda"])
    return Phi1, phi, rest


def _nominal_cases():
    """(name, controller with β₀, the same controller without β₀): the paper's trolley
    (full β and the [m, I_o] basis) and a URDF base (which always runs with β₀ = β)."""
    from nhmf import run

    parts = paper.build()
    model, cons, ch = parts["model"], parts["constraints"], parts["chained"]
    P = paper.paper_basis(model)
    g = Gains(k0=1.3, k1=2.1, k2=0.7, k3=3.2, K_e=4.0, rho=2.0, eps=0.5)
    urdf = run.build_urdf_base("diffdrive", "circle").controller
    return {
        "trolley, full beta": (
            RobustMotionForceController(model, cons, ch, g, beta0=model.beta),
            RobustMotionForceController(model, cons, ch, g),
        ),
        "trolley, basis": (
            RobustMotionForceController(model, cons, ch, g, basis=P, beta0=P.T @ model.beta),
            RobustMotionForceController(model, cons, ch, g, basis=P),
        ),
        "urdf diffdrive": (
            urdf,
            RobustMotionForceController(urdf.model, urdf.constraints, urdf.chained, urdf.gains),
        ),
    }


@pytest.mark.parametrize("case", ["trolley, full beta", "trolley, basis", "urdf diffdrive"])
@pytest.mark.parametrize("path", ["tick", "reference"])
def test_a_nominal_beta0_applies_phi1_times_beta0_plus_phi(case, path, rng):
    """With β₀ (every URDF base's setting) F = Φ₁(β₀ + φ) − K_e R₂ũ − R₂(R₂ᵀR₂)⁻¹Λ, and
    F(β₀) − F(no β₀) = Φ₁β₀ exactly (φ does not depend on β₀): dropping φ, or β₀, or
    using φ without β₀ fails here, on the compiled tick and on the Python reference."""
    ctrl, plain = _nominal_cases()[case]
    assert ctrl.beta0 is not None and plain.beta0 is None
    N, n = ctrl.constraints.n, ctrl.chained.n
    seen = 0.0
    for _ in range(10):
        q = rng.uniform(-0.6, 0.6, N)
        if hasattr(ctrl.chained, "_psib"):
            q[2] -= ctrl.chained._psib  # inside the diff drive's chart
        qd = ctrl.chained_state(q, np.zeros(N))["R2"] @ rng.normal(size=2)
        ud1 = rng.normal(size=n)
        ud1[0] += 1.5 * np.sign(ud1[0])
        des = Desired(y=rng.normal(size=n) * 0.3, ud1=ud1, ud2=rng.normal(size=2))
        eta = float(rng.normal())
        if path == "tick":
            fast, fast0 = law_tick(ctrl), law_tick(plain)  # the compiled tick, where there is one
            cmd, cmd0 = fast(0.4, q, qd, eta, des), fast0(0.4, q, qd, eta, des)
        else:
            cmd = ctrl._tick_reference(0.4, q, qd, eta, des)
            cmd0 = plain._tick_reference(0.4, q, qd, eta, des)
        Phi1, phi, rest = _law_by_hand(ctrl, q, qd, eta, des)
        scale = 1.0 + np.abs(cmd.F_motion).max()
        want = Phi1 @ (ctrl.beta0 + phi) + rest
        np.testing.assert_allclose(cmd.F_motion, want, rtol=1e-10, atol=1e-10 * scale)
        np.testing.assert_allclose(
            cmd.F_motion - cmd0.F_motion, Phi1 @ ctrl.beta0, rtol=1e-10, atol=1e-10 * scale
        )
        np.testing.assert_allclose(cmd.extra["phi"], phi, rtol=1e-10, atol=1e-12)
        seen = max(seen, float(np.abs(Phi1 @ phi).max()) / scale)
    # the robust term is far above the tolerances: a law without it cannot pass
    assert seen > 1e-3

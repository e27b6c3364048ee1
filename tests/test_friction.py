"""Joint friction (nhmf.friction): URDF <dynamics>, the plant's force, Property 1 extended.

Identities over seeded random states on the fixture tests/data/diffdrive_friction.urdf
(robots/diffdrive.urdf with <dynamics damping friction> on its two wheels, different on
each), in both wheel models.
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pytest

from nhmf import errors, friction, robot, run
from nhmf.simulate import constrained_dynamics
from nhmf.urdf import read_urdf

FIXTURE = Path(__file__).parent / "data" / "diffdrive_friction.urdf"
PLAIN = Path(__file__).parents[1] / "robots" / "diffdrive.urdf"
#: the fixture's (damping, friction) of the left and right wheel
LEFT, RIGHT = (0.8, 0.3), (0.5, 0.2)


@functools.cache
def _parts(wheel_model: str = "massless", mode: str = "model", path: Path = FIXTURE):
    return run.build_urdf_base(str(path), wheel_model=wheel_model, t_end=5.0, joint_friction=mode)


def _state(model, rng):
    q = rng.uniform(-3.0, 3.0, model.n)
    q[2:] = rng.uniform(-7.0, 7.0, model.n - 2)
    return q, rng.normal(size=model.n)


def test_urdf_dynamics_read():
    desc = read_urdf(FIXTURE)
    assert (desc.joint("wheel_left_joint").damping, desc.joint("wheel_left_joint").friction) == LEFT
    assert (
        desc.joint("wheel_right_joint").damping,
        desc.joint("wheel_right_joint").friction,
    ) == RIGHT
    plain = read_urdf(PLAIN)
    assert all(j.damping == 0.0 and j.friction == 0.0 for j in plain.joints)


def test_negative_dynamics_refused(tmp_path):
    text = FIXTURE.read_text().replace('damping="0.8"', 'damping="-0.8"')
    bad = tmp_path / "bad.urdf"
    bad.write_text(text)
    with pytest.raises(errors.UrdfError, match="damping> must be >= 0"):
        read_urdf(bad)


def test_mode_refused():
    with pytest.raises(errors.SettingError, match="model, hide, ignore"):
        run.build_urdf_base(str(FIXTURE), joint_friction="off")


@pytest.mark.parametrize("wheel_model", ["massless", "full"])
def test_rates_are_B_transpose_qdot(wheel_model, rng):
    # virtual work: the wheel joints turn at B(q)ᵀ q̇.  Checked against the full model's
    # R, whose wheel rows are the rolling rates (an independent derivation), on feasible
    # velocities q̇ = R(q) v of the model at hand
    full = _parts("full").constraints
    cons = _parts(wheel_model).constraints
    for _ in range(5):
        q = np.concatenate([rng.uniform(-3, 3, 3), rng.uniform(-7, 7, cons.n - 3)])
        v = rng.normal(size=2)
        rates = cons.B(q).T @ (cons.R(q) @ v)
        q5 = np.concatenate([q[:3], np.zeros(2)]) if cons.n == 3 else q
        wheel = full.R(q5)[list(full.wheel_index)] @ v
        np.testing.assert_allclose(rates, wheel, rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("wheel_model", ["massless", "full"])
def test_plant_force_is_its_definition(wheel_model, rng):
    model, cons = _parts(wheel_model).model, _parts(wheel_model).constraints
    eps = model.joint_friction.velocity
    for _ in range(5):
        q, qd = _state(model, rng)
        qd *= 3.0
        B = cons.B(q)
        want = np.zeros(model.n)
        power = 0.0
        for k, (b, f) in enumerate((LEFT, RIGHT)):
            rate = float(B[:, k] @ qd)
            torque = b * rate + f * rate / np.sqrt(rate * rate + eps * eps)
            want += B[:, k] * torque
            power += torque * rate
        got = model.friction_force(q, qd)
        np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-13)
        assert float(qd @ got) == pytest.approx(power, rel=1e-12)  # dissipated power
        assert power > 0


@pytest.mark.parametrize("wheel_model", ["massless", "full"])
def test_property1_extended(wheel_model, rng):
    # Φβ = D a_r + C v_r + G + Σ_k w_k (b_k w_kᵀ v_r + f_k sgn_ε(w_kᵀ q̇))
    model, cons = _parts(wheel_model).model, _parts(wheel_model).constraints
    jf = model.joint_friction
    assert model.beta.size == 10 * model._nb + 4
    np.testing.assert_array_equal(model.beta[-4:], [LEFT[0], RIGHT[0], LEFT[1], RIGHT[1]])
    for _ in range(5):
        q, qd = _state(model, rng)
        vr, ar = rng.normal(size=(2, model.n))
        B = cons.B(q)
        F = sum(
            B[:, k] * (b * (B[:, k] @ vr) + f * friction.sgn(B[:, k] @ qd, jf.velocity))
            for k, (b, f) in enumerate((LEFT, RIGHT))
        )
        rhs = model.D(q) @ ar + model.C(q, qd) @ vr + model.G(q) + F
        lhs = model.Phi(q, qd, vr, ar) @ model.beta
        np.testing.assert_allclose(lhs, rhs, rtol=1e-11, atol=1e-11 * np.abs(rhs).max())
        # with v_r = q̇ the friction columns give the plant's own force
        np.testing.assert_allclose(
            jf.regressor(q, qd, qd) @ jf.coefficients, model.friction_force(q, qd), rtol=1e-14
        )


def test_damper_is_the_force_over_the_rate(rng):
    # F(q, q̇) = K(q, q̇) q̇ with K = Σ_k w_k (b_k + f_k/√((w_kᵀq̇)² + ε²)) w_kᵀ ⪰ 0
    model, cons = _parts().model, _parts().constraints
    jf = model.joint_friction
    assert not jf.implicit  # a base alone steps its wheels' friction explicitly (as before)
    for _ in range(5):
        q, qd = _state(model, rng)
        B = cons.B(q)
        K = jf.damper(q, qd)
        want = sum(
            np.outer(B[:, k], B[:, k]) * (b + f / np.hypot(B[:, k] @ qd, jf.velocity))
            for k, (b, f) in enumerate((LEFT, RIGHT))
        )
        np.testing.assert_allclose(K, want, rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(K @ qd, model.friction_force(q, qd), rtol=1e-12, atol=1e-13)
    with pytest.raises(errors.SettingError, match="implicit"):
        friction.JointFriction(jf.joints, jf.damping, jf.friction, cons, implicit="yes")


def test_damper_entries_are_the_damper(rng):
    # the arithmetic the compiled loop prints (k_damp) is JointFriction.damper's K, and
    # the cached printing of k_fric / k_damp is what sympy prints now
    model, cons = _parts().model, _parts().constraints
    jf = model.joint_friction
    for _ in range(5):
        q, qd = _state(model, rng)
        K = friction.damper_entries(
            cons.B(q).tolist(), qd.tolist(), jf.damping, jf.friction, jf.velocity
        )
        np.testing.assert_allclose(np.array(K), jf.damper(q, qd), rtol=1e-14, atol=1e-15)
    n, r = model.n, jf.r
    assert friction.damper_c_function(n, r).code == friction._damper_c(n, r).code
    for dry in friction.DRY_RATES:
        got = friction.c_function(n, r, dry_rate=dry)
        assert got.code == friction._fric_c(n, r, dry_rate=dry).code
        assert (got.n_in, got.n_out) == (n * r + 2 * n + 1, 2 * n * r)
    assert friction.c_function(n, r).code != friction.c_function(n, r, dry_rate="reference").code


def test_viscous_part_dissipates_s(rng):
    # the plant's friction minus the model's (Slotine–Li form) is B_v s with B_v ⪰ 0
    model, cons = _parts().model, _parts().constraints
    jf = model.joint_friction
    for _ in range(5):
        q, qd = _state(model, rng)
        vr = rng.normal(size=model.n)
        diff = model.friction_force(q, qd) - jf.regressor(q, qd, vr) @ jf.coefficients
        s = qd - vr
        B = cons.B(q)
        np.testing.assert_allclose(diff, B @ np.diag(jf.damping) @ B.T @ s, rtol=1e-12, atol=1e-12)
        assert float(s @ diff) >= 0.0


def test_the_reference_forms_dry_part_dissipates_s(rng):
    # dry_rate="reference" (an arm's): the model's dry part is f sgn_ε(wᵀv_r), and the
    # plant's friction minus the model's still does sᵀ(·) ≥ 0 (sgn_ε is increasing)
    model, cons = _parts().model, _parts().constraints
    jf = model.joint_friction
    ref = friction.JointFriction(
        jf.joints, jf.damping, jf.friction, cons, jf.velocity, dry_rate="reference"
    )
    assert ref.describe()["dry_rate"] == "reference" and "dry_rate" not in jf.describe()
    for _ in range(20):
        q, qd = _state(model, rng)
        vr = qd + rng.normal(scale=rng.choice([0.01, 0.3, 3.0]), size=model.n)
        B = cons.B(q)
        want = sum(
            B[:, k] * (b * (B[:, k] @ vr) + f * friction.sgn(B[:, k] @ vr, jf.velocity))
            for k, (b, f) in enumerate((LEFT, RIGHT))
        )
        np.testing.assert_allclose(ref.regressor(q, qd, vr) @ ref.coefficients, want, rtol=1e-13)
        np.testing.assert_allclose(ref.force(q, qd), jf.force(q, qd), rtol=1e-15)  # the plant's
        assert float((qd - vr) @ (ref.force(q, qd) - want)) >= 0.0
    with pytest.raises(errors.SettingError, match="measured, reference"):
        friction.JointFriction(jf.joints, jf.damping, jf.friction, cons, dry_rate="desired")


def test_with_parameters_carries_friction(rng):
    model = _parts().model
    beta = model.beta.copy()
    beta[-4:] = [1.0, 2.0, 3.0, 4.0]
    other = model.with_parameters(beta)
    np.testing.assert_array_equal(other.beta, beta)
    assert other.joint_friction.damping == (1.0, 2.0)
    assert other.joint_friction.friction == (3.0, 4.0)
    beta[-1] = -1.0
    with pytest.raises(errors.SettingError, match="friction"):
        model.with_parameters(beta)


def test_modes_and_what_a_run_records():
    plant = _parts(mode="model")
    assert plant.controller.model.joint_friction is not None
    assert plant.robot.friction_info["mode"] == "model"
    hide = _parts(mode="hide")
    assert hide.model.joint_friction is not None
    assert hide.controller.model.joint_friction is None
    ignore = _parts(mode="ignore")
    assert ignore.model.joint_friction is None and ignore.controller.model.joint_friction is None
    assert ignore.robot.friction_info["damping"] == [LEFT[0], RIGHT[0]]
    assert _parts(path=PLAIN).robot.friction_info == {"mode": "none"}
    assert _parts(path=PLAIN).model.joint_friction is None


def test_constrained_dynamics_subtracts_friction(rng):
    # (RᵀDR) Δv̇ = −Rᵀ F(q, q̇): the plant's friction enters the reduced dynamics once
    with_f, without = _parts().model, _parts(mode="ignore").model
    cons = _parts().constraints
    for _ in range(3):
        q = rng.uniform(-3, 3, 3)
        v = rng.normal(size=2)
        Fm = rng.normal(size=3)
        a1, _ = constrained_dynamics(with_f, cons, q, v, Fm)
        a0, _ = constrained_dynamics(without, cons, q, v, Fm)
        R = cons.R(q)
        F = with_f.friction_force(q, R @ v)
        np.testing.assert_allclose(
            R.T @ with_f.D(q) @ R @ (a1 - a0), -R.T @ F, rtol=1e-10, atol=1e-12
        )


def _short_run(path, mode="model", t_end=0.3):
    return run.simulate_urdf_base(str(path), t_end=t_end, joint_friction=mode)


def test_ignore_equals_the_file_without_dynamics():
    # the same robot without <dynamics>: every recorded array bit for bit
    a, b = _short_run(FIXTURE, "ignore"), _short_run(PLAIN)
    for name in ("q", "qdot", "tau", "lambda_", "V"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert b.meta["joint_friction"] == {"mode": "none"}
    assert b.meta["compiled_loop"] == a.meta["compiled_loop"]


def test_run_states_its_mode():
    m, h = _short_run(FIXTURE, "model"), _short_run(FIXTURE, "hide")
    assert m.meta["joint_friction"]["mode"] == "model"
    assert m.meta["joint_friction"]["damping"] == [LEFT[0], RIGHT[0]]
    assert "joint friction in the plant and the controller's model" in run.format_summary(m)
    assert "hidden from the controller" in run.format_summary(h)
    # the same plant, only the law differs: the torques do from the first sample on
    np.testing.assert_array_equal(m.q[0], h.q[0])
    assert not np.allclose(m.tau[0], h.tau[0])


def test_info_lines():
    lines = friction.joint_dynamics_lines(read_urdf(FIXTURE))
    assert "wheel_left_joint" in lines[1] and "0.8" in lines[1] and "0.3" in lines[1]
    assert "no <dynamics" in friction.joint_dynamics_lines(read_urdf(PLAIN))[0]


@pytest.mark.parametrize("integrator", ["semi-implicit", "rk4"])
@pytest.mark.parametrize("mode", ["model", "hide"])
def test_fast_paths_agree_with_numeric(mode, integrator, monkeypatch):
    # the plant's and the law's friction on the fast path — the compiled loop (k_fric in
    # csrc/loop.c, semi-implicit and RK4's four evaluations) — and on the numeric
    # evaluate() of nhmf.simulate: the same run to round-off
    from nhmf import native, simulate

    kw = {"integrator": integrator}
    fast = run.simulate_urdf_base(str(FIXTURE), t_end=0.5, joint_friction=mode, **kw)
    monkeypatch.setattr(simulate, "_fused_plant", lambda cons: None)
    ref = run.simulate_urdf_base(str(FIXTURE), t_end=0.5, joint_friction=mode, **kw)
    assert ref.meta["compiled_loop"] == 0
    compiled = native.enabled() and native.compiler()
    assert fast.meta["compiled_loop"] == (501 if compiled else 0)
    for name in ("q", "qdot", "tau", "lambda_", "V"):
        np.testing.assert_allclose(getattr(fast, name), getattr(ref, name), rtol=1e-9, atol=1e-11)


def test_friction_basis_gives_a_relative_allowance():
    # P β_P0 = β₀, and a unit of ρ along a friction axis is c_j/‖β_in‖: ρ = 0.2‖β_in‖
    # allows 0.2 c_j (the controller's Φ₁ = Φ P reproduces Φβ₀)
    model = _parts().model
    ctrl = _parts().controller
    P, b0 = robot.friction_basis(model)
    np.testing.assert_allclose(P @ b0, model.beta, rtol=1e-15)
    k = model.beta.size - 4
    norm_in = float(np.linalg.norm(model.beta[:k]))
    rho = ctrl.gains.rho
    assert rho == pytest.approx(0.2 * norm_in)
    np.testing.assert_allclose(rho * np.diag(P)[k:], 0.2 * model.beta[k:])
    np.testing.assert_array_equal(ctrl.basis, P)
    np.testing.assert_array_equal(ctrl.beta0, b0)
    assert robot.friction_basis(_parts(mode="ignore").model) == (None, None)


@pytest.mark.parametrize("law", ["adaptive", "computed-torque", "basis-free"])
def test_compiled_loop_with_friction_for_every_law(law, monkeypatch):
    # the adaptive law (β̂ with the friction entries, in a box), computed torque and a
    # robust law without the friction basis: compiled loop vs numeric per-step path
    from nhmf import native, simulate
    from nhmf.baselines import ComputedTorqueController
    from nhmf.controller import Adaptation, RobustMotionForceController
    from nhmf.simulate import SimOptions

    parts = _parts()
    model, cons, ch = parts.model, parts.constraints, parts.chained
    g = parts.controller.gains
    if law == "adaptive":
        a, b = 0.5 * model.beta, 2.0 * model.beta
        lo, hi = np.minimum(a, b) - 1e-3, np.maximum(a, b) + 1e-3
        box = Adaptation(gamma=0.5, lower=lo, upper=hi)
        ctrl = RobustMotionForceController(model, cons, ch, g, adaptation=box)
    elif law == "computed-torque":
        ctrl = ComputedTorqueController(model, cons, ch, g)
    else:
        ctrl = RobustMotionForceController(model, cons, ch, g, beta0=model.beta)
    q0, qd0 = parts.start()
    opts = SimOptions(t_end=0.3, actuation="wheels")

    def go():
        return simulate.simulate(model, ctrl, parts.trajectory, q0=q0, qdot0=qd0, options=opts)

    fast = go()
    monkeypatch.setattr(simulate, "_fused_plant", lambda cons: None)
    ref = go()
    if native.enabled() and native.compiler():
        assert fast.meta["compiled_loop"] == 301
    for name in ("q", "qdot", "tau", "lambda_", "V", "beta_hat"):
        np.testing.assert_allclose(getattr(fast, name), getattr(ref, name), rtol=1e-9, atol=1e-11)


def test_info_shows_the_joints_dynamics(capsys):
    from nhmf.cli import main

    assert main(["info", str(FIXTURE), "--base-only"]) == 0
    out = capsys.readouterr().out
    assert "joint dynamics (URDF <dynamics>" in out
    for b, f in (LEFT, RIGHT):
        assert f"damping {b:>9.4g} N m s/rad   friction {f:>9.4g} N m" in out
    assert main(["info", str(PLAIN), "--base-only"]) == 0
    assert "no <dynamics damping friction> on the moving joints" in capsys.readouterr().out


@pytest.mark.parametrize("mode", ["model", "hide"])
def test_compiled_sampled_loop_with_friction(mode, monkeypatch):
    # nhmf.conditions' loop with the joints' friction (the law's columns at the measured
    # state, the plant's at the true one): the compiled loop vs its per-step path
    from nhmf import accel, native
    from nhmf.conditions import Conditions

    cond = Conditions(
        control_rate=200.0,
        control_delay=1,
        encoder_ticks=2048,
        velocity_cutoff=30.0,
        state_noise=1e-4,
        disturbance="sine:0.2@1",
    )
    fast = run.simulate_urdf_base(str(FIXTURE), t_end=0.5, joint_friction=mode, conditions=cond)
    monkeypatch.setattr(accel, "closed_loop", lambda *a, **k: None)
    ref = run.simulate_urdf_base(str(FIXTURE), t_end=0.5, joint_friction=mode, conditions=cond)
    assert ref.meta["compiled_loop"] == 0
    compiled = native.enabled() and native.compiler()
    assert fast.meta["compiled_loop"] == (501 if compiled else 0)
    for name in ("q", "qdot", "tau", "lambda_", "V"):
        np.testing.assert_allclose(getattr(fast, name), getattr(ref, name), rtol=1e-9, atol=1e-11)

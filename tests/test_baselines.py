"""Baseline controllers: same interface and kinematic loop as eqs. (15)–(19)."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import skip_unless_compiled
from nhmf import accel, errors, paper, sweep
from nhmf.accel import fast_tick, law_tick
from nhmf.baselines import ComputedTorqueController, KinematicPDController
from nhmf.controller import Gains
from nhmf.simulate import SimOptions, simulate


def _no_fast(ctrl) -> None:
    """Keep ``ctrl`` on its own (numeric) tick: no accelerator for it."""
    object.__setattr__(ctrl, accel._CACHE, (None,))


@pytest.fixture(scope="module")
def parts():
    return paper.build(paper.PaperSetup(plant_m=0.7, plant_I_o=0.3))


def _random_tick_args(parts, rng):
    ctrl = parts["controller"]
    q = np.array([2.0, 0.5, 0.3]) + rng.normal(scale=0.3, size=3)
    qd = ctrl.chained_state(q, np.zeros(3))["R2"] @ rng.normal(size=2)
    t = float(rng.uniform(0, 5))
    return t, q, qd, float(rng.normal()), parts["trajectory"].at(t)


def test_computed_torque_is_eq15_with_the_nominal_parameters_and_no_robust_term(parts, rng):
    """F = Φ₁(y, ẏ, z, ż) β₀ − K_e R₂ũ − R₂(R₂ᵀR₂)⁻¹Λ, assembled from the pieces."""
    model, P = parts["model"], paper.paper_basis(parts["model"])
    ct = ComputedTorqueController(model, parts["constraints"], parts["chained"], Gains(), basis=P)
    assert ct.gains.rho == 0.0
    beta0 = P.T @ model.beta  # the model's own (nominal) m and I_o
    for _ in range(10):
        t, q, qd, eta, des = _random_tick_args(parts, rng)
        cs, b = ct.kinematic_loop(t, q, qd, eta, des)
        R2, ut = cs["R2"], cs["u"] - b["z"]
        Phi1 = ct.regressor(q, qd, b["z"], b["z_dot"], R2, cs["R2_dot"])
        want = Phi1 @ beta0 - 5.0 * R2 @ ut - R2 @ np.linalg.solve(R2.T @ R2, b["Lambda"])
        np.testing.assert_allclose(law_tick(ct)(t, q, qd, eta, des).F_motion, want, rtol=1e-10)


#: the tick's paths: one compiled call (nhmf.native; skipped without a compiler or with
#: NHMF_NATIVE=0), the generated Python of nhmf.fused, the objects' numeric methods
PD_PATHS = ["compiled", "generated", "numeric"]


def _pd_on_path(parts, path, calls, **kw):
    """A KinematicPDController that takes ``path`` (``calls`` counts its entries)."""
    import dataclasses

    args = (parts["model"], parts["constraints"], parts["chained"])
    pd = KinematicPDController(*args, Gains(), **kw)
    if path == "compiled":
        if fast_tick(pd).native is None:
            skip_unless_compiled("no compiled tick here (no C compiler, or NHMF_NATIVE=0)")
        real = fast_tick(pd).native.pd

        def pd_counted(*a):
            calls.append(1)
            return real(*a)

        fast_tick(pd).native = dataclasses.replace(fast_tick(pd).native, pd=pd_counted)
        return pd
    fast_tick(pd).native = None
    assert fast_tick(pd) is not None
    if path == "generated":
        fn = fast_tick(pd).fused.fn

        def fn_counted(*a):
            calls.append(1)
            return fn(*a)

        fast_tick(pd).fused = dataclasses.replace(fast_tick(pd).fused, fn=fn_counted)
        return pd
    _no_fast(pd)
    loop = pd.kinematic_loop

    def loop_counted(*a):
        calls.append(1)
        return loop(*a)

    pd.kinematic_loop = loop_counted
    return pd


@pytest.mark.parametrize("path", PD_PATHS)
def test_kinematic_pd_servoes_the_embedded_control(parts, rng, path):
    """F = R₂(K_p(z − u) + K_d ż) with z, ż of eq. (17), on each path of the tick."""
    calls = []
    pd = _pd_on_path(parts, path, calls, K_p=7.0, K_d=0.3)
    for _ in range(10):
        a = _random_tick_args(parts, rng)
        cmd = law_tick(pd)(*a)
        b = pd.backstepping(cmd.y, cmd.u, a[3], a[4])  # the kinematic loop of eq. (17)
        np.testing.assert_allclose(cmd.z, b["z"])
        np.testing.assert_allclose(
            cmd.F_motion, cmd.R2 @ (7.0 * (b["z"] - cmd.u) + 0.3 * b["z_dot"]), atol=1e-12
        )
        assert cmd.eta_dot == pytest.approx(float(b["eta_dot"]))
    assert len(calls) == 10


@pytest.mark.parametrize("path", ["compiled", "generated"])
def test_kinematic_pd_fast_path_equals_its_numeric_path(parts, rng, path):
    """The compiled and the generated tick against the numeric one (each path counted)."""
    fast_calls, slow_calls = [], []
    fast = _pd_on_path(parts, path, fast_calls, K_p=np.diag([7.0, 5.0, 2.0]), K_d=0.3)
    slow = _pd_on_path(parts, "numeric", slow_calls, K_p=np.diag([7.0, 5.0, 2.0]), K_d=0.3)
    for _ in range(10):
        a = _random_tick_args(parts, rng)
        f, s = law_tick(fast)(*a), law_tick(slow)(*a)
        for name in ("F_motion", "u", "z", "z_dot", "R2", "Lambda", "e", "s", "y"):
            np.testing.assert_allclose(getattr(f, name), getattr(s, name), rtol=1e-10, atol=1e-12)
        assert f.eta_dot == pytest.approx(s.eta_dot, rel=1e-10, abs=1e-12)
    assert len(fast_calls) == len(slow_calls) == 10


def test_computed_torque_with_the_true_model_tracks_an_exciting_trajectory():
    prob = sweep.build_problem(sweep.SweepSpec(trajectory="exciting"))
    ctrl = sweep.make_controller(prob, "computed-torque")  # nominal = the plant
    r = simulate(
        prob.model,
        ctrl,
        prob.trajectory,
        q0=prob.q0,
        lambda_d=prob.lambda_d,
        options=SimOptions(t_end=10.0, dt=2e-3, integrator="rk4"),
    )
    assert r.error_at(10.0) <= 1e-9  # 3.2e-10 reached


#: (final error at 8 s, RMS error) bounds: ~1.25x and ~1.1x what each reaches (final
#: 1.0e-3 ... 1.8e-3, the semi-implicit floor at h = 2 ms; RMS 0.21 ... 0.28)
CONVERGENCE = {
    "robust": (1.5e-3, 0.24),
    "adaptive": (1.5e-3, 0.235),
    "computed-torque": (1.3e-3, 0.24),
    "kinematic-pd": (2.3e-3, 0.31),
}


@pytest.mark.parametrize("kind", sweep.ALL_CONTROLLERS)
def test_every_controller_converges_on_the_paper_circle(kind):
    """One interface: the simulator runs each; the plant differs from the nominal model."""
    spec = sweep.SweepSpec(samples=1, controllers=(kind,), t_end=8.0, dt=2e-3)
    prob = sweep.build_problem(spec)
    beta, _ = prob.ranges.sample(np.random.default_rng(3))
    row = sweep.run_one(spec, 0, kind, beta)
    final, rms = CONVERGENCE[kind]
    assert row["converged"], row
    assert row["final_error"] <= final, row
    assert row["rms_error"] <= rms, row


def test_bad_baseline_gains(parts):
    args = (parts["model"], parts["constraints"], parts["chained"])
    with pytest.raises(errors.SettingError, match="K_p must be positive definite"):
        KinematicPDController(*args, Gains(), K_p=np.diag([1.0, 0.0, 1.0]))
    with pytest.raises(errors.SettingError, match="K_d"):
        KinematicPDController(*args, Gains(), K_d=-1.0)
    with pytest.raises(TypeError, match="Gains"):
        ComputedTorqueController(*args, {"K_e": 5})

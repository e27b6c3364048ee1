"""Sec. IV reproduced: accuracy, the force loop, actuation, robustness (closed-loop runs)."""

from __future__ import annotations

import functools
import warnings

import numpy as np
import pytest

from nhmf import errors, paper


@functools.cache
def run(**kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", errors.ForceNotControllableWarning)
        return paper.simulate(**kwargs)


RK4 = {"integrator": "rk4", "dt": 1e-3, "t_end": 10.0}


def test_generalized_rk4_tracks_to_the_expected_accuracy():
    """max|q − q_d| where RK4 at 1 ms puts it (measured 7.05e-3, 1.098e-5, 3.23e-11 at
    2, 5, 10 s; the notes' adaptive reference: ≈ 7e-3, ≈ 1e-5, ≈ 1e-10): the transient is
    the law's own (a few per cent of margin), the 10 s value 3× above what it reaches."""
    r = run(**RK4)
    assert 6.5e-3 <= r.error_at(2.0) <= 7.3e-3
    assert 1.0e-5 <= r.error_at(5.0) <= 1.15e-5
    assert r.error_at(10.0) <= 1e-10


def test_rk4_is_fourth_order_in_the_transient():
    """RK4 at 1 ms against RK4 at 0.5 ms over the first second (the large errors, the λ
    dip): the paths agree to 1.7e-8 (h⁴ ≈ 1e-12 times the transient's fifth derivatives).
    A broken stage (k₄ from k₂ instead of k₃: still consistent, lower order) gives 3e-7,
    which the 10 s error alone does not show (4.4e-11)."""
    coarse = run(**RK4)
    fine = run(integrator="rk4", dt=5e-4, t_end=1.0)
    steps = fine.t.size // 2 + 1
    np.testing.assert_allclose(fine.t[::2], coarse.t[:steps], rtol=0, atol=1e-12)
    gap = np.abs(fine.q[::2] - coarse.q[:steps]).max()
    assert gap <= 4e-8, gap


def test_force_error_settles_at_m_v1_thetadot_over_1_plus_K():
    """λ = λ_d + λ_free/(1 + K_λ) with λ_free = −m v₁ θ̇ = −1 on the circle."""
    r = run(**RK4)
    m, v1, thetadot, K = 0.5, 2.0, 1.0, 10.0
    tail = r.t >= 9.0
    np.testing.assert_allclose(
        r.lambda_d[tail, 0] - r.lambda_[tail, 0], m * v1 * thetadot / (1 + K), atol=1e-3
    )


def test_the_integrated_path_obeys_the_constraint_and_V_decays():
    """Along the path the integrator produced (not J R v = 0, which holds by construction):
    the recorded q̇ is the time derivative of the recorded q, and J(q) dq/dt = 0, with dq/dt
    the fourth-order central difference of the samples q(kh).  Measured: |D₄q − q̇| 1.9e-5
    in the first second, 5.6e-11 after it; |J D₄q| 8.1e-8 and 6.5e-12; V(10)/V(0) 5.4e-22.
    A broken RK4 stage gives 2.2e-8, 5.7e-11 and 4.5e-17."""
    r = run(**RK4)
    cons = paper.TrolleyConstraints()
    h = r.t[1] - r.t[0]
    q = r.q
    dq = (-q[4:] + 8 * q[3:-1] - 8 * q[1:-3] + q[:-4]) / (12 * h)
    qdot = r.qdot[2:-2]
    drift = np.array([float((cons.J(a) @ b)[0]) for a, b in zip(q[2:-2], dq, strict=True)])
    late = r.t[2:-2] >= 1.0
    assert np.abs(dq - qdot).max() <= 4e-5
    assert np.abs(dq - qdot)[late].max() <= 2e-10
    assert np.abs(drift).max() <= 2e-7
    assert np.abs(drift[late]).max() <= 2e-11
    assert np.abs(dq).max() > 1.0  # the robot moves: the residuals above are not of a rest
    assert r.V[-1] <= 2e-21 * r.V[0]
    assert np.all(np.isfinite(r.tau))


def test_semi_implicit_error_floor_is_first_order():
    fine = run(dt=1e-3, t_end=8.0)
    coarse = run(dt=2e-3, t_end=8.0)
    floor_fine, floor_coarse = fine.error_at(8.0), coarse.error_at(8.0)
    # measured: 6.07e-4 at 1 ms (the notes: ≈ 7e-4), 1.210e-3 at 2 ms, ratio 1.994
    assert 5.7e-4 <= floor_fine <= 6.4e-4
    assert 1.95 < floor_coarse / floor_fine < 2.05


def test_wheels_identical_motion_lambda_minus_one_and_a_warning():
    with pytest.warns(errors.ForceNotControllableWarning, match="cannot track λ_d"):
        wheels = paper.simulate(actuation="wheels", t_end=6.0)
    general = run(t_end=6.0)
    np.testing.assert_allclose(wheels.q, general.q, atol=1e-9)
    assert wheels.tau.shape == (wheels.t.size, 2)
    tail = wheels.t >= 5.0
    np.testing.assert_allclose(wheels.lambda_[tail, 0], -1.0, atol=2e-3)
    assert wheels.meta["lambda_controllable"] is False
    assert wheels.meta["reachability"]["rank_J_B"] == 0


@pytest.mark.parametrize(("m", "I_o"), [(0.25, 0.25), (1.0, 1.0), (0.7, 0.1), (0.1, 0.7)])
def test_other_inertia_sets_converge_with_the_same_rho(m, I_o):
    """The paper's robustness claim: ρ = 1 for all of these (‖[m, I_o]‖ ≤ ρ... or close)."""
    r = paper.simulate(
        integrator="rk4", dt=5e-3, t_end=10.0, setup=paper.PaperSetup(plant_m=m, plant_I_o=I_o)
    )
    assert r.meta["plant_parameters"] == {"m": m, "I_o": I_o}
    assert r.error_at(10.0) <= 1e-4
    assert r.error_at(10.0) < 1e-3 * r.error_at(0.0)


def test_force_sensor_with_bandwidth_is_stable_when_h_omega_small():
    r = paper.simulate(t_end=5.0, force_feedback="sensor", sensor_bandwidth=50.0)
    tail = r.t >= 4.5
    np.testing.assert_allclose(r.lambda_d[tail, 0] - r.lambda_[tail, 0], 1 / 11, atol=5e-3)
    assert r.meta["sensor_bandwidth"] == 50.0


def test_force_sensor_too_fast_for_the_step_diverges_with_a_clear_error():
    """h ω (1 + K_λ) = 1e-3 · 400 · 11 > 2: the discrete force loop is unstable."""
    with (
        np.errstate(all="ignore"),
        pytest.raises(errors.SimulationDivergedError, match="diverged") as ei,
    ):
        paper.simulate(t_end=5.0, force_feedback="sensor", sensor_bandwidth=400.0)
    assert 0 < ei.value.t < 5.0 and np.all(np.isfinite(ei.value.last_state["q"]))


def test_summary_and_table():
    r = run(**RK4)
    s = paper.summary(r)
    assert set(s["errors"]) == {"1", "2", "5", "10"}
    text = paper.format_summary(r)
    assert "generalized" in text and "lambda_d - lambda -> [0.0909" in text


def test_results_json_schema(tmp_path):
    import json

    r = run(t_end=0.5)
    data = json.loads(r.write_json(tmp_path / "paper.json").read_text())
    N = r.t.size
    assert len(data["t"]) == N and np.shape(data["q"]) == (N, 3) and np.shape(data["q_d"]) == (N, 3)
    assert np.shape(data["lambda"]) == (N, 1) and np.shape(data["lambda_d"]) == (N, 1)
    assert np.shape(data["tau"]) == (N, 3)
    for key in ("robot", "controller", "actuation", "integrator", "dt", "gains"):
        assert key in data["meta"]
    assert data["meta"]["gains"]["K_lambda"] == 10.0


def test_results_json_is_strict_nan_is_null(tmp_path):
    import json

    r = run(t_end=0.1)
    r.q_d[0, 0] = np.nan
    text = r.write_json(tmp_path / "paper.json").read_text()
    data = json.loads(text, parse_constant=lambda name: pytest.fail(f"bare {name}"))
    assert data["q_d"][0][0] is None
    assert [p.name for p in tmp_path.iterdir()] == ["paper.json"]  # no temporary file left

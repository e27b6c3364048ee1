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
    r = run(**RK4)
    assert r.error_at(2.0) <= 1e-2
    assert r.error_at(5.0) <= 1e-4
    assert r.error_at(10.0) <= 1e-6


def test_force_error_settles_at_m_v1_thetadot_over_1_plus_K():
    """λ = λ_d + λ_free/(1 + K_λ) with λ_free = −m v₁ θ̇ = −1 on the circle."""
    r = run(**RK4)
    m, v1, thetadot, K = 0.5, 2.0, 1.0, 10.0
    tail = r.t >= 9.0
    np.testing.assert_allclose(
        r.lambda_d[tail, 0] - r.lambda_[tail, 0], m * v1 * thetadot / (1 + K), atol=1e-3
    )


def test_constraint_holds_to_round_off_and_V_decays():
    r = run(**RK4)
    cons = paper.TrolleyConstraints()
    residual = max(
        abs(float((cons.J(q) @ qd)[0])) for q, qd in zip(r.q[::50], r.qdot[::50], strict=True)
    )
    assert residual < 1e-12
    assert r.V[-1] < 1e-8 * r.V[0]
    assert np.all(np.isfinite(r.tau))


def test_semi_implicit_error_floor_is_first_order():
    fine = run(dt=1e-3, t_end=8.0)
    coarse = run(dt=2e-3, t_end=8.0)
    floor_fine, floor_coarse = fine.error_at(8.0), coarse.error_at(8.0)
    assert floor_fine <= 2e-3
    assert 1.7 < floor_coarse / floor_fine < 2.3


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

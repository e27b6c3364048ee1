"""The adaptive law of Remark 4: β̂̇ = −Γ Φ₁ᵀ R₂ (u − z), with an optional box projection."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from nhmf import errors, paper
from nhmf.controller import Adaptation, Gains, RobustMotionForceController
from nhmf.simulate import SimOptions, simulate
from nhmf.trajectory import FlatTrajectory

PLANT = paper.PaperSetup(plant_m=0.7, plant_I_o=0.3)


def _controller(parts, adaptation):
    model = parts["model"]
    return RobustMotionForceController(
        model,
        parts["constraints"],
        parts["chained"],
        Gains(),
        basis=paper.paper_basis(model),
        adaptation=adaptation,
    )


def _run(parts, ctrl, traj, t_end):
    return simulate(
        parts["plant"],
        ctrl,
        traj,
        q0=paper.Q0,
        lambda_d=10.0,
        options=SimOptions(t_end=t_end, integrator="rk4", dt=2e-3),
    )


def test_adaptive_law_tracks_and_stays_bounded_on_the_circle():
    parts = paper.build(PLANT)
    r = _run(parts, _controller(parts, Adaptation(gamma=0.5)), parts["trajectory"], 15.0)
    assert r.error_at(15.0) <= 1e-6
    assert r.beta_hat.shape == (r.t.size, 2) and np.all(np.isfinite(r.beta_hat))
    assert np.max(np.abs(r.beta_hat)) < 5.0
    assert r.meta["adaptive"] is True


def test_persistent_excitation_identifies_the_plant():
    """Varying speed and radius excite [m, I_o]: β̂ → the plant's (0.7, 0.3)."""
    parts = paper.build(PLANT)
    t = sp.Symbol("t")
    traj = FlatTrajectory(
        t - 0.5 / 0.7 * sp.cos(0.7 * t), 2 + 0.3 * sp.sin(1.3 * t), t, n=3, chained=parts["chained"]
    )
    r = _run(parts, _controller(parts, Adaptation(gamma=20.0)), traj, 40.0)
    np.testing.assert_allclose(r.beta_hat[-1], [0.7, 0.3], atol=0.05)
    assert r.error_at(40.0) <= 5e-3


def test_projection_keeps_the_estimate_in_its_box():
    parts = paper.build(PLANT)
    box = Adaptation(gamma=5.0, beta_hat0=[0.5, 0.5], lower=[0.1, 0.1], upper=[1.0, 1.0])
    r = _run(parts, _controller(parts, box), parts["trajectory"], 5.0)
    assert np.all(r.beta_hat >= 0.1 - 1e-15) and np.all(r.beta_hat <= 1.0 + 1e-15)
    np.testing.assert_array_equal(r.beta_hat[0], [0.5, 0.5])


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"gamma": [[1.0, 0.0], [0.0, -1.0]]}, "gamma must be positive definite"),
        ({"gamma": 0.0}, "gamma must be > 0"),
        ({"lower": [1.0, 1.0], "upper": [0.0, 2.0]}, "lower must be <= upper"),
        ({"beta_hat0": [np.nan, 0.0]}, "beta_hat0 must be finite"),
    ],
)
def test_bad_adaptation(kwargs, match):
    with pytest.raises(errors.SettingError, match=match):
        Adaptation(**kwargs)


def test_adaptation_shapes_are_checked():
    parts = paper.build()
    with pytest.raises(errors.ShapeError, match="adaptation.beta_hat0"):
        _controller(parts, Adaptation(beta_hat0=[1.0, 2.0, 3.0]))
    ctrl = _controller(parts, Adaptation())
    des = parts["trajectory"].at(0.0)
    with pytest.raises(errors.ShapeError, match="beta_hat"):
        ctrl.tick(0.0, np.array(paper.Q0), np.zeros(3), 0.0, des)

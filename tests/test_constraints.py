"""Constraint layer: J R = 0, Ṙ, eq. (11) and what the actuators can reach."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from nhmf import errors
from nhmf.constraints import TrolleyConstraints, force_reachability

finite = st.floats(-50, 50, allow_nan=False)


@settings(max_examples=50, deadline=None)
@given(st.tuples(finite, finite, finite), st.floats(0.1, 3), st.floats(0.1, 3))
def test_J_R_is_zero(q, L, P):
    cons = TrolleyConstraints(L=L, P=P)
    q = np.array(q)
    J, R = cons.J(q), cons.R(q)
    assert J.shape == (1, 3) and R.shape == (3, 2) and cons.B(q).shape == (3, 2)
    np.testing.assert_allclose(J @ R, 0.0, atol=1e-15)
    assert np.linalg.matrix_rank(R) == 2


def test_Rdot_is_the_time_derivative(rng):
    cons, h = TrolleyConstraints(), 1e-6
    for _ in range(10):
        q, qd = rng.normal(size=3) * 3, rng.normal(size=3)
        fd = (cons.R(q + h * qd) - cons.R(q - h * qd)) / (2 * h)
        np.testing.assert_allclose(cons.Rdot(q, qd), fd, atol=1e-8)


def test_check_feasible_returns_v_d_and_rejects_sideways_motion():
    cons = TrolleyConstraints()
    q = np.array([2.0, 0.0, 0.0])  # heading 0: forward is +y
    np.testing.assert_allclose(cons.check_feasible(q, [0.0, 2.0, 1.0]), [2.0, 1.0])
    with pytest.raises(errors.TrajectoryError, match=r"eq\. \(11\)\) at t = 1\.5 s"):
        cons.check_feasible(q, [1.0, 0.0, 0.0], t=1.5)


def test_trolley_wheels_cannot_reach_the_constraint(rng):
    cons = TrolleyConstraints()
    for _ in range(5):
        q = rng.normal(size=3)
        r = force_reachability(cons.J(q), cons.R(q), cons.B(q))
        assert r == {"m": 1, "rank_J_B": 0, "reachable": 0, "motion_rank": 2}
        np.testing.assert_allclose(cons.J(q) @ cons.B(q), 0.0, atol=1e-15)


def test_generalized_forces_reach_the_constraint():
    cons = TrolleyConstraints()
    q = np.array([0.3, -1.0, 0.7])
    r = force_reachability(cons.J(q), cons.R(q), np.eye(3))
    assert r["reachable"] == 1 and r["motion_rank"] == 2


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan")])
def test_bad_geometry(bad):
    with pytest.raises(errors.NhmfError):
        TrolleyConstraints(L=bad)
    with pytest.raises(ValueError):
        TrolleyConstraints(P=bad)

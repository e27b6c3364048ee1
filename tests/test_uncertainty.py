"""Base parameters and the bound ρ."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from nhmf import errors, paper, systems
from nhmf.model import load
from nhmf.uncertainty import base_parameter_basis, rho_bound


def test_trolley_base_parameters_are_m_first_moments_and_Izz():
    model = load("trolley")
    P = base_parameter_basis(model)
    assert P.shape == (10, 4)  # m, the first moments m c_x, m c_y, and I_zz
    proj = P @ P.T
    for idx in (0, 1, 2, 9):  # m, mcx, mcy, Izz are identifiable
        np.testing.assert_allclose(proj[idx, idx], 1.0, atol=1e-9)
    for idx in (3, 4, 5, 6, 7, 8):  # mcz and the other inertias are not
        np.testing.assert_allclose(proj[idx, idx], 0.0, atol=1e-9)


@pytest.mark.parametrize("robot", ["diffdrive", "car", "tiago"])
def test_projection_keeps_the_dynamics(robot, rng):
    model = load(robot, base_only=(robot == "tiago"))
    P = base_parameter_basis(model)
    beta = model.beta
    for _ in range(5):
        q, qd, vr, ar = rng.uniform(-3, 3, model.n), *rng.normal(size=(3, model.n))
        Phi = model.Phi(q, qd, vr, ar)
        np.testing.assert_allclose(
            Phi @ P @ (P.T @ beta), Phi @ beta, atol=1e-9 * max(1.0, np.abs(Phi @ beta).max())
        )


def test_constrained_basis_keeps_the_motion_dynamics(rng):
    """With the constraints, P keeps Rᵀ Φ β on feasible motions (and is no larger)."""
    cons = systems.get("car").constraints
    model = load("car")
    P = base_parameter_basis(model, constraints=cons)
    assert P.shape[1] <= base_parameter_basis(model).shape[1]
    beta = model.beta
    for _ in range(5):
        q = rng.uniform(-1, 1, 4)
        R = cons.R(q)
        qd, vr = R @ rng.normal(size=2), R @ rng.normal(size=2)
        ar = R @ rng.normal(size=2) + cons.Rdot(q, qd) @ rng.normal(size=2)
        lhs = R.T @ model.Phi(q, qd, vr, ar) @ P @ (P.T @ beta)
        rhs = R.T @ model.Phi(q, qd, vr, ar) @ beta
        np.testing.assert_allclose(lhs, rhs, atol=1e-9 * max(1.0, np.abs(rhs).max()))


def test_rho_bounds_the_box_at_vertices_and_inside(rng):
    model = load("trolley")
    P = paper.paper_basis(model)  # orthonormal columns
    beta0 = model.beta
    lo, hi = beta0 * 0.5, beta0 * 1.5 + 0.01
    rho = rho_bound(lo, hi, basis=P, beta0=beta0)
    corners = itertools.product(*zip(lo[[0, 9]], hi[[0, 9]], strict=True))
    for corner in corners:
        beta = beta0.copy()
        beta[[0, 9]] = corner
        assert np.linalg.norm(P.T @ (beta - beta0)) <= rho + 1e-12
    for _ in range(200):
        beta = rng.uniform(lo, hi)
        assert np.linalg.norm(P.T @ (beta - beta0)) <= rho + 1e-12
    # the paper: rho = 1 covers (m, I_o) in [0, 0.7]^2 without a nominal model
    assert rho_bound([0, 0], [0.7, 0.7]) <= 1.0


def test_bad_ranges():
    with pytest.raises(errors.SettingError, match=r"lower > upper at entries \[1\]"):
        rho_bound([0, 2], [1, 1])
    with pytest.raises(errors.SettingError, match="one length"):
        rho_bound([0, 1], [1, 1, 1])
    with pytest.raises(errors.SettingError, match="samples"):
        base_parameter_basis(load("trolley"), samples=0)

"""Chained form (36)–(37) of the trolley: round trips, eq. (9), Ω̇₁, desired jets."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from nhmf.chained import TrolleyChainedForm
from nhmf.constraints import TrolleyConstraints
from nhmf.trajectory import ConfigurationTrajectory, trolley_circle

CH, CONS = TrolleyChainedForm(), TrolleyConstraints()
finite = st.floats(-20, 20, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(st.tuples(finite, finite, finite))
def test_psi_round_trip(q):
    q = np.array(q)
    np.testing.assert_allclose(CH.psi_inv(CH.psi(q)), q, atol=1e-12)
    np.testing.assert_allclose(CH.psi(CH.psi_inv(q)), q, atol=1e-12)


def _chained_rhs(y: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Eq. (9) for n = 3."""
    return np.array([u[0], u[0] * y[2], u[1]])


def test_eq_37_along_random_motions(rng):
    """For q̇ = R v and u = Ω₁⁻¹ v, d/dt Ψ(q) is the chained vector field (37)."""
    h = 1e-6
    for _ in range(20):
        q, v = rng.normal(size=3) * 3, rng.normal(size=2)
        qd = CONS.R(q) @ v
        u = np.linalg.solve(CH.omega1(q), v)
        ydot = (CH.psi(q + h * qd) - CH.psi(q - h * qd)) / (2 * h)
        np.testing.assert_allclose(ydot, _chained_rhs(CH.psi(q), u), atol=1e-7)


def test_eq_37_along_an_integrated_motion(rng):
    """Integrate (35) with smooth random v(t) and compare Ψ(q(t)) with (37) integrated."""
    a = rng.normal(size=(2, 3))

    def v_of(t: float) -> np.ndarray:
        return a[:, 0] + a[:, 1] * np.sin(t) + a[:, 2] * np.cos(2 * t)

    q = np.array([1.0, -0.5, 0.3])
    y = CH.psi(q)
    dt = 1e-3
    for k in range(2000):
        t = k * dt

        def fq(t, q):
            return CONS.R(q) @ v_of(t)

        def fy(t, y):
            return _chained_rhs(y, np.linalg.solve(CH.omega1(CH.psi_inv(y)), v_of(t)))

        for f, name in ((fq, "q"), (fy, "y")):
            x = q if name == "q" else y
            k1 = f(t, x)
            k2 = f(t + dt / 2, x + dt / 2 * k1)
            k3 = f(t + dt / 2, x + dt / 2 * k2)
            k4 = f(t + dt, x + dt * k3)
            x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            if name == "q":
                q = x
            else:
                y = x
    np.testing.assert_allclose(CH.psi(q), y, atol=1e-9)


def test_omega1_dot_is_the_time_derivative(rng):
    h = 1e-6
    for _ in range(10):
        q, qd = rng.normal(size=3) * 2, rng.normal(size=3)
        fd = (CH.omega1(q + h * qd) - CH.omega1(q - h * qd)) / (2 * h)
        np.testing.assert_allclose(CH.omega1_dot(q, qd), fd, atol=1e-8)
        assert abs(np.linalg.det(CH.omega1(q)) + 1.0) < 1e-12


def test_R2_is_the_papers():
    q = np.array([0.7, -1.2, 0.4])
    y = CH.psi(q)
    R2 = CONS.R(q) @ CH.omega1(q)
    s, c = np.sin(y[0]), np.cos(y[0])
    np.testing.assert_allclose(R2, [[-y[1] * s, -s], [y[1] * c, c], [1, 0]], atol=1e-14)
    np.testing.assert_allclose(
        np.linalg.inv(R2.T @ R2), [[1, -y[1]], [-y[1], y[1] ** 2 + 1]], atol=1e-12
    )


def test_circle_gives_eq_39():
    traj = trolley_circle(CH)
    for t in (0.0, 0.7, 3.0, 12.5):
        d = traj.at(t)
        np.testing.assert_allclose(d.y, [t, 2.0, 0.0], atol=1e-12)
        np.testing.assert_allclose(d.ud1, [1.0, 0.0, 0.0], atol=1e-12)
        np.testing.assert_allclose(d.ud2, [0.0, 0.0], atol=1e-12)
        np.testing.assert_allclose(CONS.check_feasible(d.q, d.qdot), [2.0, 1.0], atol=1e-12)


def test_desired_from_jet_matches_finite_differences():
    """u_d2 = ẏ_d3 and u̇_d2 = ÿ_d3 along an arbitrary smooth q_d(t) (polynomial jet)."""
    c = np.array([[0.3, -1.0, 0.5, 0.2], [1.1, 0.4, -0.3, 0.1], [0.2, 0.8, 0.3, -0.05]])

    def jet(t: float) -> np.ndarray:
        powers = np.array(
            [[t**k for k in range(4)], [0, 1, 2 * t, 3 * t**2], [0, 0, 2, 6 * t], [0, 0, 0, 6]]
        )
        return powers @ c.T

    traj = ConfigurationTrajectory(jet, CH)
    h, t = 1e-5, 0.8
    y3 = lambda tt: CH.psi(jet(tt)[0])[2]  # noqa: E731
    d = traj.at(t)
    np.testing.assert_allclose(d.ud2[0], (y3(t + h) - y3(t - h)) / (2 * h), atol=1e-8)
    u2 = lambda tt: traj.at(tt).ud2[0]  # noqa: E731
    np.testing.assert_allclose(d.ud2[1], (u2(t + h) - u2(t - h)) / (2 * h), atol=1e-7)
    np.testing.assert_allclose(d.ud1[0], jet(t)[1][2])


# ------------------------------------------------------------------ Ψ⁻¹ over many rows
def _forms():
    from nhmf import run, systems
    from nhmf.diffdrive import UnicycleChainedForm

    parts = run.build_urdf_base("tiago", "circle")
    return {
        "trolley-36": CH,
        "tiago-heading": parts.chained,
        "tiago-forward": UnicycleChainedForm(parts.geometry, chart="forward"),
        **{
            name: systems.get(name).chained
            for name in ("knife-edge", "car", "tractor-trailer", "chain-5", "tractor-2-trailers")
        },
    }


FORMS = [
    "trolley-36",
    "tiago-heading",
    "tiago-forward",
    "knife-edge",
    "car",
    "tractor-trailer",
    "chain-5",
    "tractor-2-trailers",
]


@pytest.fixture(scope="module")
def forms():
    return _forms()


def _path_q(form, rng, K=200):
    """Configurations along a smooth random path inside every chart (angles < 1.2 rad)."""
    n = form.n
    s = np.linspace(0.0, 3.0, K)[:, None]
    a = rng.uniform(-1, 1, size=(3, n))
    q = a[0] + a[1] * np.sin(s) + 0.5 * a[2] * np.cos(2 * s)
    q[:, 2:] = 1.2 * np.tanh(q[:, 2:])
    return q


@pytest.mark.parametrize("name", FORMS)
def test_psi_inv_rows_is_the_sequential_inverse(forms, name, rng):
    """The override gives the base class's warm-started per-row loop (psi_inv,
    psi_inv_near) to round-off, inverts Ψ (Ψ(q) = y, and q back on a smooth path), and
    does not depend on the rows' order."""
    from nhmf.chained import ChainedForm

    form = forms[name]
    q = _path_q(form, rng)
    Y = np.array([form.psi(qq) for qq in q])
    fast = form.psi_inv_rows(Y)
    slow = ChainedForm.psi_inv_rows(form, Y)
    assert fast.shape == slow.shape == (len(Y), form.n) and fast.flags.c_contiguous
    np.testing.assert_allclose(fast, slow, rtol=0, atol=1e-12 * (1 + np.abs(slow).max()))
    np.testing.assert_allclose(fast, q, rtol=0, atol=1e-9 * (1 + np.abs(q).max()))
    np.testing.assert_allclose([form.psi(qq) for qq in fast], Y, atol=1e-12 * (1 + abs(Y).max()))
    perm = rng.permutation(len(Y))
    tol = 1e-12 * (1 + np.abs(slow).max())
    np.testing.assert_allclose(form.psi_inv_rows(Y[perm]), fast[perm], rtol=0, atol=tol)
    warm = ChainedForm.psi_inv_rows(form, Y[1:], q_start=slow[0])
    np.testing.assert_allclose(warm, slow[1:], rtol=0, atol=1e-12 * (1 + np.abs(slow).max()))
    assert form.psi_inv_rows(Y[:0]).shape == (0, form.n)


@pytest.mark.parametrize("name", ["trolley-36", "tractor-2-trailers"])
def test_psi_inv_rows_checks_its_input(forms, name):
    from nhmf import errors

    form = forms[name]
    with pytest.raises(errors.ShapeError, match=rf"Y must have shape \(2, {form.n}\)"):
        form.psi_inv_rows(np.zeros((2, form.n + 1)))
    with pytest.raises(errors.ShapeError, match="Y must have shape"):
        form.psi_inv_rows(np.zeros(form.n))
    Y = np.zeros((3, form.n))
    Y[1, 0] = np.nan
    with pytest.raises(errors.NonFiniteError, match=r"Y\[1\]"):
        form.psi_inv_rows(Y)


def test_newton_rows_outside_the_chart_raise_the_per_row_error(forms):
    """A y whose angle would be past ±π/2 falls back to psi_inv and its ChartError."""
    from nhmf import errors

    form = forms["tractor-2-trailers"]
    Y = np.array([form.psi(np.array([0.0, 0.0, 0.2, 0.1, 0.3]))] * 3)
    Y[2, 4] = 1e30
    with pytest.raises(errors.ChartError, match="inside the chart"):
        form.psi_inv_rows(Y)


def test_desired_from_jets_is_desired_from_jet():
    from nhmf.chained import ChainedForm

    traj = trolley_circle(CH, radius=1.5, omega=0.7)
    ts = np.linspace(0.0, 9.0, 50)
    jets = np.array([traj.jet(t) for t in ts])
    np.testing.assert_allclose(traj._jets(ts), jets, rtol=0, atol=1e-14)
    fast = CH.desired_from_jets(jets)
    np.testing.assert_allclose(fast, ChainedForm.desired_from_jets(CH, jets), atol=1e-13)
    assert isinstance(traj, ConfigurationTrajectory)

"""Built-in systems: J R = 0, Ṙ, Ψ round trips, eq. (9), Ω̇₁, charts, cross-checks."""

from __future__ import annotations

import numpy as np
import pytest

from nhmf import errors, systems
from nhmf.chained import TrolleyChainedForm
from nhmf.constraints import TrolleyConstraints
from nhmf.model import load
from nhmf.trajectory import trolley_circle
from nhmf.urdf import read_urdf

NAMES = systems.names()


def random_chart_state(n: int, rng: np.random.Generator) -> np.ndarray:
    q = rng.uniform(-3, 3, n)
    q[2:] = rng.uniform(-1.2, 1.2, n - 2)  # headings / steering / hitch inside |.| < pi/2
    return q


@pytest.fixture(params=NAMES)
def system(request):
    return systems.get(request.param)


def test_J_R_is_zero_and_full_rank(system, rng):
    c = system.constraints
    assert c.p == 2 and c.m == c.n - 2
    for _ in range(20):
        q = random_chart_state(c.n, rng)
        J, R = c.J(q), c.R(q)
        np.testing.assert_allclose(J @ R, 0.0, atol=1e-13)
        assert np.linalg.matrix_rank(J) == c.m and np.linalg.matrix_rank(R) == 2
        assert np.linalg.matrix_rank(R.T @ c.B(q)) == 2  # the actuators produce every motion


def test_Rdot_and_Omega1dot_are_time_derivatives(system, rng):
    c, ch, h = system.constraints, system.chained, 1e-6
    for _ in range(10):
        q, qd = random_chart_state(c.n, rng), rng.normal(size=c.n)
        np.testing.assert_allclose(
            c.Rdot(q, qd), (c.R(q + h * qd) - c.R(q - h * qd)) / (2 * h), atol=1e-7
        )
        np.testing.assert_allclose(
            ch.omega1_dot(q, qd),
            (ch.omega1(q + h * qd) - ch.omega1(q - h * qd)) / (2 * h),
            atol=1e-6,
        )


def test_psi_round_trip(system, rng):
    ch = system.chained
    for _ in range(20):
        q = random_chart_state(ch.n, rng)
        np.testing.assert_allclose(ch.psi_inv(ch.psi(q)), q, atol=1e-10)


def test_chained_form_eq_9_along_random_feasible_motions(system, rng):
    c, ch, h = system.constraints, system.chained, 1e-6
    n = ch.n
    for _ in range(20):
        q, v = random_chart_state(n, rng), rng.normal(size=2)
        qd = c.R(q) @ v
        u = np.linalg.solve(ch.omega1(q), v)
        y = ch.psi(q)
        ydot = (ch.psi(q + h * qd) - ch.psi(q - h * qd)) / (2 * h)
        expected = np.concatenate([[u[0]], u[0] * y[2:], [u[1]]])
        np.testing.assert_allclose(ydot, expected, rtol=1e-6, atol=1e-6)


def test_symbolic_trolley_equals_the_hand_written_one(rng):
    s = systems.get("trolley")
    cons, ch = TrolleyConstraints(), TrolleyChainedForm()
    for _ in range(10):
        q, qd = rng.normal(size=3) * 3, rng.normal(size=3)
        for a, b in (
            (s.constraints.J(q), cons.J(q)),
            (s.constraints.R(q), cons.R(q)),
            (s.constraints.B(q), cons.B(q)),
            (s.constraints.Rdot(q, qd), cons.Rdot(q, qd)),
            (s.chained.psi(q), ch.psi(q)),
            (s.chained.omega1(q), ch.omega1(q)),
            (s.chained.omega1_dot(q, qd), ch.omega1_dot(q, qd)),
        ):
            np.testing.assert_allclose(a, b, atol=1e-12)
    jet = trolley_circle(ch).jet(0.7)
    for a, b in zip(s.chained.desired_from_jet(jet), ch.desired_from_jet(jet), strict=True):
        np.testing.assert_allclose(a[: len(b)], b, atol=1e-12)


def test_desired_from_jet_matches_finite_differences():
    """u_d1^{[i]} and u_d2 of the car from a polynomial q_d(t) jet, against differences."""
    ch = systems.get("car").chained
    c = np.array(
        [
            [0.3, 1.0, 0.1, 0.02, 0.01],
            [0.1, 0.2, 0.1, -0.03, 0.0],
            [0.1, 0.1, -0.05, 0.01, 0.0],
            [0.05, 0.02, 0.03, 0.0, -0.01],
        ]
    )

    def q_of(t: float, k: int = 0) -> np.ndarray:
        from math import factorial

        return np.array(
            [
                sum(ci[j] * factorial(j) / factorial(j - k) * t ** (j - k) for j in range(k, 5))
                for ci in c
            ]
        )

    def jet(t: float) -> np.ndarray:
        return np.array([q_of(t, k) for k in range(5)])

    t, h = 0.4, 1e-4
    y, ud1, ud2 = ch.desired_from_jet(jet(t))
    np.testing.assert_allclose(y, ch.psi(q_of(t)))
    y4 = lambda tt: ch.psi(q_of(tt))[3]  # noqa: E731
    np.testing.assert_allclose(ud2[0], (y4(t + h) - y4(t - h)) / (2 * h), rtol=1e-6)
    np.testing.assert_allclose(ud2[1], (y4(t + h) - 2 * y4(t) + y4(t - h)) / h**2, rtol=1e-4)
    np.testing.assert_allclose(ud1[:4], [q_of(t, k)[0] for k in range(1, 5)], atol=1e-12)
    with pytest.raises(errors.TrajectoryError, match="first 4 derivatives"):
        ch.desired_from_jet(jet(t)[:4])


@pytest.mark.parametrize(
    ("name", "q", "fails"),
    [
        ("car", [0, 0, 1.6, 0], "theta"),
        ("car", [0, 0, 0.1, -1.6], "phi"),
        ("tractor-trailer", [0, 0, -1.58, 0], "theta1"),
        ("knife-edge", [0, 0, 2.0], "theta"),
    ],
)
def test_chart_errors_name_the_chart(name, q, fails):
    ch = systems.get(name).chained
    with pytest.raises(
        errors.ChartError, match=rf"leaves the chart .*\|{fails}\| < pi/2 fails"
    ) as ei:
        ch.check_chart(np.array(q), t=1.25)
    assert "t = 1.25 s" in str(ei.value) and ch.chart in str(ei.value)


def test_urdfs_match_the_kinematic_parameters():
    joints = {j.name: j for j in read_urdf(load("car").source).joints}
    assert joints["steering_joint"].xyz[0] == systems.CAR_WHEELBASE
    joints = {j.name: j for j in read_urdf(load("tractor_trailer").source).joints}
    assert joints["hitch_joint"].xyz[0] == systems.TRAILER_HITCH


def test_models_have_the_systems_coordinates(system):
    model = load(system.spec.robot)
    assert model.n == system.constraints.n


def test_unknown_system():
    with pytest.raises(errors.SettingError, match="valid systems: trolley, knife-edge, car"):
        systems.get("boat")


@pytest.mark.parametrize("k", systems.TRAILER_URDFS)
def test_shipped_trailer_urdfs_are_the_generated_ones(k):
    from nhmf.robots import bundled

    assert bundled()[f"tractor_{k}_trailers"].read_text() == systems.trailer_urdf(k)


def test_k_trailer_psi_inverse_stays_in_the_chart(rng):
    ch = systems.get("tractor-3-trailers").chained
    for _ in range(20):
        q = random_chart_state(6, rng)
        np.testing.assert_allclose(ch.psi_inv(ch.psi(q)), q, atol=1e-10)
    with pytest.raises(errors.ChartError):
        ch.check_chart(np.array([0, 0, 0.1, 0.2, 1.7, 0.0]))


@pytest.mark.parametrize("name", ["tractor-trailer", "tractor-2-trailers", "chain-6"])
def test_psi_inv_near_is_psi_inv(name, rng):
    """Ψ⁻¹ started from a nearby q (Newton) agrees with the global inverse; a far start
    falls back to it."""
    ch = systems.get(name).chained
    for _ in range(5):
        q = rng.uniform(-0.4, 0.4, size=ch.n)
        y = ch.psi(q)
        ref = ch.psi_inv(y)
        np.testing.assert_allclose(
            ch.psi_inv_near(y, q + 1e-3 * rng.normal(size=ch.n)), ref, atol=1e-11
        )
        np.testing.assert_allclose(ch.psi_inv_near(y, q + 50.0), ref, atol=1e-11)

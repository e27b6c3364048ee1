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


# ---------------------------------------------------------------------- physical ranges
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from nhmf.uncertainty import BodyRange, ParameterRanges  # noqa: E402


def _diffdrive_ranges(m_lo, m_hi, c_lo, c_hi, i_lo, i_hi):
    model = load("diffdrive")
    return ParameterRanges(
        model,
        (
            BodyRange(
                "base_link",
                mass=(m_lo, m_hi),
                com=((c_lo, -0.05, 0.0), (c_hi, 0.05, 0.1)),
                inertia=((i_lo, i_lo, i_lo), (i_hi, i_hi, i_hi)),
            ),
            BodyRange("wheel_left_joint", scale=(0.5, 2.0)),
        ),
    )


@settings(max_examples=25, deadline=None)
@given(
    m=st.tuples(st.floats(0.1, 20.0), st.floats(0.0, 20.0)),
    c=st.tuples(st.floats(-0.5, 0.5), st.floats(0.0, 0.5)),
    i=st.tuples(st.floats(0.05, 2.0), st.floats(0.0, 2.0)),
    seed=st.integers(0, 2**31),
)
def test_the_beta_box_encloses_every_sample_and_rho_bounds_it(m, c, i, seed):
    ranges = _diffdrive_ranges(m[0], m[0] + m[1], c[0], c[0] + c[1], i[0], i[0] + i[1])
    lo, hi = ranges.box()
    beta0 = ranges.model.beta
    rho = ranges.rho(beta0=beta0)
    rng = np.random.default_rng(seed)
    for _ in range(20):
        beta, drawn = ranges.sample(rng)
        tol = 1e-9 * max(1.0, float(np.abs(hi).max()))
        assert np.all(beta >= lo - tol) and np.all(beta <= hi + tol)
        assert np.linalg.norm(beta - beta0) <= rho + tol
        ranges.model.with_parameters(beta)  # a physical plant
        assert set(drawn) <= set(ranges.varied)


def test_rho_over_physical_ranges_holds_at_their_vertices():
    """Corners of (mass, com, inertia): where ‖β − β₀‖ is largest; each within ρ."""
    import pinocchio as pin

    ranges = _diffdrive_ranges(5.0, 15.0, -0.1, 0.2, 0.1, 0.6)
    model = ranges.model
    P = base_parameter_basis(model)
    rho = ranges.rho(basis=P, beta0=model.beta)
    assert rho <= ranges.rho(beta0=model.beta) + 1e-12  # the basis only tightens it
    b = ranges.bodies[0]
    for mass in b.mass:
        for cx, cy, cz in itertools.product(*zip(*b.com, strict=True)):
            for izz in b.inertia[0][2], b.inertia[1][2]:
                for scale in (0.5, 2.0):
                    beta = model.beta.copy()
                    Ic = np.diag([b.inertia[0][0], b.inertia[1][1], izz])
                    beta[:10] = pin.Inertia(mass, np.array([cx, cy, cz]), Ic).toDynamicParameters()
                    beta[10:20] *= scale
                    assert np.linalg.norm(P.T @ (beta - model.beta)) <= rho + 1e-9


def test_paper_box_needs_rho_below_one():
    model = load("trolley")
    ranges = ParameterRanges(
        model,
        (
            BodyRange(
                "base_link", mass=(0.05, 0.7), inertia=((0.25, 0.25, 0.05), (0.25, 0.25, 0.7))
            ),
        ),
    )
    assert ranges.varied == ("base_link.mass", "base_link.inertia.Izz")
    assert ranges.rho(basis=paper.paper_basis(model)) == pytest.approx(0.7 * np.sqrt(2))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"mass": (2.0, 1.0)}, r"base_link\.mass: lower > upper"),
        ({"mass": (-1.0, 1.0)}, r"base_link\.mass must be >= 0"),
        ({"com": ((0, 0, 0), (0.1, -0.1, 0))}, r"lower > upper .* at entries \[1\]"),
        ({"com": ((0, 0), (0.1, 0.1))}, "com lower"),
        ({"inertia": ((-0.1, 0, 0), (1, 1, 1))}, "must be >= 0"),
        ({"scale": (0.5, 1.5), "mass": (1.0, 2.0)}, "either scale or"),
        ({"mass": (1.0,)}, r"\(lower, upper\) pair"),
        ({"mass": (float("nan"), 1.0)}, "non-finite|finite"),
    ],
)
def test_bad_body_ranges(kwargs, match):
    with pytest.raises(errors.NhmfError, match=match):
        BodyRange("base_link", **kwargs)


def test_bad_parameter_ranges():
    model = load("diffdrive")
    with pytest.raises(errors.SettingError, match="unknown body 'chassis'; bodies: base_link"):
        ParameterRanges(model, (BodyRange("chassis", mass=(1.0, 2.0)),))
    with pytest.raises(errors.SettingError, match="two ranges"):
        ParameterRanges(
            model, (BodyRange("base_link", mass=(1, 2)), BodyRange("base_link", scale=(1, 2)))
        )
    with pytest.raises(errors.SettingError, match="non-empty"):
        ParameterRanges(model, ())


def test_an_inertia_range_below_the_products_of_inertia_is_refused():
    with pytest.raises(errors.SettingError, match="not positive semi-definite"):
        _diffdrive_ranges(1.0, 2.0, 0.0, 0.1, 0.0, 0.5)


def test_box_in_basis_is_the_tight_interval_image(rng):
    from nhmf.uncertainty import box_in_basis

    P, _ = np.linalg.qr(rng.normal(size=(6, 3)))  # mixing, signed columns
    lo = rng.uniform(-1, 0, 6)
    hi = lo + rng.uniform(0, 2, 6)
    lo_b, hi_b = box_in_basis(lo, hi, P)
    corners = np.array(list(itertools.product(*zip(lo, hi, strict=True))))
    images = corners @ P
    np.testing.assert_allclose(images.min(axis=0), lo_b, atol=1e-12)  # attained: tight
    np.testing.assert_allclose(images.max(axis=0), hi_b, atol=1e-12)
    inner = rng.uniform(lo, hi, size=(500, 6)) @ P
    assert np.all(inner >= lo_b - 1e-12) and np.all(inner <= hi_b + 1e-12)


def test_rho_bound_checks_the_basis_and_bounds_many_entries(rng):
    lo, hi = np.zeros(4), np.ones(4)
    with pytest.raises(errors.SettingError, match="finite"):
        rho_bound(lo, hi, basis=np.full((4, 2), np.nan))
    with pytest.raises(errors.SettingError, match="orthonormal"):
        rho_bound(lo, hi, basis=2.0 * np.eye(4)[:, :2])
    with pytest.raises(errors.SettingError, match=r"4×l matrix"):
        rho_bound(lo, hi, basis=np.ones(4))
    n = 20  # more entries than the vertex enumeration takes
    P, _ = np.linalg.qr(rng.normal(size=(n, 3)))
    lo, hi = rng.uniform(-1, 0, n), rng.uniform(0, 1, n)
    rho = rho_bound(lo, hi, basis=P)
    assert rho <= np.linalg.norm(np.maximum(np.abs(lo), np.abs(hi))) + 1e-12
    for _ in range(2000):
        corner = np.where(rng.random(n) < 0.5, lo, hi)
        assert np.linalg.norm(P.T @ corner) <= rho + 1e-12


def test_joint_friction_range_scales_b_and_f():
    # a URDF with <dynamics> on its wheels: the ranges vary [b; f] by one factor, the box
    # encloses every sample and ρ covers it (tests/data/diffdrive_friction.urdf)
    from pathlib import Path

    from nhmf import run
    from nhmf.errors import SettingError

    fixture = Path(__file__).parent / "data" / "diffdrive_friction.urdf"
    model = run.build_urdf_base(str(fixture), t_end=5.0).model
    ranges = ParameterRanges.scaled(model, 0.5, 2.0)
    assert ranges.joint_friction == (0.5, 2.0)
    assert "joint_friction.scale" in ranges.varied
    lo, hi = ranges.box()
    nominal = model.joint_friction.coefficients
    np.testing.assert_allclose(lo[-4:], 0.5 * nominal)
    np.testing.assert_allclose(hi[-4:], 2.0 * nominal)
    rng = np.random.default_rng(24)
    for _ in range(20):
        beta, drawn = ranges.sample(rng)
        assert np.all(beta >= lo - 1e-12) and np.all(beta <= hi + 1e-12)
        np.testing.assert_allclose(beta[-4:], drawn["joint_friction.scale"] * nominal)
        model.with_parameters(beta)  # a valid plant
        assert np.linalg.norm(beta - model.beta) <= ranges.rho(beta0=model.beta) + 1e-12
    plain = run.build_urdf_base("diffdrive", t_end=5.0).model
    with pytest.raises(SettingError, match="no joint friction"):
        ParameterRanges(plain, ranges.bodies[:1], joint_friction=(0.5, 2.0))
    assert ParameterRanges.scaled(plain, 0.5, 2.0).joint_friction is None


# ------------------------------------------------ a payload (issue #27)
def test_a_payload_is_a_point_mass_inside_the_box_and_leaves_the_other_draws_alone(rng):
    """Payload: π_p = m_p [1, c, ‖c‖²𝟙 − ccᵀ] (Pinocchio's point mass); the β box holds
    every drawn plant; the draws of the bodies are those without a payload (it is drawn
    last), and a plant with m_p = 0 is the nominal body."""
    import pinocchio as pin

    from nhmf.uncertainty import ParameterRanges, Payload

    c = rng.normal(size=3) * 0.2
    p = Payload("b", mass=(0.0, 2.0), point=c)
    for m in (0.0, 0.7, 2.0):
        expected = pin.Inertia(m, c, np.zeros((3, 3))).toDynamicParameters()
        np.testing.assert_allclose(p.parameters(m), expected, atol=1e-15)
    model = load("tiago")
    body = model.body_names[-1]
    ranges = ParameterRanges.scaled(model, 0.8, 1.2, payload=Payload(body, mass=(0, 2), point=c))
    plain = ParameterRanges.scaled(model, 0.8, 1.2)
    lo, hi = ranges.box()
    k = model.body_names.index(body)
    a, b = np.random.default_rng(4), np.random.default_rng(4)
    for _ in range(50):
        beta, drawn = ranges.sample(a)
        beta_plain, drawn_plain = plain.sample(b)
        assert np.all(beta >= lo - 1e-12) and np.all(beta <= hi + 1e-12)
        assert {k2: v for k2, v in drawn.items() if k2 != "payload.mass"} == drawn_plain
        added = beta[10 * k : 10 * k + 10] - beta_plain[10 * k : 10 * k + 10]
        np.testing.assert_allclose(added, p.parameters(drawn["payload.mass"]), atol=1e-12)
        b.uniform()  # the payload's draw, so that the two streams stay in step
    assert "payload.mass" in ranges.varied and ranges.describe()["payload"]["mass"] == [0.0, 2.0]
    with pytest.raises(errors.SettingError, match="unknown payload body 'nope'"):
        ParameterRanges.scaled(model, 0.8, 1.2, payload=Payload("nope"))
    with pytest.raises(errors.SettingError, match="payload mass must be >= 0"):
        Payload(body, mass=(-1.0, 1.0))

"""Car-like URDF bases (nhmf.carlike): geometry, J R = 0, Ṙ, Ψ round trips, eq. (9), the
built-in car as a special case, and the closed loop."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from conftest import joint_xml, link_xml, tyre, write_urdf
from nhmf import carlike, errors, run, systems
from nhmf.bases import classify
from nhmf.urdf import read_urdf


def car_xml(*, yaw: float = 0.0, offset: tuple[float, float] = (0.0, 0.0), ell: float = 0.8) -> str:
    """Rear-drive car; the wheel group yawed by ``yaw`` and shifted by ``offset`` in the
    root frame (REP-103 forward when yaw = 0)."""
    c, s = math.cos(yaw), math.sin(yaw)

    def at(x: float, y: float) -> str:
        return f"{offset[0] + c * x - s * y} {offset[1] + s * x + c * y} 0"

    lim = "<limit effort='20' lower='-0.6' upper='0.6' velocity='2'/>"
    drive = "<limit effort='8' velocity='30'/>"
    body = link_xml("chassis", 30.0)
    for side, y in (("left", 0.3), ("right", -0.3)):
        body += link_xml(f"rear_{side}", 1.0, tyre(0.15))
        body += joint_xml(
            f"rear_{side}_wheel",
            "chassis",
            f"rear_{side}",
            xyz=at(0, y),
            rpy=f"0 0 {yaw}",
            extra=drive,
        )
        body += link_xml(f"knuckle_{side}", 0.5) + link_xml(f"front_{side}", 1.0, tyre(0.15))
        body += joint_xml(
            f"{side}_steer",
            "chassis",
            f"knuckle_{side}",
            kind="revolute",
            xyz=at(ell, y),
            rpy=f"0 0 {yaw}",
            axis="0 0 1",
            extra=lim,
        )
        body += joint_xml(f"front_{side}_wheel", f"knuckle_{side}", f"front_{side}")
    return body  # fmt: skip


CASES = {
    "rep103": {},
    "yawed": {"yaw": math.pi / 2, "offset": (0.2, -0.1)},
    "backwards": {"yaw": math.pi, "offset": (-0.3, 0.05)},
}


@pytest.fixture(params=sorted(CASES))
def car(request, tmp_path):
    p = write_urdf(tmp_path, car_xml(**CASES[request.param]))
    g = carlike.detect(read_urdf(p))
    spec = carlike.spec(g, "car")
    return (
        p,
        g,
        systems.System(spec, systems.SymbolicConstraints(spec), systems.SymbolicChainedForm(spec)),
    )


def _state(g, rng):
    q = rng.uniform(-2, 2, 4)
    q[2] = rng.uniform(-1.2, 1.2) - g.heading_offset
    q[3] = rng.uniform(-1.2, 1.2)
    return q


def test_geometry_read_off_the_urdf(car):
    _, g, _ = car
    assert g.wheelbase == pytest.approx(0.8) and g.track == pytest.approx(0.6)
    assert g.steering == ("left_steer", "right_steer") and g.steer_limits == (-0.6, 0.6)
    assert [w.joint for w in g.drive] == ["rear_left_wheel", "rear_right_wheel"]
    assert g.effort == (16.0, 20.0) and not g.front_drive


def test_J_R_zero_Rdot_and_actuation(car, rng):
    _, g, s = car
    c, h = s.constraints, 1e-6
    for _ in range(10):
        q, qd = _state(g, rng), rng.normal(size=4)
        np.testing.assert_allclose(c.J(q) @ c.R(q), 0.0, atol=1e-12)
        assert np.linalg.matrix_rank(c.R(q).T @ c.B(q)) == 2
        np.testing.assert_allclose(
            c.Rdot(q, qd), (c.R(q + h * qd) - c.R(q - h * qd)) / (2 * h), atol=1e-7
        )


def test_psi_round_trip_and_eq_9(car, rng):
    _, g, s = car
    c, ch, h = s.constraints, s.chained, 1e-6
    for _ in range(10):
        q, v = _state(g, rng), rng.normal(size=2)
        np.testing.assert_allclose(ch.psi_inv(ch.psi(q)), q, atol=1e-10)
        qd = c.R(q) @ v
        u = np.linalg.solve(ch.omega1(q), v)
        y = ch.psi(q)
        ydot = (ch.psi(q + h * qd) - ch.psi(q - h * qd)) / (2 * h)
        np.testing.assert_allclose(
            ydot, [u[0], u[0] * y[2], u[0] * y[3], u[1]], rtol=1e-6, atol=1e-6
        )


def test_the_builtin_car_is_the_special_case(tmp_path, rng):
    """r_Q = 0, forward = +x, ℓ = 0.5: the same R, Ψ and constraint directions as ``car``."""
    g = carlike.detect(read_urdf(write_urdf(tmp_path, car_xml(ell=systems.CAR_WHEELBASE))))
    spec = carlike.spec(g, "c")
    mine = systems.System(
        spec, systems.SymbolicConstraints(spec), systems.SymbolicChainedForm(spec)
    )
    ref = systems.get("car")
    # each constraint row is the built-in's times one sign, the same at every q (a row
    # with one entry's sign flipped is another constraint, which |J| could not see)
    sign = None
    for _ in range(5):
        q = rng.uniform(-1, 1, 4)
        np.testing.assert_allclose(mine.constraints.R(q), ref.constraints.R(q), atol=1e-14)
        np.testing.assert_allclose(mine.chained.psi(q), ref.chained.psi(q), atol=1e-12)
        Jm, Jr = mine.constraints.J(q), ref.constraints.J(q)
        row_sign = np.sign(np.einsum("ij,ij->i", Jm, Jr))
        assert np.all(np.abs(row_sign) == 1.0), (Jm, Jr)
        sign = row_sign if sign is None else sign
        np.testing.assert_array_equal(row_sign, sign)
        np.testing.assert_allclose(Jm, sign[:, None] * Jr, atol=1e-14)


def test_steering_beyond_the_limits_is_refused_before_the_run(tmp_path):
    p = write_urdf(tmp_path, car_xml())
    with pytest.raises(
        errors.JointError, match=r"steering angles up to .* beyond the limits \[-0.6, 0.6\]"
    ):
        run.build_urdf_base(str(p), "circle", radius=1.0, speed=0.02, t_end=60.0)


def test_one_steered_wheel_and_one_drive_wheel_is_not_a_car(tmp_path):
    body = car_xml().replace(
        "<joint name='rear_right_wheel'",
        "<joint name='x' type='fixed'><parent link='chassis'/><child link='nothing'/></joint><joint name='unused'",
    )
    body = car_xml()
    body = body.replace(
        "type='continuous'><parent link='chassis'/><child link='rear_right'/>",
        "type='fixed'><parent link='chassis'/><child link='rear_right'/>",
    )
    with pytest.raises(errors.UrdfError, match="needs two unsteered wheels"):
        carlike.detect(read_urdf(write_urdf(tmp_path, body)))


def test_front_wheel_drive_when_only_the_front_wheels_are_actuated(tmp_path):
    trans = "".join(
        f"<transmission name='t{j}'><joint name='{j}'/></transmission>"
        for j in ("front_left_wheel", "front_right_wheel", "left_steer")
    )
    g = carlike.detect(read_urdf(write_urdf(tmp_path, car_xml() + trans)))
    assert g.front_drive and [w.joint for w in g.drive] == ["front_left_wheel", "front_right_wheel"]


@pytest.mark.slow
@pytest.mark.parametrize("case", ["rep103", "yawed"])
def test_the_car_tracks_the_lane_change(tmp_path, case):
    p = write_urdf(tmp_path, car_xml(**CASES[case]))
    assert classify(read_urdf(p))[0].kind == "car-like"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", errors.ForceNotControllableWarning)
        r = run.simulate_urdf_base(str(p), "lane-change", t_end=30.0)
    assert r.meta["wheels"]["kind"] == "car-like" and r.q.shape[1] == 4
    assert np.linalg.norm(r.q[-1, :2] - r.q_d[-1, :2]) <= 1e-3
    assert np.all(
        np.max(np.abs(r.tau), axis=0) <= np.array([16.0, 20.0]) + 1e-12
    )  # saturated at the efforts

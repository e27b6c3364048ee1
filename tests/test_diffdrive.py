"""URDF differential drives: detection, constraints, chained charts, tiago's closed loop."""

from __future__ import annotations

import functools
import warnings
from pathlib import Path

import numpy as np
import pytest

from nhmf import diffdrive as dd
from nhmf import errors, run
from nhmf.model import load
from nhmf.robots import resolve
from nhmf.simulate import constrained_dynamics
from nhmf.urdf import read_urdf

ROBOTS = ["tiago", "diffdrive", "offset_drive"]


@functools.cache
def geometry(robot: str) -> dd.DiffDriveGeometry:
    return dd.detect(read_urdf(resolve(robot)))


def test_tiago_wheels_as_in_the_urdf():
    g = geometry("tiago")
    assert g.wheel_joints == ("wheel_left_joint", "wheel_right_joint")
    assert g.radius == (0.0985, 0.0985) and abs(g.track - 0.4044) < 1e-12
    assert g.forward == pytest.approx((1.0, 0.0)) and g.reference == pytest.approx((0.0, 0.0))
    assert g.effort == (6.0, 6.0) and len(g.casters) == 8 and g.sense == (1.0, 1.0)


def test_own_robots_wheels():
    g = geometry("diffdrive")
    assert (
        g.radius == (0.08, 0.08)
        and g.track == pytest.approx(0.4)
        and g.casters == ("caster_joint",)
    )
    h = geometry("offset_drive")  # asymmetric wheels, axle ahead of the root frame, forward = +y
    assert h.radius == (0.07, 0.09)
    assert h.forward == pytest.approx((0.0, 1.0))
    assert h.reference == pytest.approx((0.05, 0.15)) and h.track == pytest.approx(0.5)
    assert h.sense == (1.0, -1.0)


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("wheel_model", dd.WHEEL_MODELS)
def test_J_R_zero_and_Rdot(robot, wheel_model, rng):
    cons = dd.DiffDriveConstraints(geometry(robot), wheel_model=wheel_model)
    h = 1e-6
    for _ in range(10):
        q, v = rng.normal(size=cons.n) * 2, rng.normal(size=2)
        np.testing.assert_allclose(cons.J(q) @ cons.R(q), 0.0, atol=1e-13)
        assert np.linalg.matrix_rank(cons.R(q).T @ cons.B(q)) == 2
        qd = cons.R(q) @ v
        fd = (cons.R(q + h * qd) - cons.R(q - h * qd)) / (2 * h)
        np.testing.assert_allclose(cons.Rdot(q, qd), fd, atol=1e-8)


@pytest.mark.parametrize("robot", ROBOTS)
def test_rolling_without_slipping(robot, rng):
    """Full model: each wheel's contact point has zero velocity (rolls, does not slip)."""
    g = geometry(robot)
    cons = dd.DiffDriveConstraints(g, wheel_model="full")
    for _ in range(5):
        q, v = rng.normal(size=5), rng.normal(size=2)
        qd = cons.R(q) @ v
        c, s = np.cos(q[2]), np.sin(q[2])
        Rt = np.array([[c, -s], [s, c]])
        for k, wheel in enumerate((g.left, g.right)):
            centre = Rt @ np.array(wheel.position[:2])
            v_centre = qd[:2] + qd[2] * np.array([-centre[1], centre[0]])
            axis = Rt @ np.array(wheel.axis[:2])
            spin = qd[3 + k] * np.array([axis[0], axis[1], 0.0])
            v_contact = np.append(v_centre, 0.0) + np.cross(spin, [0, 0, -g.radius[k]])
            np.testing.assert_allclose(v_contact, 0.0, atol=1e-12)


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("chart", dd.CHARTS)
def test_unicycle_charts(robot, chart, rng):
    g = geometry(robot)
    cons = dd.DiffDriveConstraints(g, wheel_model="massless")
    ch = dd.UnicycleChainedForm(g, chart=chart)
    h = 1e-6
    for _ in range(10):
        q = rng.normal(size=3)
        q[2] = rng.uniform(-1.2, 1.2) - g.heading_offset
        np.testing.assert_allclose(ch.psi_inv(ch.psi(q)), q, atol=1e-12)
        v = rng.normal(size=2)
        qd = cons.R(q) @ v
        u = np.linalg.solve(ch.omega1(q), v)
        y = ch.psi(q)
        ydot = (ch.psi(q + h * qd) - ch.psi(q - h * qd)) / (2 * h)
        np.testing.assert_allclose(ydot, [u[0], u[0] * y[2], u[1]], rtol=1e-6, atol=1e-7)
        for w in (qd, rng.normal(size=3)):  # Ω̇₁ is exact off the constraint too
            fd = (ch.omega1(q + h * w) - ch.omega1(q - h * w)) / (2 * h)
            np.testing.assert_allclose(ch.omega1_dot(q, w), fd, atol=1e-7)


def test_forward_chart_error():
    ch = dd.UnicycleChainedForm(geometry("tiago"), chart="forward")
    with pytest.raises(errors.ChartError, match=r"\|psi\| < pi/2"):
        ch.check_chart(np.array([0.0, 0.0, 2.0]), t=3.0)


def test_massless_and_full_models_agree_without_wheel_inertia():
    """Same wheel torques, zero wheel inertia: the same base motion in both models."""
    g = geometry("diffdrive")
    full = load("diffdrive", keep=list(g.wheel_joints))
    beta = full.beta.copy()
    beta[10:] = 0.0  # wheels massless
    full = full.with_parameters(beta, require_pd=False)
    light = load("diffdrive", keep=[])
    light = light.with_parameters(beta[:10])
    cf = dd.DiffDriveConstraints(g, wheel_model="full")
    cm = dd.DiffDriveConstraints(g, wheel_model="massless")
    qf, qm = np.zeros(5), np.zeros(3)
    vf, vm = np.zeros(2), np.zeros(2)
    dt = 1e-3
    for k in range(2000):
        tau = np.array([0.3 * np.sin(k * dt), 0.2 * np.cos(2 * k * dt) + 0.1])
        af, lf = constrained_dynamics(full, cf, qf, vf, cf.B(qf) @ tau)
        am, lm = constrained_dynamics(light, cm, qm, vm, cm.B(qm) @ tau)
        vf, vm = vf + dt * af, vm + dt * am
        qf, qm = qf + dt * cf.R(qf) @ vf, qm + dt * cm.R(qm) @ vm
    np.testing.assert_allclose(qf[:3], qm, atol=1e-10)
    np.testing.assert_allclose(lf[0], lm[0], atol=1e-9)  # the same lateral force


@functools.cache
def tiago_run(saturate: bool):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", errors.ForceNotControllableWarning)
        return run.simulate_urdf_base("tiago", "circle", t_end=20.0, saturate=saturate)


def test_tiago_tracks_a_1m_circle_from_0p2m_offset():
    r = tiago_run(True)
    final = float(np.linalg.norm(r.q[-1, :2] - r.q_d[-1, :2]))
    assert final <= 1e-3
    assert np.max(np.abs(r.tau)) <= 6.0 + 1e-12
    assert r.meta["torque_limits"] == [6.0, 6.0]
    assert 0 < max(r.meta["saturated_fraction"]) < 0.05  # only the initial transient
    assert np.linalg.norm(r.q[0, :2] - r.q_d[0, :2]) == pytest.approx(0.2)


def test_tiago_saturation_effect_is_small():
    sat, free = tiago_run(True), tiago_run(False)
    assert np.max(np.abs(free.tau)) > 6.0  # unsaturated, the transient asks for more
    e_sat = np.linalg.norm(sat.q[-1, :2] - sat.q_d[-1, :2])
    e_free = np.linalg.norm(free.q[-1, :2] - free.q_d[-1, :2])
    assert e_sat <= 1e-3 and e_free <= 1e-3


def test_tiago_full_wheel_model_and_lane_change():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", errors.ForceNotControllableWarning)
        r = run.simulate_urdf_base("tiago", "circle", wheel_model="full", t_end=20.0)
        lane = run.simulate_urdf_base("diffdrive", "lane-change", t_end=20.0)
    # at 20 s: 1.5e-4 m (tiago, full wheel model) and 3.4e-5 m (diffdrive, lane change)
    assert r.q.shape[1] == 5 and np.linalg.norm(r.q[-1, :2] - r.q_d[-1, :2]) <= 1e-3
    assert np.linalg.norm(lane.q[-1, :2] - lane.q_d[-1, :2]) <= 1e-4


# --------------------------------------------------------------------------- bad input
def _urdf(tmp_path: Path, body: str) -> Path:
    p = tmp_path / "r.urdf"
    p.write_text(f"<robot name='r'>{body}</robot>")
    return p


BASE = "<link name='base'><inertial><mass value='5'/><inertia ixx='1' iyy='1' izz='1' ixy='0' ixz='0' iyz='0'/></inertial></link>"


def _wheel(
    name: str, xyz: str, axis: str = "0 1 0", radius: str = "0.1", parent: str = "base"
) -> str:
    return (
        f"<link name='{name}_link'><inertial><mass value='0.5'/><inertia ixx='0.01' iyy='0.01' izz='0.01' ixy='0' ixz='0' iyz='0'/>"
        f"</inertial><collision><origin rpy='1.5707963 0 0'/><geometry><cylinder radius='{radius}' length='0.02'/>"
        f"</geometry></collision></link><joint name='{name}' type='continuous'><parent link='{parent}'/>"
        f"<child link='{name}_link'/><origin xyz='{xyz}'/><axis xyz='{axis}'/></joint>"
    )


@pytest.mark.parametrize(
    ("body", "error", "match"),
    [
        (BASE, dd.NotDifferentialDriveError, "no driven wheels"),
        (BASE + _wheel("w1", "0 0.2 0"), dd.NotDifferentialDriveError, "only one driven wheel"),
        (
            BASE + _wheel("w1", "0 0.2 0") + _wheel("w2", "0.3 -0.2 0"),
            dd.NotDifferentialDriveError,
            "'w1' and 'w2' are not coaxial",
        ),
        (
            BASE + _wheel("w1", "0 0.2 0") + _wheel("w2", "0 -0.2 0") + _wheel("w3", "0.4 0 0"),
            dd.NotDifferentialDriveError,
            "3 driven wheels",
        ),
        (
            BASE + _wheel("w1", "0 0.2 0", radius="0") + _wheel("w2", "0 -0.2 0"),
            errors.JointError,
            "'w1' has radius 0",
        ),
        (
            BASE
            + "<link name='fork'><inertial><mass value='0.2'/><inertia ixx='0.01' iyy='0.01' izz='0.01' ixy='0' ixz='0' iyz='0'/></inertial>"
            "</link><joint name='steer' type='revolute'><parent link='base'/><child link='fork'/><axis xyz='0 0 1'/>"
            "<limit effort='1' lower='-1' upper='1' velocity='1'/></joint>"
            + _wheel("w1", "0 0 0", parent="fork")
            + _wheel("w2", "0 0.2 0"),
            dd.NotDifferentialDriveError,
            "a car-like base needs two unsteered wheels on one axle; found 'w2' beside the "
            "steered w1",
        ),
    ],
)
def test_bad_bases(tmp_path, body, error, match):
    with pytest.raises(error, match=match):
        dd.detect(read_urdf(_urdf(tmp_path, body)))


def test_radius_given_by_the_user(tmp_path):
    p = _urdf(tmp_path, BASE + _wheel("w1", "0 0.2 0", radius="0") + _wheel("w2", "0 -0.2 0"))
    g = dd.detect(read_urdf(p), radius={"w1": 0.1})
    assert g.radius == (0.1, 0.1)


def test_unknown_trajectory_is_refused_with_the_choices():
    with pytest.raises(errors.SettingError, match="unknown trajectory 'figure8'; valid: circle"):
        run.build_urdf_base("tiago", "figure8")


def test_package_uris_resolve_for_tiago_and_fail_clearly(tmp_path):
    meshes = read_urdf(resolve("tiago")).resolve_meshes()
    assert meshes and all(p.is_file() for p in meshes.values())
    body = (
        BASE[:-7] + "<visual><geometry><mesh filename='package://my_robot/meshes/base.stl'/>"
        "</geometry></visual></link>"
    )
    with pytest.raises(
        errors.PackageUriError,
        match=r"cannot resolve 'package://my_robot/meshes/base.stl'.*"
        r"'my_robot' with package_dirs=\[DIR, \.\.\.\]",
    ):
        read_urdf(_urdf(tmp_path, body)).resolve_meshes(package_dirs=[str(tmp_path)])
    (tmp_path / "my_robot" / "meshes").mkdir(parents=True)
    (tmp_path / "my_robot" / "meshes" / "base.stl").write_text("solid x\nendsolid x\n")
    assert read_urdf(_urdf(tmp_path, body)).resolve_meshes(package_dirs=[str(tmp_path)])


def test_cli_run_urdf_base(tmp_path, capsys):
    from nhmf.cli import main

    assert (
        main(
            [
                "run",
                "diffdrive",
                "--trajectory",
                "lane-change",
                "--t-end",
                "1",
                "--no-figures",
                "--out",
                str(tmp_path),
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "actuation=wheels" in out and "track 0.4 m" in out and "torque limits [5.0, 5.0]" in out
    assert main(["run", "no_such_robot"]) == 2
    assert "known robot names" in capsys.readouterr().err


def test_info_lists_the_differential_drive(capsys):
    from nhmf.cli import main

    assert main(["info", "tiago", "--base-only"]) == 0
    out = capsys.readouterr().out
    assert "base: differential; left wheel_left_joint" in out and "track 0.4044 m" in out
    assert "constraints: massless-wheel model 1" in out and "caster_front_left_1_joint" in out
    assert main(["info", "trolley"]) == 0
    out = capsys.readouterr().out
    assert "base: not usable (" in out and "--wheels LEFT,RIGHT" in out


def test_naming_the_wheels_skips_a_steerable_one(tmp_path):
    body = (
        BASE
        + "<link name='fork'><inertial><mass value='0.2'/><inertia ixx='0.01' iyy='0.01' izz='0.01' ixy='0' ixz='0' iyz='0'/>"
        "</inertial></link><joint name='steer' type='revolute'><parent link='base'/><child link='fork'/>"
        "<axis xyz='0 0 1'/><limit effort='1' lower='-1' upper='1' velocity='1'/></joint>"
        + _wheel("front", "0 0 0", parent="fork")
        + _wheel("wl", "-0.3 0.2 0")
        + _wheel("wr", "-0.3 -0.2 0")
    )
    g = dd.detect(read_urdf(_urdf(tmp_path, body)), wheels=("wl", "wr"))
    assert g.wheel_joints == ("wl", "wr")


def test_wheel_index_is_checked():
    with pytest.raises(errors.JointError, match="wheel_index"):
        dd.DiffDriveConstraints(geometry("diffdrive"), wheel_model="full", wheel_index=(0, 1))

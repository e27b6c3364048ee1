"""Base kinds and wheel roles (nhmf.bases): evidence, casters, skid-steer, refusals,
variants a published URDF has (mesh-only wheels, tyres on child links, camber, yaw)."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from conftest import drive_xml, joint_xml, link_xml, tyre, write_urdf
from nhmf import bases, errors, run
from nhmf import diffdrive as dd
from nhmf.cli import main
from nhmf.urdf import read_urdf


def _classify(path, **kw):
    return bases.classify(read_urdf(path), **kw)[0]


def _skid(tmp_path, per_side: int = 2, effort: str = "<limit effort='5' velocity='9'/>"):
    body = link_xml("base", 20.0)
    xs = [0.25, -0.25, 0.0][:per_side]
    for side, y in (("left", 0.3), ("right", -0.3)):
        for k, x in enumerate(xs):
            body += link_xml(f"{side}{k}", 1.0, tyre(0.12))
            body += joint_xml(
                f"{side}_{k}_wheel", "base", f"{side}{k}", xyz=f"{x} {y} 0", extra=effort
            )
    return write_urdf(tmp_path, body)


# --------------------------------------------------------------------------- roles
def test_effort_limits_make_the_driven_wheels_and_the_rest_passive(tmp_path):
    cls = _classify(write_urdf(tmp_path, drive_xml(caster="rear_wheel_joint")))
    assert cls.kind == "differential"
    assert cls.joints("driven") == ["left_wheel", "right_wheel"]
    assert cls.joints("passive") == ["rear_wheel_joint"]  # no effort: passive, whatever its name


def test_transmissions_decide_over_effort_limits(tmp_path):
    trans = (
        "<transmission name='t'><type>SimpleTransmission</type>"
        "<joint name='left_wheel'/><joint name='right_wheel'/></transmission>"
    )
    body = drive_xml(caster="rear").replace("</robot>", "")
    body = body.replace(
        "<axis xyz='0 1 0'/></joint>", "<axis xyz='0 1 0'/><limit effort='3' velocity='1'/></joint>"
    )  # every wheel, the rear one included, now has an effort limit
    cls = _classify(write_urdf(tmp_path, body + trans))
    assert cls.joints("driven") == ["left_wheel", "right_wheel"]
    assert "transmissions" in cls.of("passive")[0].reason


def test_ros2_control_is_evidence_too(tmp_path):
    rc = (
        "<ros2_control name='base' type='system'><joint name='left_wheel'>"
        "<command_interface name='velocity'/></joint><joint name='right_wheel'>"
        "<command_interface name='velocity'/></joint></ros2_control>"
    )
    cls = _classify(write_urdf(tmp_path, drive_xml(effort="") + rc))
    assert cls.joints("driven") == ["left_wheel", "right_wheel"] and cls.kind == "differential"


@pytest.mark.parametrize("name", ["castor_joint", "swivel_wheel", "idler"])
def test_names_are_the_last_hint(tmp_path, name):
    cls = _classify(write_urdf(tmp_path, drive_xml(effort="", caster=name)))
    assert cls.joints("passive") == [name] and cls.kind == "differential"
    assert "named like a caster" in cls.of("passive")[0].reason


def test_a_wheel_under_a_passive_swivel_is_a_caster(tmp_path):
    body = drive_xml(caster="c0") + link_xml("fork", 0.1) + link_xml("cw2", 0.1, tyre(0.05))
    body += joint_xml("swivel", "base", "fork", xyz="0.3 0 0", axis="0 0 1")
    body += joint_xml("front_wheel", "fork", "cw2", xyz="-0.02 0 -0.05")
    cls = _classify(write_urdf(tmp_path, body))
    role = {r.wheel.joint: r for r in cls.roles}["front_wheel"]
    assert role.role == "caster" and role.swivel == "swivel" and cls.kind == "differential"


def test_cli_hints_use_option_words_and_python_hints_keywords(tmp_path, capsys):
    p = _skid(tmp_path, per_side=2)
    body = p.read_text().replace("<joint name='left_1_wheel'", "<joint name='spare'")
    body = body.replace("xyz='-0.25 0.3 0'", "xyz='0.6 0.0 0'")  # not on the left side's line
    q = tmp_path / "odd.urdf"
    q.write_text(body)
    with pytest.raises(bases.NotDifferentialDriveError, match=r"wheels=\(left, right\)"):
        dd.detect(read_urdf(q))
    assert main(["info", str(q)]) == 1  # `nhmf run` would refuse it
    out = capsys.readouterr().out
    assert "--wheels LEFT,RIGHT" in out and "wheels=(" not in out


# --------------------------------------------------------------------------- skid-steer
@pytest.mark.parametrize("per_side", [2, 3])
def test_skid_steer_is_a_unicycle_at_the_group_centre(tmp_path, per_side):
    g = dd.detect(read_urdf(_skid(tmp_path, per_side)), track_scale=1.5)
    assert g.kind == "skid-steer" and len(g.sides[0]) == per_side
    assert g.track == pytest.approx(1.5 * 0.6) and g.track_scale == 1.5
    assert g.reference == pytest.approx((0.0, 0.0), abs=1e-12)
    assert g.effort == (5.0 * per_side, 5.0 * per_side)
    torques = g.joint_torques(np.array([3.0, -6.0]))
    assert sum(v for k, v in torques.items() if k.startswith("left")) == pytest.approx(3.0)
    assert all(
        v == pytest.approx(-6.0 / per_side) for k, v in torques.items() if k.startswith("right")
    )
    cons = dd.DiffDriveConstraints(g)
    q = np.array([0.3, -0.2, 0.7])
    np.testing.assert_allclose(cons.J(q) @ cons.R(q), 0.0, atol=1e-14)
    # the effective track sets the yaw moment of opposite side torques: τ (track/2)/r each
    B = cons.B(q)
    assert (B[2, 0] - B[2, 1]) == pytest.approx(-(2 * 0.45) / 0.12)


def test_skid_steer_has_no_full_wheel_model(tmp_path):
    with pytest.raises(errors.SettingError, match="skid-steer base: only the massless"):
        run.build_urdf_base(str(_skid(tmp_path)), wheel_model="full")


def test_skid_steer_closes_the_loop(tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", errors.ForceNotControllableWarning)
        r = run.simulate_urdf_base(str(_skid(tmp_path)), "circle", t_end=30.0)
    assert r.meta["wheels"]["kind"] == "skid-steer"
    assert np.linalg.norm(r.q[-1, :2] - r.q_d[-1, :2]) <= 1e-3


# --------------------------------------------------------------------------- variants
def _mesh_wheels(tmp_path, radius: float) -> str:
    """drive_xml() with each wheel's cylinder replaced by a cylinder mesh of ``radius``."""
    trimesh = pytest.importorskip("trimesh")
    trimesh.creation.cylinder(radius=radius, height=0.05, sections=64).export(tmp_path / "w.stl")
    mesh = (
        "<visual><origin rpy='1.5707963267948966 0 0'/><geometry><mesh filename='w.stl'/>"
        "</geometry></visual>"
    )
    return drive_xml().replace(tyre(0.1), mesh)


def test_mesh_only_wheels_get_their_radius_from_the_mesh(tmp_path):
    p = write_urdf(tmp_path, _mesh_wheels(tmp_path, 0.11))
    g = dd.detect(read_urdf(p))
    assert g.wheel_joints == ("left_wheel", "right_wheel")
    assert g.radius == pytest.approx((0.11, 0.11), rel=1e-6)
    assert dd.detect(read_urdf(p), radius=0.15).radius == (0.15, 0.15)
    # the centre is 0.11 m above the contact plane: 0.2 m is more than half off
    with pytest.raises(errors.JointError, match=r"radius 0.2 m .*0.11 m above the contact"):
        dd.detect(read_urdf(p), radius=0.2)
    with pytest.raises(errors.JointError, match=r"radius 0.05 m"):
        dd.detect(read_urdf(p), radius=0.05)


def test_wheel_radius_makes_an_unreadable_mesh_wheel_a_candidate(tmp_path):
    mesh = "<visual><geometry><mesh filename='missing.stl'/></geometry></visual>"
    p = write_urdf(tmp_path, drive_xml().replace(tyre(0.1), mesh))
    with pytest.raises(errors.PackageUriError, match="missing.stl"):
        dd.detect(read_urdf(p))
    assert dd.detect(read_urdf(p), radius=0.09).radius == (0.09, 0.09)


def test_tyre_on_a_child_link_of_a_fixed_hub(tmp_path):
    body = drive_xml()
    for side in ("wl", "wr"):
        body = body.replace(link_xml(side, 0.5, tyre(0.1)), link_xml(side, 0.3))
        body += link_xml(side + "_tyre", 0.2, tyre(0.1, rpy="0 0 0"))
        body += joint_xml(
            side + "_hub", side, side + "_tyre", kind="fixed", rpy="1.5707963267948966 0 0"
        )
    g = dd.detect(read_urdf(write_urdf(tmp_path, body)))
    assert g.wheel_joints == ("left_wheel", "right_wheel") and g.radius == (0.1, 0.1)


def test_wheel_group_yawed_90_degrees(tmp_path):
    """Wheels on the x axis spinning about x: forward is ±y, left/right as named."""
    body = drive_xml()
    body = body.replace("xyz='0 0.2 0'", "xyz='-0.2 0 0'").replace(
        "xyz='0 -0.2 0'", "xyz='0.2 0 0'"
    )
    body = body.replace("xyz='-0.3 0 -0.05'", "xyz='0 -0.3 -0.05'").replace("'0 1 0'", "'1 0 0'")
    body = body.replace("rpy='1.5707963267948966 0 0'", "rpy='0 1.5707963267948966 0'")
    g = dd.detect(read_urdf(write_urdf(tmp_path, body)))
    assert g.left.joint == "left_wheel" and g.forward == pytest.approx((0.0, 1.0), abs=1e-12)
    assert g.track == pytest.approx(0.4)


@pytest.mark.parametrize("deg", [1.0, 2.5])
def test_camber_within_the_axis_tolerance(tmp_path, deg):
    a = math.radians(deg)
    body = drive_xml()
    body = body.replace(
        "<origin xyz='0 0.2 0' rpy='0 0 0'/>", f"<origin xyz='0 0.2 0' rpy='{a} 0 0'/>"
    ).replace("<origin xyz='0 -0.2 0' rpy='0 0 0'/>", f"<origin xyz='0 -0.2 0' rpy='{-a} 0 0'/>")
    g = dd.detect(read_urdf(write_urdf(tmp_path, body)))
    assert g.forward == pytest.approx((1.0, 0.0), abs=1e-12) and g.track == pytest.approx(0.4)


def test_camber_beyond_the_tolerance_is_not_a_wheel(tmp_path):
    a = math.radians(10)
    body = drive_xml().replace(
        "<origin xyz='0 0.2 0' rpy='0 0 0'/>", f"<origin xyz='0 0.2 0' rpy='{a} 0 0'/>"
    )
    with pytest.raises(bases.NotDifferentialDriveError, match="only one driven wheel"):
        dd.detect(read_urdf(write_urdf(tmp_path, body)))


def test_revolute_wheels_with_limits_warn_with_the_numbers(tmp_path):
    body = drive_xml().replace("type='continuous'", "type='revolute'", 1)
    body = body.replace(
        "<limit effort='5' velocity='10'/>",
        "<limit effort='5' velocity='10' lower='-3.14' upper='3.14'/>",
        1,
    )
    with pytest.warns(
        errors.UrdfWarning, match=r"'left_wheel' is revolute with limits \[-3.14, 3.14\]"
    ):
        run.build_urdf_base(str(write_urdf(tmp_path, body)))


# --------------------------------------------------------------------------- refusals
def test_virtual_joint_base_is_refused_with_its_kind(tmp_path):
    body = link_xml("world", 0.0).replace(
        "<inertial><mass value='0.0'/><inertia ixx='0.01' iyy='0.01' izz='0.01' ixy='0' ixz='0' iyz='0'/></inertial>",
        "",
    )
    body += link_xml("bx", 0.0).replace(
        "<inertial><mass value='0.0'/><inertia ixx='0.01' iyy='0.01' izz='0.01' ixy='0' ixz='0' iyz='0'/></inertial>",
        "",
    )
    body += link_xml("base", 10.0)
    body += joint_xml(
        "jx",
        "world",
        "bx",
        kind="prismatic",
        axis="1 0 0",
        extra="<limit effort='1' lower='-1' upper='1' velocity='1'/>",
    )
    body += joint_xml(
        "jt",
        "bx",
        "base",
        kind="revolute",
        axis="0 0 1",
        extra="<limit effort='1' lower='-1' upper='1' velocity='1'/>",
    )
    with pytest.raises(errors.UnsupportedBaseError, match="virtual-joint base: the joints jx, jt"):
        bases.classify(read_urdf(write_urdf(tmp_path, body)))


def test_mecanum_wheels_with_rollers_are_omnidirectional(tmp_path):
    body = drive_xml()
    for k in range(4):
        body += link_xml(f"roller{k}", 0.01, tyre(0.01))
        body += joint_xml(f"roller_{k}", "wl", f"roller{k}", axis="1 0 1")
    with pytest.raises(errors.UnsupportedBaseError, match="omnidirectional base: .*rollers"):
        bases.classify(read_urdf(write_urdf(tmp_path, body)))


def test_three_wheels_at_120_degrees_are_omnidirectional(tmp_path):
    body = link_xml("base", 5.0)
    for k in range(3):
        a = 2 * math.pi * k / 3
        body += link_xml(f"w{k}", 0.5, tyre(0.05))
        body += joint_xml(
            f"wheel_{k}", "base", f"w{k}", xyz=f"{0.2 * math.cos(a)} {0.2 * math.sin(a)} 0",
            rpy=f"0 0 {a + math.pi / 2}", extra="<limit effort='2' velocity='1'/>",
        )  # fmt: skip
    with pytest.raises(errors.UnsupportedBaseError, match="omnidirectional base: 3 driven wheels"):
        bases.classify(read_urdf(write_urdf(tmp_path, body)))


def test_wheels_on_legs_are_legged_wheeled(tmp_path):
    body = link_xml("base", 5.0) + link_xml("thigh_l", 0.5) + link_xml("thigh_r", 0.5)
    body += link_xml("wl", 0.5, tyre(0.1)) + link_xml("wr", 0.5, tyre(0.1))
    lim = "<limit effort='9' lower='-1' upper='1' velocity='1'/>"
    body += joint_xml("hip_l", "base", "thigh_l", kind="revolute", xyz="0 0.2 0", extra=lim)
    body += joint_xml("hip_r", "base", "thigh_r", kind="revolute", xyz="0 -0.2 0", extra=lim)
    body += joint_xml("knee_wheel_l", "thigh_l", "wl", xyz="0 0 -0.3", extra=lim)
    body += joint_xml("knee_wheel_r", "thigh_r", "wr", xyz="0 0 -0.3", extra=lim)
    with pytest.raises(
        errors.UnsupportedBaseError,
        match="legged-wheeled base: the round joints .*end legs .*'hip_l'",
    ):
        bases.classify(read_urdf(write_urdf(tmp_path, body)))


def test_refusals_print_one_line_on_the_command_line(tmp_path, capsys):
    body = drive_xml()
    for k in range(4):
        body += link_xml(f"roller{k}", 0.01, tyre(0.01))
        body += joint_xml(f"roller_{k}", "wl", f"roller{k}", axis="1 0 1")
    p = write_urdf(tmp_path, body)
    assert main(["run", str(p), "--t-end", "1", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "omnidirectional base" in err and "Traceback" not in err


def test_wheels_option_names_the_driven_pair(tmp_path, capsys):
    p = _skid(tmp_path, per_side=2)
    cls = _classify(p, wheels=("left_0_wheel", "right_0_wheel"))
    assert cls.kind == "differential" and cls.joints("driven") == ["left_0_wheel", "right_0_wheel"]
    assert main(["info", str(p), "--wheels", "left_0_wheel,right_0_wheel"]) == 0
    assert "base: differential; left left_0_wheel" in capsys.readouterr().out
    assert main(["info", str(p), "--wheels", "nope,right_0_wheel"]) == 2
    assert "no joint 'nope' (given with --wheels LEFT,RIGHT)" in capsys.readouterr().err


def test_actuated_mesh_wheels_beside_round_casters(tmp_path):
    """Drive wheels with only a mesh (not named "wheel"), casters with cylinders."""
    body = _mesh_wheels(tmp_path, 0.1)
    body = body.replace("'left_wheel'", "'left_drive'").replace("'right_wheel'", "'right_drive'")
    g = dd.detect(read_urdf(write_urdf(tmp_path, body)))
    assert g.wheel_joints == ("left_drive", "right_drive") and g.radius == pytest.approx((0.1, 0.1))


def test_ros2_control_state_only_joints_are_not_actuated(tmp_path):
    rc = (
        "<ros2_control name='base' type='system'>"
        "<joint name='left_wheel'><command_interface name='velocity'/></joint>"
        "<joint name='right_wheel'><command_interface name='velocity'/></joint>"
        "<joint name='caster_joint'><state_interface name='position'/></joint></ros2_control>"
    )
    cls = _classify(write_urdf(tmp_path, drive_xml(effort="") + rc))
    assert cls.joints("passive") == ["caster_joint"] and cls.kind == "differential"


def test_gazebo_drive_plugin_names_the_wheels(tmp_path):
    plugin = (
        "<gazebo><plugin name='diff_drive' filename='libgazebo_ros_diff_drive.so'>"
        "<left_joint>left_wheel</left_joint><right_joint>right_wheel</right_joint>"
        "</plugin></gazebo>"
    )
    body = drive_xml(effort="", caster="rear_joint") + plugin  # no names, no effort limits
    cls = _classify(write_urdf(tmp_path, body))
    assert cls.joints("driven") == ["left_wheel", "right_wheel"]
    assert cls.joints("passive") == ["rear_joint"]


def test_mimic_wheels_drive_with_their_leaders(tmp_path):
    """A skid-steer base whose rear wheels mimic the front ones (effort on the front only)."""
    p = _skid(tmp_path, per_side=2)
    body = p.read_text()
    for side in ("left", "right"):
        body = body.replace(
            f"<child link='{side}1'/><origin xyz='-0.25 {0.3 if side == 'left' else -0.3} 0' "
            "rpy='0 0 0'/><axis xyz='0 1 0'/><limit effort='5' velocity='9'/>",
            f"<child link='{side}1'/><origin xyz='-0.25 {0.3 if side == 'left' else -0.3} 0' "
            f"rpy='0 0 0'/><axis xyz='0 1 0'/><mimic joint='{side}_0_wheel'/>",
        )
    assert body.count("<mimic") == 2
    q = tmp_path / "mimic.urdf"
    q.write_text(body)
    g = dd.detect(read_urdf(q))
    assert g.kind == "skid-steer" and len(g.sides[0]) == 2


def test_track_scale_is_for_skid_steer_bases_only(tmp_path):
    with pytest.raises(errors.SettingError, match="track_scale=S applies to skid-steer bases"):
        dd.detect(read_urdf(write_urdf(tmp_path, drive_xml())), track_scale=1.2)


# --------------------------------------------------------------------------- geometry first
def _box_and_wheel(tmp_path, radius: float = 0.05) -> str:
    """drive_xml(radius) whose wheels' collision is a box around the wheel (corner
    distance radius·√2) and whose visual is a cylinder mesh of ``radius``: Stretch."""
    trimesh = pytest.importorskip("trimesh")
    trimesh.creation.box(extents=(2 * radius, 2 * radius, 0.04)).export(tmp_path / "box.stl")
    trimesh.creation.cylinder(radius=radius, height=0.04, sections=96).export(tmp_path / "w.stl")
    shapes = (
        "<collision><origin rpy='1.5707963267948966 0 0'/><geometry><mesh filename='box.stl'/>"
        "</geometry></collision><visual><origin rpy='1.5707963267948966 0 0'/><geometry>"
        "<mesh filename='w.stl'/></geometry></visual>"
    )
    return drive_xml(radius=radius, effort="").replace(tyre(radius), shapes, 2)


def test_a_wrist_with_an_effort_limit_is_not_a_wheel(tmp_path):
    """Stretch: wheels without effort limits, a wrist roll (horizontal axis, round, effort
    limit) high above the ground: the wheels drive it, the wrist is no wheel."""
    body = drive_xml(effort="") + link_xml("arm", 1.0) + link_xml("hand", 0.2, tyre(0.04))
    body += joint_xml("lift", "base", "arm", kind="fixed", xyz="0.1 0 0.5")
    body += joint_xml("wrist_roll", "arm", "hand", extra="<limit effort='100' velocity='1'/>")
    cls = _classify(write_urdf(tmp_path, body))
    assert cls.kind == "differential" and cls.joints("driven") == ["left_wheel", "right_wheel"]
    wrist = cls.of("none")[0]
    assert wrist.wheel.joint == "wrist_roll" and wrist.wheel.touches is False
    assert "does not touch the ground: its lowest point is 0.5" in wrist.reason
    # a role for the wrist leaves the wheels' evidence as it was
    cls = _classify(write_urdf(tmp_path, body), roles={"wrist_roll": "passive"})
    assert cls.joints("driven") == ["left_wheel", "right_wheel"]
    assert cls.joints("passive") == ["caster_joint", "wrist_roll"]


def test_the_shape_consistent_with_the_axle_height_wins_with_one_warning(tmp_path):
    p = write_urdf(tmp_path, _box_and_wheel(tmp_path, 0.05))
    with pytest.warns(errors.UrdfWarning) as rec:
        cls = _classify(p)
    msgs = [str(w.message) for w in rec if "disagree" in str(w.message)]
    assert len(msgs) == 1 and "\n" not in msgs[0]
    assert "collision mesh r = 0.07071 m, visual mesh r = 0.05 m" in msgs[0]
    w = {r.wheel.joint: r.wheel for r in cls.roles}["left_wheel"]
    assert w.radius == pytest.approx(0.05, rel=1e-3) and w.source == "visual mesh of 'wl'"
    assert w.height == pytest.approx(0.05, rel=1e-3)  # the caster places the plane too


def test_a_leg_hanging_below_its_knee_is_not_round(tmp_path):
    """A calf mesh hanging straight down reaches as far below the knee as from it, but
    neither ahead nor behind: not a wheel, and with nothing else the base is legged."""
    trimesh = pytest.importorskip("trimesh")
    trimesh.creation.box(extents=(0.03, 0.03, 0.3)).apply_translation((0, 0, -0.15)).export(
        tmp_path / "calf.stl"
    )
    calf = "<visual><geometry><mesh filename='calf.stl'/></geometry></visual>"
    body = link_xml("trunk", 5.0)
    for k, (x, y) in enumerate(((0.2, 0.1), (0.2, -0.1), (-0.2, 0.1), (-0.2, -0.1))):
        body += link_xml(f"thigh{k}", 0.5) + link_xml(f"calf{k}", 0.3, calf)
        body += joint_xml(f"hip{k}", "trunk", f"thigh{k}", xyz=f"{x} {y} 0", extra=_EFF)
        body += joint_xml(f"knee{k}", f"thigh{k}", f"calf{k}", xyz="0 0 -0.2", extra=_EFF)
    d = read_urdf(write_urdf(tmp_path, body))
    found, notes = bases.survey(d)
    knee = {w.joint: w for w in found}["knee0"]
    assert knee.touches is False and "not round on its axis" in notes["knee0"]
    with pytest.raises(errors.UnsupportedBaseError, match="legged base"):
        bases.classify(d)


_EFF = "<limit effort='20' velocity='10'/>"


def test_a_tyre_over_a_hub_with_its_own_cylinder(tmp_path):
    """The hub's small cylinder does not reach the ground; the tyre fixed on it does."""
    body = drive_xml()
    for side in ("wl", "wr"):
        body = body.replace(link_xml(side, 0.5, tyre(0.1)), link_xml(side, 0.3, tyre(0.03)))
        body += link_xml(side + "_tyre", 0.2, tyre(0.1, rpy="0 0 0"))
        body += joint_xml(
            side + "_hub", side, side + "_tyre", kind="fixed", rpy="1.5707963267948966 0 0"
        )
    cls = _classify(write_urdf(tmp_path, body))
    w = cls.of("driven")[0].wheel
    assert w.radius == 0.1 and w.source == "collision cylinder of 'wl_tyre'"
    assert {s.radius for s in w.shapes} == {0.03, 0.1}


def _caster_swivel(tmp_path, extra: str = "") -> str:
    body = drive_xml() + link_xml("fork", 0.1) + link_xml("cw2", 0.1, tyre(0.05))
    body += joint_xml("swivel", "base", "fork", xyz="0.3 0 0", axis="0 0 1", extra=extra)
    body += joint_xml("front_wheel", "fork", "cw2", xyz="-0.02 0 -0.05")
    return body


def test_an_effort_limit_alone_never_makes_a_caster_swivel_steer(tmp_path):
    cls = _classify(write_urdf(tmp_path, _caster_swivel(tmp_path, _EFF)))
    assert cls.kind == "differential" and cls.joints("caster") == ["front_wheel"]
    trans = "<transmission name='t'><joint name='swivel'/><joint name='left_wheel'/>"
    trans += "<joint name='right_wheel'/></transmission>"
    cls = _classify(write_urdf(tmp_path, _caster_swivel(tmp_path, _EFF) + trans))
    assert cls.joints("steered") == ["front_wheel"] and cls.kind == "car-like"


# --------------------------------------------------------------------------- role overrides
def test_roles_override_every_wheel(tmp_path):
    p = write_urdf(tmp_path, _caster_swivel(tmp_path))
    d = read_urdf(p)
    cls = bases.classify(d, roles={"swivel": "steered"})  # the swivel: its wheel steers
    assert cls[0].kind == "car-like" and cls[0].joints("steered") == ["front_wheel"]
    assert "set by roles={'front_wheel': 'steered'}" in cls[0].of("steered")[0].reason
    cls = bases.classify(d, roles={"caster_joint": "none"})[0]
    assert cls.joints("none") == ["caster_joint"] and cls.kind == "differential"
    cls = bases.classify(d, roles={"left_wheel": "passive", "caster_joint": "driven"})[0]
    assert cls.joints("driven") == ["right_wheel", "caster_joint"]


@pytest.mark.parametrize(
    ("roles", "wheels", "match"),
    [
        ({"left_whel": "driven"}, None, r"no joint 'left_whel' .*did you mean 'left_wheel'"),
        ({"left_wheel": "spinning"}, None, r"role 'spinning' for 'left_wheel'; valid: driven"),
        ({"left_wheel": "passive"}, ("left_wheel", "right_wheel"), "'left_wheel' named twice"),
        ({"swivel": "steered"}, ("left_wheel", "right_wheel"), "a differential drive has no"),
        ({"left_wheel": "steered"}, None, "no vertical-axis joint above 'left_wheel'"),
        ({}, ("left_wheel", "left_wheel"), "name two different wheel joints"),
        ({"base_to_nothing": "driven"}, None, "no joint 'base_to_nothing'"),
        ({"swivel": "driven"}, None, "non-horizontal axis .*a steering joint takes steered"),
    ],
)
def test_contradictory_roles_are_refused_in_one_line(tmp_path, roles, wheels, match):
    d = read_urdf(write_urdf(tmp_path, _caster_swivel(tmp_path)))
    with pytest.raises(errors.NhmfError, match=match) as exc:
        bases.classify(d, roles=roles, wheels=wheels)
    assert "\n" not in str(exc.value)


def test_role_texts_parse_and_refuse():
    assert bases.parse_roles(["a=driven", " b = none "]) == {"a": "driven", "b": "none"}
    with pytest.raises(errors.SettingError, match="expected JOINT=ROLE, got 'a'"):
        bases.parse_roles(["a"])
    with pytest.raises(errors.SettingError, match="'a' given twice"):
        bases.parse_roles(["a=driven", "a=none"])


def test_role_on_the_command_line_and_info_exit_status(tmp_path, capsys):
    p = write_urdf(tmp_path, _caster_swivel(tmp_path))
    assert main(["info", str(p), "--role", "swivel=steered"]) == 0
    out = capsys.readouterr().out
    assert "base: car-like" in out and "set by --role front_wheel=steered" in out
    assert main(["info", str(p), "--role", "right_wheel=none"]) == 2  # the user's own roles
    assert "only one driven wheel ('left_wheel')" in capsys.readouterr().err
    assert main(["info", str(p), "--role", "left_wheel"]) == 2
    assert "--role JOINT=ROLE: expected JOINT=ROLE" in capsys.readouterr().err
    lone = write_urdf(tmp_path, drive_xml().replace("<limit effort='5' velocity='10'/>", "", 1))
    assert main(["info", str(lone)]) == 1  # refused by `nhmf run`: status 1, the fix named
    out = capsys.readouterr().out
    assert "base: not usable (only one driven wheel ('right_wheel')" in out
    assert (
        "fix: --wheels left_wheel,right_wheel" in out
        or "fix: --wheels right_wheel,left_wheel" in out
    )


def test_roles_are_stored_in_config_toml_and_repeated(tmp_path, capsys):
    body = drive_xml(effort="") + link_xml("arm", 1.0) + link_xml("hand", 0.2, tyre(0.04))
    body += joint_xml("lift", "base", "arm", kind="fixed", xyz="0.1 0 0.5")
    body += joint_xml("wrist_roll", "arm", "hand", extra=_EFF)
    p = write_urdf(tmp_path, body)
    out = tmp_path / "a"
    argv = ["run", str(p), "--role", "caster_joint=none", "--t-end", "0.5", "--no-figures"]
    assert main([*argv, "--out", str(out)]) == 0
    text = (out / "config.toml").read_text()
    assert '[run.roles]\ncaster_joint = "none"' in text
    assert main(["run", "--config", str(out / "config.toml"), "--out", str(tmp_path / "b")]) == 0
    first, again = (np.load(tmp_path / d / "run.npz")["q"] for d in ("a", "b"))
    np.testing.assert_array_equal(first, again)

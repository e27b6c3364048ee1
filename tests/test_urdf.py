"""Reading URDFs (nhmf.urdf): one reading for nhmf and Pinocchio, resources confined to the
robot's folders, mimic joints, xacro, size."""

from __future__ import annotations

import os
import warnings

import numpy as np
import pytest

from conftest import drive_xml, joint_xml, link_xml, write_urdf
from nhmf import errors, urdf
from nhmf import model as nm
from nhmf.urdf import read_urdf


# --------------------------------------------------------------------------- one reading
@pytest.mark.parametrize(
    "prolog",
    [
        '<!DOCTYPE robot [<!ENTITY m "16.8">]>',
        "<!DOCTYPE robot SYSTEM 'file:///etc/passwd'>",
        '<!DOCTYPE robot [<!ENTITY a "aaaa"><!ENTITY b "&a;&a;&a;">]>',
    ],
)
def test_doctype_and_entities_are_refused(tmp_path, prolog):
    p = tmp_path / "r.urdf"
    p.write_text(f"<?xml version='1.0'?>\n{prolog}\n<robot name='r'>{drive_xml()}</robot>")
    with pytest.raises(errors.UrdfParseError, match="line 2: a DOCTYPE declaration"):
        read_urdf(p)


@pytest.mark.parametrize(
    ("where", "text", "match"),
    [
        ("<origin xyz='0 0.2 0' rpy='0 0 0'/>", "<origin xyz='0 inf 0' rpy='0 0 0'/>", "joint 'left_wheel' origin xyz: expected 3 finite numbers, got '0 inf 0'"),
        ("<origin xyz='0 0.2 0' rpy='0 0 0'/>", "<origin xyz='0 0.2 0' rpy='nan 0 0'/>", "joint 'left_wheel' origin rpy"),
        ("<axis xyz='0 1 0'/>", "<axis xyz='0 1e999 0'/>", "joint 'left_wheel' axis"),
        ("effort='5'", "effort='inf'", "joint 'left_wheel' limit effort: expected a finite number"),
        ("radius='0.1'", "radius='nan'", "link 'wl' cylinder radius"),
    ],
)  # fmt: skip
def test_non_finite_numbers_are_named_before_pinocchio(tmp_path, where, text, match):
    body = drive_xml()
    assert where in body
    with pytest.raises(errors.UrdfStructureError, match=match):
        read_urdf(write_urdf(tmp_path, body.replace(where, text, 1)))


def test_leftover_xacro_substitutions_are_named(tmp_path, monkeypatch):
    monkeypatch.setattr(urdf, "_has_xacro", lambda: False)
    body = drive_xml().replace("xyz='0 0.2 0'", "xyz='$(optenv WHEEL_XYZ 0 0.2 0)'", 1)
    with pytest.raises(
        errors.XacroError, match=r"unexpanded xacro substitution .*expand the file with xacro first"
    ):
        read_urdf(write_urdf(tmp_path, body))


def test_xacro_files_are_expanded(tmp_path):
    pytest.importorskip("xacro")
    text = (
        "<robot name='r' xmlns:xacro='http://www.ros.org/wiki/xacro'>"
        "<xacro:property name='track' value='0.5'/>"
        + drive_xml().replace("xyz='0 0.2 0'", "xyz='0 ${track/2} 0'")
        + "</robot>"
    )
    p = tmp_path / "r.urdf.xacro"
    p.write_text(text)
    d = read_urdf(p)
    assert d.source == p.resolve() and d.path != p.resolve()
    assert d.joint("left_wheel").xyz == (0.0, 0.25, 0.0)
    assert nm.load(p).name == "r"  # Pinocchio reads the expanded file
    # the same substitutions left in a .urdf: expanded too, when xacro is there
    q = tmp_path / "leftover.urdf"
    q.write_text(text)
    assert read_urdf(q).joint("left_wheel").xyz == (0.0, 0.25, 0.0)


def test_info_mass_is_the_body_table_mass(tmp_path, capsys):
    """The same file for nhmf's reader and Pinocchio: the totals agree."""
    from nhmf.cli import main

    p = write_urdf(tmp_path, drive_xml())
    assert main(["info", str(p)]) == 0
    out = capsys.readouterr().out
    total = next(ln for ln in out.splitlines() if "total mass" in ln)
    table = next(ln for ln in out.splitlines() if ln.strip().startswith("total "))
    assert float(total.split("total mass ")[1].split()[0]) == pytest.approx(float(table.split()[1]))


def test_reading_is_linear_in_links(tmp_path):
    """20,000 fixed links (each a child of the base) read and detected (benchmarks time it)."""
    from nhmf import diffdrive as dd

    extra = "".join(
        f"<link name='f{k}'/><joint name='fj{k}' type='fixed'><parent link='base'/>"
        f"<child link='f{k}'/></joint>"
        for k in range(20000)
    )
    d = read_urdf(write_urdf(tmp_path, drive_xml() + extra))
    assert len(d.links) == 20004 and dd.detect(d).wheel_joints == ("left_wheel", "right_wheel")


def test_chains_deeper_than_pinocchio_can_parse_are_refused(tmp_path):
    extra = "".join(
        f"<link name='f{k}'/><joint name='fj{k}' type='fixed'><parent link='{'base' if k == 0 else f'f{k - 1}'}'/>"
        f"<child link='f{k}'/></joint>"
        for k in range(urdf.MAX_DEPTH + 1)
    )
    with pytest.raises(errors.UrdfStructureError, match=r"chain 1001 links deep"):
        read_urdf(write_urdf(tmp_path, drive_xml() + extra))


# --------------------------------------------------------------------------- mimic joints
def _mimic_robot(tmp_path, mult: float = 2.0, off: float = 0.5):
    lim = "<limit effort='1' lower='-3' upper='3' velocity='1'/>"
    body = drive_xml() + link_xml("a", 0.2) + link_xml("b", 0.2)
    body += joint_xml(
        "lead", "base", "a", kind="revolute", axis="0 0 1", xyz="0.1 0 0.3", extra=lim
    )
    body += joint_xml(
        "follow", "base", "b", kind="revolute", axis="0 0 1", xyz="-0.1 0 0.3",
        extra=lim + f"<mimic joint='lead' multiplier='{mult}' offset='{off}'/>",
    )  # fmt: skip
    return write_urdf(tmp_path, body)


def test_a_follower_is_locked_with_its_leader(tmp_path):
    m = nm.load(_mimic_robot(tmp_path), lock={"lead": 1.0}, keep=[])
    assert m.locked["lead"] == 1.0 and m.locked["follow"] == pytest.approx(2.5)
    ref = nm.load(_mimic_robot(tmp_path), lock={"lead": 1.0, "follow": 2.5}, keep=[])
    np.testing.assert_allclose(m.beta, ref.beta, atol=1e-15)  # the mass sits where the follower is


def test_a_follower_cannot_disagree_with_its_leader(tmp_path):
    with pytest.raises(errors.JointError, match=r"'follow' mimics 'lead'.*must be 2.5"):
        nm.load(_mimic_robot(tmp_path), lock={"lead": 1.0, "follow": 0.0})
    with pytest.raises(errors.JointError, match="cannot be kept as a coordinate"):
        nm.load(_mimic_robot(tmp_path), keep=["lead", "follow"])


def test_a_follower_of_a_free_leader_is_held_with_a_warning(tmp_path):
    with pytest.warns(
        errors.UrdfWarning, match=r"'follow' mimics the free joint 'lead'.*held at 0.5"
    ):
        m = nm.load(_mimic_robot(tmp_path), keep=["lead"])
    assert m.coordinate_names == ("x", "y", "theta", "lead") and m.locked["follow"] == 0.5


def test_mimic_of_an_unknown_joint(tmp_path):
    body = drive_xml().replace(
        "<limit effort='5' velocity='10'/></joint>", "<mimic joint='nope'/></joint>", 1
    )
    with pytest.raises(errors.UrdfStructureError, match="'left_wheel' mimics unknown joint 'nope'"):
        read_urdf(write_urdf(tmp_path, body))


# --------------------------------------------------------------------------- resources
def _with_mesh(tmp_path, uri: str, name: str = "r.urdf"):
    mesh = f"<visual><geometry><mesh filename='{uri}'/></geometry></visual>"
    body = drive_xml().replace(link_xml("base", 5.0), link_xml("base", 5.0, mesh))
    return write_urdf(tmp_path, body, name)


@pytest.mark.parametrize(
    "uri",
    [
        "file:///etc/hostname",
        "/etc/hostname",
        "../../../../../../../etc/hostname",
        "package:///etc/hostname",
    ],
)
def test_meshes_outside_the_robot_folders_are_refused(tmp_path, uri):
    (tmp_path / "robot").mkdir()
    p = _with_mesh(tmp_path / "robot", uri)
    with pytest.raises(errors.PackageUriError, match="refused|not found"):
        read_urdf(p).resolve_meshes()


def test_ros_layout_meshes_next_to_the_urdf_folder_resolve(tmp_path):
    (tmp_path / "pkg" / "urdf").mkdir(parents=True)
    (tmp_path / "pkg" / "meshes").mkdir()
    (tmp_path / "pkg" / "meshes" / "base.stl").write_text("solid x\nendsolid x\n")
    p = _with_mesh(tmp_path / "pkg" / "urdf", "../meshes/base.stl")
    assert read_urdf(p).resolve_meshes() == {
        "../meshes/base.stl": (tmp_path / "pkg" / "meshes" / "base.stl").resolve()
    }


def test_a_symlink_out_of_the_robot_folder_is_refused(tmp_path):
    (tmp_path / "robot").mkdir()
    os.symlink("/etc/hostname", tmp_path / "robot" / "base.stl")
    with pytest.raises(errors.ResourceOutsideError, match="outside the robot's folders"):
        read_urdf(_with_mesh(tmp_path / "robot", "base.stl")).resolve_meshes()


def test_package_dirs_and_ros_package_path(tmp_path, monkeypatch):
    share = tmp_path / "share"
    (share / "my_robot" / "meshes").mkdir(parents=True)
    (share / "my_robot" / "meshes" / "b.stl").write_text("solid x\nendsolid x\n")
    (tmp_path / "robot").mkdir()
    d = read_urdf(_with_mesh(tmp_path / "robot", "package://my_robot/meshes/b.stl"))
    with pytest.raises(errors.PackageUriError, match="'my_robot' with package_dirs"):
        d.resolve_meshes()
    assert d.resolve_meshes([str(share)])
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(share))
    assert d.resolve_meshes()
    with pytest.raises(errors.PackageUriError, match="is not a folder"):
        d.resolve_meshes([str(tmp_path / "nope")])


def _collada(texture: str) -> str:
    return (
        "<?xml version='1.0'?><COLLADA xmlns='http://www.collada.org/2005/11/COLLADASchema' "
        "version='1.4.1'><library_images><image id='t'><init_from>"
        f"{texture}</init_from></image></library_images></COLLADA>"
    )


@pytest.mark.parametrize(
    "texture", ["/etc/shadow", "../../../../../../etc/shadow", "file:///etc/shadow"]
)
def test_collada_textures_outside_are_refused_before_export(tmp_path, texture):
    (tmp_path / "robot").mkdir()
    (tmp_path / "robot" / "m.dae").write_text(_collada(texture))
    d = read_urdf(_with_mesh(tmp_path / "robot", "m.dae"))
    with pytest.raises(errors.ResourceOutsideError, match="texture .*shadow.*refused"):
        d.resolve_meshes()


def test_collada_textures_inside_resolve(tmp_path):
    (tmp_path / "robot").mkdir()
    (tmp_path / "robot" / "m.dae").write_text(_collada("tex.png"))
    d = read_urdf(_with_mesh(tmp_path / "robot", "m.dae"))
    with pytest.raises(errors.PackageUriError, match="texture 'tex.png' of mesh 'm.dae' not found"):
        d.resolve_meshes()
    (tmp_path / "robot" / "tex.png").write_bytes(b"\x89PNG")
    assert d.resolve_meshes()


def test_resolved_copy_has_absolute_mesh_paths(tmp_path):
    (tmp_path / "pkg" / "urdf").mkdir(parents=True)
    (tmp_path / "pkg" / "meshes").mkdir()
    (tmp_path / "pkg" / "meshes" / "base.stl").write_text("solid x\nendsolid x\n")
    d = read_urdf(_with_mesh(tmp_path / "pkg" / "urdf", "../meshes/base.stl"))
    copy = d.with_resolved_meshes()
    assert str((tmp_path / "pkg" / "meshes" / "base.stl").resolve()) in copy.read_text()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert read_urdf(copy).joint("left_wheel").xyz == (0.0, 0.2, 0.0)


# --------------------------------------------------------------------------- xacro arguments
def _xacro_drive(tmp_path):
    pytest.importorskip("xacro")
    text = (
        "<robot name='r' xmlns:xacro='http://www.ros.org/wiki/xacro'>"
        "<xacro:arg name='track' default='0.4'/>"
        + drive_xml().replace("xyz='0 0.2 0'", "xyz='0 ${$(arg track)/2} 0'")
        + "</robot>"
    )
    p = tmp_path / "r.urdf.xacro"
    p.write_text(text)
    return p


def test_xacro_arguments_reach_the_file_and_unknown_ones_are_refused(tmp_path, capsys):
    from nhmf.cli import main

    p = _xacro_drive(tmp_path)
    assert read_urdf(p).joint("left_wheel").xyz == (0.0, 0.2, 0.0)
    assert read_urdf(p, xacro_args={"track": "0.6"}).joint("left_wheel").xyz == (0.0, 0.3, 0.0)
    with pytest.raises(errors.XacroError, match=r"wdith: the file declares no such .*track"):
        read_urdf(p, xacro_args={"wdith": "1"})
    assert main(["info", str(p), "--xacro-arg", "track:=0.8", "--base-only"]) == 0
    assert "track 0.6 m" in capsys.readouterr().out  # left wheel at y = 0.4, right at -0.2
    assert main(["info", str(p), "--xacro-arg", "track=0.8"]) == 2
    assert "expected NAME:=VALUE, got 'track=0.8'" in capsys.readouterr().err
    q = write_urdf(tmp_path, drive_xml())
    with pytest.raises(errors.XacroError, match="applies to .xacro files"):
        read_urdf(q, xacro_args={"track": "1"})
    assert urdf.parse_xacro_args(["a:=1", "b:=x:=y"]) == {"a": "1", "b": "x:=y"}


def test_messages_name_the_file_the_user_gave_not_the_expansion(tmp_path, capsys):
    from nhmf.bases import classify

    p = _xacro_drive(tmp_path)
    text = p.read_text().replace("<limit effort='5' velocity='10'/>", "", 1)
    p.write_text(text)
    d = read_urdf(p)
    with pytest.raises(errors.NhmfError) as exc:
        classify(d)
    assert str(exc.value).startswith(f"{p.resolve()}: only one driven wheel")
    assert "nhmf-urdf-" not in str(exc.value)


def test_a_link_and_a_joint_of_one_name_is_one_line(tmp_path, capsys):
    from nhmf.cli import main

    body = drive_xml().replace("'wl'", "'left_wheel'")  # the link now shares the joint's name
    p = write_urdf(tmp_path, body)
    assert read_urdf(p).link("left_wheel").name == "left_wheel"  # legal URDF: read
    with pytest.raises(errors.UrdfStructureError, match="share the name 'left_wheel'"):
        nm.load(p)
    assert main(["run", str(p), "--t-end", "1", "--no-figures", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err and str(p) in err

"""Bad input: every failure is an NhmfError with a message naming the problem."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from nhmf import errors
from nhmf import model as nm
from nhmf.urdf import read_urdf

GOOD_LINK = """<link name="{name}"><inertial><mass value="1"/>
<inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>"""


def write(tmp_path: Path, body: str, name: str = "r.urdf") -> Path:
    p = tmp_path / name
    p.write_text(body)
    return p


def test_missing_file(tmp_path):
    with pytest.raises(errors.RobotFileNotFoundError, match="nope.urdf"):
        nm.load(tmp_path / "nope.urdf")
    with pytest.raises(FileNotFoundError):  # also the built-in type
        nm.load(tmp_path / "nope.urdf")


def test_malformed_xml(tmp_path):
    p = write(tmp_path, "<robot name='r'><link name='a'></robot>")
    with pytest.raises(errors.UrdfParseError, match="malformed XML.*line 1"):
        nm.load(p)


def test_not_a_robot(tmp_path):
    with pytest.raises(errors.UrdfStructureError, match="expected <robot>"):
        read_urdf(write(tmp_path, "<model/>"))


def test_no_links(tmp_path):
    with pytest.raises(errors.UrdfStructureError, match="no <link>"):
        nm.load(write(tmp_path, "<robot name='r'/>"))


def test_several_roots(tmp_path):
    body = "<robot name='r'>" + GOOD_LINK.format(name="a") + GOOD_LINK.format(name="b") + "</robot>"
    with pytest.raises(
        errors.UrdfStructureError, match=r"exactly one root link, found 2: \['a', 'b'\]"
    ):
        nm.load(write(tmp_path, body))


def test_joint_to_unknown_link(tmp_path):
    body = (
        "<robot name='r'>"
        + GOOD_LINK.format(name="a")
        + "<joint name='j' type='fixed'><parent link='a'/><child link='zz'/></joint></robot>"
    )
    with pytest.raises(errors.UrdfStructureError, match="unknown link 'zz'"):
        nm.load(write(tmp_path, body))


@pytest.mark.parametrize(
    ("inertial", "match"),
    [
        (
            '<mass value="-1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/>',
            "mass must be positive",
        ),
        (
            '<mass value="0"/><inertia ixx="1" iyy="-1" izz="1" ixy="0" ixz="0" iyz="0"/>',
            "mass 0 and an indefinite inertia",
        ),
        (
            '<mass value="1"/><inertia ixx="1" iyy="-1" izz="1" ixy="0" ixz="0" iyz="0"/>',
            "positive semi-definite",
        ),
        (
            '<mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="5" ixz="0" iyz="0"/>',
            "positive semi-definite",
        ),
        ('<mass value="nan"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/>', "finite"),
    ],
)
def test_non_physical_inertia(tmp_path, inertial, match):
    body = f"<robot name='r'><link name='base'><inertial>{inertial}</inertial></link></robot>"
    with pytest.raises(errors.NonPhysicalInertiaError, match=f"link 'base': .*{match}"):
        nm.load(write(tmp_path, body))


def test_mass_zero_with_inertia_is_read_as_pinocchio_reads_it(tmp_path):
    body = (
        "<robot name='r'><link name='base'><inertial><mass value='2'/><inertia ixx='1' iyy='1' "
        "izz='1' ixy='0' ixz='0' iyz='0'/></inertial></link><link name='b'><inertial><mass "
        "value='0'/><inertia ixx='0.3' iyy='0.3' izz='0.3' ixy='0' ixz='0' iyz='0'/></inertial></link><joint name='j' type='fixed'><parent link='base'/>"
        "<child link='b'/></joint></robot>"
    )
    with pytest.warns(errors.UrdfWarning, match="link 'b' has mass 0 but a rotational inertia"):
        m = nm.load(write(tmp_path, body))
    assert m.D([0.0, 0.0, 0.0])[2, 2] == pytest.approx(1.0 + 0.3)


def test_inertia_needs_all_six_attributes(tmp_path):
    """urdfdom drops an <inertial> with a missing attribute: nhmf refuses it instead."""
    body = (
        "<robot name='r'><link name='base'><inertial><mass value='2'/><inertia ixx='1' iyy='1' "
        "izz='1'/></inertial></link></robot>"
    )
    with pytest.raises(
        errors.UrdfStructureError, match="link 'base' inertia: missing ixy, ixz, iyz"
    ):
        read_urdf(write(tmp_path, body))


def test_massless_robot_is_rejected(tmp_path):
    with pytest.raises(errors.UrdfStructureError, match="D\\(q\\) is singular"):
        nm.load(write(tmp_path, "<robot name='r'><link name='base'/></robot>"))


def test_unknown_joint_to_lock():
    with pytest.raises(
        errors.UnknownJointError, match="unknown joint 'elbow'.*wheel_left_joint"
    ) as ei:
        nm.load("diffdrive", lock=["elbow"])
    assert ei.value.name == "elbow" and "wheel_right_joint" in ei.value.valid
    with pytest.raises(errors.UnknownJointError):
        nm.load("diffdrive", keep=["elbow"])
    with pytest.raises(errors.JointError, match="string"):
        nm.load("diffdrive", lock="wheel_left_joint")  # type: ignore[arg-type]


@pytest.mark.parametrize("method", ["D", "G"])
def test_wrong_shape_q(trolley, method):
    with pytest.raises(errors.ShapeError, match=r"q must have shape \(3,\), got \(4,\)") as ei:
        getattr(trolley, method)(np.zeros(4))
    assert ei.value.expected == (3,) and ei.value.got == (4,)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_q_and_qdot(trolley, bad):
    with pytest.raises(errors.NonFiniteError, match="q must be finite"):
        trolley.D([0.0, bad, 0.0])
    with pytest.raises(errors.NonFiniteError, match="qdot must be finite"):
        trolley.C(np.zeros(3), [bad, 0.0, 0.0])
    with pytest.raises(ValueError):  # also the built-in type
        trolley.Phi(np.zeros(3), np.zeros(3), [0.0, 0.0, bad], np.zeros(3))


def test_wrong_shape_qdot_and_regressor_args(trolley):
    with pytest.raises(errors.ShapeError, match="qdot"):
        trolley.C(np.zeros(3), np.zeros((3, 1)))
    with pytest.raises(errors.ShapeError, match="a_r"):
        trolley.Phi(np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(2))
    with pytest.raises(errors.ShapeError, match="beta"):
        trolley.with_parameters(np.zeros(3))


def test_unsupported_joint_must_be_locked(tmp_path):
    body = (
        "<robot name='r'>"
        + GOOD_LINK.format(name="a")
        + GOOD_LINK.format(name="b")
        + "<joint name='free' type='floating'><parent link='a'/><child link='b'/></joint></robot>"
    )
    p = write(tmp_path, body)
    with pytest.raises(errors.UnsupportedJointError, match="'free'.*lock it"):
        nm.load(p)
    assert nm.load(p, lock=["free"]).n == 3


def test_disconnected_loop_is_rejected(tmp_path):
    body = (
        "<robot name='r'>"
        + GOOD_LINK.format(name="a")
        + GOOD_LINK.format(name="b")
        + GOOD_LINK.format(name="c")
        + "<joint name='j1' type='fixed'><parent link='b'/><child link='c'/></joint>"
        + "<joint name='j2' type='fixed'><parent link='c'/><child link='b'/></joint></robot>"
    )
    with pytest.raises(
        errors.UrdfStructureError, match=r"not connected to the root 'a'.*\['b', 'c'\]"
    ):
        read_urdf(write(tmp_path, body))


@pytest.mark.parametrize(
    ("snippet", "match"),
    [
        (
            "<link name='a'><inertial><mass value='1'/><inertia ixx='abc' iyy='1' izz='1' ixy='0' ixz='0' iyz='0'/></inertial></link>",
            "link 'a' inertia ixx: expected a number, got 'abc'",
        ),
        (
            "<link name='a'><collision><geometry><cylinder radius='r1' length='1'/></geometry></collision></link>",
            "link 'a' cylinder radius: expected a number, got 'r1'",
        ),
    ],
)
def test_non_numeric_attributes_name_the_place(tmp_path, snippet, match):
    with pytest.raises(errors.UrdfStructureError, match=match):
        read_urdf(write(tmp_path, f"<robot name='r'>{snippet}</robot>"))


def test_non_numeric_effort(tmp_path):
    body = (
        "<robot name='r'>"
        + GOOD_LINK.format(name="a")
        + GOOD_LINK.format(name="b")
        + "<joint name='j' type='continuous'><parent link='a'/><child link='b'/><axis xyz='0 1 0'/>"
        + "<limit effort='lots'/></joint></robot>"
    )
    with pytest.raises(
        errors.UrdfStructureError, match="joint 'j' limit effort: expected a number"
    ):
        read_urdf(write(tmp_path, body))


def test_with_parameters_rejects_non_physical_bodies(trolley):
    beta = trolley.beta.copy()
    bad_mass = beta.copy()
    bad_mass[0] = -1.0
    with pytest.raises(errors.SettingError, match="body 'base_link': mass -1"):
        trolley.with_parameters(bad_mass)
    massless_but_not = beta.copy()
    massless_but_not[0] = 0.0
    with pytest.raises(errors.SettingError, match="all ten parameters zero"):
        trolley.with_parameters(massless_but_not, require_pd=False)
    bad_inertia = beta.copy()
    bad_inertia[9] = -5.0
    with pytest.raises(errors.SettingError, match="not positive semi-definite"):
        trolley.with_parameters(bad_inertia, require_pd=False)

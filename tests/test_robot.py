"""The robot read once (:mod:`nhmf.robot`): one object for every command and plant."""

from __future__ import annotations

import shutil
import warnings

import numpy as np
import pytest

from nhmf import errors, robot, run, urdf
from nhmf.cli import main

T_END = 0.2


@pytest.fixture(scope="module")
def tiago():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", errors.UrdfWarning)
        return robot.read_robot("tiago")


def test_the_robot_holds_one_model_for_every_setup(tiago):
    a = tiago.setup("circle", t_end=T_END)
    b = tiago.setup("lane-change", t_end=T_END)
    assert a.model is b.model is tiago.model
    assert a.constraints is tiago.constraints and a.geometry is tiago.geometry
    assert a.chained.chart.startswith("all headings") and "|psi| < pi/2" in b.chained.chart
    assert tiago.kind == "differential" and tiago.path.name == "tiago.urdf"
    assert len(tiago.sha256) == 64 and tiago.given == "tiago"


def test_the_start_is_the_desired_pose_plus_the_offset_moving_on_the_path(tiago):
    setup = tiago.setup("circle", t_end=T_END)
    off = np.array([0.05, -0.1, 0.2])
    q0, qdot0 = setup.start(off)
    des0 = setup.trajectory.at(0.0)
    np.testing.assert_array_equal(q0[:3], des0.q + off)
    # moving with the desired chained velocity, and so on the constraint: J q̇ = 0
    J = tiago.constraints.J(q0)
    assert np.abs(J @ qdot0).max() < 1e-12 * max(1.0, np.abs(qdot0).max())
    assert np.abs(qdot0).max() > 0.1
    with pytest.raises(errors.ShapeError, match="offset"):
        setup.start([0.0, 0.1])


def test_a_robot_read_once_gives_the_results_of_a_name(tiago):
    by_name = run.simulate_urdf_base("tiago", t_end=T_END)
    by_robot = run.simulate_urdf_base(tiago, t_end=T_END)
    np.testing.assert_array_equal(by_name.q, by_robot.q)
    np.testing.assert_array_equal(by_name.tau, by_robot.tau)
    assert by_robot.meta["robot_sha256"] == tiago.sha256


def test_a_robot_read_once_refuses_other_reading_options(tiago):
    with pytest.raises(errors.SettingError, match="read with its own options; drop wheel_model"):
        run.simulate_urdf_base(tiago, wheel_model="full", t_end=T_END)
    with pytest.raises(errors.SettingError, match="drop track_scale"):
        run.build_urdf_base(tiago, track_scale=2.0)


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"wheel_model": "rigid"}, "wheel model must be one of massless, full; got 'rigid'"),
        ({"track_scale": 0.0}, "track_scale must be > 0"),
        ({"wheel_radius": float("nan")}, "wheel_radius"),
        ({"wheel_radius": {"wheel_left_joint": -0.1}}, r"wheel_radius\['wheel_left_joint'\]"),
        ({"wheels": ("a", "b", "c")}, "names two joints"),
        ({"lock": {"torso_lift_joint": "high"}}, "lock"),
    ],
)
def test_bad_options_are_refused_in_one_line_before_reading(kw, match, monkeypatch):
    def no_read(*a, **k):  # pragma: no cover - the point: never reached
        raise AssertionError("the file was read before the options were checked")

    monkeypatch.setattr(urdf, "read_urdf", no_read)
    with pytest.raises(errors.NhmfError, match=match) as info:
        robot.read_robot("tiago", **kw)
    assert "\n" not in str(info.value)


def test_nhmf_run_parses_the_file_once(tmp_path, monkeypatch):
    calls = []
    real = urdf.read_urdf

    def counted(path, *a, **k):
        calls.append(str(path))
        return real(path, *a, **k)

    from nhmf import model

    monkeypatch.setattr(urdf, "read_urdf", counted)  # every reader of the file, counted
    monkeypatch.setattr(model, "read_urdf", counted)
    argv = ["run", "tiago", "--t-end", "0.05", "--no-figures", "--out", str(tmp_path / "o")]
    assert main(argv) == 0
    assert len(calls) == 1, calls


def test_a_run_config_finds_its_robot_from_any_folder_and_refuses_a_changed_file(
    tmp_path, monkeypatch, capsys
):
    here, elsewhere = tmp_path / "here", tmp_path / "elsewhere"
    here.mkdir()
    elsewhere.mkdir()
    shutil.copy(_bundled(), here)
    monkeypatch.chdir(here)
    argv = ["run", "diffdrive.urdf", "--t-end", "0.05", "--no-figures", "--out", "first"]
    assert main(argv) == 0
    cfg = here / "first" / "config.toml"
    text = cfg.read_text()
    assert "robot_path" in text and "robot_sha256" in text
    first = np.load(here / "first" / "run.npz")["q"]
    monkeypatch.chdir(elsewhere)  # "diffdrive.urdf" names no file here: robot_path does
    assert main(["run", "--config", str(cfg), "--out", "again", "--no-figures"]) == 0
    np.testing.assert_array_equal(np.load(elsewhere / "again" / "run.npz")["q"], first)
    with open(here / "diffdrive.urdf", "a") as f:
        f.write("<!-- edited -->\n")
    capsys.readouterr()
    assert main(["run", "--config", str(cfg), "--out", "third", "--no-figures"]) == 2
    err = capsys.readouterr().err
    assert "missing or changed since the run" in err and err.count("\n") == 1
    assert not (elsewhere / "third").exists()


def _bundled():
    from nhmf.robots import bundled

    return bundled()["diffdrive"]


def test_a_car_like_path_is_checked_on_the_whole_horizon():
    """A URDF car's desired path leaving the chart |psi| < pi/2 anywhere on the horizon is
    refused before any work, naming the first time (issue #25, as the built-in car)."""
    car = robot.read_robot("pybullet_data:racecar")
    setup = car.setup("lane-change", t_end=5.0)
    grid = np.linspace(0.0, 4.0, 5)
    q_d = [np.array([t, 0.0, 0.0, 0.0]) for t in grid]
    robot._chart_check(setup.chained, grid, q_d, car.model.n, "the test path")  # inside
    q_d[3] = np.array([3.0, 0.0, 1.6, 0.0])  # heading past pi/2 at t = 3 s
    with pytest.raises(errors.ChartError, match=r"the test path leaves the chart .* t = 3 s"):
        robot._chart_check(setup.chained, grid, q_d, car.model.n, "the test path")

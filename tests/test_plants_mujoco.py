"""nhmf.plants.mujoco: the robot in MuJoCo, read in nhmf's coordinates, the loop closed on it.

Checks are identities and cross-checks against nhmf's own plant: the contact forces of a
robot at rest carry its weight, the measured λ follows nhmf's constraint force on the same
scenario, J(q) of the MuJoCo side equals the constraints' own, settings and inputs are
refused before any work.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from nhmf.errors import (
    MissingExtraError,
    NhmfError,
    SettingError,
    UnsupportedBaseError,
    UrdfError,
)
from nhmf.plants.mujoco import MujocoSettings, _import_mujoco, _repair_inertia

ROOT = Path(__file__).resolve().parents[1]
G = 9.81


# ------------------------------------------------------------------ settings (no MuJoCo)
@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"friction": 0.0}, "friction"),
        ({"friction": 50.0}, "friction must be in"),
        ({"friction": float("nan")}, "friction"),
        ({"timestep": 0.1}, "timestep"),
        ({"timestep": -1e-3}, "timestep"),
        ({"solver": "newton"}, "Newton, CG, PGS"),
        ({"integrator": "rk45"}, "implicitfast"),
        ({"cone": "round"}, "elliptic, pyramidal"),
        ({"base": "fixed"}, "auto, free, upright"),
        ({"wheel_contact": "mesh"}, "point, urdf"),
        ({"solref": (0.001, 1.0)}, "at least 2 x timestep"),
        ({"solref": (0.02,)}, "solref"),
        ({"solimp": (0.9, 1.2, 0.001, 0.5, 2.0)}, "solimp"),
        ({"settle": -1.0}, "settle"),
        ({"arm_dynamics": "model"}, "arm_dynamics must be one of urdf, none"),
    ],
)
def test_settings_refuse_bad_values_naming_them(kwargs, words):
    with pytest.raises(NhmfError, match=words) as exc:
        MujocoSettings(**kwargs)
    assert isinstance(exc.value, ValueError)


def test_settings_are_frozen_keyword_only_and_json_ready():
    s = MujocoSettings(friction=0.5, solref=[0.04, 1])
    assert s.solref == (0.04, 1.0) and s.friction == 0.5
    with pytest.raises(AttributeError):
        s.friction = 2.0  # type: ignore[misc]
    assert MujocoSettings(**s.as_dict()) == s
    json.dumps(s.as_dict())


def test_settings_speak_the_command_line_there():
    from nhmf import errors

    token = errors.SURFACE.set("cli")
    try:
        with pytest.raises(SettingError, match="--friction must be in"):
            MujocoSettings(friction=20.0)
    finally:
        errors.SURFACE.reset(token)


def test_missing_mujoco_is_one_clear_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco", None)
    with pytest.raises(MissingExtraError, match=r"pip install 'nhmf\[mujoco\]'"):
        _import_mujoco()


def test_cli_refuses_mujoco_options_without_the_plant_and_bad_ones_before_running(
    monkeypatch, capsys, tmp_path
):
    from nhmf import run
    from nhmf.cli import main

    def fail(*_a, **_kw):
        raise AssertionError("simulated although the command line was wrong")

    monkeypatch.setattr(run, "simulate_urdf_base", fail)
    out = ["--out", str(tmp_path / "o")]
    assert main(["run", "diffdrive", "--friction", "0.5", *out]) == 2
    assert "--friction apply to --plant mujoco only" in capsys.readouterr().err
    pytest.importorskip("mujoco")
    import nhmf.plants.mujoco as pmj

    monkeypatch.setattr(pmj, "simulate_mujoco", fail)
    for extra, words in (
        (["--friction", "20"], "--friction must be in"),
        (["--mj-timestep", "0.5"], "--mj-timestep (MuJoCo's step) must be in"),
        (["--integrator", "rk4"], "--integrator rk4 do not apply to --plant mujoco"),
        (["--mj-timestep", "0.0003"], "whole number of --mj-timestep"),
    ):
        assert main(["run", "diffdrive", "--plant", "mujoco", *extra, *out]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and words in err[0], err


def test_inertia_repair_only_touches_what_mujoco_refuses():
    import xml.etree.ElementTree as ET

    ok = ET.fromstring('<inertia ixx="1" iyy="2" izz="2.5" ixy="0" ixz="0" iyz="0"/>')
    assert not _repair_inertia(ok)
    # tiago's antenna: indefinite
    bad = ET.fromstring(
        '<inertia ixx="2.371e-8" ixy="6.119e-8" ixz="1.179e-8" iyy="2.833e-8" '
        'iyz="7.74e-9" izz="3.849e-8"/>'
    )
    assert _repair_inertia(bad)
    keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    xx, xy, xz, yy, yz, zz = (float(bad.get(k)) for k in keys)
    w = np.linalg.eigvalsh(np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]))
    assert w.min() > 0 and w[0] + w[1] >= w[2]


# ------------------------------------------------------------------ plants (MuJoCo)
@pytest.fixture(scope="module")
def mj():
    return pytest.importorskip("mujoco")


@pytest.fixture(scope="module")
def diffdrive_parts(mj):
    from nhmf import run

    return run.build_urdf_base("diffdrive", "circle", t_end=2.0)


@pytest.fixture(scope="module")
def diffdrive_plant(diffdrive_parts):
    from nhmf.plants.mujoco import plant_for_base

    return plant_for_base(diffdrive_parts)


def test_diffdrive_in_mujoco_has_a_free_base_and_two_wheel_joints(diffdrive_plant, mj):
    p = diffdrive_plant
    m = p.model
    assert p.base == "free"  # the caster ball touches the ground
    assert m.njnt == 3 and m.nv == 8 and m.nu == 2
    assert m.jnt_type[0] == mj.mjtJoint.mjJNT_FREE
    names = [mj.mj_id2name(m, mj.mjtObj.mjOBJ_JOINT, i) for i in range(m.njnt)]
    assert names[1:] == ["wheel_left_joint", "wheel_right_joint"]
    # the bodies of nhmf's model, with its masses: 6 + 2 x 0.4 + 0.1 kg
    assert m.body_subtreemass[1] == pytest.approx(6.9)


@pytest.mark.parametrize("seed", range(4))
def test_the_mujoco_side_constraint_rows_are_the_constraints_own(diffdrive_plant, seed):
    q = np.random.default_rng(seed).uniform(-3, 3, 5)
    J = diffdrive_plant.constraints.J(q)
    np.testing.assert_allclose(diffdrive_plant.J(q), J, atol=1e-14)


def test_state_reads_back_the_state_it_was_reset_to(diffdrive_plant):
    p = diffdrive_plant
    q = np.array([0.3, -0.2, 2.9])
    qdot = np.array([-0.1, 0.05, 0.4])
    p.reset(q, qdot)
    q2, qd2, qf, qdf = p.state()
    np.testing.assert_allclose(q2, q, atol=1e-12)
    np.testing.assert_allclose(qd2[:3], qdot, atol=1e-9)
    # the wheels spin as rolling needs: both rolling rows vanish, the lateral one is J q̇
    slip = p.slip(qf, qdf)
    np.testing.assert_allclose(slip[1:], 0.0, atol=1e-9)
    np.testing.assert_allclose(slip[0], p.J(qf)[0, :3] @ qdot, atol=1e-12)


def test_at_rest_the_contacts_carry_the_weight_and_push_no_sideways(diffdrive_plant):
    p = diffdrive_plant
    p.reset(np.array([1.0, 2.0, 0.7]), np.zeros(3))
    _, _, qf, _ = p.state()
    J = p.J(qf)
    meas = p.step([0.0, 0.0], 200, J)
    weight = p.model.body_subtreemass[1] * -p.model.opt.gravity[2]
    assert weight == pytest.approx(6.9 * G)
    assert meas.normal == pytest.approx(weight, rel=1e-4)
    assert abs(meas.lam[0]) < 1e-6 * weight
    assert meas.contacts >= 2  # each wheel touches the ground
    _, qd, qf, qdf = p.state()
    assert np.max(np.abs(qd)) < 1e-4 and np.max(np.abs(p.slip(qf, qdf))) < 1e-4


def test_a_wheel_torque_shows_up_as_a_forward_contact_force(diffdrive_plant):
    """With both wheels pushing forward the rolling rows' λ (the ground's forward force on
    each wheel) is positive and about τ/r while the base accelerates slowly."""
    p = diffdrive_plant
    p.reset(np.zeros(3), np.zeros(3))
    p.constraints_m_used = 3
    try:
        _, _, qf, _ = p.state()
        meas = p.step([0.5, 0.5], 20, p.J(qf))
    finally:
        p.constraints_m_used = 1
    forward = meas.lam[1:]
    assert np.all(forward > 0)
    np.testing.assert_allclose(forward, 0.5 / 0.08, rtol=0.1)


@pytest.fixture(scope="module")
def circle_runs(mj):
    from nhmf import run
    from nhmf.plants.mujoco import simulate_mujoco

    kw = {"t_end": 2.0}
    return simulate_mujoco("diffdrive", "circle", **kw), run.simulate_urdf_base(
        "diffdrive", "circle", **kw
    )


def test_lambda_measured_on_mujoco_follows_nhmfs_constraint_force(circle_runs):
    mjr, native = circle_runs
    assert mjr.meta["plant"] == "mujoco" and mjr.lambda_.shape == native.lambda_.shape
    tail = mjr.t >= 0.5
    diff = mjr.lambda_[tail, 0] - native.lambda_[tail, 0]
    scale = np.sqrt(np.mean(native.lambda_[tail, 0] ** 2))
    assert scale > 0.3  # the circle needs a lateral force
    assert np.sqrt(np.mean(diff**2)) < 0.05 * scale


def test_the_mujoco_loop_tracks_like_nhmfs_with_small_slip(circle_runs):
    from nhmf.plants.mujoco import comparison, series

    mjr, native = circle_runs
    e = np.linalg.norm(mjr.q[:, :2] - mjr.q_d[:, :2], axis=1)
    assert e[-1] < 0.8 * e.max()  # past its transient peak, converging
    en = np.linalg.norm(native.q[:, :2] - native.q_d[:, :2], axis=1)
    assert abs(e[-1] - en[-1]) < 0.1 * en[-1]
    slip = series(mjr)["slip"]
    assert slip.shape == (len(mjr.t), 3)
    assert 0 < np.max(np.abs(slip[mjr.t > 0.5, 0])) < 1e-2  # it slips, a little
    c = comparison(native, mjr)
    assert c["lambda_rms_difference"] < 0.05 and c["final_error_mujoco"] == pytest.approx(e[-1])


def test_mujoco_results_have_the_native_format(circle_runs, tmp_path):
    mjr, native = circle_runs
    a, b = mjr.to_dict(), native.to_dict()
    assert set(a) == set(b)
    for k in b:
        if k != "meta":
            assert np.shape(a[k]) == np.shape(b[k]), k
    path = mjr.write_json(tmp_path / "run.json")
    back = json.loads(path.read_text())
    from nhmf.viz import robot_of  # Meshcat playback finds the model as for a native run

    assert robot_of(mjr).n == mjr.q.shape[1]
    assert back["meta"]["mujoco"]["settings"]["friction"] == 1.0
    assert len(back["meta"]["mujoco"]["slip"]) == len(mjr.t)


def test_overlay_figure_is_written(circle_runs, tmp_path):
    pytest.importorskip("matplotlib")
    from nhmf.plants.mujoco import overlay_figure

    mjr, native = circle_runs
    written = overlay_figure(native, mjr, tmp_path / "plants_overlay")
    assert [p.suffix for p in written] == [".png"]  # PNG by default, as every figure
    written = overlay_figure(native, mjr, tmp_path / "both", formats=("png", "svg"))
    assert [p.suffix for p in written] == [".png", ".svg"]
    assert all(p.stat().st_size > 1000 for p in written)


def test_less_friction_more_slip(mj):
    from nhmf.plants.mujoco import series, simulate_mujoco

    peaks = []
    for mu in (1.0, 0.05):
        r = simulate_mujoco(
            "diffdrive", "circle", t_end=0.5, settings=MujocoSettings(friction=mu, settle=0.1)
        )
        peaks.append(np.max(np.abs(series(r)["slip"][:, 0])))
    assert peaks[1] > 3 * peaks[0]


def test_the_trolley_is_built_from_its_urdf_upright(mj):
    from nhmf import systems
    from nhmf.plants.mujoco import plant_for_trolley

    p = plant_for_trolley()
    assert p.base == "upright"  # nothing but its two wheels touches the ground
    # its lateral row is the paper's J = [cos θ, sin θ, 0] up to the sense (left of
    # forward = body −x), which the loop takes from the paper's J
    q = np.array([0.1, 0.2, 0.7])
    J = systems.get("trolley").constraints.J(q)
    np.testing.assert_allclose(p.J(np.r_[q, 0.0, 0.0])[0, :3], -J[0], atol=1e-12)
    assert p.model.nu == 2 and p.model.nv == 6
    p.reset(np.array([3.0, 0.0, 0.5]), np.zeros(3))
    q, *_ = p.state()
    np.testing.assert_allclose(q, [3.0, 0.0, 0.5], atol=1e-9)
    _, _, qf, _ = p.state()
    meas = p.step([0.0, 0.0], 50, p.J(qf))
    assert meas.normal == pytest.approx(p.model.body_subtreemass[1] * G, rel=1e-3)


# ------------------------------------------------------------------ bad URDFs
def _diffdrive_text() -> str:
    return (ROOT / "robots" / "diffdrive.urdf").read_text()


def _plant_of(path):
    from nhmf import run
    from nhmf.plants.mujoco import plant_for_base

    return plant_for_base(run.build_urdf_base(str(path), "circle", t_end=2.0))


def test_a_mesh_mujoco_cannot_read_is_one_line(mj, tmp_path):
    (tmp_path / "broken.3ds").write_text("not a mesh")
    text = _diffdrive_text().replace(
        '<collision>\n      <geometry><sphere radius="0.03"/></geometry>',
        '<collision>\n      <geometry><mesh filename="broken.3ds"/></geometry>',
    )
    assert "broken.3ds" in text
    path = tmp_path / "dd.urdf"
    path.write_text(text)
    with pytest.raises(UrdfError, match="MuJoCo reads STL, OBJ and MSH meshes only") as exc:
        _plant_of(path)
    assert "\n" not in str(exc.value)


def test_a_root_mujoco_takes_for_its_world_is_refused(mj, tmp_path):
    text = _diffdrive_text().replace('"base_link"', '"world"')
    path = tmp_path / "world_root.urdf"
    path.write_text(text)
    with pytest.raises(UnsupportedBaseError, match="give the base its own root link"):
        _plant_of(path)


# ------------------------------------------------------------------ sweeps
@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"system": "paper", "plant": "mujoco"}, "sweeps URDF differential drives"),
        ({"plant": "bullet"}, "nhmf, mujoco"),
        ({"plant": "mujoco", "friction": (1.0, 0.1)}, "lowest 1 > highest 0.1"),
        ({"plant": "mujoco", "friction": (0.0, 1.0)}, "friction"),
        ({"plant": "mujoco", "friction": (0.1, 20.0)}, "friction must be in"),
        ({"plant": "mujoco", "scale": (0.8, 1.2)}, "scale applies to plant='nhmf'"),
        ({"plant": "mujoco", "dt": 1.5e-3}, "whole number of MuJoCo timesteps"),
    ],
)
def test_sweep_spec_refuses_bad_mujoco_settings(kwargs, words):
    from nhmf.sweep import SweepSpec

    kw = {"system": "diffdrive", **kwargs}
    with pytest.raises(NhmfError, match=words):
        SweepSpec(**kw)


def test_a_mujoco_sweep_samples_frictions_geometrically_with_the_urdfs_parameters(mj):
    from nhmf.sweep import SweepSpec, _cached_problem, iter_samples

    spec = SweepSpec(system="diffdrive", plant="mujoco", samples=3, friction=(0.1, 1.6))
    got = list(iter_samples(spec))
    mus = [d["friction"] for _, d in got]
    np.testing.assert_allclose(mus, [0.1, 0.4, 1.6])
    beta = _cached_problem(spec).model.beta
    for b, _ in got:
        np.testing.assert_array_equal(b, beta)


def test_cli_sweep_on_mujoco_writes_a_row_per_friction(mj, tmp_path, capsys):
    import csv

    from nhmf.cli import main

    out = tmp_path / "sw"
    argv = ["sweep", "diffdrive", "--plant", "mujoco", "--samples", "2", "--t-end", "0.3"]
    argv += ["--friction", "0.5", "2", "--workers", "1", "--controllers", "robust"]
    assert main([*argv, "--out", str(out)]) == 0
    rows = list(csv.DictReader((out / "sweep.csv").open()))
    assert [float(r["friction"]) for r in rows] == [0.5, 2.0]
    assert all(r["error"] == "" for r in rows)
    assert "on MuJoCo: 2 friction coefficients 0.5-2" in (out / "summary.md").read_text()


def test_cli_sweep_on_mujoco_takes_the_loop_conditions(mj, tmp_path):
    """nhmf sweep --plant mujoco with loop conditions: every friction's run under them
    (the loop in C), the rows those of close_loop's runs under the same conditions."""
    import csv

    from nhmf import sweep
    from nhmf.cli import main

    out = tmp_path / "sw"
    argv = ["sweep", "diffdrive", "--plant", "mujoco", "--samples", "2", "--t-end", "0.3"]
    argv += ["--friction", "0.5", "2", "--workers", "1", "--controllers", "robust"]
    argv += ["--control-rate", "200", "--encoder-ticks", "1024", "--disturbance", "const:2"]
    assert main([*argv, "--out", str(out)]) == 0
    rows = list(csv.DictReader((out / "sweep.csv").open()))
    assert [float(r["friction"]) for r in rows] == [0.5, 2.0]
    assert all(r["error"] == "" and "PerformanceWarning" not in r["warnings"] for r in rows)
    plain = tmp_path / "plain"
    assert main([*argv[:-6], "--out", str(plain)]) == 0
    ideal = list(csv.DictReader((plain / "sweep.csv").open()))
    assert [r["final_error"] for r in rows] != [r["final_error"] for r in ideal]
    spec = sweep.SweepSpec(
        system="diffdrive", plant="mujoco", samples=2, t_end=0.3, friction=(0.5, 2.0),
        conditions=(("control_rate", 200.0), ("encoder_ticks", 1024), ("disturbance", "const:2")),
    )  # fmt: skip
    row = sweep.run_one(spec, 1, "robust", *sweep.samples(spec)[1])
    assert float(rows[1]["final_error"]) == pytest.approx(row["final_error"], rel=1e-9)


def test_mujoco_giving_up_is_a_divergence_and_a_warning_not_a_log_file(mj, tmp_path, monkeypatch):
    """The paper's trolley at μ = 1: 34 N·m on 1 m wheels against μ m g = 4.9 N of grip
    spins the wheels free until MuJoCo's solver gives up (BADQACC, t ≈ 2.7 s)."""
    from nhmf.errors import SimulationDivergedError
    from nhmf.plants.mujoco import simulate_mujoco

    monkeypatch.chdir(tmp_path)
    with pytest.warns(RuntimeWarning, match="MuJoCo: .*QACC"):
        with pytest.raises(SimulationDivergedError, match="BADQACC") as exc:
            simulate_mujoco("trolley", "circle", t_end=4.0)
    assert 0.5 < exc.value.t < 4.0
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()
    assert mj.get_mju_user_warning() is None  # the caller's handler is back
    # the loop in C gave up where the Python loop gives up
    import nhmf.plants.mujoco.loop as loop

    original = loop.close_loop
    monkeypatch.setattr(loop, "close_loop", lambda *a, **k: original(*a, **k, compiled=False))
    with pytest.warns(RuntimeWarning, match="MuJoCo: .*QACC"):
        with pytest.raises(SimulationDivergedError, match="BADQACC") as slow:
            loop.simulate_mujoco("trolley", "circle", t_end=4.0)
    assert slow.value.t == exc.value.t


def test_cli_run_on_mujoco_writes_results_and_the_overlay(tmp_path, capsys):
    """`nhmf run --plant mujoco` writes the results files of every run (arrays in run.npz)
    and the overlay figure, its SVG only with --svg like the other figures."""
    from nhmf.cli import main
    from nhmf.results import Results

    argv = ["run", "diffdrive", "--plant", "mujoco", "--t-end", "0.3", "--out"]
    assert main([*argv, str(tmp_path / "png")]) == 0
    names = {p.name for p in (tmp_path / "png").iterdir()}
    assert {"run.npz", "run.json", "plants_overlay.png", "fig3_errors.png"} <= names
    assert not [n for n in names if n.endswith(".svg")]
    out = tmp_path / "svg"
    assert main([*argv, str(out), "--svg"]) == 0
    names = {p.name for p in out.iterdir()}
    assert {"plants_overlay.svg", "fig3_errors.svg"} <= names
    res = Results.read(out / "run.npz")
    assert res.meta["mujoco"]["settings"]["friction"] > 0 and np.isfinite(res.q).all()


# ------------------------------------------------------------------ the loop in C
#: every array of a run's Results and of its meta["mujoco"] series
RECORDS = ("t", "q", "q_d", "qdot", "y", "y_d", "u", "u_d", "z", "eta", "tau", "lambda_")
RECORDS += ("lambda_d", "V", "V1", "beta_hat")
SERIES = ("slip", "normal_force", "wheel_contacts")


def _assert_same_run(a, b, rel=1e-10):
    """The two runs' arrays agree to round-off (MuJoCo's contacts amplify it a little):
    every entry within ``rel`` of the array's largest magnitude."""
    assert len(a.t) == len(b.t)
    arrays = [(n, getattr(a, n), getattr(b, n)) for n in RECORDS]
    arrays += [
        (n, np.asarray(a.meta["mujoco"][n]), np.asarray(b.meta["mujoco"][n])) for n in SERIES
    ]
    for name, x, y in arrays:
        assert x.shape == y.shape, name
        scale = 1.0 + (np.nanmax(np.abs(y)) if y.size else 0.0)
        np.testing.assert_allclose(x, y, rtol=0, atol=rel * scale, err_msg=name)
        np.testing.assert_array_equal(np.isnan(x), np.isnan(y), err_msg=name)


@pytest.fixture(scope="module")
def sweep_problem(mj):
    from nhmf.plants.mujoco import MujocoSettings, plant_for_base
    from nhmf.sweep import SweepSpec, build_problem

    spec = SweepSpec(system="diffdrive", plant="mujoco", samples=1, t_end=0.3)
    prob = build_problem(spec)
    return spec, prob, plant_for_base(prob.setup, MujocoSettings(friction=0.5))


def _sweep_loop(sweep_problem, controller, **kw):
    from nhmf.plants.mujoco import close_loop

    spec, prob, plant = sweep_problem
    return close_loop(
        plant, controller, prob.trajectory, model=prob.model, q0=prob.q0, qdot0=prob.qdot0,
        t_end=spec.horizon, dt=spec.dt, lambda_d=prob.lambda_d,
        torque_limits=prob.torque_limits, **kw,
    )  # fmt: skip


@pytest.mark.parametrize("kind", ["robust", "adaptive", "computed-torque", "kinematic-pd"])
def test_the_loop_in_c_gives_the_python_loops_results(sweep_problem, kind):
    """Every controller of a sweep, saturating wheel torques at μ = 0.5: the loop in C
    (MuJoCo stepped from C) and the Python loop give the same arrays to round-off."""
    from nhmf.sweep import make_controller

    ctrl = make_controller(sweep_problem[1], kind)
    fast = _sweep_loop(sweep_problem, ctrl)
    slow = _sweep_loop(sweep_problem, ctrl, compiled=False)
    assert fast.meta["compiled_loop"] == len(fast.t) and slow.meta["compiled_loop"] == 0
    _assert_same_run(fast, slow)
    assert np.ptp(slow.tau) > 0.1 and np.ptp(slow.lambda_[:, 0]) > 0.01  # not a trivial run


@pytest.mark.parametrize(
    ("robot", "kw"),
    [
        # the paper's trolley: upright base, no torque limits, λ_d ≠ 0
        ("trolley", {"t_end": 0.4, "settings": MujocoSettings(friction=10.0, settle=0.1)}),
        # MuJoCo's pyramidal cone: the contact forces by mj_contactForce
        ("diffdrive", {"t_end": 0.3, "settings": MujocoSettings(cone="pyramidal", settle=0.1)}),
        # the full wheel model: q has the wheel angles, λ three rows (its stiff wheels
        # amplify the round-off of θ̇ = R[2, :] ω — NumPy's product against the C sum —
        # to 1e-8 m in q after 0.3 s: a short run)
        (
            "diffdrive",
            {"t_end": 0.05, "wheel_model": "full", "settings": MujocoSettings(settle=0.1)},
        ),
    ],
    ids=["trolley-upright", "pyramidal-cone", "full-wheel-model"],
)
def test_the_loop_in_c_gives_the_python_loops_results_on_other_plants(mj, monkeypatch, robot, kw):
    """The loop in C and the Python loop agree on other bases, cones and wheel models;
    a whole run is in C."""
    import nhmf.plants.mujoco.loop as loop

    fast = loop.simulate_mujoco(robot, "circle", **kw)
    original = loop.close_loop
    monkeypatch.setattr(loop, "close_loop", lambda *a, **k: original(*a, **k, compiled=False))
    slow = loop.simulate_mujoco(robot, "circle", **kw)
    assert fast.meta["compiled_loop"] == len(fast.t) and slow.meta["compiled_loop"] == 0
    _assert_same_run(fast, slow)
    assert np.ptp(slow.lambda_[:, 0]) > 0.01
    if robot == "trolley":
        assert fast.meta["mujoco"]["base_joint"] == "upright"
    if "wheel_model" in kw:
        assert fast.q.shape[1] == 5 and fast.lambda_.shape[1] == 3


def test_a_step_the_c_loop_leaves_goes_on_in_python(sweep_problem, monkeypatch):
    """The C loop stops where it cannot go on (here: made to stop after 137 steps); the
    Python loop takes over from that step with the same state: the run is the Python
    loop's, its first 137 rows from C."""
    from nhmf.plants.mujoco import compiled
    from nhmf.sweep import make_controller

    ctrl = make_controller(sweep_problem[1], "adaptive")  # η, θ and β̂ handed over
    run = compiled.CompiledLoop.run

    def stop_at_137(self, state, rows, rec, mrec, k0, last):
        return run(self, state, rows[: max(0, 137 - k0)], rec, mrec, k0, last)

    monkeypatch.setattr(compiled.CompiledLoop, "run", stop_at_137)
    both = _sweep_loop(sweep_problem, ctrl)
    slow = _sweep_loop(sweep_problem, ctrl, compiled=False)
    assert both.meta["compiled_loop"] == 137
    _assert_same_run(both, slow)


def test_a_mujoco_without_headers_or_entry_points_runs_the_python_loop_with_one_warning(
    sweep_problem, monkeypatch, tmp_path
):
    import types

    from nhmf.errors import PerformanceWarning
    from nhmf.plants.mujoco import compiled
    from nhmf.sweep import make_controller

    # what is missing is found and named: the headers, then the library
    pkg = tmp_path / "mujoco"
    pkg.mkdir()
    fake = types.SimpleNamespace(__file__=str(pkg / "__init__.py"), __version__="0")
    assert "ships no headers mujoco.h" in compiled._library.__wrapped__(fake)
    (pkg / "include" / "mujoco").mkdir(parents=True)
    for name in compiled.HEADERS:
        (pkg / "include" / "mujoco" / name).write_text("")
    assert "no libmujoco" in compiled._library.__wrapped__(fake)
    (pkg / "libmujoco.so.0").write_bytes(b"")
    assert "not loaded" in compiled._library.__wrapped__(fake)  # (not the bindings' copy)
    # without them: the Python loop, the same results, one warning naming why
    ctrl = make_controller(sweep_problem[1], "robust")
    slow = _sweep_loop(sweep_problem, ctrl, compiled=False)
    monkeypatch.setattr(compiled, "_library", lambda mj: "this MuJoCo ships no headers")
    with pytest.warns(PerformanceWarning) as got:
        fell = _sweep_loop(sweep_problem, ctrl)
    said = [str(w.message) for w in got if issubclass(w.category, PerformanceWarning)]
    assert len(said) == 1 and "ships no headers" in said[0] and "from Python" in said[0]
    assert fell.meta["compiled_loop"] == 0
    _assert_same_run(fell, slow, rel=0.0)


def test_urdf_joint_dynamics_reach_mujoco(mj, diffdrive_plant):
    # the URDF's <dynamics damping friction> as MuJoCo imported them, and the wheels'
    # frictionloss made stiff enough to apply f (tests/data/diffdrive_friction.urdf)
    from pathlib import Path

    from nhmf import run
    from nhmf.plants.mujoco import plant_for_base

    fixture = Path(__file__).parent / "data" / "diffdrive_friction.urdf"
    plant = plant_for_base(run.build_urdf_base(str(fixture), "circle", t_end=2.0))
    assert plant.joint_dynamics() == {
        "wheel_left_joint": (0.8, 0.3),
        "wheel_right_joint": (0.5, 0.2),
    }
    m, ts = plant.model, plant.settings.timestep
    for w in plant.wheels:
        dof = int(m.jnt_dofadr[mj.mj_name2id(m, mj.mjtObj.mjOBJ_JOINT, w.joint)])
        np.testing.assert_allclose(m.dof_solref[dof], [2 * ts, 1.0])
    plain = diffdrive_plant.model  # no <dynamics>: MuJoCo's defaults stay
    np.testing.assert_allclose(plain.dof_solref[-1], [0.02, 1.0])
    assert diffdrive_plant.joint_dynamics() == {
        "wheel_left_joint": (0.0, 0.0),
        "wheel_right_joint": (0.0, 0.0),
    }


@pytest.mark.parametrize("stiff", [False, True])
def test_frictionloss_on_a_light_wheel(mj, stiff):
    # Stretch's wheel (5.1e-5 kg m², b = 21.75, f = 10.48) driven by 128 N m: with MuJoCo's
    # default soft frictionloss it feels a few % of f, with nhmf's settings all of it
    from nhmf.plants.mujoco import FRICTIONLOSS_SOLIMP, frictionloss_solref

    ts = 1e-3
    extra = ""
    if stiff:
        sr = " ".join(map(str, frictionloss_solref(ts)))
        extra = f'solreffriction="{sr}" solimpfriction="{" ".join(map(str, FRICTIONLOSS_SOLIMP))}"'
    xml = (
        f'<mujoco><option timestep="{ts}" integrator="implicitfast"/><worldbody><body>'
        f'<joint type="hinge" axis="0 0 1" damping="21.75" frictionloss="10.48" {extra}/>'
        '<inertial pos="0 0 0" mass="0.2" diaginertia="5.1e-5 5.1e-5 5.1e-5"/>'
        "</body></worldbody></mujoco>"
    )
    m = mj.MjModel.from_xml_string(xml)
    d = mj.MjData(m)
    d.qfrc_applied[0] = 128.0
    for _ in range(1000):
        mj.mj_step(m, d)
    loss = -float(d.qfrc_constraint[0])
    if stiff:
        assert loss == pytest.approx(10.48, rel=1e-3)
        assert float(d.qvel[0]) == pytest.approx((128.0 - 10.48) / 21.75, rel=1e-3)
    else:
        assert 0 < loss < 0.1 * 10.48


# ------------------------------------------------ a loop like a robot's (issue #26)
def test_mujoco_loop_takes_the_loop_conditions():
    """The MuJoCo loop under nhmf.conditions: τ held between ticks, shifted by the delay,
    the whole run in C (no warning); off: unchanged."""
    import warnings

    from nhmf.conditions import Conditions
    from nhmf.plants.mujoco import simulate_mujoco

    ideal = simulate_mujoco("diffdrive", "circle", t_end=0.3)
    same = simulate_mujoco(
        "diffdrive", "circle", t_end=0.3, conditions=Conditions(control_rate=1e3)
    )
    assert np.array_equal(same.q, ideal.q) and np.array_equal(same.tau, ideal.tau)
    cond = Conditions(control_rate=100.0, control_delay_s=2e-3, encoder_ticks=2048, force_noise=0.5)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        res = simulate_mujoco("diffdrive", "circle", t_end=0.3, conditions=cond)
    k = np.arange(len(res.t))
    assert not np.any(res.tau[:2])  # nothing has arrived in the first 2 ms
    later = k[2:]
    assert np.array_equal(res.tau[later], res.tau[later - (later - 2) % 10])  # held
    assert not np.array_equal(res.tau, ideal.tau)
    assert res.meta["conditions"] == cond.as_meta() and res.meta["compiled_loop"] == len(k)
    assert not np.allclose(res.lambda_, ideal.lambda_)  # the noisy force sensor


SAMPLED = {
    # every condition at once on the free base (wheel angles not in q)
    "all-free": (
        "diffdrive",
        {"t_end": 0.6},
        {
            "control_rate": 100.0, "control_delay_s": 2e-3, "encoder_ticks": 2048,
            "velocity_cutoff": 30.0, "state_noise": 1e-4, "force_noise": 0.5,
            "disturbance": "random:1", "seed": 2,
        },
    ),
    # the upright trolley: a delay of two controller samples, a sine push, λ_d ≠ 0
    "trolley-sine": (
        "trolley",
        {"t_end": 0.4, "settings": MujocoSettings(friction=10.0, settle=0.1)},
        {"control_rate": 250.0, "control_delay": 2, "disturbance": "sine:2@3"},
    ),
    # the wheel angles in q: encoders on them, the disturbance on their dofs (short: the
    # stiff wheels amplify round-off, as in the ideal comparison above)
    "full-wheels": (
        "diffdrive",
        {"t_end": 0.05, "wheel_model": "full", "settings": MujocoSettings(settle=0.1)},
        {"control_rate": 500.0, "encoder_ticks": 4096, "disturbance": "const:0.3"},
    ),
}  # fmt: skip


@pytest.mark.parametrize("case", list(SAMPLED))
def test_the_loop_in_c_takes_the_loop_conditions_as_the_python_loop(mj, monkeypatch, case):
    """Under the loop conditions the loop in C (the tick every k_c steps on the measured
    state, the ring of commands in flight, the disturbance in qfrc_applied, the force
    sensor's noise) gives the Python loop's arrays to round-off, the whole run in C."""
    import nhmf.plants.mujoco.loop as loop
    from nhmf.conditions import Conditions

    robot, kw, ckw = SAMPLED[case]
    cond = Conditions(**ckw)
    fast = loop.simulate_mujoco(robot, "circle", conditions=cond, **kw)
    original = loop.close_loop
    monkeypatch.setattr(loop, "close_loop", lambda *a, **k: original(*a, **k, compiled=False))
    slow = loop.simulate_mujoco(robot, "circle", conditions=cond, **kw)
    assert fast.meta["compiled_loop"] == len(fast.t) and slow.meta["compiled_loop"] == 0
    _assert_same_run(fast, slow)
    ideal = loop.simulate_mujoco(robot, "circle", **kw)
    assert np.max(np.abs(slow.q - ideal.q)) > 1e-6  # the conditions changed the run


def test_a_sampled_run_the_c_loop_leaves_runs_again_in_python(sweep_problem, monkeypatch):
    """Under the loop conditions the C loop's sampled state (ring, held tick, encoder
    memory) stays in C: a run it leaves (here: made to stop after 137 steps) runs again,
    whole, in Python, with one PerformanceWarning: the Python loop's results."""
    from nhmf.conditions import Conditions
    from nhmf.errors import PerformanceWarning
    from nhmf.plants.mujoco import compiled
    from nhmf.sweep import make_controller

    ctrl = make_controller(sweep_problem[1], "robust")
    cond = Conditions(control_rate=200.0, encoder_ticks=1024, disturbance="random:0.5")
    slow = _sweep_loop(sweep_problem, ctrl, compiled=False, conditions=cond)
    real = compiled.CompiledLoop.run

    def stopping(self, state, rows, rec, mrec, k0, last):
        return real(self, state, rows[: max(0, 137 - k0)], rec, mrec, k0, last)

    monkeypatch.setattr(compiled.CompiledLoop, "run", stopping)
    with pytest.warns(PerformanceWarning, match="left step 137 under the loop conditions"):
        again = _sweep_loop(sweep_problem, ctrl, conditions=cond)
    assert again.meta["compiled_loop"] == 0
    _assert_same_run(again, slow, rel=0.0)


def _random_pose(p, rng):
    """A random tilted pose and a random velocity of every MuJoCo dof."""
    d = p.data
    n = 3 + len(p.wheel_coordinates)
    p.reset(np.zeros(n), np.zeros(n))
    if p.base == "free":
        quat = rng.normal(size=4)
        d.qpos[3:7] = quat / np.linalg.norm(quat)
    else:
        d.qpos[3] = rng.uniform(-3, 3)
    d.qvel[:] = rng.normal(size=p.model.nv)


@pytest.fixture(scope="module")
def disturbed_plants(mj, diffdrive_plant):
    from nhmf import run
    from nhmf.plants.mujoco import plant_for_base, plant_for_trolley

    full = run.build_urdf_base("diffdrive", "circle", t_end=2.0, wheel_model="full")
    return {
        "diffdrive": diffdrive_plant,
        "diffdrive wheels in q": plant_for_base(full),
        "trolley": plant_for_trolley(),
    }


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("which", ["diffdrive", "diffdrive wheels in q", "trolley"])
def test_a_disturbance_on_nhmfs_coordinates_does_the_same_power_in_mujoco(
    disturbed_plants, mj, which, seed
):
    """apply_force maps f on q = (x, y, θ, wheels…) to qfrc_applied so that its power on
    MuJoCo's dofs, qfrc_applied · qvel, equals f · q̇ with q̇ read by state() (any tilt,
    any spin): the free joint's yaw torque enters its body-frame dofs as Rᵀ (0, 0, f_θ),
    a wheel coordinate's entry its joint's dof."""
    p = disturbed_plants[which]
    rng = np.random.default_rng(seed)
    _random_pose(p, rng)
    n = 3 + len(p.wheel_coordinates)
    f = rng.uniform(-2, 2, n)
    p.apply_force(f)
    _, qdot, _, _ = p.state()
    d = p.data
    np.testing.assert_allclose(d.qfrc_applied @ d.qvel, f @ qdot, rtol=1e-12, atol=1e-12)
    wheels = list(p.layout().qvel_wheels)
    np.testing.assert_array_equal(d.qfrc_applied[wheels][: n - 3], f[3:])
    np.testing.assert_array_equal(d.qfrc_applied[:2], f[:2])
    assert d.qfrc_applied[2] == 0.0
    if p.base == "free":
        R = np.zeros(9)
        mj.mju_quat2Mat(R, d.qpos[3:7])
        world = R.reshape(3, 3) @ d.qfrc_applied[3:6]
        np.testing.assert_allclose(world, [0.0, 0.0, f[2]], atol=1e-14)
    else:
        assert d.qfrc_applied[3] == f[2]
    if n == 3:  # no wheel coordinates: nothing on the wheels
        assert not np.any(d.qfrc_applied[6 if p.base == "free" else 4 :])
    p.apply_force(None)
    assert not np.any(d.qfrc_applied)


def _pushed(p, f, tau=(0.0, 0.0), steps=200):
    p.reset(np.zeros(3), np.zeros(3))
    p.apply_force(None if f is None else np.array(f))
    try:
        _, _, qf, _ = p.state()
        p.step(list(tau), steps, p.J(qf))
    finally:
        p.apply_force(None)
    return p.state()[0]


@pytest.mark.parametrize("sense", [1.0, -1.0])
def test_a_constant_disturbance_moves_the_base_its_way(diffdrive_plant, sense):
    """At rest heading along +x: a push along ±x rolls the base forward/back as both wheels
    driving it do (the lateral friction holds y; the URDF base's off-centre mass turns it a
    little, by the same θ/x as the wheel drive's); a yaw torque ±τ turns it in place."""
    p = diffdrive_plant
    q = _pushed(p, (3.0 * sense, 0.0, 0.0))
    drive = _pushed(p, None, tau=(0.05 * sense, 0.05 * sense))
    assert sense * q[0] > 5e-3 and sense * drive[0] > 1e-3
    assert abs(q[1]) < 2e-3 * abs(q[0])
    assert q[2] / q[0] == pytest.approx(drive[2] / drive[0], rel=0.02)
    q = _pushed(p, (0.0, 0.0, 0.5 * sense))
    assert sense * q[2] > 1e-2 and np.max(np.abs(q[:2])) < 0.02 * abs(q[2])


def test_the_mujoco_loop_adds_the_disturbance_draw_by_draw(monkeypatch):
    """The Python loop holds conditions.draws' disturbance row k over step k (the
    recorded τ stays the controller's), and leaves qfrc_applied zero after the run."""
    import nhmf.plants.mujoco.loop as loop
    from nhmf.conditions import Conditions, draws
    from nhmf.plants.mujoco import MujocoPlant, simulate_mujoco

    seen: list = []
    plants: list = []
    real = MujocoPlant.apply_force

    def spy(self, f):
        seen.append(None if f is None else np.array(f))
        plants.append(self)
        real(self, f)

    monkeypatch.setattr(MujocoPlant, "apply_force", spy)
    cond = Conditions(disturbance="random:2", seed=3)
    ideal = simulate_mujoco("diffdrive", "circle", t_end=0.1)
    assert not seen  # the ideal loop applies nothing
    original = loop.close_loop
    monkeypatch.setattr(loop, "close_loop", lambda *a, **k: original(*a, **k, compiled=False))
    res = simulate_mujoco("diffdrive", "circle", t_end=0.1, conditions=cond)
    steps = len(res.t) - 1
    want = draws(cond, steps=steps, dt=1e-3, n=3, m=1).disturbance
    assert len(seen) == steps + 1 and seen[-1] is None
    np.testing.assert_array_equal(np.array(seen[:-1]), want[:steps])
    assert not np.any(plants[-1].data.qfrc_applied)
    assert res.meta["conditions"]["disturbance"] == "random:2"
    assert not np.allclose(res.q, ideal.q, atol=1e-6)  # it pushed the robot


# ------------------------------------------------------------------ an arm on MuJoCo (#27)
#: the arm's error bound of test_the_arms_urdf_friction_on_mujoco_is_the_laws_to_model [rad]
BOUND_MODEL = 2e-3
TIAGO_ARM = (
    "torso_lift_joint,arm_1_joint,arm_2_joint,arm_3_joint,arm_4_joint,arm_5_joint,"
    "arm_6_joint,arm_7_joint"
)


@pytest.fixture(scope="module")
def tiago_arm(mj):
    """tiago with its torso and arm free, on the sine (the setup, and its MuJoCo plant with
    the arm joints' URDF <dynamics> left out, as nhmf's plant and law under
    ``joint_friction="ignore"``: the two plants the same law was built for)."""
    from nhmf import run
    from nhmf.plants.mujoco import plant_for_base

    setup = run.build_urdf_base(
        "tiago", "circle", t_end=2.0, arm=TIAGO_ARM, arm_trajectory="sine",
        joint_friction="ignore",
    )  # fmt: skip
    plant = plant_for_base(setup, MujocoSettings(arm_dynamics="none", settle=0.1))
    return setup, plant


def _arm_pose(setup, seed):
    """A seeded random (q, q̇) of the robot: the base anywhere, the arm inside its limits."""
    rng = np.random.default_rng(seed)
    q = np.zeros(setup.model.n)
    q[:3] = rng.uniform(-2.0, 2.0, 3)
    for a in setup.robot.arm:
        q[a.index] = rng.uniform(a.lower, a.upper)
    return q, rng.uniform(-0.5, 0.5, setup.model.n)


def test_the_arm_joints_are_free_and_driven_by_motors_at_their_effort(tiago_arm, mj):
    setup, p = tiago_arm
    m = p.model
    joints = [mj.mj_id2name(m, mj.mjtObj.mjOBJ_JOINT, i) for i in range(m.njnt)]
    arm = TIAGO_ARM.split(",")
    # free base, the two driven wheels, the arm; every other joint (head, hand) fixed
    wheels = list(setup.geometry.wheel_joints)
    assert joints[0] == "nhmf_base" and sorted(joints[1:3]) == sorted(wheels)
    assert joints[3:] == arm
    assert m.nv == 6 + 2 + len(arm) and m.nu == 2 + len(arm)
    targets = [mj.mj_id2name(m, mj.mjtObj.mjOBJ_JOINT, int(j)) for j in m.actuator_trnid[:, 0]]
    assert targets == [*wheels, *arm]  # τ's order: the wheels, then the arm
    effort = np.array([a.effort for a in setup.robot.arm])
    np.testing.assert_array_equal(m.actuator_forcelimited, [0, 0, *[1] * len(arm)])
    np.testing.assert_array_equal(m.actuator_forcerange[2:], np.column_stack([-effort, effort]))
    np.testing.assert_array_equal(m.actuator_gear[:, 0], 1.0)
    types = [int(t) for t in m.jnt_type[3:]]
    want = [
        mj.mjtJoint.mjJNT_SLIDE if a.type == "prismatic" else mj.mjtJoint.mjJNT_HINGE
        for a in setup.robot.arm
    ]
    assert types == [int(t) for t in want]
    assert not np.any(m.jnt_limited)  # as nhmf's plant: the limits are the motion's
    # the URDF's arm <dynamics> left out here (arm_dynamics="none"), kept by default
    assert all(p.joint_dynamics()[a] == (0.0, 0.0) for a in arm)


@pytest.mark.parametrize("seed", range(3))
def test_the_state_map_round_trips_with_the_arm(tiago_arm, seed):
    """q, q̇ = (base, arm) reset into mjData read back; mjData's arm entries are where
    reset put them; a generalized force on an arm coordinate lands on its MuJoCo dof."""
    setup, p = tiago_arm
    q, qdot = _arm_pose(setup, seed)
    p.reset(q, qdot)
    q2, qd2, qf, _ = p.state()
    np.testing.assert_allclose(q2, q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(qd2, qdot, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(p.data.qpos[p._arm_qadr], q[3:])
    np.testing.assert_array_equal(p.data.qvel[p._arm_dadr], qdot[3:])
    np.testing.assert_array_equal(qf[:3], q2[:3])  # the MuJoCo side's model: base and wheels
    f = np.arange(1.0, 1.0 + setup.model.n)
    p.apply_force(f)
    np.testing.assert_array_equal(p.data.qfrc_applied[p._arm_dadr], f[3:])
    p.apply_force(None)


@pytest.mark.parametrize("seed", range(3))
def test_mujocos_mass_matrix_is_nhmfs_D_of_the_same_reduced_model(tiago_arm, mj, seed):
    """At a seeded pose (the base level, the arm anywhere in its limits) MuJoCo's joint-space
    inertia on the dofs of nhmf's q — the free joint's x, y and yaw, the arm's joints — is
    Pinocchio's D(q) of nhmf's reduced model (massless wheel model: the wheels' spin dofs
    are MuJoCo's only extra ones)."""
    setup, p = tiago_arm
    m, d = p.model, p.data
    q, _ = _arm_pose(setup, seed)
    p.reset(q, np.zeros_like(q))
    d.qpos[3:7] = [np.cos(q[2] / 2), 0.0, 0.0, np.sin(q[2] / 2)]  # level (not settled)
    mj.mj_forward(m, d)
    M = np.zeros((m.nv, m.nv))
    mj.mj_fullM(m, d, M)
    dofs = [0, 1, 5, *p._arm_dadr]
    D = setup.model.D(q)
    scale = np.abs(D).max()
    # (tiago's 1 mg antennas: their repaired inertia differs from the URDF's by ~1e-8)
    np.testing.assert_allclose(M[np.ix_(dofs, dofs)], D, rtol=0, atol=1e-9 * scale)
    assert np.abs(D[3:, :3]).max() > 1e-2 * scale  # the arm couples to the base


@pytest.fixture(scope="module")
def tiago_arm_runs(tiago_arm):
    """2 s of the arm on the sine with the base on its path (offset 0), on MuJoCo and on
    nhmf's plant."""
    from nhmf import run
    from nhmf.plants.mujoco import close_loop

    setup, p = tiago_arm
    q0, qdot0 = setup.start((0.0, 0.0, 0.0))
    kw = {"model": setup.model, "q0": q0, "qdot0": qdot0, "t_end": 2.0}
    limits = setup.robot.torque_limits()
    mjr = close_loop(
        p, setup.controller, setup.trajectory, torque_limits=limits, meta=setup.meta(), **kw
    )
    native = run.simulate_urdf_base(
        setup.robot, "circle", t_end=2.0, arm_trajectory="sine", offset=(0.0, 0.0, 0.0)
    )
    return mjr, native


def test_the_arm_tracks_on_mujoco_as_on_nhmfs_plant(tiago_arm_runs):
    """Measured: the arm's error 1.3e-3 rad at 2 s on MuJoCo (its free base rocks on soft
    contacts, which the planar model has not), 6e-5 on nhmf's plant; the arm's torques
    agree to 4e-3 N m."""
    mjr, native = tiago_arm_runs
    e = np.abs(mjr.q[:, 3:] - mjr.q_d[:, 3:])
    moved = np.abs(mjr.q_d[-1, 3:] - mjr.q_d[0, 3:])
    assert moved.max() > 0.15  # the sine has moved the joints by up to 0.17 rad
    assert e.max() < 2e-3
    en = np.abs(native.q[:, 3:] - native.q_d[:, 3:])
    assert en.max() < 1e-4  # nhmf's plant: the ideal constraint and no contact softness
    np.testing.assert_allclose(mjr.q[:, 3:], native.q[:, 3:], rtol=0, atol=2e-3)
    assert mjr.tau.shape[1] == 10
    # the arm's torques are the law's on either plant (mostly the arm's gravity load)
    np.testing.assert_allclose(mjr.tau[-1, 2:], native.tau[-1, 2:], rtol=0, atol=1e-2)
    assert np.linalg.norm(mjr.q[-1, :2] - mjr.q_d[-1, :2]) < 5e-3


@pytest.mark.parametrize("mode", ["model", "ignore"])
def test_the_arms_urdf_friction_on_mujoco_is_the_laws_to_model(mj, mode):
    """MuJoCo with the arm joints' URDF <dynamics> (b = f = 1 on arm_1..7, stiction by
    frictionloss): with the law modelling them (nhmf.friction, the reference rate's sign)
    the arm tracks as without them; with the law ignoring them the outer joints stick.
    Measured over 2 s from the path: max arm error 1.3e-3 rad (model), 2.1e-2 (ignore)."""
    from nhmf import run
    from nhmf.plants.mujoco import close_loop, plant_for_base

    setup = run.build_urdf_base(
        "tiago", "circle", t_end=2.0, arm=TIAGO_ARM, arm_trajectory="sine", joint_friction=mode
    )
    plant = plant_for_base(setup, MujocoSettings(settle=0.1))
    assert plant.joint_dynamics()["arm_7_joint"] == (1.0, 1.0)
    q0, qdot0 = setup.start((0.0, 0.0, 0.0))
    r = close_loop(
        plant, setup.controller, setup.trajectory, model=setup.model, q0=q0, qdot0=qdot0,
        t_end=2.0, torque_limits=setup.robot.torque_limits(), meta=setup.meta(),
    )  # fmt: skip
    err = np.abs(r.q[:, 3:] - r.q_d[:, 3:]).max()
    print(f"{mode}: max arm error {err:.2e} rad")
    assert ("Python" in r.meta["arm"]["loop"]) == (mode == "model")  # (C: no friction columns)
    if mode == "model":
        assert err < BOUND_MODEL
    else:
        assert err > 5 * BOUND_MODEL


def test_the_mujoco_loop_with_an_arm_runs_in_c_and_says_so(tiago_arm_runs):
    from nhmf.plants.mujoco.loop import ARM_LOOP_C

    mjr, _ = tiago_arm_runs
    assert mjr.meta["compiled_loop"] == len(mjr.t) and mjr.meta["arm"]["loop"] == ARM_LOOP_C
    assert mjr.meta["arm"]["joints"] == TIAGO_ARM.split(",")
    assert mjr.meta["plant"] == "mujoco"


#: arm_1's torque limit in the C/Python comparisons [N m]
ARM_1_CUT = 2.0


def _arm_loop(tiago_arm, t_end, **kw):
    """tiago's arm on the sine, 0.2 m off at the start, on MuJoCo: its torque limits with
    arm_1's cut to 2 N m (below the ~4.8 N m the start asks of it: its motor saturates)."""
    from nhmf.plants.mujoco import close_loop

    setup, p = tiago_arm
    q0, qdot0 = setup.start(None)
    limits = np.array(setup.robot.torque_limits(), dtype=float)
    limits[3] = ARM_1_CUT  # (τ = wheels, torso, arm_1, …)
    return close_loop(
        p, setup.controller, setup.trajectory, model=setup.model, q0=q0, qdot0=qdot0,
        t_end=t_end, torque_limits=limits, meta=setup.meta(), **kw,
    )  # fmt: skip


#: loop conditions with the arm: every one at once (rate, delay, encoders on the arm's
#: joints too, state and force noise, a random push on every coordinate)
ARM_CONDITIONS = {
    "control_rate": 250.0, "control_delay_s": 2e-3, "encoder_ticks": 4096,
    "velocity_cutoff": 30.0, "state_noise": 1e-4, "force_noise": 0.5,
    "disturbance": "random:1", "seed": 3,
}  # fmt: skip


@pytest.mark.parametrize("conditions", [False, True], ids=["ideal", "conditions"])
def test_the_loop_in_c_with_an_arm_gives_the_python_loops_results(tiago_arm, conditions):
    """tiago's torso and arm on the sine, the base 0.2 m off: the loop in C (the arm's
    q_a, q̇_a read from mjData, its desired rows in the tick, its motors' ctrl clipped at
    their force limits) gives the Python loop's arrays to round-off, the whole run in C;
    under the loop conditions too (the disturbance on the arm's dofs)."""
    from nhmf.conditions import Conditions
    from nhmf.plants.mujoco.loop import ARM_LOOP_C, ARM_LOOP_PYTHON

    kw = {"conditions": Conditions(**ARM_CONDITIONS)} if conditions else {}
    fast = _arm_loop(tiago_arm, 0.5, **kw)
    slow = _arm_loop(tiago_arm, 0.5, compiled=False, **kw)
    assert fast.meta["compiled_loop"] == len(fast.t) and slow.meta["compiled_loop"] == 0
    assert fast.meta["arm"]["loop"] == ARM_LOOP_C
    assert slow.meta["arm"]["loop"] == ARM_LOOP_PYTHON.format(
        reason="the compiled loop was not asked for"
    )
    _assert_same_run(fast, slow)
    assert fast.tau.shape[1] == 2 + len(TIAGO_ARM.split(","))
    assert fast.u.shape[1] == fast.z.shape[1] == fast.tau.shape[1]
    # not a trivial run: the arm moves, its motors work, and one is at its limit
    assert np.ptp(slow.q[:, 3:], axis=0).min() > 1e-3 and np.ptp(slow.tau[:, 2:]) > 1.0
    cut = np.abs(slow.tau[:, 3]) == ARM_1_CUT
    assert cut.any() and np.mean(cut) > 0.01
    if conditions:
        ideal = _arm_loop(tiago_arm, 0.5)
        assert np.max(np.abs(slow.q[:, 3:] - ideal.q[:, 3:])) > 1e-6  # they changed the run


@pytest.mark.parametrize("kind", ["adaptive", "computed-torque", "pd"])
def test_every_controller_kind_with_an_arm_runs_in_c_as_in_python(mj, kind):
    """The adaptive law (β̂ and its box in C), computed torque and the kinematic PD
    baseline (its pd_core) over tiago's torso and two arm joints: C and Python agree."""
    from nhmf.plants.mujoco import close_loop, plant_for_base
    from nhmf.plants.mujoco.loop import ARM_LOOP_C
    from nhmf.robot import read_robot

    # (the plant without the arm's <dynamics>, the law too: an arm's friction in the law
    # keeps MuJoCo's loop in Python, test_the_arms_urdf_friction_on_mujoco_is_the_laws_to_model)
    arm = ("torso_lift_joint", "arm_1_joint", "arm_2_joint")
    robot = read_robot("tiago", arm=arm, joint_friction="ignore")
    setup = robot.setup("circle", t_end=0.3, controller=kind, arm_trajectory="sine")
    p = plant_for_base(setup, MujocoSettings(arm_dynamics="none", settle=0.1))
    q0, qdot0 = setup.start(None)
    kw = {"model": setup.model, "q0": q0, "qdot0": qdot0, "t_end": 0.3}
    kw |= {"torque_limits": robot.torque_limits(), "meta": setup.meta()}
    fast = close_loop(p, setup.controller, setup.trajectory, **kw)
    slow = close_loop(p, setup.controller, setup.trajectory, compiled=False, **kw)
    assert fast.meta["compiled_loop"] == len(fast.t) and fast.meta["arm"]["loop"] == ARM_LOOP_C
    _assert_same_run(fast, slow)
    assert np.ptp(slow.tau[:, 2:]) > 1.0
    if kind == "adaptive":
        assert np.ptp(slow.beta_hat, axis=0).max() > 0  # β̂ moved


def test_a_step_the_c_loop_leaves_with_an_arm_goes_on_in_python(tiago_arm, monkeypatch):
    """The C loop made to stop after 137 steps: the Python loop takes over with the same
    state (the arm's too), and meta["arm"]["loop"] says where."""
    from nhmf.plants.mujoco import compiled
    from nhmf.plants.mujoco.loop import ARM_LOOP_LEFT

    slow = _arm_loop(tiago_arm, 0.2, compiled=False)
    real = compiled.CompiledLoop.run

    def stop_at_137(self, state, rows, rec, mrec, k0, last):
        return real(self, state, rows[: max(0, 137 - k0)], rec, mrec, k0, last)

    monkeypatch.setattr(compiled.CompiledLoop, "run", stop_at_137)
    both = _arm_loop(tiago_arm, 0.2)
    assert both.meta["compiled_loop"] == 137
    assert both.meta["arm"]["loop"] == ARM_LOOP_LEFT.format(k=137)
    _assert_same_run(both, slow)


def test_an_arms_law_with_joint_friction_keeps_the_python_loop_and_says_why(
    mj, tmp_path, monkeypatch
):
    """The Stretch's wheels have URDF <dynamics>, so its law has friction columns, which
    the C MuJoCo loop has not: the run steps in Python, meta["arm"]["loop"] says why.
    (What MuJoCo says while it reads the Stretch's file is a warning, not a log file.)"""
    from nhmf.plants.mujoco import simulate_mujoco

    monkeypatch.chdir(tmp_path)
    with pytest.warns(RuntimeWarning, match="MuJoCo: joint 'joint_gripper_finger_left'"):
        res = simulate_mujoco(
            "stretch_urdf:stretch_description_SE3_eoa_wrist_dw3_tool_sg3", "circle",
            arm="joint_lift,joint_arm_l0", arm_trajectory="sine", t_end=0.003,
            settings=MujocoSettings(settle=0.02, timestep=1e-4),
        )  # fmt: skip
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()
    assert res.meta["joint_friction"]["mode"] == "model"
    assert res.meta["compiled_loop"] == 0
    assert res.meta["arm"]["loop"] == (
        "per-step Python on MuJoCo: the law models joint friction (its columns are in "
        "nhmf's own compiled loop only)"
    )


def test_the_urdfs_arm_friction_is_in_mujoco_by_default_and_what_it_costs(mj):
    """By default the arm joints keep the <dynamics> MuJoCo imports (tiago: 1 N m of dry
    friction and 1 N m s/rad on each arm joint, 1000 N s/m on the torso); a law that does
    not model them (``joint_friction="ignore"``; the default models them,
    test_the_arms_urdf_friction_on_mujoco_is_the_laws_to_model) has a feedback on a light
    wrist weaker than 1 N m: the wrist joints lag the sine (measured: 13–17 % of its 0.10 rad
    behind after 1.5 s; docs/mujoco.md)."""
    from nhmf.plants.mujoco import simulate_mujoco

    arm = "arm_5_joint,arm_6_joint,arm_7_joint"
    kw = {"arm": arm, "arm_trajectory": "sine", "t_end": 1.5, "offset": (0.0, 0.0, 0.0)}
    kw["joint_friction"] = "ignore"
    res = simulate_mujoco("tiago", "circle", settings=MujocoSettings(settle=0.1), **kw)
    dyn = res.meta["joint_friction"]["mujoco"]
    assert {j: dyn[j] for j in arm.split(",")} == {j: [1.0, 1.0] for j in arm.split(",")}
    moved = np.abs(res.q_d[-1, 3:] - res.q_d[0, 3:])
    e = np.abs(res.q[-1, 3:] - res.q_d[-1, 3:])
    assert moved.min() > 0.05
    assert np.all(e > 0.1 * moved)  # they lag by a tenth of the motion or more


def test_a_plant_refuses_an_arm_joint_that_is_a_wheel_or_not_in_mujocos_model(mj, diffdrive_parts):
    """One line each, before MuJoCo reads the file (a wheel) or as it builds (a joint its
    model has not)."""
    from dataclasses import replace

    from nhmf.arm import ArmJoint
    from nhmf.plants.mujoco import plant_for_base

    robot = diffdrive_parts.robot
    for name, err, words in (
        ("wheel_left_joint", SettingError, "'wheel_left_joint' is named twice, or is also a wheel"),
        ("elbow", UnsupportedBaseError, "MuJoCo's model has no joint 'elbow'"),
    ):
        joint = ArmJoint(name, "revolute", 3, None, None, None, 0.0)
        with pytest.raises(err, match=words) as exc:
            plant_for_base(replace(robot, arm=(joint,)))
        assert "\n" not in str(exc.value)


def test_cli_runs_an_arm_on_mujoco_and_refuses_what_it_cannot_take_in_one_line(
    mj, tmp_path, capsys
):
    from nhmf.cli import main

    out = ["--out", str(tmp_path / "o"), "--no-figures"]
    for argv, words in (
        (
            ["tiago", "--plant", "mujoco", "--mj-arm-dynamics", "none"],
            "--mj-arm-dynamics needs --arm",
        ),
        (["trolley", "--plant", "mujoco", "--mj-arm-dynamics", "none"], "apply to URDF bases only"),
        (
            ["tiago", "--mj-arm-dynamics", "none", "--arm", "arm_1_joint"],
            "apply to --plant mujoco only",
        ),
        (
            ["tiago", "--plant", "mujoco", "--arm", "arm_1_joint", "--controller", "adaptive"],
            "runs the robust law",
        ),
    ):
        assert main(["run", *argv, *out]) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and words in err[0], err
    argv = ["run", "tiago", "--plant", "mujoco", "--arm", "arm_1_joint,arm_2_joint"]
    argv += ["--arm-trajectory", "sine", "--t-end", "0.05", "--mj-arm-dynamics", "none", *out]
    assert main(argv) == 0
    meta = json.loads((tmp_path / "o" / "run.json").read_text())["meta"]
    assert meta["plant"] == "mujoco" and meta["arm"]["joints"] == ["arm_1_joint", "arm_2_joint"]
    assert meta["mujoco"]["settings"]["arm_dynamics"] == "none"
    assert "arm arm_1_joint, arm_2_joint on sine" in capsys.readouterr().out

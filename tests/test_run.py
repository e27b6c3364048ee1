"""Closed loops of the built-in systems (issue: any chain length) and ``nhmf run``."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from nhmf import errors, run
from nhmf.chained import TrolleyChainedForm
from nhmf.cli import SYSTEMS, TRAJECTORIES, main
from nhmf.constraints import TrolleyConstraints
from nhmf.controller import Gains, RobustMotionForceController
from nhmf.model import load
from nhmf.plots import FIGURES
from nhmf.results import Results
from nhmf.systems import names


def _final_chained_error(r) -> float:
    return float(np.max(np.abs(r.y[-1] - r.y_d[-1])))


@pytest.mark.parametrize(
    ("system", "trajectory"),
    [
        ("car", "circle"),
        ("car", "lane-change"),
        ("tractor-trailer", "circle"),
    ],
)
def test_n4_loops_converge_rk4_1khz_20s(system, trajectory):
    # converged by 20 s: car 7.8e-6 (arc), 4.5e-6 (lane change); tractor-trailer 5.6e-5
    r = run.simulate(system, trajectory, integrator="rk4", dt=1e-3, t_end=20.0)
    assert _final_chained_error(r) <= 1e-4
    assert np.max(np.abs(r.y[0] - r.y_d[0])) >= 0.3 - 1e-9  # it did start offset
    assert r.meta["n"] == 4 and r.q.shape[1] == 4 and r.lambda_.shape[1] == 2


def test_knife_edge_lane_change_semi_implicit():
    r = run.simulate("knife-edge", "lane-change", t_end=20.0)
    assert _final_chained_error(r) <= 1e-4


def test_car_with_drive_and_steering_actuators():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", errors.ForceNotControllableWarning)
        wheels = run.simulate("car", "lane-change", actuation="wheels", t_end=3.0)
    general = run.simulate("car", "lane-change", t_end=3.0)
    np.testing.assert_allclose(wheels.q, general.q, atol=1e-8)
    assert wheels.tau.shape[1] == 2
    assert wheels.meta["reachability"]["reachable"] == 0


def test_plant_parameters_may_differ(rng):
    model = load("car")
    beta = model.beta * (1 + 0.1 * rng.uniform(-1, 1, model.beta.size))
    r = run.simulate("car", "lane-change", t_end=10.0, plant_beta=beta)
    assert np.isfinite(r.V).all() and _final_chained_error(r) < 0.05


def test_p_not_2_is_rejected():
    class OneVelocity(TrolleyConstraints):
        m = 2

    with pytest.raises(errors.SettingError, match="p = 2"):
        RobustMotionForceController(load("trolley"), OneVelocity(), TrolleyChainedForm(), Gains())


def test_offset_outside_the_chart_is_an_error():
    with pytest.raises(errors.ChartError, match="leaves the chart"):
        run.simulate("car", "lane-change", t_end=1.0, offset=[0, 0, 2.0, 0])


def test_cli_lists_agree_with_the_library():
    assert tuple(names()) == SYSTEMS and tuple(run.TRAJECTORIES) == TRAJECTORIES


def test_cli_run_writes_run_json_and_figures(tmp_path, capsys):
    import json

    assert (
        main(["run", "car", "--trajectory", "lane-change", "--t-end", "1", "--out", str(tmp_path)])
        == 0
    )
    out = capsys.readouterr().out
    assert "car on lane-change (n = 4)" in out and "max|y - y_d|" in out
    names_ = sorted(p.name for p in tmp_path.iterdir())
    assert names_ == sorted(
        [*(f"{s}.png" for s in FIGURES), "run.npz", "run.json", "config.toml", "nhmf-manifest.json"]
    )
    data = json.loads((tmp_path / "run.json").read_text())
    assert data["meta"]["system"] == "car" and data["meta"]["gains"]["k_tail"] == [1.0]
    stored = Results.read(tmp_path / "run.npz")
    assert stored.q.shape == (1001, 4) and stored.lambda_.shape == (1001, 2)
    assert stored.meta == data["meta"]


def test_cli_run_bad_combination(capsys):
    assert main(["run", "trolley", "--trajectory", "lane-change", "--no-figures"]) == 2
    assert "only 'circle'" in capsys.readouterr().err


def test_cli_rejects_zero_horizon_and_urdf_options_on_built_ins(capsys):
    assert main(["run", "car", "--t-end", "0", "--no-figures"]) == 2
    assert "t_end must be > 0" in capsys.readouterr().err
    assert main(["run", "car", "--wheel-model", "full", "--no-figures"]) == 2
    assert "--wheel-model apply to URDF bases only" in capsys.readouterr().err


# --- one default per setting, read by Python and the command line (issue #25) ---------


def test_partial_gains_change_only_what_they_name():
    default = run.build_urdf_base("tiago", t_end=1.0).controller.gains
    mine = run.build_urdf_base("tiago", t_end=1.0, gains={"k0": 2.0}).controller.gains
    assert mine.k0 == 2.0 and default.k0 != 2.0
    for name in ("K_e", "k1", "k2", "k3", "k_tail", "rho", "K_lambda", "eps"):
        np.testing.assert_array_equal(getattr(mine, name), getattr(default, name), err_msg=name)
    model = run.read_robot("tiago").model
    np.testing.assert_allclose(mine.K_e, 5.0 * model.D(np.zeros(model.n)), rtol=1e-12)
    assert mine.eps == max(run.URDF_EPS, mine.rho) and mine.rho > 1.0
    whole = run.build_urdf_base("tiago", t_end=1.0, gains=Gains(k0=2.0)).controller.gains
    assert whole.rho == 1.0 and whole.eps == 2.0  # a Gains is taken whole, as documented
    builtin = run.build("car", t_end=1.0, gains={"k2": 3.0})["controller"].gains
    base = run.build("car", t_end=1.0)["controller"].gains
    assert builtin.k2 == 3.0 and builtin.rho == base.rho and builtin.k0 == base.k0


def test_unknown_gain_name_has_a_did_you_mean():
    with pytest.raises(errors.SettingError, match=r"unknown gain 'rh0' \(did you mean rho\?\)"):
        run.build("car", t_end=1.0, gains={"rh0": 2.0})


@pytest.fixture(scope="module")
def s_curve_12s(tmp_path_factory):
    """A 12 s S-curve (t, x, y): its horizon is its last sample in Python and the CLI."""
    t = np.linspace(0.0, 12.0, 61)
    path = tmp_path_factory.mktemp("paths") / "s12.csv"
    rows = [f"{a:.6f},{0.3 * a:.9f},{0.5 * np.sin(0.3 * a):.9f}" for a in t]
    path.write_text("t,x,y\n" + "\n".join(rows) + "\n")
    return path


def test_cli_and_python_agree_on_gains_horizon_and_offset(tmp_path, s_curve_12s, capsys):
    from nhmf.trajectory import PathSamples

    argv = ["run", "tiago", "--trajectory", str(s_curve_12s), "--gain", "k0=2"]
    argv += ["--gain", "K_e=300,300,5", "--offset", "0,0.1,0.05", "--no-figures"]
    assert main([*argv, "--out", str(tmp_path)]) == 0
    cli = Results.read(tmp_path / "run.json")
    gains = {"k0": 2, "K_e": np.diag([300.0, 300.0, 5.0])}
    path = PathSamples.read_csv(s_curve_12s)
    py = run.simulate_urdf_base("tiago", path, gains=gains, offset=(0.0, 0.1, 0.05))
    assert cli.meta["gains"] == py.meta["gains"]
    assert cli.t[-1] == py.t[-1] == pytest.approx(12.0)
    np.testing.assert_array_equal(cli.q, py.q)
    np.testing.assert_allclose(py.q[0] - py.q_d[0], [0.0, 0.1, 0.05], atol=1e-12)


def test_horizon_defaults_are_the_cli_ones():
    assert run.URDF_SCENARIO.t_end == run.URDF_CAR_SCENARIO.t_end == 40.0
    assert run.scenario("car", 4).t_end == 30.0
    assert run.build_urdf_base("tiago").trajectory is not None  # named: 40 s, no error


@pytest.mark.parametrize(
    ("kind", "label"),
    [
        ("robust", "robust"),
        ("adaptive", "adaptive"),
        ("computed-torque", "computed-torque"),
        ("pd", "kinematic-pd"),
    ],
)
def test_controller_kinds(kind, label):
    from nhmf import baselines

    r = run.simulate("car", t_end=0.05, controller=kind)
    assert r.meta["controller_kind"] == label
    ctrl = run.build("car", t_end=1.0, controller=kind)["controller"]
    assert baselines.controller_kind_of(ctrl) == label
    if kind == "computed-torque":
        assert ctrl.gains.rho == 0.0
    if kind == "adaptive":
        assert r.beta_hat.shape == (len(r.t), ctrl.n_params)


def test_unknown_controller_names_the_choices():
    with pytest.raises(errors.SettingError, match="unknown controller 'pid'.*robust, adaptive"):
        run.build("car", t_end=1.0, controller="pid")


# --- a run that fails keeps what it computed -------------------------------------------


def test_failed_run_keeps_the_samples_before_the_failure():
    from nhmf import paper

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        kept = paper.simulate(dt=0.1, on_failure="keep")
        with pytest.raises(errors.SimulationDivergedError) as info:
            paper.simulate(dt=0.1)
    assert kept.failed and kept.status == "failed"
    f = kept.failure
    assert f["kind"] == "SimulationDivergedError" and f["t"] == pytest.approx(info.value.t)
    assert f["message"] == str(info.value)
    assert kept.t[-1] < f["t"] and len(kept.t) >= 2
    for name in ("q", "qdot", "tau", "lambda_", "V"):
        assert np.all(np.isfinite(getattr(kept, name))), name
    # the kept samples are those of the same run stopped just before the failure
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        short = paper.simulate(dt=0.1, t_end=float(kept.t[-1]))
    assert short.status == "ok" and short.failure is None
    np.testing.assert_array_equal(kept.q, short.q)
    np.testing.assert_array_equal(kept.tau, short.tau)
    # rounded: no raw 17-digit floats, and a hint of what to try
    assert not __import__("re").search(r"\d\.\d{6,}", f["message"])
    assert "smaller dt" in f["message"]


def test_chart_departure_during_a_run_is_kept_with_a_hint():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = run.simulate("car", offset=(0.0, 2.0, 1.4, 0.0), t_end=10.0, on_failure="keep")
    assert r.failed, r.meta.get("status")
    assert r.failure["kind"] in ("ChartError", "SimulationDivergedError")
    assert 0.0 < r.failure["t"] <= 10.0 and r.t[-1] <= r.failure["t"]

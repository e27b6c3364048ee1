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

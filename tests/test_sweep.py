"""Robustness sweeps: the Sec. IV claim, local processes vs Dask, bad input."""

from __future__ import annotations

import csv
import io
import warnings

import numpy as np
import pytest

from nhmf import cli, errors, paper, sweep


def _comparable(rows):
    """The CSV of ``rows`` without the wall time (the only field that may differ)."""
    return sweep.to_csv([{**r, "wall_time": 0.0} for r in rows])


def test_sec4_robustness_200_inertia_sets_all_converge(tmp_path):
    """Sec. IV: one ρ = 1 for every (m, I_o) in the box it covers; all 200 runs converge."""
    spec = sweep.SweepSpec(samples=200, seed=2003, controllers=("robust",), t_end=10.0, dt=2e-3)
    prob = sweep.build_problem(spec)
    assert prob.rho == 1.0 and prob.rho_bound <= 1.0
    P = paper.paper_basis(prob.model)
    for beta, drawn in sweep.samples(spec):
        assert np.linalg.norm(P.T @ beta) <= 1.0  # inside the box rho = 1 covers
        assert 0.05 <= drawn["base_link.mass"] <= 0.7
    rows = sweep.run_sweep(spec, workers=2)
    assert len(rows) == 200
    bad = [r for r in rows if not r["converged"]]
    assert not bad, bad[:3]
    assert max(r["final_error"] for r in rows) <= 5e-3
    written = sweep.write_outputs(spec, rows, tmp_path)
    names = {p.name for p in written}
    assert {"sweep.csv", "sweep.json", "summary.md", "sweep_error.png", "sweep_error.svg"} <= names
    table = list(csv.DictReader(io.StringIO((tmp_path / "sweep.csv").read_text())))
    assert len(table) == 200 and all(r["converged"] == "True" for r in table)
    assert "| robust | 200/200 |" in (tmp_path / "summary.md").read_text()


def test_local_processes_and_dask_give_identical_rows():
    distributed = pytest.importorskip("distributed")
    spec = sweep.SweepSpec(
        samples=3, seed=7, controllers=("robust", "kinematic-pd"), t_end=1.0, dt=2e-3
    )
    local = sweep.run_sweep(spec, workers=2)
    inproc = sweep.run_sweep(spec, workers=1)
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        seen = []
        dask_rows = sweep.run_sweep(
            spec, scheduler=cluster.scheduler_address, progress=lambda d, n: seen.append((d, n))
        )
    assert seen[-1] == (6, 6)
    assert _comparable(local) == _comparable(dask_rows) == _comparable(inproc)
    assert [(r["sample"], r["controller"]) for r in local] == [
        (i, k) for i in range(3) for k in ("robust", "kinematic-pd")
    ]


def test_same_seed_same_samples_other_seed_other_samples():
    a = sweep.samples(sweep.SweepSpec(samples=5, seed=1))
    b = sweep.samples(sweep.SweepSpec(samples=5, seed=1))
    c = sweep.samples(sweep.SweepSpec(samples=5, seed=2))
    np.testing.assert_array_equal(np.array([x[0] for x in a]), np.array([x[0] for x in b]))
    assert not np.allclose(np.array([x[0] for x in a]), np.array([x[0] for x in c]))


def test_unreachable_scheduler_is_a_clear_error_and_writes_nothing(tmp_path, capsys):
    pytest.importorskip("distributed")
    spec = sweep.SweepSpec(samples=1, t_end=0.1)
    with pytest.raises(errors.SchedulerError, match=r"tcp://127\.0\.0\.1:9.*dask scheduler"):
        sweep.run_sweep(spec, scheduler="tcp://127.0.0.1:9", connect_timeout=1.0)
    out = tmp_path / "never"
    code = cli.main(["sweep", "paper", "--scheduler", "tcp://127.0.0.1:9", "--out", str(out)])
    assert code == 2
    assert "cannot reach the Dask scheduler" in capsys.readouterr().err
    assert not out.exists()


def test_cli_sweep_writes_the_table_and_figures(tmp_path, capsys):
    out = tmp_path / "sw"
    code = cli.main(
        ["sweep", "paper", "--samples", "2", "--workers", "1", "--t-end", "0.5", "--out", str(out)]
    )
    assert code == 0
    text = capsys.readouterr().out
    for kind in sweep.ALL_CONTROLLERS:
        assert f"| {kind} |" in text
    rows = list(csv.DictReader(io.StringIO((out / "sweep.csv").read_text())))
    assert len(rows) == 2 * len(sweep.ALL_CONTROLLERS)
    assert {"base_link.mass", "base_link.inertia.Izz", "chattering", "converged"} <= set(rows[0])
    assert (out / "sweep_error.png").stat().st_size > 0


def test_urdf_base_sweep_bounds_rho_from_the_ranges():
    spec = sweep.SweepSpec(
        system="diffdrive", samples=1, controllers=("robust", "adaptive"), t_end=1.0
    )
    prob = sweep.build_problem(spec)
    assert prob.rho == pytest.approx(prob.rho_bound)
    lo, hi = prob.ranges.box()
    for beta, _ in sweep.samples(sweep.SweepSpec(system="diffdrive", samples=20)):
        assert np.all(beta >= lo - 1e-12) and np.all(beta <= hi + 1e-12)
        assert np.linalg.norm(beta - prob.model.beta) <= prob.rho + 1e-12
    rows = sweep.run_sweep(spec, workers=1)
    assert [r["controller"] for r in rows] == ["robust", "adaptive"]
    assert np.isnan(rows[0]["beta_hat_error"]) and np.isfinite(rows[1]["beta_hat_error"])


def test_a_rho_that_does_not_bound_the_ranges_warns_with_the_bound():
    with pytest.warns(errors.RhoBoundWarning, match=r"guaranteed bound is 0\.98994") as rec:
        sweep.build_problem(sweep.SweepSpec(rho=0.5))
    (w,) = [w for w in rec if issubclass(w.category, errors.RhoBoundWarning)]
    assert w.message.rho == 0.5
    with warnings.catch_warnings():
        warnings.simplefilter("error", errors.RhoBoundWarning)
        sweep.build_problem(sweep.SweepSpec(rho=1.0))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"samples": 0}, "samples must be an integer >= 1"),
        ({"seed": -1}, "seed"),
        ({"controllers": ("robust", "pid")}, "controller must be one of robust, adaptive"),
        ({"controllers": ()}, "must not be empty"),
        ({"controllers": ("robust", "robust")}, "repeat"),
        ({"gamma": -1.0}, "gamma must be > 0"),
        ({"system": "diffdrive", "scale": (1.3, 0.7)}, "lower 1.3 > upper 0.7"),
        ({"system": "diffdrive", "scale": (1.0,)}, "scale must be a"),
        ({"scale": (0.5, 1.5)}, "scale applies to URDF bases"),
        ({"trajectory": "lane-change"}, "circle, exciting"),
        ({"integrator": "euler"}, "integrator must be one of"),
    ],
)
def test_bad_sweep_settings(kwargs, match):
    with pytest.raises(errors.SettingError, match=match):
        sweep.SweepSpec(**kwargs)


def test_bad_run_options():
    spec = sweep.SweepSpec(samples=1, t_end=0.1)
    with pytest.raises(errors.SettingError, match="not both"):
        sweep.run_sweep(spec, workers=2, scheduler="tcp://127.0.0.1:9")
    for bad in (0, 2.0, float("nan"), True):
        with pytest.raises(errors.SettingError, match="workers must be an integer >= 1"):
            sweep.run_sweep(spec, workers=bad)
    with pytest.raises(errors.SettingError, match="cannot sweep 'no-such-robot'"):
        sweep.build_problem(sweep.SweepSpec(system="no-such-robot"))


def test_an_interrupted_sweep_keeps_the_finished_runs(tmp_path, monkeypatch, capsys):
    spec = sweep.SweepSpec(samples=2, t_end=0.2, dt=2e-3)

    def stop_after_three(done, total):
        if done == 3:
            raise KeyboardInterrupt

    with pytest.raises(errors.SweepInterrupted, match="after 3 of 8 runs") as info:
        sweep.run_sweep(spec, workers=1, progress=stop_after_three)
    assert len(info.value.rows) == 3 and "base_link.mass" in info.value.rows[0]
    monkeypatch.setattr(sweep, "progress_bar", lambda: stop_after_three)
    out = tmp_path / "sw"
    argv = [
        "sweep",
        "paper",
        "--samples",
        "2",
        "--workers",
        "1",
        "--t-end",
        "0.2",
        "--out",
        str(out),
    ]
    assert cli.main(argv) == 130
    assert "the finished runs are in" in capsys.readouterr().err
    assert len((out / "sweep.partial.csv").read_text().splitlines()) == 1 + 3
    assert not (out / "sweep.csv").exists()


def test_a_run_that_fails_numerically_is_a_failed_row_not_an_aborted_sweep():
    """dt = 50 ms makes the Sec. IV loop blow up (non-finite inputs, overflow)."""
    spec = sweep.SweepSpec(samples=1, controllers=("robust", "kinematic-pd"), t_end=2.0, dt=0.05)
    rows = sweep.run_sweep(spec, workers=1)
    assert len(rows) == 2
    failed = [r for r in rows if not r["converged"]]
    assert failed and all(r["error"] for r in failed)
    assert "error" in sweep.to_csv(rows).splitlines()[0]


def test_controllers_as_one_string_and_the_cli_list_matches():
    assert sweep.SweepSpec(controllers="robust,adaptive").controllers == ("robust", "adaptive")
    assert cli.CONTROLLERS == sweep.ALL_CONTROLLERS


def test_adaptive_start_and_box_respect_the_ranges():
    """β̂(0) = β₀ is projected into the β box when the nominal lies outside the ranges."""
    spec = sweep.SweepSpec(system="diffdrive", samples=1, scale=(1.1, 1.3), t_end=1.0)
    prob = sweep.build_problem(spec)
    ctrl = sweep.make_controller(prob, "adaptive")
    lo, hi = prob.ranges.box()
    start = ctrl.initial_beta_hat()
    assert np.all(start >= lo - 1e-12) and np.all(start <= hi + 1e-12)
    assert not np.allclose(start, prob.model.beta)  # the nominal (scale 1) is outside


def test_the_estimate_error_is_relative_in_base_parameters():
    from types import SimpleNamespace

    prob = sweep.build_problem(sweep.SweepSpec())
    beta = prob.model.beta.copy()
    beta[[0, 9]] = [0.6, 0.2]
    exact = SimpleNamespace(beta_hat=np.array([[0.6, 0.2]]))  # β̂ = the plant's [m, I_o]
    assert sweep._estimate_error(prob, exact, beta) == pytest.approx(0.0, abs=1e-12)
    off = SimpleNamespace(beta_hat=np.array([[0.6 * 1.1, 0.2]]))
    assert sweep._estimate_error(prob, off, beta) == pytest.approx(
        0.06 / np.hypot(0.6, 0.2), rel=1e-9
    )


def test_spec_takes_the_urdf_base_options():
    from nhmf.sweep import SweepSpec

    s = SweepSpec(
        system="diffdrive", wheels=["wheel_left_joint", "wheel_right_joint"], track_scale=1.2
    )
    assert s.wheels == ("wheel_left_joint", "wheel_right_joint") and s.track_scale == 1.2
    with pytest.raises(errors.SettingError, match="wheels must be two joint names"):
        SweepSpec(system="diffdrive", wheels="left,right")
    with pytest.raises(errors.SettingError, match="track_scale"):
        SweepSpec(system="diffdrive", track_scale=0.0)

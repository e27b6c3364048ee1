"""Flat trajectories: the chain (12) and exact derivatives; named trajectories' checks."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from nhmf import errors, run, systems
from nhmf.trajectory import FlatTrajectory


@pytest.mark.parametrize("n", [3, 4, 5, 6])
def test_flat_trajectory_obeys_eq_12(n):
    t = sp.Symbol("t")
    traj = FlatTrajectory(0.8 * t + 0.1 * sp.sin(t), 0.5 * sp.sin(0.3 * t) + 0.1 * t**2, t, n=n)
    h = 1e-5
    for tt in (0.3, 1.7, 4.0):
        d, dp, dm = traj.at(tt), traj.at(tt + h), traj.at(tt - h)
        ydot = (dp.y - dm.y) / (2 * h)
        u1, u2 = d.ud1[0], d.ud2[0]
        np.testing.assert_allclose(
            ydot, np.concatenate([[u1], u1 * d.y[2:], [u2]]), rtol=1e-6, atol=1e-8
        )
        np.testing.assert_allclose(
            (dp.ud1[:-1] - dm.ud1[:-1]) / (2 * h), d.ud1[1:], rtol=1e-5, atol=1e-7
        )
        np.testing.assert_allclose(
            (dp.ud2[0] - dm.ud2[0]) / (2 * h), d.ud2[1], rtol=1e-5, atol=1e-7
        )
        assert d.ud1.size == n


def test_named_trajectories_start_inside_the_chart():
    for name in ("car", "tractor-trailer", "knife-edge"):
        s = systems.get(name)
        for traj in ("circle", "lane-change"):
            tr = run.make_trajectory(s, traj, radius=25.0, speed=1.0, t_end=30.0)
            for tt in np.linspace(0, 30, 31):
                s.chained.check_chart(tr.at(float(tt)).q)


def test_circle_arc_too_tight_for_the_chart():
    with pytest.raises(errors.TrajectoryError, match="need radius > speed"):
        run.make_trajectory(systems.get("car"), "circle", radius=10.0, speed=1.0, t_end=30.0)


def test_trolley_has_no_lane_change_and_names_are_checked():
    with pytest.raises(errors.SettingError, match="Assumption A1"):
        run.make_trajectory(systems.get("trolley"), "lane-change", radius=2, speed=2, t_end=20)
    with pytest.raises(errors.SettingError, match="valid trajectories: circle, lane-change"):
        run.make_trajectory(systems.get("car"), "figure9", radius=2, speed=2, t_end=20)
    with pytest.raises(errors.SettingError, match="n >= 3"):
        FlatTrajectory(sp.Symbol("t"), 0, sp.Symbol("t"), n=2)


# ------------------------------------------------------------------ paths from samples
def _write_csv(path, columns, header):
    np.savetxt(path, np.column_stack(columns), delimiter=",", header=header, comments="")
    return path


def _s_curve(t):
    """A hand-made S-curve: 0.3 m/s along x, one sine period of lateral sway."""
    x = 0.3 * t
    return x, 0.5 * np.sin(0.6 * x)


def _analytic(system, mode):
    t = sp.Symbol("t", real=True)
    if mode == "heading":  # the trolley: y1 = theta = psi - pi/2 on an ellipse
        X, Y = 2.5 * sp.cos(0.8 * t), 1.5 * sp.sin(0.8 * t)
        th = sp.atan2(sp.diff(Y, t), sp.diff(X, t)) - sp.pi / 2
        y1, y2 = th, X * sp.cos(th) + Y * sp.sin(th)
    else:  # knife edge, car: (y1, y2) = (x, y) on the S-curve
        X, Y = 0.3 * t, 0.5 * sp.sin(0.18 * t)
        y1, y2 = X, Y
    ref = FlatTrajectory(y1, y2, t, n=system.chained.n, chained=system.chained)
    fx, fy = sp.lambdify(t, X, "numpy"), sp.lambdify(t, Y, "numpy")
    return ref, fx, fy


@pytest.mark.parametrize(
    ("name", "mode"), [("trolley", "heading"), ("knife-edge", "position"), ("car", "position")]
)
def test_spline_flat_outputs_equal_the_analytic_chain(name, mode):
    """The spline's exact derivatives against the symbolic chain (12) of the same path
    (an independent derivation), away from the ends; and the chain identity itself."""
    from nhmf.trajectory import flat_kind

    s = systems.get(name)
    ref, fx, fy = _analytic(s, mode)
    ts = np.linspace(0.0, 8.0, 161)
    traj = FlatTrajectory.from_samples(ts, fx(ts), fy(ts), chained=s.chained)
    assert flat_kind(s.chained)[0] == mode == traj.mode
    assert traj.degree == s.chained.n + (2 if mode == "heading" else 1)
    for tt in (1.3, 4.05, 6.6):
        a, b = traj.at(tt), ref.at(tt)
        wrap = 2 * np.pi * np.round((a.y[0] - b.y[0]) / (2 * np.pi)) if mode == "heading" else 0
        np.testing.assert_allclose(a.y - [wrap, *[0] * (s.chained.n - 1)], b.y, atol=1e-7)
        np.testing.assert_allclose(a.ud1, b.ud1, rtol=1e-3, atol=2e-4)
        np.testing.assert_allclose(a.ud2, b.ud2, rtol=1e-3, atol=2e-4)
        np.testing.assert_allclose(a.q[:2], b.q[:2], atol=1e-7)
        h = 1e-4  # eq. (12) on the spline: dy/dt = (u1, u1 y3, …, u2)
        yd = (traj.at(tt + h).y - traj.at(tt - h).y) / (2 * h)
        u1, u2 = a.ud1[0], a.ud2[0]
        np.testing.assert_allclose(yd, np.concatenate([[u1], u1 * a.y[2:], [u2]]), atol=1e-6)


@pytest.mark.slow
def test_s_curve_csv_is_tracked_by_tiago(tmp_path):
    from nhmf.trajectory import PathSamples

    t = np.linspace(0.0, 10.0, 101)
    csv = _write_csv(tmp_path / "s.csv", [t, *_s_curve(t)], "t,x,y")
    path = PathSamples.read_csv(csv)
    res = run.simulate_urdf_base("tiago", path, offset=(0.0, 0.0, 0.0), t_end=3.0)
    err = np.linalg.norm(res.q[:, :2] - res.q_d[:, :2], axis=1)
    assert err.max() <= 1e-3
    assert res.meta["trajectory"] == str(csv)
    # q_d is the path itself: the reference point passes the CSV's samples
    np.testing.assert_allclose(res.q_d[::100, :2], np.column_stack(_s_curve(t))[:31], atol=1e-9)


@pytest.mark.slow
def test_trolley_tracks_a_sampled_circle_as_the_named_one(tmp_path):
    """The paper's circle as a CSV (t, x, y, theta) is the named circle: same q_d, the
    same closed loop to 1e-6, and tracked to <= 1e-3 m."""
    from nhmf.trajectory import PathSamples

    t = np.linspace(0.0, 8.0, 161)
    csv = _write_csv(tmp_path / "c.csv", [t, 2 * np.cos(t), 2 * np.sin(t), t], "t,x,y,theta")
    kw = {"offset": (0.0, 0.0, 0.0), "t_end": 3.0, "start_moving": True}
    res = run.simulate("trolley", PathSamples.read_csv(csv), **kw)
    named = run.simulate("trolley", "circle", **kw)
    np.testing.assert_allclose(res.q_d, named.q_d, atol=1e-7)
    np.testing.assert_allclose(res.q, named.q, atol=1e-6)
    err = np.linalg.norm(res.q[:, :2] - res.q_d[:, :2], axis=1)
    assert err.max() <= 1e-3


def test_s_curve_breaks_the_trolleys_chart_at_its_inflection(tmp_path):
    """The trolley's y1 = theta: at an S-curve's inflection theta_dot_d = 0 (A1 fails);
    refused with the time and the place of the first one."""
    t = np.linspace(0.0, 20.0, 201)
    x, y = _s_curve(t)
    with pytest.raises(errors.TrajectoryError, match="Assumption A1 fails at t = ") as exc:
        FlatTrajectory.from_samples(
            t, x, y - 0.5 * np.sin(0.6 * 3.0), chained=systems.get("trolley").chained
        )
    # inflections of sin(0.18 t + ...) : x = k pi / 0.6; the first inside is t = pi/0.18
    text = str(exc.value)
    t_fail = float(text.split("t = ")[1].split(" s")[0])
    assert min(abs(t_fail - k * np.pi / 0.18) for k in range(4)) < 0.05
    assert "(x, y) = (" in text and "turning" in text


def test_reversal_is_refused_with_its_time():
    t = np.linspace(0.0, 10.0, 201)
    s = 5 * np.sin(0.3 * t)  # back and forth along a line: reverses at t = pi / 0.6
    for name in ("car", "trolley"):
        with pytest.raises(errors.TrajectoryError, match="reverses at t = ") as exc:
            FlatTrajectory.from_samples(t, s, 0.5 * s, chained=systems.get(name).chained)
        t_rev = float(str(exc.value).split("t = ")[1].split(" s")[0])
        assert abs(t_rev - np.pi / 0.6) < 0.02


def test_theta_column_must_be_the_heading():
    from nhmf.trajectory import PathSamples

    t = np.linspace(0.0, 8.0, 81)
    chained = systems.get("car").chained
    x, y = _s_curve(t)
    backwards = PathSamples(t, x, y, np.full_like(t, np.pi))
    with pytest.raises(errors.TrajectoryError, match="runs backwards at sample 0"):
        FlatTrajectory.from_samples(backwards, chained=chained)
    with pytest.raises(errors.TrajectoryError, match="differs by"):
        FlatTrajectory.from_samples(PathSamples(t, x, y, np.full_like(t, 0.5)), chained=chained)


@pytest.mark.parametrize(
    ("rows", "match"),
    [
        (
            "t,x,y\n0,0,0\n0.2,0.1,0\n0.1,0.2,0\n",
            r"time must increase strictly, but t = 0\.1 s at line 4",
        ),
        ("t,x,y\n0,0,0\n0.1,nan,0\n0.2,0.2,0\n", r"line 3 is not finite"),
        ("t,x,y\n0,0,0\n0.1,,0\n0.2,0.2,0\n", r"line 3 is not finite"),
        (
            "t,x,y,theta\n0,0,0,0\n1,1,0,10\n",
            r"theta jumps by 10 between line 2 and line 3 .*radians",
        ),
        ("time,x,y\n0,0,0\n", r"header 'time,x,y'; expected t,x,y"),
        ("t,x,y\n0,0\n", r"line 2 has 2 fields"),
        ("x,y\n0,0\n1,0\n", r"waypoints without times: give a speed"),
        ("t,x,y\n0,0,0\n1,1,0\n", r"2 samples are too few for a degree-5 spline"),
    ],
)
def test_bad_csv_is_one_clear_line(tmp_path, rows, match):
    from nhmf.trajectory import PathSamples

    p = tmp_path / "bad.csv"
    p.write_text(rows)
    with pytest.raises(errors.TrajectoryError, match=match) as exc:
        FlatTrajectory.from_samples(PathSamples.read_csv(p), chained=systems.get("car").chained)
    assert "\n" not in str(exc.value)


def test_waypoints_at_a_speed(tmp_path):
    from nhmf.trajectory import PathSamples

    x = np.linspace(0.0, 6.0, 25)
    p = _write_csv(tmp_path / "w.csv", [x, 0.4 * np.sin(x)], "x,y")
    path = PathSamples.read_csv(p, speed=0.5)
    length = np.sum(np.hypot(np.diff(x), np.diff(0.4 * np.sin(x))))
    assert path.duration == pytest.approx(length / 0.5)
    traj = FlatTrajectory.from_samples(path, chained=systems.get("car").chained)
    d = traj.at(path.t[7])
    np.testing.assert_allclose(d.y[:2], [x[7], 0.4 * np.sin(x[7])], atol=1e-12)
    with pytest.raises(errors.TrajectoryError, match="a speed applies to x,y waypoints only"):
        PathSamples.read_csv(_write_csv(tmp_path / "t.csv", [x, x, x], "t,x,y"), speed=1.0)
    with pytest.raises(errors.TrajectoryError, match="past the last sample"):
        FlatTrajectory.from_samples(path, chained=systems.get("car").chained, t_end=1e3)


def test_cli_refuses_a_bad_file_before_running(tmp_path, monkeypatch, capsys):
    from nhmf.cli import main

    def fail(*_a, **_kw):
        raise AssertionError("simulated although the file was bad")

    monkeypatch.setattr(run, "simulate", fail)
    monkeypatch.setattr(run, "simulate_urdf_base", fail)
    bad = tmp_path / "bad.csv"
    bad.write_text("t,x,y\n0,0,0\n0.2,0.1,0\n0.1,0.2,0\n")
    t = np.linspace(0.0, 10.0, 201)
    rev = _write_csv(tmp_path / "rev.csv", [t, 5 * np.sin(0.3 * t), np.sin(0.3 * t)], "t,x,y")
    for system, f in (("car", bad), ("tiago", bad), ("car", rev), ("trolley", rev)):
        assert main(["run", system, "--trajectory", str(f), "--out", str(tmp_path / "o")]) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("nhmf: error: ") and "\n" not in err, err
        assert ("time must increase" if f == bad else "reverses at t = ") in err
    assert main(["run", "car", "--trajectory", str(rev), "--radius", "3"]) == 2
    assert (
        "--radius applies to --trajectory circle and figure-eight only" in capsys.readouterr().err
    )


@pytest.mark.parametrize("mode", ["heading", "position"])
def test_spline_jets_over_an_array_are_the_scalar_jets(mode):
    """_Spline.jets does jet's operations over an array: the same numbers, bit for bit
    (inside the samples, on the knots and past both ends)."""
    s = systems.get("trolley" if mode == "heading" else "car")
    _, fx, fy = _analytic(s, mode)
    ts = np.linspace(0.0, 8.0, 81)
    traj = FlatTrajectory.from_samples(ts, fx(ts), fy(ts), chained=s.chained)
    tq = np.concatenate([np.linspace(-0.5, 8.5, 301), ts])
    K = traj._K
    for spline in (traj._sx, traj._sy):
        want = np.array([spline.jet(float(t), K + 2) for t in tq]).T
        np.testing.assert_array_equal(spline.jets(tq, K + 2), want)


def test_configuration_jets_of_the_wrong_shape_are_refused():
    from nhmf.chained import TrolleyChainedForm
    from nhmf.trajectory import ConfigurationTrajectory, trolley_circle

    ch = TrolleyChainedForm()
    good = trolley_circle(ch)
    bad = ConfigurationTrajectory(good.jet, ch, jets=lambda ts: np.zeros((ts.size, 3)))
    with pytest.raises(errors.TrajectoryError, match=r"jets\(ts\) must have shape \(4, 4, 3\)"):
        bad.sample_block(np.arange(4.0))
    assert ConfigurationTrajectory(good.jet, ch).sample_block(np.arange(4.0)) is None


def test_a_trajectory_file_of_too_many_samples_is_refused_before_the_spline(tmp_path):
    from nhmf.trajectory import MAX_CSV_ROWS, PathSamples

    n = MAX_CSV_ROWS + 1
    t = np.linspace(0.0, n / 100.0, n)
    p = tmp_path / "long.csv"
    np.savetxt(p, np.c_[t, 0.3 * t, 0.0 * t], delimiter=",", header="t,x,y", comments="")
    with pytest.raises(errors.TrajectoryError, match=f"has {n} samples, more than the"):
        PathSamples.read_csv(p)  # on reading: no spline is fitted


def test_a_path_of_values_beyond_any_base_is_refused_before_its_spline_overflows(tmp_path):
    from nhmf.trajectory import PathSamples

    p = tmp_path / "far.csv"
    rows = "".join(f"{k},{k}e300,0\n" for k in range(8))
    p.write_text("t,x,y\n" + rows)
    with pytest.raises(errors.TrajectoryError, match=r"line 3 has a value beyond ±1e\+07"):
        PathSamples.read_csv(p)


def test_a1_refusal_cites_the_first_time_it_fails():
    """A decaying wave y = 2 e^(-0.3 x) sin x: the trolley's y1 = theta fails A1 first
    near its first inflection (t ~ 2 s); the slowest sample is at a later, flatter one
    (t ~ 5.2 s), which the refusal used to cite."""
    t = np.linspace(0.0, 12.0, 241)
    x = t + 0.5
    y = 2 * np.exp(-0.3 * x) * np.sin(x)
    with pytest.raises(errors.TrajectoryError, match="Assumption A1 fails at t = ") as exc:
        FlatTrajectory.from_samples(t, x, y, chained=systems.get("trolley").chained)
    t_fail = float(str(exc.value).split("t = ")[1].split(" s")[0])
    assert 1.5 < t_fail < 2.5

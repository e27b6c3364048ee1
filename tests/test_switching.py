"""Chart switching (nhmf.switching): the rotation identities it rests on, the plan, the
closed loop through the switches, and the refusals."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from conftest import check_V_jumps
from nhmf import run, switching, systems
from nhmf.errors import ChartError, TrajectoryError
from nhmf.simulate import SimOptions, constrained_dynamics
from nhmf.simulate import simulate as run_loop
from nhmf.trajectory import PathSamples

DATA = Path(__file__).resolve().parents[1] / "examples"  # rounded_square.csv, a user's path


@pytest.fixture(scope="module")
def tiago():
    return run.read_robot("tiago")


def _dT(n, a):
    T = np.eye(n)
    T[:2, :2] = [[math.cos(a), math.sin(a)], [-math.sin(a), math.cos(a)]]
    return T


def _models(tiago):
    from nhmf.model import load

    car = systems.get("car")
    yield "tiago", tiago.model, tiago.constraints
    yield "car", load(car.spec.robot), car.constraints
    tt = systems.get("tractor-trailer")
    yield "tractor-trailer", load(tt.spec.robot), tt.constraints


def test_rotating_the_world_leaves_D_C_G_J_R_B_and_lambda_invariant(tiago):
    rng = np.random.default_rng(25)
    for name, model, cons in _models(tiago):
        n = cons.n
        for _ in range(5):
            q = rng.uniform(-1.5, 1.5, n)
            v = rng.normal(size=cons.p)
            qdot = cons.R(q) @ v
            F = rng.normal(size=n)
            a = float(rng.uniform(-4.0, 4.0))
            T, qr, qdr = _dT(n, a), switching.rotate(q, a), switching.rotate_velocity(qdot, a)
            np.testing.assert_allclose(qdr, T @ qdot, atol=1e-14)
            np.testing.assert_allclose(model.D(qr), T @ model.D(q) @ T.T, atol=1e-11, err_msg=name)
            np.testing.assert_allclose(
                model.C(qr, qdr), T @ model.C(q, qdot) @ T.T, atol=1e-11, err_msg=name
            )
            np.testing.assert_allclose(model.G(qr), T @ model.G(q), atol=1e-11, err_msg=name)
            np.testing.assert_allclose(cons.J(qr), cons.J(q) @ T.T, atol=1e-13, err_msg=name)
            np.testing.assert_allclose(cons.R(qr), T @ cons.R(q), atol=1e-13, err_msg=name)
            np.testing.assert_allclose(cons.B(qr), T @ cons.B(q), atol=1e-13, err_msg=name)
            # the same motion and the same constraint force in the rotated world
            vdot, lam = constrained_dynamics(model, cons, q, v, F)
            vdot_r, lam_r = constrained_dynamics(model, cons, qr, v, T @ F)
            np.testing.assert_allclose(vdot_r, vdot, rtol=1e-10, atol=1e-10, err_msg=name)
            np.testing.assert_allclose(lam_r, lam, rtol=1e-10, atol=1e-10, err_msg=name)
        assert switching.planar_symmetry_error(cons) < 1e-12


def test_abstract_chain_is_not_planar_and_is_refused():
    chain = systems.get("chain-3")
    assert switching.planar_symmetry_error(chain.constraints) > 1e-3
    with pytest.raises(Exception, match="rotated world"):
        run.build("chain-3", "figure-eight")
    with pytest.raises(Exception, match="only 'circle'"):
        run.build("trolley", "lane-change")


def test_trolley_figure_eight_in_its_forward_chart():
    """The paper's trolley (forward = body +y) in its forward chart y = (x, y, tan psi),
    psi = theta + pi/2, re-anchored: from the paper's start (1 m, 0.5 rad off, at rest)
    the error falls by three orders in 20 s, and lambda tracks lambda_d = 10 N."""
    r = run.simulate("trolley", "figure-eight", t_end=20.0)
    e = _errors(r)
    assert r.meta["chart_switches"] and "re-anchored" in r.meta["chart"]
    assert e[0] == pytest.approx(1.0) and e[-1] < 1e-2
    assert abs(r.lambda_[-1, 0] - 10.0) < 0.2


def test_trolley_takes_a_path_its_heading_chart_cannot_hold():
    """The S-curve has an inflection (theta_dot_d = 0 at t = 0): the trolley's heading chart
    refuses it, so it runs in the trolley's forward chart, the error falling from the start."""
    path = PathSamples.read_csv(DATA / "s_curve.csv")
    with pytest.raises(TrajectoryError, match="Assumption A1"):
        _heading_only(path)
    r = run.simulate("trolley", path, t_end=20.0)
    assert r.meta["chart"] != systems.get("trolley").chained.chart
    e = _errors(r)
    assert e[-1] < 2e-3 and e[-1] < e[0] / 100


def _heading_only(path: PathSamples) -> None:
    from nhmf.trajectory import FlatTrajectory

    FlatTrajectory.from_samples(path, chained=systems.get("trolley").chained, t_end=20.0)


def test_plan_switches_at_the_threshold_with_the_dwell_time(tiago):
    setup = tiago.setup("figure-eight", t_end=60.0)
    traj = setup.trajectory
    assert isinstance(traj, switching.SwitchedTrajectory)
    dt = 1e-3
    ks = traj.plan(dt)
    psi, _, _ = switching.heading(traj.path, np.arange(60001) * dt)
    assert ks[0] == (0, pytest.approx(psi[0])) and psi[0] == pytest.approx(math.pi / 4)
    bounds = [k for k, _ in ks[1:]] + [60000]
    for (k0, a), k1 in zip(ks, bounds, strict=True):
        assert a == pytest.approx(psi[k0], abs=0)
        gap = np.abs(psi[k0:k1] - a)
        assert gap.max() < switching.THRESHOLD  # the chart holds the path with margin pi/6
        if k1 < 60000:
            assert abs(psi[k1] - a) >= switching.THRESHOLD
    gaps = np.diff([k for k, _ in ks]) * dt
    assert len(ks) > 10 and gaps.min() >= traj.dwell_bound() - dt
    # the bound is nearly reached (the tightest lobe), not a loose number
    assert gaps.min() < 1.5 * traj.dwell_bound()


def _errors(r):
    return np.linalg.norm(r.q[:, :2] - r.q_d[:, :2], axis=1)


def test_figure_eight_on_tiago_tracked_through_every_switch(tiago):
    setup = tiago.setup("figure-eight", t_end=60.0)
    q0, _ = setup.start()
    assert np.linalg.norm(q0[:2] - setup.trajectory.at(0.0).q[:2]) == pytest.approx(0.2)
    r = run.simulate_urdf_base(tiago, "figure-eight", t_end=60.0)
    e = _errors(r)
    sw = r.meta["chart_switches"]
    assert e[-1] <= 1e-3 and e[0] == pytest.approx(0.2)
    assert len(sw) >= 20 and r.meta["compiled_loop"] == r.t.size + len(sw)
    for s in sw:
        k = round(s["t"] / 1e-3)
        # the state does not move at a switch: the world error is continuous
        assert abs(e[k] - e[k - 1]) <= 1e-3 * 0.5
        # the world heading stays in the new chart with margin
        psi = r.q[k:, 2]
        assert abs(psi[0] - s["alpha"]) < math.pi / 3 + 0.05
    # after the transient every switch finds a small error, and the error stays small
    late = r.t > 10
    assert e[late].max() < 5e-4
    assert np.all(np.diff(r.t) > 0) and r.t[-1] == pytest.approx(60.0)


def test_V_jump_at_a_switch_is_the_chart_change_and_bounded(tiago):
    """V_after is V of the same state in the new chart; its ratio to V_before is bounded
    by the local constant c of the chart change (the largest generalized eigenvalue of
    V_new's and V_old's Hessians at the desired state), not by the run."""
    r = run.simulate_urdf_base(tiago, "figure-eight", t_end=30.0)
    setup = tiago.setup("figure-eight", t_end=30.0)
    assert check_V_jumps(r, setup) >= 5


def test_without_re_anchoring_the_figure_eight_leaves_the_chart(tiago, monkeypatch):
    """The mutation: one chart for the whole run (no switch) fails; so the test above
    fails when the re-anchoring is removed."""
    setup = tiago.setup("figure-eight", t_end=20.0)
    traj = setup.trajectory
    first = traj.plan(1e-3)[:1]
    monkeypatch.setattr(type(traj), "plan", lambda self, dt, steps=None: first)
    q0, qd0 = setup.start()
    with pytest.raises(ChartError, match="anchored at"):
        run_loop(setup.model, setup.controller, traj, q0=q0, qdot0=qd0,
                 options=SimOptions(t_end=20.0, actuation="wheels"))  # fmt: skip


def test_one_segment_at_alpha_zero_is_the_existing_loop(monkeypatch):
    """The driver with a single chart anchored at 0 reproduces the plain run of the same
    path (the lane change) to round-off: the segments are the existing loop."""
    import sympy as sp

    parts = run.build("car", "lane-change", t_end=10.0)
    plain = run.simulate("car", "lane-change", t_end=10.0)
    t = sp.Symbol("t", real=True)
    x = 1.0 * t
    y = sp.Float(1.0) * (1 + sp.tanh((x - 10.0 / 3) / 2))
    path = switching.PathJets.from_sympy(x, y, t, order=4, source="lane-change")
    traj = switching.SwitchedTrajectory(path, parts["system"].chained, t_end=10.0, name="lc")
    monkeypatch.setattr(type(traj), "plan", lambda self, dt, steps=None: [(0, 0.0)])
    sc = parts["scenario"]
    r = run_loop(parts["model"], parts["controller"], traj, q0=plain.q[0], qdot0=plain.qdot[0],
                 options=SimOptions(t_end=10.0))  # fmt: skip
    assert r.meta["chart_switches"] == [] and sc.lambda_d == 0.0
    for name in ("q", "q_d", "qdot", "y", "y_d", "u", "z", "tau", "V"):
        np.testing.assert_allclose(getattr(r, name), getattr(plain, name), rtol=1e-9, atol=1e-9)


def test_circle_and_lane_change_do_not_switch(tiago):
    for traj in ("circle", "lane-change"):
        setup = tiago.setup(traj, t_end=5.0)
        assert not isinstance(setup.trajectory, switching.SwitchedTrajectory)
        r = run.simulate_urdf_base(tiago, traj, t_end=1.0)
        assert "chart_switches" not in r.meta
    r = run.simulate("car", "lane-change", t_end=1.0)
    assert "chart_switches" not in r.meta


def test_car_figure_eight_tracked():
    r = run.simulate("car", "figure-eight", t_end=60.0, radius=5.0, offset=(0.0, 0.2, 0.0, 0.0))
    assert _errors(r)[-1] <= 1e-3 and len(r.meta["chart_switches"]) >= 10


def rounded_square_eight(a: float = 3.0, duration: float = 60.0) -> np.ndarray:
    """examples/rounded_square.csv: two superellipse loops x⁴ + (y ∓ a)⁴ = a⁴ joined at
    the origin (heading +x there), the upper one counter-clockwise, the lower one
    clockwise (the heading turns through +2π, then −2π), at constant speed, 10 Hz."""
    s = np.linspace(0.0, 2 * math.pi, 200_001)
    loops = []
    for sign, cy in ((1, a), (-1, -a)):
        ang = -sign * math.pi / 2 + sign * s
        r = a / (np.cos(ang) ** 4 + np.sin(ang) ** 4) ** 0.25
        loops.append(np.stack([r * np.cos(ang), cy + r * np.sin(ang)], 1))
    P = np.vstack([loops[0], loops[1][1:]])
    d = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(P, axis=0).T))])
    t = np.arange(0.0, duration + 1e-9, 0.1)
    dd = t / duration * d[-1]
    return np.stack([t, np.interp(dd, d, P[:, 0]), np.interp(dd, d, P[:, 1])], 1)


def test_the_rounded_square_file_is_its_recipe():
    got = np.loadtxt(DATA / "rounded_square.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(got, rounded_square_eight(), atol=1e-6)


@pytest.mark.parametrize("robot", ["tiago", "car"])
def test_rounded_square_both_ways_tracked(robot, tiago):
    path = PathSamples.read_csv(DATA / "rounded_square.csv")
    if robot == "tiago":
        r = run.simulate_urdf_base(tiago, path, t_end=60.0)
    else:
        r = run.simulate("car", path, t_end=60.0, offset=(0.0, 0.2, 0.0, 0.0))
    psi = np.unwrap(np.arctan2(np.diff(r.q_d[:, 1]), np.diff(r.q_d[:, 0])))
    assert psi.max() - psi[0] > 1.9 * math.pi and psi.max() - psi[-1] > 1.9 * math.pi
    assert _errors(r)[-1] <= 1e-3 and len(r.meta["chart_switches"]) >= 8


def test_a_path_that_stops_or_reverses_is_refused_at_its_first_time_and_place(tiago):
    t = np.linspace(0.0, 10.0, 101)
    x = 2.0 * t - 0.2 * t**2  # stops (5 % of the peak speed) at t = 4.75 s, x = 4.99 m
    path = PathSamples(t, x, 0.1 * np.sin(t), source="back.csv")
    with pytest.raises(
        TrajectoryError, match=r"back\.csv: the path stops at t = 4\.7\d* s, \(x, y\) = \(4\.9\d*,"
    ):
        tiago.setup(path, t_end=10.0)


def test_records_are_in_the_world_frame_through_the_switches():
    """Every row of a switched run, whichever chart it ran in, satisfies the world-frame
    identities: J(q) q̇ = 0, and the recorded generalized force F gives the recorded λ
    through the plant (1)–(2) at the recorded world state (so F was rotated back)."""
    from nhmf.model import load

    car = systems.get("car")
    model, cons = load(car.spec.robot), car.constraints
    r = run.simulate("car", "figure-eight", t_end=20.0, radius=5.0)
    starts = [round(s["t"] / 1e-3) for s in r.meta["chart_switches"]]
    assert len(starts) >= 4
    rng = np.random.default_rng(7)
    rows = sorted({*starts, *(k - 1 for k in starts), *rng.integers(0, r.t.size, 20).tolist()})
    for k in rows:
        q, qdot = r.q[k], r.qdot[k]
        assert abs(cons.J(q) @ qdot).max() < 1e-9
        v = cons.velocities(q, qdot)
        _, lam = constrained_dynamics(model, cons, q, v, r.tau[k])
        np.testing.assert_allclose(lam, r.lambda_[k], rtol=1e-6, atol=1e-6)

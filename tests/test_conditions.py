"""nhmf.conditions: the sampled loop (rate, hold, delay), encoders, noise, disturbance."""

from __future__ import annotations

import math

import numpy as np
import pytest

from nhmf import errors, paper
from nhmf.conditions import (
    Conditions,
    Disturbance,
    draws,
    measure,
    quantise,
    rotational,
    velocity_estimate,
)
from nhmf.simulate import SimOptions, simulate

FIELDS = ("q", "qdot", "y", "u", "z", "eta", "tau", "lambda_", "V", "V1")


@pytest.fixture(scope="module")
def parts():
    return paper.build()


def run(parts, cond, *, t_end=1.0, dt=1e-3, **kw):
    opts = SimOptions(t_end=t_end, dt=dt, conditions=cond, **kw)
    return simulate(
        parts["plant"],
        parts["controller"],
        parts["trajectory"],
        q0=paper.Q0,
        qdot0=paper.QDOT0,
        lambda_d=paper.LAMBDA_D,
        options=opts,
    )


@pytest.fixture(scope="module")
def ideal(parts):
    return run(parts, None)


# ------------------------------------------------------------------ off = unchanged
def test_off_and_rate_equal_to_the_plant_rate_is_bit_for_bit(parts, ideal):
    for cond in (Conditions(), Conditions(control_rate=1000.0, seed=7)):
        res = run(parts, cond)
        for f in FIELDS:
            assert np.array_equal(getattr(res, f), getattr(ideal, f)), f
        assert "conditions" not in res.meta


def test_sampled_loop_with_everything_off_is_the_ideal_loop(parts, ideal, monkeypatch):
    # the sampled loop's own path (hold of one step, no delay, exact sensors) against the
    # ideal loop: the same dynamics by another order of operations, to round-off
    monkeypatch.setattr(SimOptions, "sampled", lambda self: True)
    res = run(parts, Conditions())
    for f in FIELDS:
        a, b = getattr(res, f), getattr(ideal, f)
        assert np.abs(a - b).max() <= 1e-9 * (1 + np.abs(b).max()), f


# ------------------------------------------------------------------ hold and delay
def changes(tau):
    """The steps k ≥ 1 at which τ differs from step k − 1."""
    return np.flatnonzero(np.any(tau[1:] != tau[:-1], axis=1)) + 1


def test_zero_order_hold_keeps_tau_between_ticks(parts):
    res = run(parts, Conditions(control_rate=100.0))
    tau = res.tau
    k = np.arange(len(tau))
    assert np.array_equal(tau, tau[k - k % 10])  # constant over each 10-step period
    assert set(changes(tau)) <= set(range(0, len(tau), 10))
    assert len(changes(tau)) > 50  # (and it does change at the ticks)
    assert res.meta["conditions"] == {"control_rate_hz": 100.0}


def motion_part(parts, res, k, at):
    """R(q_at)ᵀ F of step k's τ record (the part that moved the robot, where tick ``at``
    computed it: Rᵀ Jᵀ = 0 there)."""
    cons = parts["controller"].constraints
    return cons.R(res.q[at]).T @ res.tau[k]


def law_motion(parts, res, k):
    """Rᵀ F_motion of the law at step k's recorded (exact) state."""
    ctrl, cons = parts["controller"], parts["controller"].constraints
    des = parts["trajectory"].at(res.t[k])
    cmd = ctrl.tick(res.t[k], res.q[k], res.qdot[k], float(res.eta[k]), des)
    return cons.R(res.q[k]).T @ cmd.F_motion


@pytest.mark.parametrize(
    ("cond", "d"),
    [
        (Conditions(control_rate=100.0, control_delay=2), 20),
        (Conditions(control_rate=100.0, control_delay_s=1e-3), 1),
        (Conditions(control_delay=3), 3),
    ],
)
def test_delay_shifts_tau_by_the_stated_steps(parts, cond, d):
    res = run(parts, cond)
    kc = 1 if cond.control_rate is None else 10
    assert not np.any(res.tau[:d])  # nothing has arrived yet
    assert set(changes(res.tau)) <= {j * kc + d for j in range(len(res.t))}
    for j in (0, 1, 5, 40):  # the command of tick j acts from step j kc + d on
        k = j * kc
        got, want = motion_part(parts, res, k + d, k), law_motion(parts, res, k)
        assert np.abs(got - want).max() <= 1e-9 * (1 + np.abs(want).max()), j
        # and not the one of the tick after (the shift is exact)
        assert (
            np.abs(motion_part(parts, res, k + d, k) - law_motion(parts, res, k + kc)).max() > 1e-6
        )


def test_tick_is_evaluated_on_the_measured_state(parts):
    cond = Conditions(control_rate=100.0, encoder_ticks=64)
    res = run(parts, cond)
    ctrl = parts["controller"]
    mask = rotational(parts["plant"])
    sched = cond.schedule(1e-3, 1.0)
    for k in (0, 10, 250, 730):
        y_true = ctrl.chained.psi(res.q[k])
        y_meas = ctrl.chained.psi(quantise(res.q[k], sched.tick_size, mask))
        assert np.allclose(res.y[k], y_meas, atol=1e-12, rtol=0)
        if k:
            assert not np.allclose(res.y[k], y_true, atol=1e-6, rtol=0)
        assert np.array_equal(res.y[k + 5], res.y[k])  # held between ticks


# ------------------------------------------------------------------ sensors
def test_measured_angle_is_the_true_one_rounded_to_the_tick():
    rng = np.random.default_rng(261)
    mask = np.array([False, False, True, True, False])
    for ticks in (1, 7, 4096):
        delta = 2 * math.pi / ticks
        q = rng.normal(scale=10.0, size=(50, 5))
        for row in q:
            got = quantise(row, delta, mask)
            assert np.array_equal(got[~mask], row[~mask])
            counts = got[mask] / delta
            assert np.allclose(counts, np.round(counts), atol=1e-9, rtol=0)
            assert np.all(np.abs(got[mask] - row[mask]) <= delta / 2 * (1 + 1e-12))
            # the nearest tick: no other count is closer
            nearest = np.round(row[mask] / delta) * delta
            assert np.allclose(got[mask], nearest, atol=1e-12 * (1 + np.abs(row).max()), rtol=0)


def test_velocity_estimate_is_the_documented_filter_of_the_counts():
    cond = Conditions(control_rate=200.0, encoder_ticks=1024, velocity_cutoff=20.0)
    dt = 1e-3
    sched = cond.schedule(dt, 1.0)
    T = 5 * dt
    a = 1 - math.exp(-2 * math.pi * 20.0 * T)  # the module docstring's a, by hand
    assert sched.period == pytest.approx(T, rel=1e-15) and sched.filter_gain == pytest.approx(a)
    mask = np.array([False, False, True, True])
    rng = np.random.default_rng(7)
    qs = np.cumsum(rng.normal(scale=0.02, size=(30, 4)), axis=0)
    qdot0 = rng.normal(size=4)
    memory = None
    counts_prev, est = None, None
    for j, q in enumerate(qs):
        qm, vm, memory = measure(q, qdot0, j, sched, mask, None, memory)
        counts = np.where(mask, np.rint(q / sched.tick_size), np.nan)
        assert np.array_equal(qm[mask], counts[mask] * sched.tick_size)
        if j == 0:
            est = qdot0.copy()
        else:
            assert counts_prev is not None and est is not None
            raw = np.where(mask, (counts - counts_prev) * sched.tick_size, q - qs[j - 1]) / T
            est = est + a * (raw - est)
        assert np.allclose(vm, est, atol=1e-9, rtol=1e-12), j
        counts_prev = counts


def test_velocity_estimate_without_filter_is_the_difference():
    v = velocity_estimate(
        np.array([1.0, 3.0]), np.array([0.5, 1.0]), np.array([9.0, 9.0]), 0.5, 1.0
    )
    assert np.allclose(v, [1.0, 4.0])


def test_noise_is_seeded_and_independent_per_stream():
    base = Conditions(state_noise=0.1, force_noise=2.0, disturbance="random:0.5", seed=3)
    a = draws(base, steps=99, dt=1e-3, n=3, m=1)
    b = draws(base, steps=99, dt=1e-3, n=3, m=1)
    assert a.state is not None and a.force is not None and a.disturbance is not None
    assert np.array_equal(a.state, b.state) and np.array_equal(a.force, b.force)
    other = draws(Conditions(state_noise=0.1, seed=4), steps=99, dt=1e-3, n=3, m=1)
    assert other.state is not None and not np.array_equal(other.state, a.state)
    alone = draws(Conditions(state_noise=0.1, seed=3), steps=99, dt=1e-3, n=3, m=1)
    assert np.array_equal(alone.state, a.state)  # the force stream does not move it
    assert a.state.shape == (100, 6) and a.force.shape == (100, 1)
    assert abs(a.state.std() - 0.1) < 0.02 and abs(a.force.std() - 2.0) < 0.4
    assert np.abs(a.disturbance).max() <= 0.5 and np.abs(a.disturbance).max() > 0.4


def test_disturbance_kinds_and_bounds():
    t = np.arange(1001) * 1e-3
    rng = np.random.default_rng(0)
    c = Disturbance.parse("const:0.5").sequence(t, 3, rng)
    assert np.all(c == 0.5)
    s = Disturbance.parse("sine:0.5@2").sequence(t, 3, rng)
    assert np.allclose(s[:, 1], 0.5 * np.sin(4 * np.pi * t)) and np.abs(s).max() <= 0.5
    assert Disturbance.parse(" sine:0.5@2 ").label() == "sine:0.5@2"


def test_noisy_runs_repeat_and_move_with_the_seed(parts):
    cond = Conditions(control_rate=200.0, state_noise=1e-3, force_noise=0.5, seed=11)
    a, b = run(parts, cond, t_end=0.3), run(parts, cond, t_end=0.3)
    assert np.array_equal(a.q, b.q) and np.array_equal(a.lambda_, b.lambda_)
    c = run(
        parts, Conditions(control_rate=200.0, state_noise=1e-3, force_noise=0.5, seed=12), t_end=0.3
    )
    assert not np.array_equal(a.q, c.q)
    assert a.meta["conditions"]["seed"] == 11


def test_disturbance_enters_the_plant_not_the_record(parts, ideal):
    res = run(parts, Conditions(disturbance="const:2"))
    assert not np.allclose(res.q, ideal.q)
    # at step 0 the command is the ideal loop's (same state); the disturbance is not in τ
    assert np.array_equal(res.tau[0], ideal.tau[0])


# ------------------------------------------------------------------ bad input
@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"control_rate": 300.0}, r"control_rate = 300 Hz does not divide into whole plant steps"),
        ({"control_rate": 100.0, "control_delay": 200}, r"longer than the run"),
        ({"control_delay_s": 2.5}, r"longer than the run"),
        ({"control_delay_s": 1.5e-3}, r"not a whole number of plant steps"),
    ],
)
def test_bad_schedules_one_line_before_any_work(kw, match):
    with pytest.raises(errors.SettingError, match=match) as info:
        SimOptions(t_end=1.0, dt=1e-3, conditions=Conditions(**kw))
    assert "\n" not in str(info.value)


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"state_noise": -0.1}, r"state_noise must be >= 0, got -0.1"),
        ({"force_noise": -1}, r"force_noise must be >= 0"),
        ({"state_noise": float("nan")}, r"state_noise"),
        ({"disturbance": "const"}, r"disturbance 'const' has no bound: write const:B"),
        ({"disturbance": "sine:0.5"}, r"sine disturbance needs its frequency"),
        ({"disturbance": "push:1"}, r"must be const:B, sine:B@F"),
        ({"disturbance": "const:-1"}, r"disturbance bound must be > 0"),
        ({"control_rate": 0}, r"control_rate must be > 0"),
        ({"control_delay": 1.5}, r"control_delay must be a whole number"),
        ({"control_delay": -1}, r"control_delay must be >= 0"),
        ({"encoder_ticks": 0}, r"encoder_ticks must be >= 1"),
        ({"control_delay": 1, "control_delay_s": 0.01}, r"not both"),
        ({"velocity_cutoff": 20.0}, r"applies only with encoder_ticks"),
    ],
)
def test_bad_conditions_one_line(kw, match):
    with pytest.raises(errors.NhmfError, match=match) as info:
        Conditions(**kw)
    assert "\n" not in str(info.value)


def test_conditions_need_semi_implicit():
    with pytest.raises(errors.SettingError, match="semi-implicit only"):
        SimOptions(t_end=1.0, integrator="rk4", conditions=Conditions(control_rate=100.0))
    SimOptions(t_end=1.0, integrator="rk4", conditions=Conditions(control_rate=1000.0))


def test_conditions_are_frozen_and_keyword_only():
    with pytest.raises(TypeError):
        Conditions(100.0)  # type: ignore[misc]
    c = Conditions(control_rate=100.0)
    with pytest.raises(AttributeError):
        c.control_rate = 5.0  # type: ignore[misc]


# ------------------------------------------------------------------ the robust law's bound
def test_robust_bound_states_what_rho_covers(parts):
    from nhmf.conditions import robust_bound

    cond = Conditions(control_rate=100.0, disturbance="const:0.5", state_noise=1e-3)
    b = robust_bound(parts["controller"], parts["plant"], cond)
    assert b is not None
    # the paper's plant (m, I_o) = (0.5, 0.5) against rho = 1 of eq. (16), beta0 = 0
    assert b["parameter_error"] == pytest.approx(math.hypot(0.5, 0.5), rel=1e-12)
    assert b["rho_covers_parameters"] and b["rho"] == 1.0
    assert b["disturbance_norm"] == pytest.approx(0.5 * math.sqrt(3))
    assert b["V_dot_margin"] == pytest.approx(0.75 / (4 * 5.0))  # ||d||^2/(4 lambda_min(K_e))
    assert b["outside_proof"] == ["control rate", "state noise"]
    heavy = paper.build(paper.PaperSetup(plant_m=1.0, plant_I_o=0.9))
    b2 = robust_bound(heavy["controller"], heavy["plant"], cond)
    assert b2 is not None and not b2["rho_covers_parameters"]
    assert b2["parameter_error"] == pytest.approx(math.hypot(1.0, 0.9))


def test_run_summary_reports_the_conditions_and_the_bound(parts):
    from nhmf import report

    res = run(parts, Conditions(control_rate=100.0, disturbance="sine:0.5@2"), t_end=0.2)
    text = report.format_summary(res, "x")
    assert "loop conditions: control_rate_hz = 100.0, disturbance = sine:0.5@2" in text
    assert "rho = 1 vs the plant's ||beta_p - beta0|| = 0.7071 (covered)" in text
    assert "bounded tracking, not convergence" in text
    assert res.meta["robust_bound"]["outside_proof"] == ["control rate"]
    assert "loop conditions" not in report.format_summary(run(parts, None, t_end=0.2), "x")


# ------------------------------------------------------------------ the command line
def test_cli_grammar_is_the_modules():
    from nhmf import conditions
    from nhmf.cli import _common

    assert _common.DISTURBANCE_GRAMMAR == conditions.DISTURBANCE_GRAMMAR


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["--control-rate", "300"], "control_rate = 300 Hz does not divide into whole plant steps"),
        (["--control-rate", "100", "--control-delay", "500"], "longer than the run"),
        (["--control-delay", "2s"], "longer than the run"),
        (["--control-delay", "soon"], "--control-delay 'soon' must be N controller samples"),
        (["--state-noise", "-0.1"], "state_noise must be >= 0, got -0.1"),
        (["--force-noise", "-2"], "force_noise must be >= 0"),
        (["--disturbance", "sine"], "disturbance 'sine' has no bound: write sine:B@F"),
        (["--disturbance", "kick:3"], "must be const:B, sine:B@F"),
        (["--velocity-cutoff", "20"], "--velocity-cutoff applies only with --encoder-ticks"),
    ],
)
def test_cli_bad_conditions_one_line_before_any_work(tmp_path, capsys, argv, match):
    from nhmf.cli import main

    out = tmp_path / "out"
    assert main(["paper", "--t-end", "1", "--no-figures", "--out", str(out), *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert match in err and len(err.splitlines()) == 1
    assert not out.exists()  # nothing was written


def test_cli_run_with_conditions_and_its_config_repeats(tmp_path, capsys):
    import json

    from nhmf.cli import main

    out = tmp_path / "r"
    argv = ["run", "trolley", "--t-end", "0.5", "--no-figures", "--out", str(out)]
    cond = ["--control-rate", "100", "--control-delay", "1ms", "--encoder-ticks", "4096"]
    cond += ["--state-noise", "1e-4", "--disturbance", "random:0.2", "--seed", "3"]
    assert main([*argv, *cond]) == 0
    text = capsys.readouterr().out
    assert "loop conditions: control_rate_hz = 100.0, control_delay_s = 0.001" in text
    meta = json.loads((out / "run.json").read_text())["meta"]
    assert meta["conditions"]["seed"] == 3 and meta["conditions"]["encoder_ticks"] == 4096
    first = np.load(out / "run.npz")["q"]
    again = tmp_path / "again"
    assert main(["run", "--config", str(out / "config.toml"), "--out", str(again)]) == 0
    assert np.array_equal(np.load(again / "run.npz")["q"], first)
    capsys.readouterr()
    pytest.importorskip("mujoco")
    mj = tmp_path / "mj"
    assert main([*argv[:-2], "--t-end", "0.1", "--out", str(mj), "--plant", "mujoco", *cond]) == 0
    assert "warning" not in capsys.readouterr().err  # the loop in C takes them
    meta = json.loads((mj / "run.json").read_text())["meta"]
    assert meta["plant"] == "mujoco" and meta["conditions"]["disturbance"] == "random:0.2"
    assert meta["compiled_loop"] == len(np.load(mj / "run.npz")["t"])


def test_a_sampled_run_that_fails_keeps_the_samples_before_the_failure():
    """The trolley at a 10 Hz controller diverges (docs/conditions.md): with
    on_failure="keep" its samples up to the failure are returned, equal to the same run
    stopped at its last kept sample, and marked failed."""
    import warnings

    cond = Conditions(control_rate=10.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        kept = paper.simulate(conditions=cond, on_failure="keep")
        with pytest.raises(errors.SimulationDivergedError):
            paper.simulate(conditions=cond)
    assert kept.failed and kept.failure["kind"] == "SimulationDivergedError"
    assert 0.5 < kept.t[-1] < kept.failure["t"] and np.isfinite(kept.q).all()
    short = paper.simulate(conditions=cond, t_end=float(kept.t[-1]))
    assert not short.failed and short.t.size == kept.t.size
    np.testing.assert_array_equal(short.q, kept.q)
    np.testing.assert_array_equal(short.tau, kept.tau)

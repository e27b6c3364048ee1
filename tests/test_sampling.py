"""nhmf.sampling: the trajectory on the step grid, in blocks, against the per-step path."""

from __future__ import annotations

import dataclasses
import gc
import math
import weakref

import numpy as np
import pytest
import sympy as sp

from nhmf import errors, paper, run, systems
from nhmf import simulate as sim
from nhmf.sampling import StepSamples
from nhmf.trajectory import FlatTrajectory, PathSamples

#: a small block so that three blocks (and two boundaries) cover the grid
BLOCK, DT, STEPS = 64, 0.01, 150


def _csv(tmp_path_factory, name: str, t, x, y) -> PathSamples:
    path = tmp_path_factory.mktemp("csv") / f"{name}.csv"
    np.savetxt(path, np.column_stack([t, x, y]), delimiter=",", header="t,x,y", comments="")
    return PathSamples.read_csv(path)


def _ellipse(t):
    return 2.5 * np.cos(0.8 * t), 1.5 * np.sin(0.8 * t)


def _s_curve(t):
    return 0.3 * t, 0.5 * np.sin(0.18 * t)


def _build(case: str, tmp) -> object:
    t = np.linspace(0.0, 8.0, 161)
    if case == "paper":  # the configuration trajectory of Sec. IV (jets vectorised)
        return paper.build()["trajectory"]
    if case == "tiago-circle":
        return run.build_urdf_base("tiago", "circle").trajectory
    if case == "csv-trolley":  # heading flat outputs (ψ's branch), y1 = θ
        return FlatTrajectory.from_samples(
            _csv(tmp, case, t, *_ellipse(t)), chained=systems.get("trolley").chained
        )
    if case == "csv-tiago":  # the forward chart of the unicycle
        return run.build_urdf_base("tiago", _csv(tmp, case, t, *_s_curve(t)), t_end=8.0).trajectory
    if case == "csv-car":  # position flat outputs, n = 4
        return FlatTrajectory.from_samples(
            _csv(tmp, case, t, *_s_curve(t)), chained=systems.get("car").chained
        )
    return run.build(case, "circle")["trajectory"]


CASES = [
    "paper",
    "trolley",
    "tiago-circle",
    "csv-trolley",
    "csv-tiago",
    "csv-car",
    "chain-5",
    "tractor-2-trailers",
]


@pytest.fixture(scope="module")
def trajectories(tmp_path_factory):
    """case ↦ its trajectory, built once per module."""
    built: dict[str, object] = {}

    def get(case: str) -> object:
        if case not in built:
            built[case] = _build(case, tmp_path_factory)
        return built[case]

    return get


def _close(a, b, what):
    """Equal to 1e-12 relative, per column (a column's scale is its largest entry)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    scale = np.maximum(1.0, np.abs(b).max(axis=0, initial=0.0))
    np.testing.assert_allclose(a / scale, b / scale, rtol=0, atol=1e-12, err_msg=what)


@pytest.mark.parametrize("case", CASES)
def test_blocks_are_the_per_step_samples(trajectories, case):
    """rows(b) and q_d(b) at every grid point of three blocks equal trajectory.at(t_k) and
    chained.psi_inv of its y_d; Ψ(q_d) = y_d (the inverse's residual)."""
    traj = trajectories(case)
    s = StepSamples(traj, dt=DT, steps=STEPS, block=BLOCK)
    assert s.vectorised and s.block_size == BLOCK and s.n == traj.n
    assert s.blocks == 3
    seen = 0
    for b in range(s.blocks):
        rows, q = s.rows(b), s.q_d(b)
        assert rows.dtype == np.float64 and rows.flags.c_contiguous
        assert q.dtype == np.float64 and q.flags.c_contiguous
        ks = range(b * BLOCK, min((b + 1) * BLOCK, STEPS + 1))
        assert rows.shape == (len(ks), 2 * traj.n + 2) and q.shape[0] == len(ks)
        ref = [traj.at(k * DT) for k in ks]
        _close(rows, [np.concatenate([d.y, d.ud1, d.ud2]) for d in ref], f"{case} rows {b}")
        _close(q, [d.q for d in ref], f"{case} q_d {b} against at()")
        _close(q, [traj.chained.psi_inv(d.y) for d in ref], f"{case} q_d {b} against psi_inv")
        _close([traj.chained.psi(qq) for qq in q], rows[:, : traj.n], f"{case} Psi(q_d)")
        seen += len(ks)
    assert seen == STEPS + 1


@pytest.mark.parametrize("case", CASES)
def test_call_is_the_trajectorys_at(trajectories, case):
    """On the grid (across block boundaries) and off it (the Runge–Kutta half steps),
    the object gives what the trajectory's at(t) gives: y_d, u_d, q_d, q̇_d."""
    traj = trajectories(case)
    opts = sim.SimOptions(t_end=STEPS * DT, dt=DT)
    today = traj.at
    s = StepSamples(traj, dt=DT, steps=math.ceil(opts.t_end / DT - 1e-9), block=BLOCK)
    for k in (0, 1, 2, 62, 63, 64, 65, 127, 128, 129, 149, 150):
        for t in (k * DT, (k + 0.5) * DT):
            a, b = s(t), today(t)
            for name in ("y", "ud1", "ud2", "q", "qdot"):
                va, vb = getattr(a, name), getattr(b, name)
                assert (va is None) == (vb is None), (case, name, t)
                if va is not None:
                    _close([va], [vb], f"{case} {name} at t = {t}")


def test_a_non_finite_row_goes_to_at():
    """A row the numpy evaluation leaves NaN (y₂ = √(t − 0.5) up to 0.5 s) is where the
    sample comes from at(t) — with its error; the rest of the block is vectorised, and
    its q_d is NaN only on those rows."""
    t = sp.Symbol("t")
    traj = FlatTrajectory(t, sp.sqrt(t - 0.5), t, n=3, chained=systems.get("trolley").chained)
    s = StepSamples(traj, dt=DT, steps=STEPS, block=BLOCK)
    rows, q = s.rows(0), s.q_d(0)
    bad = ~np.all(np.isfinite(rows), axis=1)
    np.testing.assert_array_equal(np.flatnonzero(bad), np.arange(51))  # t <= 0.5 s
    assert np.isnan(q[bad]).all() and np.isfinite(q[~bad]).all()
    with pytest.raises(ValueError, match="math domain error"):
        traj.at(0.2)
    with pytest.raises(ValueError, match="math domain error"):
        s(0.2)
    good = [k * DT for k in range(51, 64)]
    _close(q[~bad], [traj.at(tt).q for tt in good], "q_d after the gap")
    _close([s(tt).y for tt in good], [traj.at(tt).y for tt in good], "y_d after the gap")


def test_other_trajectories_fall_back_to_at():
    """A trajectory without sample_block, or a subclass that overrides at() alone, is
    sampled per step: vectorised is False, rows() / q_d() are None, calls are at()."""
    t = sp.Symbol("t")
    chained = systems.get("trolley").chained

    class Shifted(FlatTrajectory):
        def at(self, tt):
            return super().at(tt + 1.0)

    traj = Shifted(t, sp.Float(2.0), t, n=3, chained=chained)
    s = StepSamples(traj, dt=DT, steps=10, block=4)
    assert not s.vectorised and s.rows(0) is None and s.q_d(2) is None
    np.testing.assert_array_equal(s(0.03).y, traj.at(0.03).y)
    plain = paper.build()["trajectory"]
    plain._jets = None  # a configuration trajectory without vectorised jets
    s = StepSamples(plain, dt=DT, steps=10)
    assert not s.vectorised and s.rows(0) is None
    np.testing.assert_array_equal(s(0.05).q, plain.at(0.05).q)


def test_block_gives_rows_and_q_d_for_every_trajectory():
    """block(b): the vectorised rows() / q_d() when there are some, else the same layout
    from at() per step, made once per block; a sample that cannot be read is a NaN row."""
    plain = paper.build()["trajectory"]
    vec = StepSamples(plain, dt=DT, steps=10, block=4)
    rows, q = vec.block(1)
    assert rows is vec.rows(1) and q is vec.q_d(1)
    calls = []

    class Counted:  # at() and n only: no vectorised form
        n = plain.n

        def at(self, tt):
            calls.append(tt)
            d = plain.at(tt)
            return dataclasses.replace(d, ud2=None) if abs(tt - 0.06) < 1e-12 else d

    s = StepSamples(Counted(), dt=DT, steps=10, block=4)
    slow_rows, slow_q = s.block(1)
    assert s.block(1)[0] is slow_rows and len(calls) == 4  # made once: k = 4 … 7
    good = [0, 1, 3]  # k = 6 (t = 0.06) cannot be read
    np.testing.assert_allclose(slow_rows[good], rows[good], rtol=1e-14)
    np.testing.assert_allclose(slow_q, q, rtol=1e-14)
    assert np.isnan(slow_rows[2]).all()
    assert s.block(2)[0].shape == (3, 2 * plain.n + 2)  # the last block: k = 8 … 10


def test_one_block_held(trajectories):
    """Asking for block 1 frees block 0 (rows and q_d), even while samples of block 0
    are still referenced (they are copies, not views)."""
    s = StepSamples(trajectories("tractor-2-trailers"), dt=DT, steps=STEPS, block=BLOCK)
    rows, q, d = s.rows(0), s.q_d(0), s(0.0)
    refs = [weakref.ref(rows), weakref.ref(q)]
    del rows, q
    s.rows(1)
    gc.collect()
    assert all(r() is None for r in refs)
    assert d.y.base is None or d.y.base.shape == (2 * s.n + 2,)
    assert s.rows(1).shape == (BLOCK, 2 * s.n + 2)


def test_q_d_of_a_block_computed_alone(trajectories):
    """A block asked for out of order (no warm start from the previous one) gives the
    same q_d."""
    traj = trajectories("tractor-2-trailers")
    ahead = StepSamples(traj, dt=DT, steps=STEPS, block=BLOCK)
    ahead.q_d(0)
    ahead.q_d(1)
    alone = StepSamples(traj, dt=DT, steps=STEPS, block=BLOCK)
    _close(alone.q_d(1), ahead.q_d(1), "block 1 cold against warm")


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"dt": 0.0}, "dt"),
        ({"dt": math.nan}, "dt"),
        ({"steps": -1}, "steps must be an integer >= 0"),
        ({"steps": 2.0}, "steps must be an integer >= 0"),
        ({"block": 0}, "block must be an integer >= 1"),
        ({"block": True}, "block must be an integer >= 1"),
    ],
)
def test_settings_are_checked(kwargs, match):
    traj = paper.build()["trajectory"]
    args = {"dt": DT, "steps": 10, "block": 4, **kwargs}
    with pytest.raises(errors.NhmfError, match=match):
        StepSamples(traj, **args)


def test_trajectory_and_block_index_are_checked():
    with pytest.raises(errors.SettingError, match="must be an nhmf.trajectory.Trajectory"):
        StepSamples(lambda t: t, dt=DT, steps=10)
    s = StepSamples(paper.build()["trajectory"], dt=DT, steps=10, block=4)
    assert s.blocks == 3
    for bad in (-1, 3, 1.0):
        with pytest.raises(errors.SettingError, match=r"block must be an integer in \[0, 2\]"):
            s.rows(bad)


@pytest.mark.parametrize("case", ["paper", "csv-tiago", "chain-5"])
def test_stages_are_the_per_step_rk4_samples(trajectories, case):
    """stages(b): for each step k of block b, the samples the per-step Runge–Kutta path
    reads at t_k + dt/2 (at(t) there, to round-off) and at t_k + dt (the grid's row k + 1,
    across the block boundary: exactly)."""
    traj = trajectories(case)
    s = StepSamples(traj, dt=DT, steps=STEPS, block=BLOCK)
    w = 2 * traj.n + 2
    for b in range(s.blocks):
        st = s.stages(b)
        ks = range(b * BLOCK, min((b + 1) * BLOCK, STEPS + 1))
        assert st.shape == (len(ks), 2, w) and st.flags.c_contiguous
        assert s.stages(b) is st  # kept
        half = [traj.at(k * DT + 0.5 * DT) for k in ks]
        _close(st[:, 0], [np.concatenate([d.y, d.ud1, d.ud2]) for d in half], f"{case} half {b}")
        for i, k in enumerate(ks[:-1] if b == s.blocks - 1 else ks):
            nb, ni = divmod(k + 1, BLOCK)
            np.testing.assert_array_equal(st[i, 1], s.rows(nb)[ni])


def test_stages_of_a_trajectory_without_blocks():
    """Without a vectorised form the stages are at(t) itself at the per-step path's times
    (t_k + 0.5 dt, t_k + 1.0 dt), a NaN row where a sample cannot be read."""
    plain = paper.build()["trajectory"]

    class Counted:
        n = plain.n

        def at(self, tt):
            d = plain.at(tt)
            return dataclasses.replace(d, ud2=None) if abs(tt - 0.065) < 1e-12 else d

    s = StepSamples(Counted(), dt=DT, steps=10, block=4)
    st = s.stages(1)  # k = 4 … 7
    for i, k in enumerate(range(4, 8)):
        for j, c in enumerate((0.5, 1.0)):
            t = k * DT + c * DT
            if abs(t - 0.065) < 1e-12:
                assert np.isnan(st[i, j]).all()
                continue
            d = plain.at(t)
            np.testing.assert_array_equal(st[i, j], np.concatenate([d.y, d.ud1, d.ud2]))

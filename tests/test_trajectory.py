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

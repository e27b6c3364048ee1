"""Metrics of a run, checked on synthetic runs with known values."""

from __future__ import annotations

import numpy as np
import pytest

from nhmf import errors, metrics
from nhmf.simulate import Results


def _results(t, err, tau, lam_err=None):
    """A Results whose tracking error is ``err`` (on x), torques ``tau``, λ − λ_d ``lam_err``."""
    N = t.size
    q = np.zeros((N, 3))
    q[:, 0] = err
    q_d = np.zeros((N, 3))
    lam_err = np.zeros((N, 1)) if lam_err is None else lam_err.reshape(N, 1)
    z2, z1 = np.zeros((N, 2)), np.zeros(N)
    return Results(
        t=t,
        q=q,
        q_d=q_d,
        qdot=q,
        y=q,
        y_d=q,
        u=z2,
        u_d=z2,
        z=z2,
        eta=z1,
        tau=tau,
        lambda_=10.0 + lam_err,
        lambda_d=np.full((N, 1), 10.0),
        V=z1,
        V1=z1,
        meta={"wall_time_s": 1.5},
    )


@pytest.mark.parametrize("rate", [0.5, 1.0, 3.0])
def test_settling_rms_and_final_error_of_an_exponential(rate):
    t = np.linspace(0.0, 10.0, 10001)
    e = np.exp(-rate * t)
    m = metrics.compute(_results(t, e, np.zeros((t.size, 2))), settle_tol=1e-2)
    assert m.settling_time == pytest.approx(np.log(100) / rate, abs=1.5e-3)
    assert m.final_error == pytest.approx(np.exp(-10 * rate))
    # RMS over the samples ≈ sqrt(∫ e² dt / T) = sqrt((1 − e^{−20 rate}) / (20 rate))
    assert m.rms_error == pytest.approx(np.sqrt((1 - np.exp(-20 * rate)) / (20 * rate)), rel=2e-3)
    assert m.converged == (np.exp(-10 * rate) <= metrics.CONVERGED_TOL)
    assert m.wall_time == 1.5


def test_torque_and_force_metrics_of_a_sine():
    t = np.linspace(0.0, 2.0, 20001)
    A, f = 3.0, 5.0
    tau = np.column_stack([A * np.sin(2 * np.pi * f * t), np.full(t.size, 4.0)])
    m = metrics.compute(_results(t, np.zeros(t.size), tau, lam_err=np.full(t.size, 0.5)))
    assert m.peak_tau == pytest.approx(4.0)
    assert m.rms_tau == pytest.approx(np.sqrt(A**2 / 2 + 16), rel=1e-3)
    # total variation of A sin(2πft) per second: 4 A f
    assert m.chattering == pytest.approx(4 * A * f, rel=1e-3)
    assert m.rms_force_error == pytest.approx(0.5)
    assert m.settling_time == 0.0 and m.converged


def test_never_settling_and_nan_tracking():
    t = np.linspace(0.0, 1.0, 11)
    m = metrics.compute(_results(t, np.full(t.size, 0.5), np.zeros((t.size, 1))))
    assert np.isnan(m.settling_time) and not m.converged
    r = _results(t, np.zeros(t.size), np.zeros((t.size, 1)))
    r.q_d[:, 2] = np.nan  # a cyclic coordinate is not tracked
    r.q[:, 2] = 100.0
    assert metrics.tracking_error(r).max() == 0.0
    assert metrics.Metrics.failed().converged is False


def test_bad_tolerances():
    t = np.linspace(0.0, 1.0, 11)
    r = _results(t, np.zeros(t.size), np.zeros((t.size, 1)))
    with pytest.raises(errors.SettingError, match="settle_tol"):
        metrics.compute(r, settle_tol=0.0)
    with pytest.raises(errors.NonFiniteError):
        metrics.compute(r, converged_tol=float("nan"))

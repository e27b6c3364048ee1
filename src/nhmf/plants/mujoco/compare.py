"""The MuJoCo plant next to nhmf's on the same scenario: numbers and the overlay figure."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .loop import series


def comparison(native: Any, results: Any, *, after: float = 5.0) -> dict[str, float]:
    """Numbers of a MuJoCo run against nhmf's plant on the same scenario (``native``,
    or None): final position error |(x, y) − (x_d, y_d)| [m] on each, the lateral slip
    speed (peak and RMS after ``after`` s) [m/s], λ at the end and the RMS of the λ
    difference after ``after`` s [N]."""
    s = series(results)
    after = min(after, 0.5 * float(results.t[-1]))
    tail = results.t >= after
    lat = np.abs(s["slip"][tail, 0])
    out = {
        "after": after,
        "final_error_mujoco": float(np.linalg.norm(results.q[-1, :2] - results.q_d[-1, :2])),
        "slip_lateral_peak": float(lat.max()),
        "slip_lateral_rms": float(np.sqrt(np.mean(lat**2))),
        "lambda_final_mujoco": float(np.mean(results.lambda_[tail][-1000:, 0])),
    }
    if native is not None:
        n = min(len(native.t), len(results.t))
        out["final_error_nhmf"] = float(np.linalg.norm(native.q[-1, :2] - native.q_d[-1, :2]))
        out["lambda_final_nhmf"] = float(np.mean(native.lambda_[tail[:n]][-1000:, 0]))
        diff = results.lambda_[:n, 0] - native.lambda_[:n, 0]
        out["lambda_rms_difference"] = float(np.sqrt(np.mean(diff[tail[:n]] ** 2)))
    return out


def format_comparison(results: Any, native: Any = None) -> str:
    """The lines ``nhmf run --plant mujoco`` prints about the MuJoCo plant."""
    c = comparison(native, results)
    mjm = results.meta["mujoco"]
    st = mjm["settings"]
    text = (
        f"  MuJoCo {mjm['version']} plant: mu = {st['friction']:g}, timestep {st['timestep']:g} s, "
        f"{st['solver']}/{st['integrator']}/{st['cone']}, base joint {mjm['base_joint']}, "
        f"wheel contact {st['wheel_contact']}\n"
        f"  lateral slip |J_lat qdot| after {c['after']:g} s: peak {c['slip_lateral_peak']:.3e} m/s, "
        f"RMS {c['slip_lateral_rms']:.3e} m/s; lambda (contact forces) -> "
        f"{c['lambda_final_mujoco']:.4g} N"
    )
    if native is not None:
        text += (
            f"\n  nhmf's plant: final position error {c['final_error_nhmf']:.3e} m, lambda -> "
            f"{c['lambda_final_nhmf']:.4g} N; RMS lambda difference {c['lambda_rms_difference']:.3e} N"
        )
    return text


def overlay_figure(
    native: Any, results: Any, stem: str | Path, *, formats: tuple[str, ...] = ("png",)
) -> list[Path]:
    """The two plants overlaid (:func:`nhmf.plots.plants_overlay`: the path with the
    desired one, λ(t), the MuJoCo plant's slip speeds) as ``stem``.png (and .svg, as
    ``formats`` say), written atomically; returns the paths."""
    from ...plots import plants_overlay, save_figure

    return save_figure(plants_overlay(native, results), stem, formats=formats)

"""The MuJoCo plant next to nhmf's on the same scenario: numbers and the overlay figure."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ...errors import MissingExtraError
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
    native: Any, results: Any, stem: str | Path, *, formats: tuple[str, ...] = ("png", "svg")
) -> list[Path]:
    """The two plants overlaid — path (x, y) with the desired one, λ(t), and the MuJoCo
    plant's slip velocities (nhmf's plant has none) — as ``stem``.png (and .svg, as
    ``formats`` say), written atomically; returns the paths."""
    from ..._files import atomic_file

    try:
        import matplotlib
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise MissingExtraError("matplotlib", "viz") from exc
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = series(results)
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2), constrained_layout=True)
    ax = axes[0]
    ax.plot(native.q[:, 0], native.q[:, 1], color="C0", label="nhmf plant [m]")
    ax.plot(results.q[:, 0], results.q[:, 1], "--", color="C3", label="MuJoCo plant [m]")
    # the desired path on top (thin, dotted), so that the actual paths cannot hide it
    ax.plot(
        results.q_d[:, 0], results.q_d[:, 1], ":", color="k", lw=1.2, label="desired [m]", zorder=5
    )
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("$x$ [m]")
    ax.set_ylabel("$y$ [m]")
    ax.set_title("path")
    ax = axes[1]
    ax.plot(native.t, native.lambda_[:, 0], color="C0", label=r"$\lambda$ nhmf (constraint) [N]")
    ax.plot(
        results.t,
        results.lambda_[:, 0],
        "--",
        color="C3",
        label=r"$\lambda$ MuJoCo (contacts) [N]",
    )
    ax.set_xlabel("time $t$ [s]")
    ax.set_ylabel(r"lateral force $\lambda$ [N]")
    ax.set_title(r"$\lambda(t)$")
    ax = axes[2]
    rows = results.meta["mujoco"]["slip_rows"]
    for i, name in enumerate(rows):
        ax.plot(results.t, s["slip"][:, i], lw=1.0 if i else 1.6, label=f"{name} [m/s]")
    ax.set_xlabel("time $t$ [s]")
    ax.set_ylabel("slip velocity [m/s]")
    ax.set_title("MuJoCo: slip (nhmf's plant: 0)")
    ax.set_yscale("symlog", linthresh=1e-4)
    for a in axes:
        a.grid(True, alpha=0.3)
        a.legend(fontsize=8)
    meta = results.meta
    fig.suptitle(
        f"{meta.get('system')} on {meta.get('trajectory')}: nhmf's plant vs MuJoCo "
        f"(mu = {meta['mujoco']['settings']['friction']:g})"
    )
    stem = Path(stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    written = []
    for fmt in formats:
        path = stem.with_suffix(f".{fmt}")
        with atomic_file(path) as fh:
            fig.savefig(fh, dpi=120, format=fmt)
        written.append(path)
    plt.close(fig)
    return written

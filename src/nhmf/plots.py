"""Figures of a closed-loop run with matplotlib (headless Agg backend).

The paper's Fig. 3 (q − q_d), Fig. 4 (λ_d − λ) and Fig. 5 (the x–y path), plus the
inputs τ(t), the Lyapunov functions V(t), V₁(t) and the chained-form errors, as PNG and SVG.
Every function returns the matplotlib ``Figure`` so tests can inspect axes and labels.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .errors import MissingExtraError
from .simulate import Results


def _pyplot() -> Any:
    try:
        import matplotlib
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise MissingExtraError("matplotlib", "viz") from exc
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def fig3_errors(results: Results) -> Any:
    """Fig. 3: x − x_d [m], y − y_d [m], θ − θ_d [rad] against t [s]."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.0), constrained_layout=True)
    err = results.q - results.q_d
    names = results.meta.get("coordinates", ["x", "y", "theta"])
    labels = {"x": "$x - x_d$ [m]", "y": "$y - y_d$ [m]", "theta": r"$\theta - \theta_d$ [rad]"}
    for i, name in enumerate(names[: err.shape[1]]):
        ax.plot(results.t, err[:, i], label=labels.get(name, f"{name} error"))
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("tracking error $q - q_d$")
    ax.set_title("Fig. 3: configuration tracking errors")
    ax.grid(True, alpha=0.3)
    ax.legend()
    return fig


def fig4_force_error(results: Results) -> Any:
    """Fig. 4: λ_d − λ [N] against t [s]."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.0), constrained_layout=True)
    err = results.lambda_d - results.lambda_
    for j in range(err.shape[1]):
        ax.plot(
            results.t,
            err[:, j],
            label=r"$\lambda_d - \lambda$" + (f" [{j}]" if err.shape[1] > 1 else ""),
        )
    ax.set_xlabel("time t [s]")
    ax.set_ylabel(r"force error $\lambda_d - \lambda$ [N]")
    ax.set_title("Fig. 4: constraint-force tracking error")
    ax.grid(True, alpha=0.3)
    ax.legend()
    return fig


def fig5_path(results: Results) -> Any:
    """Fig. 5: the path y against x [m], actual and desired."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(5.0, 5.0), constrained_layout=True)
    ax.plot(results.q_d[:, 0], results.q_d[:, 1], "--", color="0.5", label="desired $q_d$")
    ax.plot(results.q[:, 0], results.q[:, 1], label="actual $q$")
    ax.plot(results.q[0, 0], results.q[0, 1], "o", label="start")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title("Fig. 5: path in the plane")
    ax.grid(True, alpha=0.3)
    ax.legend()
    return fig


def fig_torques(results: Results) -> Any:
    """τ(t): the applied generalized force (n-vector) or the actuator torques."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.0), constrained_layout=True)
    names = results.meta.get("actuators") if results.meta.get("actuation") == "wheels" else None
    coords = results.meta.get("coordinates", [])
    for j in range(results.tau.shape[1]):
        label = (
            names[j]
            if names and j < len(names)
            else (f"F[{coords[j]}]" if j < len(coords) else f"tau[{j}]")
        )
        ax.plot(results.t, results.tau[:, j], label=label)
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("input τ [N, N m]")
    ax.set_title(f"inputs ({results.meta.get('actuation', '?')} actuation)")
    ax.grid(True, alpha=0.3)
    ax.legend()
    return fig


def fig_lyapunov(results: Results) -> Any:
    """V(t) of eq. (24) and V₁(t) of eq. (25), log scale."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.0), constrained_layout=True)
    ax.semilogy(results.t, np.maximum(results.V, 1e-300), label="$V = V_1 + V_2$ (24)")
    ax.semilogy(results.t, np.maximum(results.V1, 1e-300), "--", label="$V_1$ (25)")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("Lyapunov function")
    ax.set_title("Lyapunov functions")
    ax.grid(True, alpha=0.3, which="both")
    ax.legend()
    return fig


def fig_chained_errors(results: Results) -> Any:
    """|y_i − y_di| of the chained form against t, log scale."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.0), constrained_layout=True)
    err = np.abs(results.y - results.y_d)
    for i in range(err.shape[1]):
        ax.semilogy(
            results.t, np.maximum(err[:, i], 1e-300), label=f"$|y_{i + 1} - y_{{d{i + 1}}}|$"
        )
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("chained-form error")
    ax.set_title("chained-form errors (eq. (9))")
    ax.grid(True, alpha=0.3, which="both")
    ax.legend()
    return fig


#: file stem -> figure function, as written by :func:`write_figures`
FIGURES = {
    "fig3_errors": fig3_errors,
    "fig4_force_error": fig4_force_error,
    "fig5_path": fig5_path,
    "inputs": fig_torques,
    "lyapunov": fig_lyapunov,
    "chained_errors": fig_chained_errors,
}


def write_figures(
    results: Results, out: str | Path, *, formats: tuple[str, ...] = ("png", "svg")
) -> list[Path]:
    """Write every figure of :data:`FIGURES` into the folder ``out`` in each format."""
    plt = _pyplot()
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for stem, make in FIGURES.items():
        fig = make(results)
        for fmt in formats:
            path = folder / f"{stem}.{fmt}"
            fig.savefig(path, dpi=120)
            paths.append(path)
        plt.close(fig)
    return paths

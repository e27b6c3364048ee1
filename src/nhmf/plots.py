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


def _axes(title: str, ylabel: str, *, size: tuple[float, float] = (6.4, 4.0)) -> tuple[Any, Any]:
    """A new figure with one axes: time on x (unless relabelled), ``ylabel``, ``title``."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=size, constrained_layout=True)
    ax.set_xlabel("time t [s]")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    return fig, ax


def _finish(fig: Any, ax: Any, *, log: bool = False) -> Any:
    ax.grid(True, alpha=0.3, which="both" if log else "major")
    ax.legend()
    return fig


def fig3_errors(results: Results) -> Any:
    """Fig. 3: x − x_d [m], y − y_d [m], θ − θ_d [rad] against t [s]."""
    fig, ax = _axes("Fig. 3: configuration tracking errors", "tracking error $q - q_d$")
    err = results.q - results.q_d
    names = results.meta.get("coordinates", ["x", "y", "theta"])
    labels = {"x": "$x - x_d$ [m]", "y": "$y - y_d$ [m]", "theta": r"$\theta - \theta_d$ [rad]"}
    for i, name in enumerate(names[: err.shape[1]]):
        ax.plot(results.t, err[:, i], label=labels.get(name, f"{name} error"))
    return _finish(fig, ax)


def fig4_force_error(results: Results) -> Any:
    """Fig. 4: λ_d − λ [N] against t [s]."""
    fig, ax = _axes(
        "Fig. 4: constraint-force tracking error", r"force error $\lambda_d - \lambda$ [N]"
    )
    err = results.lambda_d - results.lambda_
    for j in range(err.shape[1]):
        suffix = f" [{j}]" if err.shape[1] > 1 else ""
        ax.plot(results.t, err[:, j], label=r"$\lambda_d - \lambda$" + suffix)
    return _finish(fig, ax)


def fig5_path(results: Results) -> Any:
    """Fig. 5: the path y against x [m], actual and desired."""
    fig, ax = _axes("Fig. 5: path in the plane", "y [m]", size=(5.0, 5.0))
    ax.set_xlabel("x [m]")
    ax.plot(results.q_d[:, 0], results.q_d[:, 1], "--", color="0.5", label="desired $q_d$")
    ax.plot(results.q[:, 0], results.q[:, 1], label="actual $q$")
    ax.plot(results.q[0, 0], results.q[0, 1], "o", label="start")
    ax.set_aspect("equal", adjustable="datalim")
    return _finish(fig, ax)


def fig_torques(results: Results) -> Any:
    """τ(t): the applied generalized force (n-vector) or the actuator torques."""
    fig, ax = _axes(f"inputs ({results.meta.get('actuation', '?')} actuation)", "input τ [N, N m]")
    wheels = results.meta.get("actuation") == "wheels"
    names = results.meta.get("actuators") if wheels else None
    coords = results.meta.get("coordinates", [])
    for j in range(results.tau.shape[1]):
        if names and j < len(names):
            label = names[j]
        else:
            label = f"F[{coords[j]}]" if j < len(coords) else f"tau[{j}]"
        ax.plot(results.t, results.tau[:, j], label=label)
    return _finish(fig, ax)


def fig_lyapunov(results: Results) -> Any:
    """V(t) of eq. (24) and V₁(t) of eq. (25), log scale."""
    fig, ax = _axes("Lyapunov functions", "Lyapunov function")
    ax.semilogy(results.t, np.maximum(results.V, 1e-300), label="$V = V_1 + V_2$ (24)")
    ax.semilogy(results.t, np.maximum(results.V1, 1e-300), "--", label="$V_1$ (25)")
    return _finish(fig, ax, log=True)


def fig_chained_errors(results: Results) -> Any:
    """|y_i − y_di| of the chained form against t, log scale."""
    fig, ax = _axes("chained-form errors (eq. (9))", "chained-form error")
    err = np.abs(results.y - results.y_d)
    for i in range(err.shape[1]):
        ax.semilogy(
            results.t, np.maximum(err[:, i], 1e-300), label=f"$|y_{i + 1} - y_{{d{i + 1}}}|$"
        )
    return _finish(fig, ax, log=True)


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
    """Write every figure of :data:`FIGURES` into the folder ``out`` in each format, each
    file atomically (a killed run leaves the previous file, never a torn one)."""
    from ._files import atomic_file

    plt = _pyplot()
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for stem, make in FIGURES.items():
        fig = make(results)
        for fmt in formats:
            path = folder / f"{stem}.{fmt}"
            with atomic_file(path) as fh:
                fig.savefig(fh, dpi=120, format=fmt)
            paths.append(path)
        plt.close(fig)
    return paths

"""Figures of a closed-loop run with matplotlib (headless Agg backend).

The paper's Fig. 3 (q − q_d), Fig. 4 (λ_d − λ) and Fig. 5 (the x–y path), as PNG.
Every function returns the matplotlib ``Figure`` so tests can inspect axes and labels.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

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


#: file name -> figure function, as written by :func:`write_figures`
FIGURES = {
    "fig3_errors.png": fig3_errors,
    "fig4_force_error.png": fig4_force_error,
    "fig5_path.png": fig5_path,
}


def write_figures(results: Results, out: str | Path) -> list[Path]:
    """Write every figure of :data:`FIGURES` into the folder ``out``; return the paths."""
    plt = _pyplot()
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, make in FIGURES.items():
        fig = make(results)
        path = folder / name
        fig.savefig(path, dpi=120)
        plt.close(fig)
        paths.append(path)
    return paths

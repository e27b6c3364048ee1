"""Figures: written, non-empty, with the expected axes, labels and curves."""

from __future__ import annotations

import functools

import pytest

from nhmf import paper, plots

pytest.importorskip("matplotlib")


@functools.cache
def results():
    return paper.simulate(t_end=1.0)


def test_fig3_axes_and_curves():
    fig = plots.fig3_errors(results())
    (ax,) = fig.axes
    assert ax.get_xlabel() == "time t [s]"
    assert "q - q_d" in ax.get_ylabel()
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["$x - x_d$ [m]", "$y - y_d$ [m]", r"$\theta - \theta_d$ [rad]"]
    assert len(ax.lines) == 3 and len(ax.lines[0].get_xdata()) == results().t.size


def test_fig4_and_fig5_labels():
    ax4 = plots.fig4_force_error(results()).axes[0]
    assert "lambda_d - \\lambda" in ax4.get_ylabel() and ax4.get_xlabel() == "time t [s]"
    ax5 = plots.fig5_path(results()).axes[0]
    assert (ax5.get_xlabel(), ax5.get_ylabel()) == ("x [m]", "y [m]")
    assert [t.get_text() for t in ax5.get_legend().get_texts()] == [
        "desired $q_d$",
        "actual $q$",
        "start",
    ]


def test_inputs_lyapunov_and_chained_figures():
    ax = plots.fig_torques(results()).axes[0]
    assert ax.get_xlabel() == "time t [s]" and "τ" in ax.get_ylabel()
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["F[x]", "F[y]", "F[theta]"]
    ax = plots.fig_lyapunov(results()).axes[0]
    assert ax.get_yscale() == "log" and len(ax.lines) == 2
    ax = plots.fig_chained_errors(results()).axes[0]
    assert ax.get_ylabel() == "chained-form error" and len(ax.lines) == 3


def test_write_figures(tmp_path):
    paths = plots.write_figures(results(), tmp_path / "figs")
    assert [p.name for p in paths] == [f"{s}.{f}" for s in plots.FIGURES for f in ("png", "svg")]
    for p in paths:
        head = p.read_bytes()[:200]
        assert (
            head[:8] == b"\x89PNG\r\n\x1a\n"
            if p.suffix == ".png"
            else b"<svg" in head or b"<?xml" in head
        )
        assert p.stat().st_size > 5_000


def test_figures_are_replaced_atomically_a_failed_write_keeps_the_old_file(tmp_path, request):
    plots.write_figures(results(), tmp_path, formats=("svg",))
    good = (tmp_path / "fig3_errors.svg").read_bytes()
    request.getfixturevalue("full_disk")
    with pytest.raises(OSError, match="No space"):
        plots.write_figures(results(), tmp_path, formats=("svg",))
    assert (tmp_path / "fig3_errors.svg").read_bytes() == good
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(f"{s}.svg" for s in plots.FIGURES)

"""Figures: written, non-empty, with the expected axes, labels (units in brackets, the
paper's symbols), curves, limits fitted to the data and the Fig. 4 note on λ."""

from __future__ import annotations

import dataclasses
import functools
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from nhmf import paper, plots
from nhmf.simulate import Results

pytest.importorskip("matplotlib")

UNIT = re.compile(r"\[[^\]]+\]")


@functools.cache
def results():
    return paper.simulate(t_end=1.0)


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    import matplotlib.pyplot as plt

    plt.close("all")


def synthetic(
    *, controllable: bool | None = True, n_lambda: int = 1, samples: int = 501
) -> Results:
    """A URDF-like run: a fourth coordinate (a steering joint), errors exactly 0 at t = 0
    and one chained error identically 0, a lane-change-shaped path 10 m long, 1.9 m wide
    (5 s in ``samples`` samples)."""
    t = np.linspace(0.0, 5.0, samples)
    x_d = 2.0 * t
    y_d = 1.9 / (1.0 + np.exp(-(x_d - 5.0)))
    q_d = np.column_stack([x_d, y_d, np.zeros_like(t), np.zeros_like(t)])
    bump = np.sin(np.pi * t / 10.0) * np.exp(-t)  # 0 at t = 0 exactly
    q = q_d + np.column_stack([0.1 * bump, 0.2 * bump, 0.05 * bump, 0.3 * bump])
    y = q[:, :3].copy()
    y_d = q_d[:, :3].copy()
    y[:, 2] = y_d[:, 2]  # e_3 identically 0
    meta: dict = {
        "coordinates": ["x", "y", "theta", "steering_joint"],
        "actuation": "generalized",
        "reachability": {"reachable": 0, "rank_J_B": 0},
    }
    if controllable is not None:
        meta["lambda_controllable"] = controllable
    lam = np.column_stack([np.cos(t + j) for j in range(n_lambda)])
    V = 0.5 * np.sum((q - q_d) ** 2, axis=1)  # V(0) = 0 exactly
    return Results(
        t=t,
        q=q,
        q_d=q_d,
        qdot=np.gradient(q, t, axis=0),
        y=y,
        y_d=y_d,
        u=np.zeros((t.size, 2)),
        u_d=np.zeros((t.size, 2)),
        z=np.zeros((t.size, 3)),
        eta=np.zeros((t.size, 2)),
        tau=np.column_stack([np.sin(t + j) for j in range(4)]),
        lambda_=lam,
        lambda_d=np.zeros_like(lam),
        V=V,
        V1=0.5 * V,
        meta=meta,
    )


def with_events(r: Results) -> Results:
    """``r`` with the keys this session's other work records: two chart switches and a
    failure (COMMON.md)."""
    r.meta["chart_switches"] = [
        {"t": 1.0, "alpha": 0.5, "V_before": 1.0, "V_after": 0.5},
        {"t": 2.5, "alpha": 2.0, "V_before": 0.4, "V_after": 0.3},
    ]
    r.meta["failure"] = {"t": 4.0, "kind": "SimulationDivergedError", "message": "boom"}
    r.meta["status"] = "failed"
    return r


def legend_texts(ax):
    return [t.get_text() for t in ax.get_legend().get_texts()]


def test_fig3_axes_and_curves():
    fig = plots.fig3_errors(results())
    lin, log = fig.axes
    assert log.get_xlabel() == "time t [s]" and lin.get_xlabel() == ""
    assert lin.get_ylabel() == "$q - q_d$: x, y [m]; θ [rad]"
    assert legend_texts(lin) == ["$x - x_d$ [m]", "$y - y_d$ [m]", r"$\theta - \theta_d$ [rad]"]
    assert len(lin.lines) == 3 and len(lin.lines[0].get_xdata()) == results().t.size
    # the log panel: |q_i - q_d,i| and the max-norm, where the errors span decades
    assert log.get_yscale() == "log" and len(log.lines) == 4
    err = np.abs(results().q - results().q_d)
    assert np.allclose(log.lines[3].get_ydata(), _pos(err.max(axis=1)), equal_nan=True)
    assert np.allclose(log.lines[1].get_ydata(), _pos(err[:, 1]), equal_nan=True)
    lo, hi = log.get_ylim()
    assert lo <= np.nanmin(_pos(err)) and hi >= err.max()
    assert log.get_shared_x_axes().joined(lin, log)


def _pos(v):
    return np.where(v > 0, v, np.nan)


def test_fig3_names_a_urdf_joint_by_symbol_and_unit():
    ax = plots.fig3_errors(synthetic()).axes[0]
    assert legend_texts(ax)[3] == r"$q_{4} - q_{d,4}$ ($\mathrm{steering\_joint}$) [rad]"
    assert ax.get_ylabel() == "$q - q_d$: x, y [m]; θ, q₄ [rad]"


def test_fig4_and_fig5_labels():
    ax4 = plots.fig4_force_error(results()).axes[0]
    assert ax4.get_ylabel() == r"$\lambda_d - \lambda$ [N]"
    assert ax4.get_xlabel() == "time t [s]"
    assert legend_texts(ax4) == [r"$\lambda_d - \lambda$ (no side slip) [N]"]
    r = results()
    assert np.array_equal(ax4.lines[0].get_ydata(), r.lambda_d[:, 0] - r.lambda_[:, 0])
    fig5 = plots.fig5_path(results())
    ax5 = fig5.axes[0]
    assert (ax5.get_xlabel(), ax5.get_ylabel()) == ("x [m]", "y [m]")
    assert legend_texts(ax5) == [
        "actual $q$: $(x, y)$ [m]",
        "desired $q_d$: $(x_d, y_d)$ [m]",
        "start $q(0)$",
        "end $q(T)$",
    ]
    start, end = ax5.lines[2], ax5.lines[3]
    q = results().q
    assert (start.get_xdata()[0], start.get_ydata()[0]) == (q[0, 0], q[0, 1])
    assert (end.get_xdata()[0], end.get_ydata()[0]) == (q[-1, 0], q[-1, 1])


def test_fig4_multi_lambda_legend_uses_subscripts_and_constraint_names():
    r = synthetic(n_lambda=2)
    ax = plots.fig4_force_error(r).axes[0]
    assert legend_texts(ax) == [
        r"$\lambda_{d,1} - \lambda_{1}$ (constraint 1) [N]",
        r"$\lambda_{d,2} - \lambda_{2}$ (constraint 2) [N]",
    ]
    r.meta["constraint_names"] = ["no side slip, rear axle", "no side slip, front wheels"]
    ax = plots.fig4_force_error(r).axes[0]
    assert legend_texts(ax)[1] == r"$\lambda_{d,2} - \lambda_{2}$ (no side slip, front wheels) [N]"


def _note(fig):
    legend = fig.axes[0].get_legend()
    title = legend.get_title().get_text() if legend.get_title().get_visible() else ""
    return title if "not controllable" in title else None


def test_fig4_notes_an_uncontrollable_lambda_and_only_then():
    fig = plots.fig4_force_error(synthetic(controllable=False))
    note = _note(fig)
    assert note is not None and "wheel" not in note and "0 of the 1" in note
    assert "not controllable" in fig.axes[0].get_title()
    for ok in (synthetic(controllable=True), synthetic(controllable=None), results()):
        fig = plots.fig4_force_error(ok)
        assert _note(fig) is None and "not controllable" not in fig.axes[0].get_title()
    # the paper's run (generalized actuation) is controllable
    assert results().meta.get("lambda_controllable", True) is True


def test_fig4_note_on_tiago_like_wheel_actuation():
    r = synthetic(controllable=False)
    r.meta["actuation"] = "wheels"
    r.meta["actuators"] = ["wheel_left_joint torque [N m]", "wheel_right_joint torque [N m]"]
    r = dataclasses.replace(r, tau=r.tau[:, :2])
    assert "with wheel actuation" in _note(plots.fig4_force_error(r))
    ax = plots.fig_torques(r).axes[0]
    assert legend_texts(ax) == r.meta["actuators"]


@pytest.mark.parametrize("make", [plots.fig_lyapunov, plots.fig_chained_errors])
def test_log_axes_ignore_exact_zeros(make):
    r = synthetic()
    ax = make(r).axes[0]
    assert ax.get_yscale() == "log"
    lo, hi = ax.get_ylim()
    if make is plots.fig_lyapunov:
        data = np.concatenate([r.V, r.V1])
    else:
        data = np.abs(r.y - r.y_d).ravel()
    positive = data[data > 0]
    assert np.isfinite([lo, hi]).all() and 0 < lo < hi
    # fitted to the positive data (a factor 2 of margin), not to the 1e-300 of a clamp
    assert positive.min() / 2.01 <= lo <= positive.min()
    assert positive.max() <= hi <= 2.01 * positive.max()
    # the zeros are gaps (NaN), not clamped values
    for line in ax.lines:
        y = np.asarray(line.get_ydata(), float)
        assert not np.any(y[np.isfinite(y)] <= 0)


def test_log_axis_spans_at_most_16_decades():
    r = synthetic()
    y = r.y.copy()
    y[10, 0] += 1e-200  # a near-cancellation must not squash the curves
    ax = plots.fig_chained_errors(dataclasses.replace(r, y=y)).axes[0]
    lo, hi = ax.get_ylim()
    assert np.log10(hi / lo) <= plots._LOG_DECADES + 1


def test_fig5_desired_path_drawn_over_the_actual_one_and_axes_fitted():
    r = synthetic()
    fig = plots.fig5_path(r)
    ax = fig.axes[0]
    actual, desired = ax.lines[0], ax.lines[1]
    assert desired.get_linestyle() == "--" and desired.get_zorder() > actual.get_zorder()
    fig.canvas.draw()
    xs = np.concatenate([r.q[:, 0], r.q_d[:, 0]])
    ys = np.concatenate([r.q[:, 1], r.q_d[:, 1]])
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    # within 10 % of the data's extent on either side, on both axes (no empty half)
    for (a, b), v in (((x0, x1), xs), ((y0, y1), ys)):
        span = v.max() - v.min()
        assert a <= v.min() and b >= v.max()
        assert v.min() - a <= 0.1 * span and b - v.max() <= 0.1 * span
    # an elongated path (10 m × 1.9 m) gets a wide figure and says it is not to scale
    w, h = fig.get_size_inches()
    assert w > 1.5 * h and "not to scale" in ax.get_title()
    assert ax.get_aspect() != 1.0
    # the paper's circle is drawn to scale
    ax = plots.fig5_path(results()).axes[0]
    assert ax.get_aspect() == 1.0 and "not to scale" not in ax.get_title()


def test_inputs_lyapunov_and_chained_figures():
    ax = plots.fig_torques(results()).axes[0]
    assert ax.get_xlabel() == "time t [s]"
    assert legend_texts(ax) == ["$F_{x}$ [N]", "$F_{y}$ [N]", r"$F_{\theta}$ [N m]"]
    assert ax.get_ylabel() == r"τ: $F_{x}$, $F_{y}$ [N]; $F_{\theta}$ [N m]"  # its curves' units
    assert "generalized-force actuation" in ax.get_title()
    wheels = results()
    wheels.meta.update(actuation="wheels", actuators=["left torque [N m]", "right torque [N m]"])
    wheels.tau = wheels.tau[:, :2]
    ax = plots.fig_torques(wheels).axes[0]
    assert ax.get_ylabel() == "τ [N m]" and "wheel actuation" in ax.get_title()
    ax = plots.fig_torques(synthetic()).axes[0]
    assert legend_texts(ax)[3] == r"$F_{4}$ ($\mathrm{steering\_joint}$) [N m]"
    ax = plots.fig_lyapunov(results()).axes[0]
    assert ax.get_yscale() == "log" and len(ax.lines) == 2
    assert "eq. (24)" in ax.get_title() and "eq. (25)" in ax.get_title()
    assert legend_texts(ax) == ["$V = V_1 + V_2$, eq. (24) [–]", "$V_1$, eq. (25) [–]"]
    ax = plots.fig_chained_errors(results()).axes[0]
    # the paper's chained form (36): y1 = θ [rad], y2, y3 lengths [m]
    assert results().meta["chained_units"] == ["rad", "m", "m"]
    assert ax.get_ylabel() == "|e|: e₁ [rad]; e₂, e₃ [m]"
    assert len(ax.lines) == 3
    assert legend_texts(ax)[0] == "$|e_{1}| = |y_{1} - y_{d,1}|$ [rad]"


#: legend entries that are not quantities (markers, events) or a norm over mixed units
NO_UNIT = re.compile(r"^(start|end|chart switch|failed: )|\\\|q - q_d\\\|")


@pytest.mark.parametrize("which", ["paper", "synthetic", "uncontrollable", "events"])
def test_every_axis_and_legend_entry_has_a_unit_and_renders(which):
    r = {
        "paper": results,
        "synthetic": synthetic,
        "uncontrollable": lambda: synthetic(controllable=False, n_lambda=2),
        "events": lambda: with_events(synthetic()),
    }[which]()
    for stem, make in plots.FIGURES.items():
        fig = make(r)
        fig.canvas.draw()  # a mathtext error in any label raises here
        for ax in fig.axes:
            for label in (ax.get_xlabel(), ax.get_ylabel()):
                if label:  # (the upper of stacked panels shares the lower one's time axis)
                    assert UNIT.search(label), (stem, label)
            assert ax.get_ylabel(), stem
            assert "units of" not in ax.get_ylabel() and "mixed units" not in ax.get_ylabel()
            texts = legend_texts(ax) if ax.get_legend() else []
            for text in texts:
                if not NO_UNIT.search(text):
                    assert UNIT.search(text), (stem, text)
            for text in [*texts, ax.get_title(), ax.get_xlabel(), ax.get_ylabel()]:
                # no plain-text subscripts (q_d outside $…$) and no index suffixes like [0]
                outside = re.sub(r"\$[^$]*\$", "", text)
                # ([1] is the SI unit of a dimensionless quantity, not an index)
                assert "_d" not in outside and not re.search(r"\[(0|[2-9]|\d\d+)\]", text), (
                    stem,
                    text,
                )
                assert not re.search(r"(?<!eq\. )\(\d\d\)", text), (stem, text)  # "eq. (24)"


def test_parameter_label():
    assert plots.parameter_label("base_link.mass") == "base_link mass $m$ [kg]"
    assert plots.parameter_label("body.inertia.Izz") == "body $I_{zz}$ [kg m²]"
    assert plots.parameter_label("body.com.x") == "body CoM $c_x$ [m]"
    assert plots.parameter_label("body.scale") == "body inertial scale [1]"
    assert plots.parameter_label("sample") == "sample"


def test_write_figures_png_by_default_svg_on_request(tmp_path):
    assert [p.name for p in plots.write_figures(results(), tmp_path / "png")] == [
        f"{s}.png" for s in plots.FIGURES
    ]
    paths = plots.write_figures(results(), tmp_path / "figs", formats=("png", "svg"))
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


# ------------------------------------------------------------------ decimation
@settings(max_examples=60, deadline=None)
@given(
    n=st.integers(1, 3000),
    bins=st.integers(1, 200),
    curves=st.integers(1, 3),
    seed=st.integers(0, 2**32 - 1),
    holes=st.booleans(),
)
def test_decimate_keeps_ends_extremes_and_gaps(n, bins, curves, seed, holes):
    rng = np.random.default_rng(seed)
    v = np.cumsum(rng.normal(size=(n, curves)), axis=0)
    if holes:
        v[rng.random((n, curves)) < 0.05] = np.nan
    keep = plots.decimate(v, bins=bins)
    assert np.all(np.diff(keep) > 0) and keep[0] == 0 and keep[-1] == n - 1
    if n <= 4 * bins:
        assert np.array_equal(keep, np.arange(n))
        return
    size = -(-n // bins)
    for c in range(curves):
        col = v[:, c]
        finite = np.isfinite(col)
        for start in range(0, n, size):  # every bin: its extremes are drawn
            run_ = col[start : start + size]
            if np.isfinite(run_).any():
                kept = col[keep[(keep >= start) & (keep < start + size)]]
                assert np.nanmax(kept) == np.nanmax(run_) and np.nanmin(kept) == np.nanmin(run_)
        flips = np.flatnonzero(finite[1:] != finite[:-1])
        assert set(flips) <= set(keep) and set(flips + 1) <= set(keep)  # gaps stay gaps
    # at most the ends, two extremes per curve and the gap edges per bin
    assert len(keep) <= bins * (2 + 2 * curves) + 2 * int((~np.isfinite(v)).sum()) * 2


def test_decimate_rejects_no_bins():
    with pytest.raises(ValueError, match="bins must be >= 1"):
        plots.decimate(np.zeros(10), bins=0)


@functools.cache
def chattering() -> Results:
    """:func:`synthetic` with 20,001 samples and a fast, decaying chatter on every signal
    (a robust term's), plus one spike: what min/max decimation must keep."""
    r = synthetic(samples=20_001)
    t = r.t[:, None]
    buzz = 0.02 * np.sin(2 * np.pi * 83.0 * t) * np.exp(-t)
    r.q[:] = r.q + buzz
    r.y[:] = r.y + buzz[:, :1]
    r.q[7_777, 1] += 0.05  # one sample: a spike the eye must see
    return r


def _pixels(fig):
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())[..., :3].astype(float) / 255.0


@pytest.mark.parametrize("make", [plots.fig3_errors, plots.fig5_path, plots.fig_chained_errors])
def test_decimated_figures_draw_what_the_full_data_draws(make, monkeypatch):
    """20,001 samples with chattering: drawn from a third of the points or fewer, and the
    picture equals the one of every sample except for antialiasing."""
    r = chattering()
    decimated = make(r)
    lines = [ln for ln in decimated.axes[0].lines if len(ln.get_xdata()) > 1]
    assert all(len(ln.get_xdata()) < r.t.size / 3 for ln in lines)
    monkeypatch.setattr(plots, "decimate", lambda v, *, bins: np.arange(len(v)))
    full = make(r)
    assert all(len(ln.get_xdata()) == r.t.size for ln in full.axes[0].lines[: len(lines)])
    a, b = _pixels(decimated), _pixels(full)
    assert a.shape == b.shape
    diff = np.abs(a - b).max(axis=-1)
    # a stride-7 subsample fails this (fig3: 0.44 % of the pixels off by > 50 %, chained
    # errors: 5 %); min/max decimation differs only in antialiasing of the log-axis dips
    assert np.mean(diff > 0.5) < 1e-3 and np.mean(diff > 0.1) < 5e-3


def test_prismatic_coordinates_are_in_metres():
    r = synthetic()
    r.meta["coordinates"] = ["x", "y", "theta", "lift_joint"]
    r.meta["coordinate_units"] = ["m", "m", "rad", "m"]
    ax = plots.fig3_errors(r).axes[0]
    assert legend_texts(ax)[3] == r"$q_{4} - q_{d,4}$ ($\mathrm{lift\_joint}$) [m]"
    assert ax.get_ylabel() == "$q - q_d$: x, y, q₄ [m]; θ [rad]"
    ax = plots.fig_torques(r).axes[0]
    assert legend_texts(ax)[3] == r"$F_{4}$ ($\mathrm{lift\_joint}$) [N]"
    r.meta["coordinate_units"] = ["m", "m", "rad", "rad"]
    assert legend_texts(plots.fig_torques(r).axes[0])[3].endswith("[N m]")


# ------------------------------------------------------------------ cheap PNGs (issue #30)
def _decoded(data) -> np.ndarray:
    import io

    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(data)).convert("RGBA"))


@pytest.mark.parametrize("which", ["paper", "uncontrollable"])
def test_written_pngs_have_the_pixels_savefig_draws(tmp_path, monkeypatch, which):
    """One draw per figure, a canvas shared by figures of one size, RGB storage and the
    stored mathtext layouts change nothing: every PNG decodes to savefig's pixels."""
    import io

    monkeypatch.setenv("NHMF_CACHE_DIR", str(tmp_path / "cache"))
    r = results() if which == "paper" else synthetic(controllable=False)
    for run in ("cold", "warm"):  # layouts parsed, then layouts from the store
        paths = plots.write_figures(r, tmp_path / run)
        for path, make in zip(paths, plots.FIGURES.values(), strict=True):
            ref = io.BytesIO()
            make(r).savefig(ref, dpi=plots.DPI, format="png")
            got, want = _decoded(path.read_bytes()), _decoded(ref.getvalue())
            assert got.shape == want.shape, (run, path.name)
            assert np.array_equal(got, want), (run, path.name)


def test_mathtext_layouts_are_stored_used_and_survive_a_corrupt_store(tmp_path, monkeypatch):
    import json

    from matplotlib.mathtext import MathTextParser

    monkeypatch.setenv("NHMF_CACHE_DIR", str(tmp_path / "cache"))
    first = plots.write_figures(results(), tmp_path / "a")
    (store,) = (tmp_path / "cache" / "mathtext").glob("layouts_*.json")
    rows = json.loads(store.read_text())
    assert any("$x - x_d$ [m]" in key for key in rows) and len(rows) >= 15

    def refuse(*args, **kwargs):
        raise AssertionError("parsed although stored")

    with monkeypatch.context() as m:  # a second run parses nothing
        m.setattr(MathTextParser, "parse", refuse)
        again = plots.write_figures(results(), tmp_path / "b")
    for a, b in zip(first, again, strict=True):
        assert np.array_equal(_decoded(a.read_bytes()), _decoded(b.read_bytes())), a.name
    store.write_text('{"torn')  # a torn store is parsed afresh and rewritten
    for a, c in zip(first, plots.write_figures(results(), tmp_path / "c"), strict=True):
        assert np.array_equal(_decoded(a.read_bytes()), _decoded(c.read_bytes())), a.name
    assert json.loads(store.read_text()) == rows


def test_a_stored_mathtext_layout_is_the_parsers_own(tmp_path, monkeypatch):
    """dump → load is the identity on the parser's result, rules (fraction bars, roots)
    and glyphs of several fonts included; the store tells sizes, styles and dpi apart."""
    from matplotlib.font_manager import FontProperties
    from matplotlib.mathtext import MathTextParser

    monkeypatch.setenv("NHMF_CACHE_DIR", str(tmp_path))
    parser = MathTextParser("path")
    cases = [
        (s, dpi, FontProperties(size=size, weight=weight))
        for s in (r"$\frac{a}{b} + \sqrt{x_{d,1}^2}$", r"$\lambda_d - \mathrm{lift\_joint}$ [N]")
        for size in (8.0, 10.0)
        for weight in ("normal", "bold")
        for dpi in (100.0, 120.0)
    ]
    for _ in range(2):  # parsed and stored, then from the store of a new process
        layouts = plots._MathtextLayouts()
        for s, dpi, prop in cases:
            want = parser.parse(s, dpi, prop)
            assert plots._MathtextLayouts._load(plots._MathtextLayouts._dump(want)) == want
            assert layouts.parse(parser, s, dpi, prop, None) == want
            assert want.rects or "frac" not in s
        layouts.save()
    assert len(layouts.stored) == len(cases)


# ------------------------------------------------------------------ reviewer's figures (#29)
def _vlines(ax):
    """x positions and colours of the vertical event lines of ``ax``."""
    out = []
    for ln in ax.lines:
        x = np.asarray(ln.get_xdata(), float)
        if len(x) == 2 and x[0] == x[1] and ln.get_transform() is not ax.transData:
            out.append((float(x[0]), ln.get_label()))
    return out


def test_chart_switches_and_the_failure_are_marked_on_every_time_axis():
    r = with_events(synthetic())
    for stem, make in plots.FIGURES.items():
        fig = make(r)
        if stem == "fig5_path":  # the path: a marker where each happened
            labels = legend_texts(fig.axes[0])
            assert "chart switch" in labels and "failed: SimulationDivergedError" in labels
            assert labels.count("chart switch") == 1
            continue
        for ax in fig.axes:
            got = _vlines(ax)
            assert [t for t, _ in got] == [1.0, 2.5, 4.0], (stem, got)
        labels = legend_texts(fig.axes[0])
        assert labels.count("chart switch") == 1, (stem, labels)
        assert "failed: SimulationDivergedError" in labels, (stem, labels)
    # without the keys: no marks at all
    assert _vlines(plots.fig3_errors(synthetic()).axes[0]) == []
    assert plots.events(synthetic()) == []


def test_events_skip_malformed_entries():
    r = synthetic()
    r.meta["chart_switches"] = [{"t": float("nan")}, {"alpha": 1.0}, "x", {"t": 3}]
    r.meta["failure"] = {"kind": "X"}  # no time: nothing to mark
    assert plots.events(r) == [(3.0, "chart switch", "0.45")]


def test_a_spike_at_the_start_is_clipped_and_its_peak_stated():
    r = synthetic(controllable=False)
    lam = np.full((r.t.size, 1), 6.0) + 0.5 * np.sin(r.t)[:, None]
    lam[1] = -60.0  # a wheeled base's t = 0 transient
    r = dataclasses.replace(r, lambda_=lam, lambda_d=np.zeros_like(lam))
    ax = plots.fig4_force_error(r).axes[0]
    lo, hi = ax.get_ylim()
    assert -1.0 < lo < 5.5 and 6.5 < hi < 9.0  # the rest fills the axis
    note = ax.get_legend().get_title().get_text()  # (the legend takes the emptiest corner)
    assert (
        "off scale: $\\lambda$ peaks at -60 N (t = 0.01 s)" in note and "not controllable" in note
    )
    # λ itself, named by its constraint, where it cannot be controlled
    r.meta["constraint_names"] = ["no side slip at Q (axle middle)"]
    ax = plots.fig4_force_error(r).axes[0]
    assert legend_texts(ax)[0] == r"$\lambda$ (no side slip at Q (axle middle)) [N]"
    assert np.array_equal(ax.lines[0].get_ydata(), lam[:, 0])
    assert ax.get_ylabel() == "constraint force λ [N]"
    # no spike, no clipping
    smooth = dataclasses.replace(r, lambda_=np.full((r.t.size, 1), 6.0) + np.sin(r.t)[:, None])
    ax = plots.fig4_force_error(smooth).axes[0]
    assert "off scale" not in ax.get_legend().get_title().get_text()
    assert ax.get_ylim()[0] < -0.1  # the set point 0 is on the axis


@pytest.mark.parametrize(
    ("lo", "hi", "want"),
    [
        (3.0e-3, 1.6e-2, [3e-3, 5e-3, 1e-2]),  # 1-2-5 gives two: 1-2-3-5
        (4e-4, 0.1, [1e-3, 1e-2, 1e-1]),
        (3e-4, 2e-3, [5e-4, 1e-3, 2e-3]),
        (1e-3, 3.0, [1e-3, 1e-2, 0.1, 1.0]),
        (1e-16, 10.0, [1e-15, 1e-12, 1e-9, 1e-6, 1e-3, 1.0]),  # every third decade
    ],
)
def test_log_axes_carry_at_least_three_labelled_ticks(lo, hi, want):
    got = plots.log_ticks(lo, hi)
    assert np.allclose(got, want, rtol=1e-12) and len(got) >= 3


def test_log_tick_labels_are_plain_text():
    assert [plots.log_tick_label(v) for v in (1e-3, 2e-3, 5e-7, 1.0, 20.0, 1e3, 0.1)] == [
        "10⁻³",
        "2×10⁻³",
        "5×10⁻⁷",
        "1",
        "20",
        "10³",
        "10⁻¹",
    ]


def test_chained_units_follow_the_chain():
    from nhmf import systems
    from nhmf.chained import TrolleyChainedForm

    assert TrolleyChainedForm().units() == ["rad", "m", "m"]
    assert systems.get("car").chained.units() == ["m", "m", "1", "1/m"]
    assert systems.get("tractor-2-trailers").chained.units()[-1] == "1/m²"
    assert systems.get("tractor-2-trailers").constraints.names == [
        "no side slip, trailer 2 axle",
        "no side slip, trailer 1 axle",
        "no side slip, tractor axle",
    ]


def _rows(diverged=0, spread=True):
    rng = np.random.default_rng(3)
    rows = []
    mus = [0.05, 0.0987, 0.195, 0.385, 0.76, 1.5]
    for kind in ("robust", "adaptive", "computed-torque", "kinematic-pd"):
        for i, mu in enumerate(mus):
            err = 3.2e-3 if kind in ("robust", "computed-torque") else 3.6e-3 + 1e-4 * rng.random()
            err = 1.6e-2 if kind == "kinematic-pd" and spread else err
            err = 3.5e2 if kind == "adaptive" and i == 2 and spread else err
            if i < diverged and kind != "adaptive":
                err = float("nan")
            rows.append({"sample": i, "controller": kind, "friction": mu, "final_error": err})
    return rows


def test_sweep_figure_shows_diverged_runs_overlaps_and_a_geometric_axis():
    fig = plots.sweep_figure(_rows(diverged=2), ["friction"], title="t")
    (ax,) = fig.axes
    (legend,) = fig.legends  # one legend for every panel, over them
    labels = [t.get_text() for t in legend.get_texts()]
    assert labels[0] == "robust: 2 of 6 diverged" and labels[1] == "adaptive"
    title = legend.get_title().get_text()
    assert "robust and computed-torque coincide" in title
    assert ax.get_xscale() == "log" and ax.get_yscale() == "log"
    assert ax.get_xlabel() == "friction coefficient μ [1]"
    # the diverged runs are drawn, in the band at the top (axes fraction > 0.9)
    robust_bad = ax.collections[1]
    pts = robust_bad.get_offsets()
    assert len(pts) == 2 and np.all(np.asarray(pts)[:, 1] > plots._DIVERGED_BAND)
    assert len(plots.ticks(ax, "y")[0]) >= 3
    assert plots._axis_ticks(ax, "y").upto == plots._DIVERGED_BAND  # no tick in the band
    # distinct hollow markers of decreasing size: a series under another stays visible
    sizes = [c.get_sizes()[0] for c in ax.collections if len(c.get_offsets())]
    assert sizes == sorted(sizes, reverse=True)
    fig = plots.sweep_figure(_rows(), ["friction"])
    assert "diverged" not in " ".join(t.get_text() for t in fig.legends[0].get_texts())
    # final errors within a decade: a linear axis, so that close series stay apart
    (ax,) = plots.sweep_figure(_rows(diverged=1, spread=False), ["friction"]).axes
    assert ax.get_yscale() == "linear"
    lo, hi = ax.get_ylim()
    assert lo < 3.2e-3 and 3.7e-3 < lo + plots._DIVERGED_BAND * (hi - lo) < 3.9e-3
    locs, labels = plots.ticks(ax, "x")  # the log x axis: >= 3 labels
    assert len(locs) >= 3 and labels[:3] == ["0.05", "0.1", "0.2"]


def test_geometric_values_get_a_log_axis_and_uniform_ones_do_not():
    assert plots.geometric([0.05, 0.0987, 0.195, 0.385, 0.76, 1.5])
    assert not plots.geometric(np.random.default_rng(0).uniform(0.05, 0.7, 50))
    assert plots.geometric([1e-4, 3e-1, 2.0])
    assert not plots.geometric([-1.0, 1.0, 10.0, 100.0])


def test_svg_is_written_for_every_command_on_request_and_a_bad_format_refused(tmp_path):
    from nhmf.errors import SettingError

    fig = plots.sweep_figure(_rows(), ["friction"])
    paths = plots.save_figure(fig, tmp_path / "sweep_error", formats=("png", "svg"))
    assert [p.name for p in paths] == ["sweep_error.png", "sweep_error.svg"]
    assert [p.name for p in plots.save_figure(fig, tmp_path / "x")] == ["x.png"]
    with pytest.raises(SettingError, match="png, svg.*'pdf'"):
        plots.save_figure(fig, tmp_path / "y", formats=("pdf",))


def test_ticks_follow_the_limits_and_scale_when_drawn():
    """The tick artists compute ticks from the axis as it is when the figure is drawn (a
    user's set_xlim after the figure was made is honoured) and leave matplotlib's own tick
    artists unbuilt."""
    fig = plots.fig_torques(results())
    ax = fig.axes[0]
    ax.set_xlim(0.0, 0.5)
    locs, labels = plots.ticks(ax, "x")
    assert locs[0] == 0.0 and locs[-1] == 0.5 and labels[-1] == "0.5"
    fig.canvas.draw()
    assert len(ax.xaxis.get_major_ticks()) <= 1 and ax.xaxis.get_major_locator()() == []
    ax = plots.fig_lyapunov(results()).axes[0]
    locs, labels = plots.ticks(ax, "y")
    lo, hi = ax.get_ylim()
    assert all(lo <= v <= hi for v in locs) and len(locs) >= 3
    power = re.compile(r"^(\d+(\.\d+)?|(\d×)?10[⁻⁰¹²³⁴⁵⁶⁷⁸⁹]+)$")  # 0.05, 2, 10⁻³, 2×10⁻³
    assert labels and all(power.match(t) for t in labels), labels
    # the axis label clears the tick labels once drawn
    fig = plots.fig3_errors(results())
    fig.canvas.draw()
    ax = fig.axes[1]
    label = ax.yaxis.label.get_window_extent()
    widest = max(len(t) for t in plots.ticks(ax, "y")[1])
    assert widest >= 3 and label.x1 < ax.bbox.x0 - 5


def test_the_lean_import_of_the_command_draws_the_same_pixels(tmp_path):
    """nhmf's command imports matplotlib without the 3-D toolkit and the generated
    docstrings and set() signatures, and with the modules of plots._DEFERRED imported on
    first use (plots.lean_matplotlib_import): the figures are the same, pixel for pixel,
    set() works, the deferred modules work when used, and the process is left as it was
    (kwdoc and the signature hook restored, mplot3d importable)."""
    import subprocess
    import sys

    code = """
import sys, numpy as np
from nhmf import paper, plots
if sys.argv[1] == "lean":
    plots.lean_matplotlib_import()
    import matplotlib.artist
    assert "mpl_toolkits.mplot3d" not in sys.modules
    assert matplotlib.artist.kwdoc.__name__ == "kwdoc"  # restored
    from matplotlib.artist import Artist
    from matplotlib.lines import Line2D
    assert "_update_set_signature_and_docstring" in Artist.__dict__  # restored
    line = Line2D([0, 1], [0, 1])
    line.set(color="red", lw=3.0)  # set() without its generated signature works
    assert line.get_color() == "red" and line.get_linewidth() == 3.0
fig = plots.fig4_force_error(paper.simulate(t_end=1.0))
fig.canvas.draw()
np.save(sys.argv[2], np.asarray(fig.canvas.buffer_rgba()))
if sys.argv[1] == "lean":  # the deferred modules: not run to draw, run on first use
    assert all(type(sys.modules[n]).__name__ == "_Deferred" for n in plots._DEFERRED)
    import fontTools.agl, socket
    from matplotlib.figure import Figure
    assert fontTools.agl.toUnicode("Aacute") == "\u00c1" and socket.AF_INET
    fig = Figure()
    ax = fig.add_subplot()
    fig.colorbar(ax.imshow([[0.0, 1.0]]))  # matplotlib.colorbar, imported now
    assert type(sys.modules["matplotlib.colorbar"]).__name__ == "module"
"""
    for mode in ("lean", "plain"):
        subprocess.run([sys.executable, "-c", code, mode, str(tmp_path / mode)], check=True)
    lean, plain = np.load(tmp_path / "lean.npy"), np.load(tmp_path / "plain.npy")
    assert np.array_equal(lean, plain)
    plots.lean_matplotlib_import()  # matplotlib is imported here already: nothing changes
    import matplotlib.artist

    assert matplotlib.artist.kwdoc.__name__ == "kwdoc"


def test_a_deferred_module_runs_once_for_all_threads_and_fails_as_an_import(tmp_path, monkeypatch):
    """plots._defer_import: the module runs on the first attribute access, once, while
    threads that ask at the same time wait for it; one that raises leaves sys.modules
    and raises again when asked again; a package is not deferred."""
    import sys
    import threading

    (tmp_path / "nhmf_slow_mod.py").write_text(
        "import time\ncount = [0]\ntime.sleep(0.2)\nvalue = 42\n"
    )
    (tmp_path / "nhmf_bad_mod.py").write_text("raise RuntimeError('broken on purpose')\n")
    (tmp_path / "nhmf_pkg_mod").mkdir()
    (tmp_path / "nhmf_pkg_mod" / "__init__.py").write_text("x = 1\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    for name in ("nhmf_slow_mod", "nhmf_bad_mod", "nhmf_pkg_mod"):
        monkeypatch.delitem(sys.modules, name, raising=False)
        plots._defer_import(name)
    assert "nhmf_pkg_mod" not in sys.modules
    slow = sys.modules["nhmf_slow_mod"]
    assert type(slow).__name__ == "_Deferred"
    got: list[object] = []

    def ask() -> None:
        try:
            got.append(slow.value)
        except Exception as exc:  # pragma: no cover - the failure this test is for
            got.append(exc)

    threads = [threading.Thread(target=ask) for _ in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert got == [42] * 8 and type(slow).__name__ == "module"
    import nhmf_slow_mod

    assert nhmf_slow_mod is slow and slow.count == [0]
    bad = sys.modules["nhmf_bad_mod"]
    for _ in range(2):
        with pytest.raises(RuntimeError, match="broken on purpose"):
            _ = bad.anything
        assert "nhmf_bad_mod" not in sys.modules
    monkeypatch.delitem(sys.modules, "nhmf_slow_mod")


def test_a_saturated_start_of_the_torques_is_not_clipped():
    r = synthetic()
    r.meta.update(actuation="wheels", actuators=["left [N m]", "right [N m]"])
    tau = np.column_stack([np.full(r.t.size, 0.1), np.full(r.t.size, -0.1)])
    tau[:5] = [6.0, -6.0]  # at the limits for a moment
    r = dataclasses.replace(r, tau=tau)
    r.meta["torque_limits"] = [6.0, 6.0]
    ax = plots.fig_torques(r).axes[0]
    assert ax.get_ylim()[1] >= 6.0
    r.meta["torque_limits"] = [60.0, 60.0]  # far from its limits: a spike, clipped
    ax = plots.fig_torques(r).axes[0]
    assert ax.get_ylim()[1] < 1.0
    assert "left peaks at 6 N m" in ax.get_legend().get_title().get_text()


def test_the_legend_leaves_the_start_visible_when_every_corner_holds_an_event_marker():
    """A figure-eight's path figure (issue #25): chart switches in every corner and the
    start in the middle — the legend goes over a switch marker, never over the start."""
    fig = plots._figure((6.0, 4.0))
    ax = fig.add_axes((0.1, 0.1, 0.8, 0.8))
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    for x, y in ((0.05, 0.95), (0.95, 0.95), (0.05, 0.05), (0.95, 0.05)):
        for d in (0.0, 0.03):  # two switches in each corner, none in the middle
            ax.plot(abs(x - d), abs(y - d), "D", label="chart switch")
    ax.plot(0.5, 0.55, "o", label="start $q(0)$")
    handles, labels = ax.get_legend_handles_labels()
    once = dict(zip(labels, handles, strict=True))
    legend = plots._legend(ax, list(once.values()), list(once.keys()))
    assert legend._loc != 10  # matplotlib's code of "center": over the start


def test_the_png_writer_stores_the_exact_pixels_with_the_resolution_and_text():
    """plots._png_bytes (unfiltered rows, zlib): Pillow reads back the very RGBA pixels,
    with the dpi and the text entries."""
    import io

    from PIL import Image

    rgba = np.random.default_rng(3).integers(0, 256, size=(17, 23, 4), dtype=np.uint8)
    data = plots._png_bytes(rgba, dpi=120.0, text={"Software": "nhmf test"})
    image = Image.open(io.BytesIO(data))
    image.load()
    assert image.mode == "RGBA" and image.size == (23, 17)
    assert np.array_equal(np.asarray(image), rgba)
    assert image.info["Software"] == "nhmf test"
    assert image.info["dpi"] == pytest.approx((120.0, 120.0), abs=0.02)
    with pytest.raises(ValueError, match="H×W×4 uint8"):
        plots._png_bytes(np.zeros((4, 4, 3), dtype=np.uint8), dpi=120.0)


@pytest.mark.parametrize("deflate", ["isal", "zlib"])
def test_the_png_writer_deflates_with_isal_or_else_zlib(monkeypatch, deflate):
    """plots._deflate: ISA-L where installed, zlib at _PNG_LEVEL without it (or at a
    given level); every stream is zlib's format, so the pixels read back the same."""
    import io
    import sys
    import zlib

    from PIL import Image

    if deflate == "zlib":
        monkeypatch.setitem(sys.modules, "isal", None)  # as if not installed
    else:
        isal_zlib = pytest.importorskip("isal.isal_zlib")
    rgba = np.zeros((40, 50, 4), dtype=np.uint8)
    rgba[..., 3] = 255
    rgba[10:30, 5:45, :3] = np.random.default_rng(5).integers(0, 256, (20, 40, 3))
    data = plots._png_bytes(rgba, dpi=120.0)
    assert np.array_equal(np.asarray(Image.open(io.BytesIO(data))), rgba)
    raw = np.arange(10_000, dtype=np.uint16).astype(np.uint8).tobytes()
    assert zlib.decompress(plots._deflate(raw)) == raw
    assert plots._deflate(raw, 9) == zlib.compress(raw, 9)
    if deflate == "zlib":
        assert plots._deflate(raw) == zlib.compress(raw, plots._PNG_LEVEL)
    else:
        assert plots._deflate(raw) == isal_zlib.compress(raw, plots._ISAL_LEVEL)


@pytest.mark.parametrize("name", list(plots.FIGURES))
def test_legends_laid_out_once_a_draw_have_matplotlibs_pixels(name):
    """plots._legend_class keeps each legend box's extent for one draw: the pixels of
    every figure are those of matplotlib's own Legend, and the kept extents are gone
    after the draw (a moved legend is laid out anew)."""
    from matplotlib.legend import Legend

    def pixels(fig):
        fig.canvas.draw()
        return np.asarray(fig.canvas.buffer_rgba()).copy()

    ours, theirs = plots.FIGURES[name](results()), plots.FIGURES[name](results())
    legends = [ax.get_legend() for ax in theirs.axes if ax.get_legend() is not None]
    assert legends and all(type(leg) is plots._legend_class() for leg in legends)
    for leg in legends:
        leg.__class__ = Legend
    assert np.array_equal(pixels(ours), pixels(theirs))
    leg = next(ax.get_legend() for ax in ours.axes if ax.get_legend() is not None)
    assert "get_bbox" not in leg._legend_box.__dict__
    twin = next(ax.get_legend() for ax in theirs.axes if ax.get_legend() is not None)
    for legend in (leg, twin):  # a longer label and a larger font: laid out anew
        legend.get_texts()[0].set_text("a much longer label than before [m]")
        for text in legend.get_texts():
            text.set_fontsize(12)
    assert np.array_equal(pixels(ours), pixels(theirs))


def test_a_saved_figure_has_the_pixels_of_its_canvas(tmp_path):
    from PIL import Image

    fig = plots.fig_lyapunov(results())
    (path,) = plots.save_figure(fig, tmp_path / "v")
    saved = np.asarray(Image.open(path))
    assert np.array_equal(saved, np.asarray(fig.canvas.buffer_rgba()))


def test_panels_without_prototype_ticks_draw_the_pixels_of_matplotlibs_axes(monkeypatch):
    """The panels' Axes (plots._axes_class) build no tick artists, yet a figure's pixels
    are those of matplotlib's own Axes (spines at the axes' edges, labels in place); a
    locator set by a user draws matplotlib's ticks again."""
    from matplotlib.axes import Axes
    from matplotlib.ticker import AutoLocator

    def pixels(fig):
        fig.canvas.draw()
        return np.asarray(fig.canvas.buffer_rgba()).copy()

    lean = plots.fig3_errors(results())
    assert all(not ax.xaxis.majorTicks and not ax.yaxis.minorTicks for ax in lean.axes)
    lean_pixels = pixels(lean)
    monkeypatch.setattr(plots, "_axes_class", lambda: Axes)
    plain = plots.fig3_errors(results())
    assert type(plain.axes[0]) is Axes
    assert np.array_equal(lean_pixels, pixels(plain))
    monkeypatch.undo()
    fig = plots.fig_torques(results())
    ax = fig.axes[0]
    ax.xaxis.set_major_locator(AutoLocator())
    pixels(fig)
    assert ax.xaxis.get_ticks_position() == "bottom"
    assert len([t for t in ax.get_xticklabels() if t.get_text()]) >= 3

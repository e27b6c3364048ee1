"""Figures of a closed-loop run with matplotlib (headless Agg backend).

The paper's Fig. 3 (q − q_d), Fig. 4 (λ_d − λ) and Fig. 5 (the x–y path), plus the
inputs τ(t), the Lyapunov functions V(t), V₁(t) and the chained-form errors e_i(t), as PNG
(and SVG on request). Every axis label and legend entry carries its unit in brackets and
the paper's symbols in mathtext; the unit of a joint coordinate follows its joint (m for
prismatic, rad for revolute: ``results.meta["coordinate_units"]``, see
:func:`nhmf.results.coordinate_units`); log axes ignore exact zeros (e.g. the errors at
t = 0); Fig. 4 says so when λ cannot be controlled (``results.meta["lambda_controllable"]``
is False).

Lines are drawn from a decimated copy of the data (:func:`decimate`): per bin of samples,
finer than the figure's pixel columns, the first, last, smallest and largest value of each
curve, so the drawn line has the same extremes and the same pixels as the full one at a
fraction of the points (a 20,000-sample run draws ≤ 4 points per bin).
:func:`write_figures` draws each figure once (not twice as ``savefig`` does with
constrained layout), figures of one size on one canvas, with the mathtext layouts of
earlier runs (:class:`_MathtextLayouts`); the PNGs have ``savefig``'s pixels.
Every function returns the matplotlib ``Figure`` so tests can inspect axes and labels.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np

from .errors import MissingExtraError
from .results import Results

#: paper symbol (mathtext, without $) and unit of the planar base coordinates
_BASE = {"x": ("x", "m"), "y": ("y", "m"), "theta": (r"\theta", "rad")}
#: log axes span at most this many decades below the largest value (so that a cancellation
#: to 1e-300 does not squash the curves)
_LOG_DECADES = 16.0
#: log axes spanning more decades than this get no minor ticks
_MINOR_DECADES = 6.0


def _pyplot() -> Any:
    try:
        import matplotlib
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise MissingExtraError("matplotlib", "viz") from exc
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


#: figures are saved at this resolution [dots per inch]
DPI = 120


def _figure(size: tuple[float, float]) -> Any:
    """A new figure of ``size`` [in] at :data:`DPI` on its own Agg canvas, with constrained
    layout; not registered with pyplot (nothing to close, and pyplot is not imported)."""
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise MissingExtraError("matplotlib", "viz") from exc
    fig = Figure(figsize=size, dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save_png(fig: Any, fh: Any) -> None:
    """Write ``fig`` as PNG to the binary file ``fh`` from one draw of its canvas.

    ``savefig`` draws a figure with a layout engine twice (once for the layout, on a
    throw-away renderer, then for the pixels, so every text is measured twice); the
    layout and the pixels of a single ``canvas.draw()`` are the same, at half the cost.
    The pixels are those ``savefig(fh, dpi=DPI, format="png")`` writes; an opaque figure
    (all of ours) is stored as RGB (the alpha channel is 255 everywhere), at zlib level
    :data:`_PNG_LEVEL`.
    """
    import matplotlib
    from PIL import Image, PngImagePlugin

    fig.canvas.draw()
    rgba = np.asarray(fig.canvas.buffer_rgba())
    pixels = rgba[..., :3] if bool((rgba[..., 3] == 255).all()) else rgba
    info = PngImagePlugin.PngInfo()
    info.add_text(
        "Software", f"Matplotlib version{matplotlib.__version__}, https://matplotlib.org/"
    )
    image = Image.fromarray(np.ascontiguousarray(pixels))
    image.save(fh, format="png", pnginfo=info, dpi=(fig.dpi, fig.dpi), compress_level=_PNG_LEVEL)


#: zlib level of the PNGs (savefig's default 6 costs twice the time for 5 % smaller files)
_PNG_LEVEL = 3


class _MathtextLayouts:
    """Mathtext layouts (:class:`matplotlib.mathtext.VectorParse`: boxes and glyph
    positions) kept across runs in ``cache_root("mathtext")``, one JSON file per
    matplotlib version and font/text/mathtext settings.

    Parsing a label costs 5-25 ms (pyparsing); a run draws ~40 distinct ones, the same
    from run to run.  A stored layout is the parser's own result, so the pixels are the
    same; anything unexpected (a font file gone, a changed format) parses afresh.
    """

    #: at most this many layouts are stored (~1.5 kB of JSON each)
    LIMIT = 2000

    def __init__(self) -> None:
        import hashlib
        import json

        import matplotlib

        from ._files import read_trusted, warn_untrusted
        from .backstepping import cache_root

        rc = matplotlib.rcParams
        settings = sorted(
            (k, repr(rc[k])) for k in rc if k.startswith(("mathtext.", "font.", "text."))
        )
        digest = hashlib.sha256(repr((matplotlib.__version__, settings)).encode()).hexdigest()
        folder = cache_root("mathtext")
        self.path = None if folder is None else folder / f"layouts_{digest[:16]}.json"
        self.stored: dict[str, Any] = {}
        self.memo: dict[str, Any] = {}
        self.added = False
        if self.path is None:
            return
        data, why = read_trusted(self.path)
        if why:
            warn_untrusted(self.path, why)
        try:
            loaded = json.loads(data) if data else {}
        except ValueError:
            loaded = {}
        self.stored = loaded if isinstance(loaded, dict) else {}

    @staticmethod
    def _key(s: str, dpi: float, prop: Any, antialiased: bool | None) -> str:
        import json

        import matplotlib
        from matplotlib.font_manager import FontProperties

        prop = prop if prop is not None else FontProperties()
        aa = matplotlib.rcParams["text.antialiased"] if antialiased is None else antialiased
        return json.dumps(
            [
                s,
                float(dpi),
                bool(aa),
                list(prop.get_family()),
                prop.get_style(),
                prop.get_variant(),
                str(prop.get_weight()),
                str(prop.get_stretch()),
                float(prop.get_size_in_points()),
                prop.get_file() and str(prop.get_file()),
                prop.get_math_fontfamily(),
            ]
        )

    @staticmethod
    def _dump(parse: Any) -> list[Any]:
        glyphs = [
            [str(f.fname), float(size), int(num), int(idx), float(ox), float(oy)]
            for f, size, num, idx, ox, oy in parse.glyphs
        ]
        rects = [[float(v) for v in r] for r in parse.rects]
        return [float(parse.width), float(parse.height), float(parse.depth), glyphs, rects]

    @staticmethod
    def _load(row: Any) -> Any:
        from matplotlib.font_manager import get_font
        from matplotlib.mathtext import VectorParse

        try:
            w, h, d, glyphs, rects = row
            fonts: list[Any] = [
                (get_font(f), float(sz), int(n), int(i), float(x), float(y))
                for f, sz, n, i, x, y in glyphs
            ]
            boxes: list[Any] = [
                (float(x), float(y), float(bw), float(bh)) for x, y, bw, bh in rects
            ]
            return VectorParse(float(w), float(h), float(d), fonts, boxes)
        except (OSError, RuntimeError, TypeError, ValueError):
            return None

    def parse(self, parser: Any, s: str, dpi: float, prop: Any, antialiased: bool | None) -> Any:
        """``parser.parse(s, dpi, prop, antialiased=antialiased)``, from the store if there."""
        key = self._key(s, dpi, prop, antialiased)
        hit = self.memo.get(key)
        if hit is None:
            hit = self._load(self.stored[key]) if key in self.stored else None
            if hit is None:
                hit = parser.parse(s, dpi, prop, antialiased=antialiased)
                if len(self.stored) < self.LIMIT:
                    self.stored[key] = self._dump(hit)
                    self.added = True
            self.memo[key] = hit
        return hit

    def save(self) -> None:
        """Write the store if this run added layouts (atomically: parallel runs are safe)."""
        import json

        from ._files import atomic_write

        if self.added and self.path is not None:
            try:
                atomic_write(self.path, json.dumps(self.stored))
            except OSError:  # a read-only cache: the layouts stay in memory
                pass
            self.added = False


class _StoredMathtext:
    """A renderer's ``mathtext_parser`` that asks :class:`_MathtextLayouts` first."""

    def __init__(self, parser: Any, layouts: _MathtextLayouts) -> None:
        self.parser, self.layouts = parser, layouts

    def parse(self, s: str, dpi: float = 72, prop: Any = None, *, antialiased: Any = None) -> Any:
        return self.layouts.parse(self.parser, s, dpi, prop, antialiased)


def _use_layouts(fig: Any, layouts: _MathtextLayouts) -> None:
    """Let the Agg renderer of ``fig``'s canvas take its mathtext layouts from ``layouts``
    (only a vector-output parser, which is what Agg uses; others are left alone)."""
    renderer = fig.canvas.get_renderer()
    parser = getattr(renderer, "mathtext_parser", None)
    if getattr(parser, "_output_type", None) == "vector":
        renderer.mathtext_parser = _StoredMathtext(parser, layouts)


def decimate(values: Any, *, bins: int) -> np.ndarray:
    """Indices of the samples that draw ``values`` (N, or N×k: k curves sharing the
    indices) as the full data would at ``bins`` columns or fewer: in each of ``bins``
    equal runs of consecutive samples the first, the last and, for every curve, the
    smallest and the largest finite value; where a curve turns finite or non-finite both
    samples are kept (so gaps stay gaps).  Extremes are exact: the kept values' minimum
    and maximum equal the data's.  All indices if N ≤ 4·bins.
    """
    v = np.asarray(values, dtype=float)
    v = v.reshape(len(v), -1)
    n = len(v)
    if bins < 1:
        raise ValueError(f"bins must be >= 1, got {bins!r}")
    if n <= 4 * bins:
        return np.arange(n)
    size = -(-n // bins)  # samples per run
    rows = -(-n // size)
    pad = rows * size - n
    starts = np.arange(rows) * size
    keep = [starts, np.minimum(starts + size - 1, n - 1)]
    for col in v.T:
        finite = np.isfinite(col)
        for fill, pick in ((np.inf, np.argmin), (-np.inf, np.argmax)):
            grid = np.concatenate([np.where(finite, col, fill), np.full(pad, fill)])
            grid = grid.reshape(rows, size)
            idx = starts + pick(grid, axis=1)
            keep.append(idx[np.isfinite(grid[np.arange(rows), idx - starts])])
        edges = np.flatnonzero(finite[1:] != finite[:-1])
        keep += [edges, edges + 1]
    return np.unique(np.concatenate(keep))


def _bins(fig: Any) -> int:
    """Sample bins of the lines of ``fig``: its width in pixels (every axes is narrower,
    so a pixel column holds at least one bin)."""
    return max(int(fig.get_figwidth() * DPI), 1)


def _plot(ax: Any, x: Any, y: Any, *args: Any, log: bool = False, **kw: Any) -> Any:
    """``ax.plot`` (``ax.semilogy`` with ``log``) of the curve (x, y) decimated by sample
    index, keeping the extremes of both x and y (see :func:`decimate`; for x = t those
    are each bin's first and last sample)."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    keep = decimate(np.column_stack([x, y]), bins=_bins(ax.figure))
    draw = ax.semilogy if log else ax.plot
    return draw(x[keep], y[keep], *args, **kw)


def _axes(title: str, ylabel: str, *, size: tuple[float, float] = (6.4, 4.0)) -> tuple[Any, Any]:
    """A new figure with one axes: time on x (unless relabelled), ``ylabel``, ``title``."""
    fig = _figure(size)
    ax = fig.add_subplot()
    ax.set_xlabel("time $t$ [s]")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    return fig, ax


def _finish(fig: Any, ax: Any, *, log: bool = False) -> Any:
    ax.grid(True, alpha=0.3, which="both" if log else "major")
    ax.legend()
    return fig


def _tex(name: str) -> str:
    """``name`` as plain text inside mathtext (underscores and spaces escaped)."""
    return r"\mathrm{" + re.sub(r"([_#$%&{}])", r"\\\1", name).replace(" ", r"\ ") + "}"


def coordinate_symbol(name: str, index: int, unit: str | None = None) -> tuple[str, str]:
    """The mathtext symbol (without ``$``) and unit of coordinate ``name`` (q index ``index``).

    x, y [m] and θ [rad] as in the paper; any other coordinate (a URDF joint) is
    q_{index+1} in ``unit`` (from :func:`~nhmf.results.coordinate_units`: m for a prismatic
    joint, rad for a revolute one; rad when not known).
    """
    if name in _BASE:
        return _BASE[name]
    return f"q_{{{index + 1}}}", unit or "rad"


def _units(results: Results, names: list[str]) -> list[str]:
    """The unit of each coordinate of ``results`` (``meta["coordinate_units"]``, else by
    :func:`coordinate_symbol`'s default)."""
    known = list(results.meta.get("coordinate_units") or [])
    return [
        known[i] if i < len(known) else coordinate_symbol(name, i)[1]
        for i, name in enumerate(names)
    ]


def desired_symbol(sym: str) -> str:
    """The desired counterpart of a :func:`coordinate_symbol`: x → x_d, q_{4} → q_{d,4}."""
    if sym.startswith("q_{"):
        return "q_{d," + sym[3:]
    return sym + "_d"


def _positive(values: np.ndarray) -> np.ndarray:
    """``values`` with the non-positive and non-finite entries as NaN (skipped on log axes)."""
    v = np.asarray(values, dtype=float)
    return np.where(np.isfinite(v) & (v > 0.0), v, np.nan)


def _log_limits(ax: Any, curves: list[np.ndarray]) -> None:
    """Fit a log y-axis to the positive finite values of ``curves`` (at most
    :data:`_LOG_DECADES` decades below their maximum); leave it alone if there are none."""
    finite = [c[np.isfinite(c)] for c in curves]
    values = np.concatenate(finite) if finite else np.zeros(0)
    if values.size == 0:
        return
    top = float(values.max())
    bottom = max(float(values.min()), top * 10.0**-_LOG_DECADES)
    if bottom >= top:
        bottom, top = top / 10.0, top * 10.0
    ax.set_ylim(bottom / 2.0, top * 2.0)
    if np.log10(top / bottom) > _MINOR_DECADES:  # unreadable, and costly to draw
        from matplotlib.ticker import NullLocator

        ax.yaxis.set_minor_locator(NullLocator())


def _names(results: Results, n: int) -> list[str]:
    names = list(results.meta.get("coordinates", ["x", "y", "theta"]))
    return [names[i] if i < len(names) else f"q{i + 1}" for i in range(n)]


def fig3_errors(results: Results) -> Any:
    """Fig. 3: x − x_d [m], y − y_d [m], θ − θ_d [rad] (and further joints: [rad] if
    revolute, [m] if prismatic) against t [s]."""
    err = results.q - results.q_d
    names = _names(results, err.shape[1])
    units = _units(results, names)
    shown = ", ".join(dict.fromkeys(units))
    fig, ax = _axes("Fig. 3: configuration tracking errors", f"tracking error $q - q_d$ [{shown}]")
    for i, name in enumerate(names):
        sym, unit = coordinate_symbol(name, i, units[i])
        label = f"${sym} - {desired_symbol(sym)}$"
        if name not in _BASE:
            label += f" (${_tex(name)}$)"
        _plot(ax, results.t, err[:, i], label=f"{label} [{unit}]")
    return _finish(fig, ax)


def _lambda_note(results: Results) -> str | None:
    """The Fig. 4 annotation when λ cannot be controlled, else None."""
    if results.meta.get("lambda_controllable", True) is not False:
        return None
    reach = results.meta.get("reachability") or {}
    m = results.lambda_.shape[1]
    how = ""
    if "reachable" in reach:
        how = f"the inputs reach {reach['reachable']} of the {m} constraint direction(s), so\n"
    actuation = str(results.meta.get("actuation", "this"))
    actuation = "wheel" if actuation == "wheels" else actuation
    return (
        r"$\lambda$ is not controllable with "
        f"{actuation} actuation:\n{how}"
        r"$\lambda$ is fixed by the motion and $\lambda_d - \lambda$ is not driven to 0"
    )


def fig4_force_error(results: Results) -> Any:
    """Fig. 4: λ_d − λ [N] against t [s]; annotated when λ is not controllable."""
    fig, ax = _axes(
        "Fig. 4: constraint-force tracking error", r"force error $\lambda_d - \lambda$ [N]"
    )
    err = results.lambda_d - results.lambda_
    for j in range(err.shape[1]):
        sub = f"_{{{j + 1}}}" if err.shape[1] > 1 else ""
        sub_d = f"_{{d,{j + 1}}}" if err.shape[1] > 1 else "_d"
        _plot(ax, results.t, err[:, j], label=rf"$\lambda{sub_d} - \lambda{sub}$ [N]")
    note = _lambda_note(results)
    ax.grid(True, alpha=0.3)
    if note is None:
        ax.legend()
        return fig
    # the note is the legend's title, so that loc="best" keeps it off the curves
    legend = ax.legend(title=note, title_fontsize=8, loc="best")
    legend.get_frame().set_facecolor("lightyellow")
    legend.set_gid("lambda-not-controllable")
    ax.set_title(r"Fig. 4: constraint-force error ($\lambda$ not controllable)")
    return fig


#: Fig. 5 keeps equal x and y scales while the path's aspect ratio is within these bounds
_ASPECT_RANGE = (0.25, 4.0)


def fig5_path(results: Results) -> Any:
    """Fig. 5: the path y against x [m]; the desired path dashed on top of the actual one.

    The figure's shape follows the path's extent, to scale unless the path is very elongated
    (aspect ratio outside :data:`_ASPECT_RANGE`; then the title says "not to scale").
    """
    xy = np.vstack([results.q[:, :2], results.q_d[:, :2]])
    xy = xy[np.all(np.isfinite(xy), axis=1)]
    lo, hi = (xy.min(axis=0), xy.max(axis=0)) if xy.size else (np.zeros(2), np.ones(2))
    span = np.maximum(hi - lo, 1e-9)
    span = np.maximum(span, 0.02 * span.max())
    ratio = float(span[1] / span[0])
    to_scale = _ASPECT_RANGE[0] <= ratio <= _ASPECT_RANGE[1]
    shape = min(max(ratio, 0.45), 1.6)
    size = (7.0, 1.4 + 5.6 * shape) if shape <= 1.0 else (1.4 + 7.0 / shape, 7.0 + 1.4)
    title = "Fig. 5: path in the plane" + ("" if to_scale else " (not to scale)")
    fig, ax = _axes(title, "$y$ [m]", size=size)
    ax.set_xlabel("$x$ [m]")
    _plot(
        ax, results.q[:, 0], results.q[:, 1], lw=2.5, color="C0", label="actual $q$: $(x, y)$ [m]"
    )
    _plot(
        ax,
        results.q_d[:, 0],
        results.q_d[:, 1],
        "--",
        lw=1.3,
        color="k",
        zorder=3,
        label="desired $q_d$: $(x_d, y_d)$ [m]",
    )
    ax.plot(results.q[0, 0], results.q[0, 1], "o", color="C1", zorder=4, label="start $q(0)$")
    pad = 0.05 * span
    ax.set_xlim(lo[0] - pad[0], hi[0] + pad[0])
    ax.set_ylim(lo[1] - pad[1], hi[1] + pad[1])
    if to_scale:
        ax.set_aspect("equal", adjustable="box")
    return _finish(fig, ax)


def _force_unit(unit: str) -> str:
    """Unit of the generalized force along a coordinate in ``unit``: N along a length [m],
    N m about an angle [rad]."""
    return "N" if unit == "m" else "N m"


def fig_torques(results: Results) -> Any:
    """τ(t): the applied generalized force F_i (n-vector) or the actuator torques τ_j."""
    fig, ax = _axes(
        f"inputs ({results.meta.get('actuation', '?')} actuation)", r"input $\tau$ [N, N m]"
    )
    wheels = results.meta.get("actuation") == "wheels"
    names = results.meta.get("actuators") if wheels else None
    coords = list(results.meta.get("coordinates", []))
    units = _units(results, coords)
    seen: list[str] = []  # the curves' units, for the axis label
    for j in range(results.tau.shape[1]):
        if names and j < len(names):
            label = str(names[j])
            if "[" not in label:
                label += " [N m]"
        elif j < len(coords):
            name = coords[j]
            sub = _BASE[name][0] if name in _BASE else f"{j + 1}"
            extra = "" if name in _BASE else f" (${_tex(name)}$)"
            label = f"$F_{{{sub}}}${extra} [{_force_unit(units[j])}]"
        else:
            label = rf"$\tau_{{{j + 1}}}$ [N, N m]"
        unit = label.rsplit("[", 1)[-1].rstrip("]")
        if unit not in seen:
            seen.append(unit)
        _plot(ax, results.t, results.tau[:, j], label=label)
    if seen:
        ax.set_ylabel(rf"input $\tau$ [{', '.join(seen)}]")
    return _finish(fig, ax)


def fig_lyapunov(results: Results) -> Any:
    """V(t) of eq. (24) and V₁(t) of eq. (25), log scale (zeros left out)."""
    fig, ax = _axes("Lyapunov functions", "Lyapunov function [mixed units]")
    curves = [_positive(results.V), _positive(results.V1)]
    _plot(ax, results.t, curves[0], log=True, label="$V = V_1 + V_2$ (24) [mixed units]")
    _plot(ax, results.t, curves[1], "--", log=True, label="$V_1$ (25) [mixed units]")
    _log_limits(ax, curves)
    return _finish(fig, ax, log=True)


def fig_chained_errors(results: Results) -> Any:
    """|e_i| = |y_i − y_{d,i}| of the chained form (eq. (9)) against t, log scale (zeros,
    e.g. at t = 0, left out)."""
    fig, ax = _axes("chained-form errors (eq. (9))", "chained-form error $|e_i|$ [units of $y_i$]")
    err = np.abs(results.y - results.y_d)
    curves = [_positive(err[:, i]) for i in range(err.shape[1])]
    for i, curve in enumerate(curves):
        k = i + 1
        _plot(
            ax,
            results.t,
            curve,
            log=True,
            label=f"$|e_{{{k}}}| = |y_{{{k}}} - y_{{d,{k}}}|$ [units of $y_{{{k}}}$]",
        )
    _log_limits(ax, curves)
    return _finish(fig, ax, log=True)


_PARAMETER_UNITS = {
    "mass": ("mass $m$", "kg"),
    "scale": ("inertial scale", "1"),
    "com.x": ("CoM $c_x$", "m"),
    "com.y": ("CoM $c_y$", "m"),
    "com.z": ("CoM $c_z$", "m"),
    "inertia.Ixx": ("$I_{xx}$", "kg m²"),
    "inertia.Iyy": ("$I_{yy}$", "kg m²"),
    "inertia.Izz": ("$I_{zz}$", "kg m²"),
}


def parameter_label(name: str) -> str:
    """An axis label with its unit for a drawn physical parameter ``BODY.QUANTITY`` (as
    named by :attr:`nhmf.uncertainty.ParameterRanges.varied`), e.g. ``base_link.mass`` →
    ``base_link mass $m$ [kg]``; other names are returned unchanged."""
    for suffix, (what, unit) in _PARAMETER_UNITS.items():
        if name.endswith("." + suffix):
            return f"{name[: -len(suffix) - 1]} {what} [{unit}]"
    return name


#: file stem -> figure function, as written by :func:`write_figures`
def fig_arm_errors(results: Results) -> Any:
    """|q_a − q_a,d|(t) of each free arm joint (``meta["arm"]``, :mod:`nhmf.arm`), log
    scale [rad; m for a prismatic joint]."""
    arm = results.meta["arm"]
    fig, ax = _axes(
        f"arm joint errors (arm on {arm['trajectory']})",
        r"$|q_a - q_{a,d}|$ [rad, m]",
    )
    curves = []
    for k, name, kind in zip(arm["index"], arm["joints"], arm["type"], strict=True):
        err = _positive(np.abs(results.q[:, k] - results.q_d[:, k]))
        curves.append(err)
        unit = "m" if kind == "prismatic" else "rad"
        _plot(ax, results.t, err, log=True, label=f"{name} [{unit}]")
    _log_limits(ax, curves)
    return _finish(fig, ax, log=True)


#: figures written only for a run with an arm (``meta["arm"]``)
ARM_FIGURES = {"arm_errors": fig_arm_errors}


FIGURES = {
    "fig3_errors": fig3_errors,
    "fig4_force_error": fig4_force_error,
    "fig5_path": fig5_path,
    "inputs": fig_torques,
    "lyapunov": fig_lyapunov,
    "chained_errors": fig_chained_errors,
}


#: formats :func:`write_figures` can write
FORMATS = ("png", "svg")


def write_figures(
    results: Results, out: str | Path, *, formats: tuple[str, ...] = ("png",)
) -> list[Path]:
    """Write every figure of :data:`FIGURES` (and, for a run with an arm, of
    :data:`ARM_FIGURES`) into the folder ``out`` in each of ``formats``
    (of :data:`FORMATS`; default PNG only), each file atomically (a killed run leaves the
    previous file, never a torn one)."""
    from .errors import SettingError

    bad = [f for f in formats if f not in FORMATS]
    if bad or not formats:
        raise SettingError(
            f"formats must be a non-empty tuple of {', '.join(FORMATS)}, got {formats!r}"
        )
    from ._files import atomic_file

    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    canvases: dict[tuple[int, int], Any] = {}  # one canvas, so one renderer, per size
    layouts = _MathtextLayouts() if "png" in formats else None
    extra = ARM_FIGURES if results.meta.get("arm") else {}
    for stem, make in {**FIGURES, **extra}.items():
        fig = make(results)
        canvas = canvases.setdefault(fig.canvas.get_width_height(physical=True), fig.canvas)
        if canvas is not fig.canvas:  # the renderer's text and mathtext caches carry over
            canvas.figure = fig
            fig.set_canvas(canvas)
        if layouts is not None:
            _use_layouts(fig, layouts)
        for fmt in formats:
            path = folder / f"{stem}.{fmt}"
            with atomic_file(path) as fh:
                if fmt == "png":
                    _save_png(fig, fh)
                else:
                    fig.savefig(fh, dpi=DPI, format=fmt)
            paths.append(path)
    if layouts is not None:
        layouts.save()
    return paths

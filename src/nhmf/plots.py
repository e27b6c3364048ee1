"""Figures of a closed-loop run, of a sweep and of the MuJoCo comparison, with matplotlib
(headless Agg canvas; pyplot is never imported).

The paper's Fig. 3 (q − q_d, linear and log), Fig. 4 (λ_d − λ, or λ itself where it
cannot be controlled) and Fig. 5 (the x–y path), plus the inputs τ(t), the Lyapunov
functions V(t), V₁(t) of eqs. (24), (25) and the chained-form errors e_i(t) of eq. (9),
as PNG (and SVG on request: every command, one option).  Every axis names each
quantity with its unit from the model: a joint coordinate's follows its joint (m for
prismatic, rad for revolute: ``results.meta["coordinate_units"]``, see
:func:`nhmf.results.coordinate_units`), a chained coordinate's comes from its chained form
(``meta["chained_units"]``), a constraint force is named by its constraint
(``meta["constraint_names"]``).  Log axes ignore exact zeros (e.g. the errors at t = 0)
and carry at least three labelled ticks; an initial spike that would hide the rest of a
run is clipped and its peak stated; chart switches and a failure (``meta["chart_switches"]``,
``meta["failure"]``) are marked on every time axis.

Cheap to draw (issue #30: the command with figures at most twice the command without):
lines are drawn from a decimated copy of the data (:func:`decimate`): per bin of samples,
finer than the figure's pixel columns, the first, last, smallest and largest value of each
curve, so the drawn line has the same extremes and the same pixels as the full one at a
fraction of the points (a 20,000-sample run draws ≤ 4 points per bin).  Panels sit at
fixed margins (no layout engine measuring every text), titles at a fixed height, tick
labels of log axes are plain text (10⁻³, not mathtext), minor ticks are off; the panels'
Axes build no tick artists of matplotlib's (:func:`_axes_class`: each axis' ticks and grid
are one artist, :class:`_AxisTicksMixin`, its labels measured once: nhmf's canvas keeps
each text's extent).
:func:`write_figures` draws each figure once, figures of one size on one canvas, with the
mathtext layouts of earlier runs (:class:`_MathtextLayouts`), on nhmf's Agg canvas
(:mod:`nhmf._agg`: matplotlib's pixels, its text drawn with fewer and cheaper FreeType
calls); a legend lays out each of its boxes once a draw (:func:`_legend_class`); the PNGs
have ``savefig``'s pixels, deflated by ISA-L where installed and without Pillow's per-row
filter search (:func:`_png_bytes`).  The ``nhmf`` command imports matplotlib without what
only ``help()`` reads and with what it does not draw with left for first use
(:func:`lean_matplotlib_import`).  Every function returns the matplotlib ``Figure`` so
tests can inspect axes and labels.
"""

from __future__ import annotations

import functools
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


#: modules matplotlib imports but does not use to draw nhmf's figures, imported by
#: :func:`lean_matplotlib_import` on first use instead (the Adobe glyph list of
#: ``fontTools.agl`` for TeX's fonts, PIL's EXIF tags, ``socket`` for the web backends,
#: ``plistlib`` for macOS' fonts, the colorbar, the inset axes, Adobe's font metrics):
#: ~25 ms of CPU
_DEFERRED = (
    "fontTools.agl",
    "PIL.ExifTags",
    "socket",
    "plistlib",
    "matplotlib.colorbar",
    "matplotlib.inset",
    "matplotlib._afm",
)


def _defer_import(name: str) -> None:
    """Put a module ``name`` into ``sys.modules`` that imports itself on the first access
    to one of its attributes (its spec, name and path are there from the start, so the
    ``import`` statements that find it bind it without running it).

    ``importlib.util.LazyLoader`` would be the standard way, but in Python 3.11 every
    ``import`` statement of a module already in ``sys.modules`` reads its ``__spec__``,
    which makes a LazyLoader module import itself there and then: measured, it defers
    nothing of matplotlib's.  The module runs under a lock, so other threads wait for it
    to be complete (its own thread sees it as an import in progress); if it fails, it
    leaves ``sys.modules`` and the error is raised, as an import's would be.  Nothing is
    done if the module is imported already, is a package (a submodule imported first
    would run the package half-way through), or is not found."""
    import importlib.util
    import sys
    import threading
    import types

    if name in sys.modules:
        return
    try:
        spec = importlib.util.find_spec(name)
    except (ImportError, ValueError):
        return
    if spec is None or spec.loader is None or spec.submodule_search_locations is not None:
        return
    lock = threading.RLock()
    loading: list[bool] = []  # non-empty while the module runs

    class _Deferred(types.ModuleType):
        def __getattr__(self, attr: str) -> Any:
            with lock:
                if type(self) is _Deferred and not loading:
                    loading.append(True)
                    try:
                        spec.loader.exec_module(self)  # type: ignore[union-attr]
                    except BaseException:
                        if sys.modules.get(name) is self:
                            del sys.modules[name]
                        raise
                    finally:
                        loading.clear()
                    me: Any = self
                    me.__class__ = types.ModuleType  # complete: a module as any other
                if type(self) is _Deferred:  # its own thread, while it runs
                    try:
                        return self.__dict__[attr]
                    except KeyError:
                        raise AttributeError(
                            f"partially initialized module {name!r} has no attribute {attr!r}"
                        ) from None
            return getattr(self, attr)

    module = importlib.util.module_from_spec(spec)
    module.__class__ = _Deferred
    sys.modules[name] = module
    parent, _, child = name.rpartition(".")
    if parent:
        setattr(sys.modules[parent], child, module)


def lean_matplotlib_import() -> None:
    """Import the parts of matplotlib the figures use, skipping what a command-line
    process that only writes figures does not need (issue #30: together about a third of
    the import's CPU):

    - the modules of :data:`_DEFERRED`, imported on first use
      (:func:`_defer_import`);
    - the 3-D toolkit (``mpl_toolkits.mplot3d``, which ``matplotlib.projections``
      imports for the "3d" projection);
    - the generated parts of matplotlib's docstrings, for ``help()`` only: the
      property lists of the artists and of their ``set()`` (``matplotlib.artist.kwdoc``),
      the shared snippets (``matplotlib._docstring.interpd`` and ``Substitution``: the
      docstrings keep their ``%(name)s`` placeholders) and the *data* notes of the plotting methods
      (``matplotlib._add_data_doc``);
    - the generated signature of every artist's ``set()``
      (``Artist._update_set_signature_and_docstring``, for ``help()`` and
      ``inspect.signature`` only: ``set(**kwargs)`` works the same).

    For the ``nhmf`` command only (:func:`nhmf.cli._common.write_results`): in that
    process ``projection="3d"`` is not registered and ``help(Line2D.set)`` lists no
    properties; a library user's process imports matplotlib as usual.  Does nothing if
    matplotlib's figures are imported already.
    """
    import sys
    import warnings

    if "matplotlib.figure" in sys.modules:
        return
    for name in _DEFERRED:  # (before matplotlib, which imports PIL's EXIF tags)
        _defer_import(name)
    try:
        import matplotlib.artist
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise MissingExtraError("matplotlib", "viz") from exc
    kwdoc = matplotlib.artist.kwdoc
    artist: Any = matplotlib.artist.Artist  # (private hooks, not in its stubs)
    update = artist.__dict__["_update_set_signature_and_docstring"]
    blocked = "mpl_toolkits.mplot3d" not in sys.modules
    if blocked:
        sys.modules["mpl_toolkits.mplot3d"] = None  # type: ignore[assignment]

    def flag_only(cls: Any) -> None:  # what subclasses test for; no signature, no doc
        cls.set._autogenerated_signature = True

    import matplotlib._docstring

    substitutions: list[Any] = [  # the docstring decorators that fill in %(name)s
        matplotlib._docstring._ArtistPropertiesSubstitution,
        matplotlib._docstring.Substitution,
    ]
    interpolate = [cls.__call__ for cls in substitutions]
    mpl: Any = matplotlib  # (private hooks, not in its stubs)
    data_doc = mpl._add_data_doc
    matplotlib.artist.kwdoc = lambda artist: "(see the matplotlib documentation)"
    for cls in substitutions:
        cls.__call__ = lambda self, obj: obj
    mpl._add_data_doc = lambda docstring, replace_names: docstring
    artist._update_set_signature_and_docstring = classmethod(flag_only)
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="Unable to import Axes3D")
            import matplotlib.backends.backend_agg
            import matplotlib.figure
    finally:
        matplotlib.artist.kwdoc = kwdoc
        for cls, call in zip(substitutions, interpolate, strict=True):
            cls.__call__ = call
        mpl._add_data_doc = data_doc
        artist._update_set_signature_and_docstring = update
        if blocked:
            del sys.modules["mpl_toolkits.mplot3d"]


#: figures are saved at this resolution [dots per inch]
DPI = 120


def _figure(size: tuple[float, float]) -> Any:
    """A new figure of ``size`` [in] at :data:`DPI` on its own Agg canvas
    (:func:`nhmf._agg.canvas_class`: matplotlib's pixels, cheaper text), without a
    layout engine (the panels are placed at fixed margins); not registered with pyplot
    (nothing to close, and pyplot is not imported)."""
    try:
        from matplotlib.figure import Figure
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise MissingExtraError("matplotlib", "viz") from exc
    from ._agg import canvas_class

    fig = Figure(figsize=size, dpi=DPI)
    canvas_class()(fig)
    return fig


def _save_png(fig: Any, fh: Any) -> None:
    """Write ``fig`` as PNG to the binary file ``fh`` from one draw of its canvas.

    ``savefig`` draws a figure with a layout engine twice (once for the layout, on a
    throw-away renderer, then for the pixels, so every text is measured twice); the
    layout and the pixels of a single ``canvas.draw()`` are the same, at half the cost.
    The pixels are those ``savefig(fh, dpi=DPI, format="png")`` writes, encoded by
    :func:`_png_bytes`.
    """
    import matplotlib

    fig.canvas.draw()
    rgba = np.asarray(fig.canvas.buffer_rgba())
    software = f"Matplotlib version{matplotlib.__version__}, https://matplotlib.org/"
    fh.write(_png_bytes(rgba, dpi=fig.dpi, text={"Software": software}))


#: zlib level of the PNGs where ISA-L is not installed (6, savefig's default, costs three
#: times the time for 15 % smaller files)
_PNG_LEVEL = 3
#: ISA-L's level of the PNGs (its fastest but 0, which stores 15 % larger files)
_ISAL_LEVEL = 1


def _deflate(data: Any, level: int | None = None) -> bytes:
    """The zlib stream of the bytes ``data``: at zlib ``level`` if given, else with
    Intel's ISA-L (``isal.isal_zlib``, the ``viz`` extra) at :data:`_ISAL_LEVEL`, or
    zlib at :data:`_PNG_LEVEL` without it.  ISA-L deflates the six PNGs of ``nhmf paper``
    in 5 ms against zlib's 30 ms, into 4 % smaller files (issue #30); any zlib reads its
    stream."""
    import zlib

    if level is None:
        try:
            from isal import isal_zlib
        except ImportError:
            level = _PNG_LEVEL
        else:
            return isal_zlib.compress(data, _ISAL_LEVEL)
    return zlib.compress(data, level)


def _png_chunk(kind: bytes, data: bytes) -> bytes:
    """One PNG chunk: length, type, data and the CRC-32 of type and data."""
    import struct
    import zlib

    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def _png_bytes(
    pixels: Any, *, dpi: float, text: dict[str, str] | None = None, level: int | None = None
) -> bytes:
    """The PNG file (bytes) of the image ``pixels`` (H×W×4 uint8 RGBA, top row first),
    8-bit RGBA as ``savefig`` stores it, at ``dpi`` [dots per inch] (``pHYs``), with the
    Latin-1 ``text`` entries (``tEXt``), deflated by :func:`_deflate` (at zlib ``level``
    if given).

    Every row is stored unfiltered (PNG filter type 0): Pillow tries the five filters on
    every row and keeps the best, which costs three times the deflate for 2 % smaller
    files of a plot (mostly flat colour); and the canvas' RGBA bytes are stored as they
    are (dropping the alpha channel of an opaque figure, a strided copy, costs more than
    deflating it).  The pixels are exact (lossless).
    """
    import struct

    a = np.asarray(pixels)
    if a.dtype != np.uint8 or a.ndim != 3 or a.shape[2] != 4:
        raise ValueError(f"pixels must be H×W×4 uint8 (RGBA), got {a.dtype} {a.shape}")
    h, w = a.shape[:2]
    raw = np.empty((h, 1 + w * 4), dtype=np.uint8)
    raw[:, 0] = 0  # a filter-type byte (0: none) per row
    raw[:, 1:] = a.reshape(h, w * 4)
    per_metre = int(dpi / 0.0254 + 0.5)
    chunks = [
        _png_chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 6, 0, 0, 0)),
        _png_chunk(b"pHYs", struct.pack(">IIB", per_metre, per_metre, 1)),
        *(
            _png_chunk(b"tEXt", k.encode("latin-1") + b"\0" + v.encode("latin-1"))
            for k, v in (text or {}).items()
        ),
        _png_chunk(b"IDAT", _deflate(raw.data, level)),  # (the rows, not a copy)
        _png_chunk(b"IEND", b""),
    ]
    return b"\x89PNG\r\n\x1a\n" + b"".join(chunks)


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
            faces = {f: get_font(f) for f in {g[0] for g in glyphs}}  # (a lookup per file)
            fonts: list[Any] = [
                (faces[f], float(sz), int(n), int(i), float(x), float(y))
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
    keep = np.zeros(n, dtype=bool)
    keep[starts] = True
    keep[np.minimum(starts + size - 1, n - 1)] = True
    cols = np.empty((v.shape[1], rows * size))  # each curve contiguous, padded to the runs
    cols[:, :n] = v.T
    for col in cols:
        finite = np.isfinite(col[:n])
        if finite.all():  # (the usual case: the padding repeats the last sample, which
            col[n:] = col[n - 1]  # comes first in its run, so no index past n - 1 is kept)
            grid = col.reshape(rows, size)
            keep[starts + grid.argmin(axis=1)] = True
            keep[starts + grid.argmax(axis=1)] = True
            continue
        usable = np.concatenate([finite, np.zeros(pad, dtype=bool)])
        for fill, pick in ((np.inf, np.argmin), (-np.inf, np.argmax)):
            grid = np.where(usable, col, fill).reshape(rows, size)
            idx = pick(grid, axis=1)
            keep[(starts + idx)[np.isfinite(grid[np.arange(rows), idx])]] = True
        edges = np.flatnonzero(finite[1:] != finite[:-1])
        keep[edges] = keep[edges + 1] = True
    return np.flatnonzero(keep)


def _bins(fig: Any) -> int:
    """Sample bins of the lines of ``fig``: its width in pixels (every axes is narrower,
    so a pixel column holds at least one bin)."""
    return max(int(fig.get_figwidth() * DPI), 1)


def _plot(ax: Any, x: Any, y: Any, *args: Any, **kw: Any) -> Any:
    """``ax.plot`` of the curve (x, y) decimated by sample index, keeping the extremes of
    both x and y (see :func:`decimate`; for x = t those are each bin's first and last
    sample)."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    keep = decimate(np.column_stack([x, y]), bins=_bins(ax.figure))
    return ax.plot(x[keep], y[keep], *args, **kw)


# ------------------------------------------------------------------ fixed layouts
#: margins of every figure [in]: left (tick labels and a y label), right, bottom (tick
#: labels and the x label), top (the title), and the gap between stacked panels
_MARGINS = {"left": 0.95, "right": 0.2, "bottom": 0.55, "top": 0.42, "gap": 0.14}


def _panels(
    size: tuple[float, float], heights: tuple[float, ...] = (1.0,), *, title: str = ""
) -> tuple[Any, list[Any]]:
    """A figure of ``size`` [in] with panels stacked top to bottom in the proportions
    ``heights``, sharing the time axis (tick labels on the bottom panel only), placed
    at fixed margins (:data:`_MARGINS`: no layout engine measures the texts), with the
    figure's ``title`` over the top panel."""
    fig = _figure(size)
    w, h = size
    m = _MARGINS
    inner = h - m["top"] - m["bottom"] - m["gap"] * (len(heights) - 1)
    unit = inner / sum(heights)
    axes: list[Any] = []
    top = h - m["top"]
    for share in heights:
        bottom = top - share * unit
        rect = (m["left"] / w, bottom / h, (w - m["left"] - m["right"]) / w, share * unit / h)
        ax = fig.add_axes(rect, sharex=axes[0] if axes else None, axes_class=_axes_class())
        axes.append(ax)
        top = bottom - m["gap"]
    axes[-1].set_xlabel("time t [s]")
    if title:
        axes[0].set_title(title, y=1.0)  # a fixed position: no search for overlaps
    for k, ax in enumerate(axes):
        _style(ax)
        if k < len(axes) - 1:  # the time axis is labelled on the bottom panel only
            _axis_ticks(ax, "x").labels = False
    return fig, axes


def _plain_set(self: Any, **kwargs: Any) -> Any:
    """``Artist.set(**kwargs)``: the ``set`` of this module's artist subclasses, defined so
    that matplotlib does not generate one with a signature and a docstring listing every
    property for each new subclass (``Artist.__init_subclass__``: ~8 ms a class, for
    ``help()`` only; the same properties are set)."""
    from matplotlib.artist import Artist

    return Artist.set(self, **kwargs)


class _NoTickPrototypes:
    """The ``majorTicks`` / ``minorTicks`` of an axis of :func:`_axes_class`: an empty
    list where matplotlib's lazy list holds one prototype tick, built for every axis
    of every new Axes (a tick is five artists: two marks, a grid line, two labels)
    and never drawn on a panel of this module (its locators are null, the ticks are
    :class:`_AxisTicks`).  Ticks are still built when asked for (``get_major_ticks``)."""

    def __init__(self, name: str) -> None:
        self.name = name

    def __get__(self, axis: Any, owner: Any = None) -> Any:
        if axis is None:
            return self
        ticks: list[Any] = []
        setattr(axis, self.name, ticks)  # until the axis is cleared (del axis.majorTicks)
        return ticks


@functools.cache
def _axes_class() -> Any:
    """The Axes of this module's panels: matplotlib's ``Axes`` whose x and y axes
    (``XAxis``, ``YAxis`` subclasses) start without prototype ticks
    (:class:`_NoTickPrototypes`): a fifth of a panel's cost.  An axis given a locator
    of its own again (a user's ``set_major_locator``) builds its ticks as matplotlib's
    does, without the axes' clip path on their grid lines."""
    from matplotlib.axes import Axes
    from matplotlib.axis import Axis, XAxis, YAxis
    from matplotlib.ticker import NullLocator

    base: Any = Axis  # (private methods, not in matplotlib's stubs)
    panel: Any = Axes

    def ticks_position(self: Any) -> Any:  # it reads a prototype where a locator is set
        for locator, get in (
            (self.get_major_locator(), self.get_major_ticks),
            (self.get_minor_locator(), self.get_minor_ticks),
        ):
            if not isinstance(locator, NullLocator):
                get(1)
        return base._get_ticks_position(self)

    body = {
        "majorTicks": _NoTickPrototypes("majorTicks"),
        "minorTicks": _NoTickPrototypes("minorTicks"),
        "_get_ticks_position": ticks_position,
        "set": _plain_set,
    }
    x_axis = type("_XAxis", (XAxis,), dict(body))
    y_axis = type("_YAxis", (YAxis,), dict(body))

    def init_axis(self: Any) -> None:
        panel._init_axis(self)
        self.xaxis.__class__, self.yaxis.__class__ = x_axis, y_axis

    def clear(self: Any) -> None:
        panel.clear(self)
        for spine in self.spines.values():  # matplotlib's default, which a tick sets
            spine.set_position(("outward", 0.0))

    return type("_PanelAxes", (Axes,), {"_init_axis": init_axis, "clear": clear, "set": _plain_set})


#: at most this many intervals between the ticks of a linear axis (fewer ticks, fewer
#: texts to draw than matplotlib's default for the width)
_TICK_BINS = 5
#: tick length and the gap to its label [pt], matplotlib's defaults
_TICK_LENGTH, _TICK_PAD = 3.5, 3.5


def _style(ax: Any) -> None:
    """Ticks, tick labels and grid of a panel, drawn by two :class:`_AxisTicks` (one per
    axis) instead of matplotlib's per-tick artists."""
    cls = _axis_ticks_class()
    for which in ("x", "y"):
        ax.add_artist(cls(ax, which))
    _no_ticks(ax)


def _no_ticks(ax: Any, which: str = "xy") -> None:
    """No tick artists of matplotlib's own on the axes ``which`` of ``ax`` (a change of
    scale installs its locators again)."""
    from matplotlib.ticker import NullLocator

    for axis in [ax.xaxis] * ("x" in which) + [ax.yaxis] * ("y" in which):
        axis.set_major_locator(NullLocator())
        axis.set_minor_locator(NullLocator())


def _axis_ticks(ax: Any, which: str) -> Any:
    """The :class:`_AxisTicks` of ``ax`` for axis ``which`` ("x" or "y")."""
    cls = _axis_ticks_class()
    return next(a for a in ax.artists if isinstance(a, cls) and a.which == which)


def ticks(ax: Any, which: str = "y") -> tuple[list[float], list[str]]:
    """The tick positions and labels drawn on axis ``which`` of a panel of this module,
    for its current limits and scale (what the figure shows)."""
    return _axis_ticks(ax, which).ticks()


def _text(renderer: Any, gc: Any, x: float, y: float, text: str, prop: Any) -> None:
    """Draw ``text`` with its baseline's left end at display (x, y) [px, from the bottom
    left], as ``Text.draw`` does (a renderer that flips y counts from the top)."""
    if renderer.flipy():
        y = renderer.get_canvas_width_height()[1] - y
    renderer.draw_text(gc, x, y, text, prop, 0.0, ismath=False)


@functools.cache
def _axis_ticks_class() -> Any:
    """:class:`_AxisTicks`, defined on first use (it subclasses matplotlib's ``Artist``,
    which this module does not import until a figure is drawn)."""
    from matplotlib.artist import Artist

    return type("_AxisTicks", (_AxisTicksMixin, Artist), {"set": _plain_set})


class _AxisTicksMixin:
    """The ticks, tick labels and grid lines of one axis of an Axes (``_AxisTicks``, a
    matplotlib ``Artist``), computed when the figure is drawn from the axis' current
    limits and scale: on a linear axis ``MaxNLocator(_TICK_BINS)`` labelled by
    ``ScalarFormatter`` (a ×10ⁿ offset for small or large values), on a log axis
    :func:`log_ticks` labelled by :func:`log_tick_label`.

    Matplotlib draws every tick as five artists (two tick lines, a grid line, two labels)
    built afresh for each figure, most of a figure's cost; this draws the grid and the
    tick marks as one path each and the labels as plain texts, the same pictures.  It
    also sets the axis label's distance (``labelpad``) so that the label clears the tick
    labels, as matplotlib's own layout does.
    """

    zorder = 1.5  # the grid under the curves (matplotlib's "axes.axisbelow": "line")

    def __init__(self, ax: Any, which: str, *, labels: bool = True) -> None:
        from matplotlib import rcParams
        from matplotlib.ticker import ScalarFormatter

        artist: Any = super()
        artist.__init__()  # matplotlib's Artist (see _axis_ticks_class)
        self.ax, self.which, self.labels = ax, which, labels
        self.upto = 1.0  # ticks up to this fraction of the axis (a band above: none)
        self.axis = ax.xaxis if which == "x" else ax.yaxis
        # (use_mathtext given: the formatter does not look up the font to warn of cmr10)
        self.formatter = ScalarFormatter(useMathText=rcParams["axes.formatter.use_mathtext"])
        self.formatter.set_powerlimits((-3, 4))
        artist.set_clip_on(False)

    def ticks(self) -> tuple[list[float], list[str]]:
        from matplotlib.ticker import MaxNLocator

        lo, hi = sorted(float(v) for v in self.axis.get_view_interval())
        if self.axis.get_scale() == "log":
            if not (lo > 0 and hi > lo):
                return [], []
            locs = log_ticks(lo, hi)
            decimal = bool(locs) and all(1e-2 <= t < 1e3 for t in locs)
            return locs, [log_tick_label(v, decimal=decimal) for v in locs]
        locator = MaxNLocator(_TICK_BINS, steps=[1, 2, 2.5, 5, 10])
        eps = 1e-9 * max(hi - lo, abs(hi), 1e-300)
        locs = [float(v) for v in locator.tick_values(lo, hi) if lo - eps <= v <= hi + eps]
        self.formatter.set_axis(self.axis)
        self.formatter.set_locs(locs)
        return locs, [self.formatter(v) for v in locs]

    def draw(self, renderer: Any) -> None:
        import matplotlib
        from matplotlib.font_manager import FontProperties
        from matplotlib.path import Path as MplPath
        from matplotlib.transforms import IdentityTransform

        me: Any = self
        if not me.get_visible():
            return
        ax, x_axis = self.ax, self.which == "x"
        locs, labels = self.ticks()
        box = ax.bbox
        px = renderer.points_to_pixels(1.0)
        length, pad = _TICK_LENGTH * px, _TICK_PAD * px
        trans = ax.get_xaxis_transform() if x_axis else ax.get_yaxis_transform()
        pts = (
            list(trans.transform([(v, 0.0) if x_axis else (0.0, v) for v in locs])) if locs else []
        )
        if self.upto < 1.0:
            end = (box.x0 + self.upto * box.width) if x_axis else (box.y0 + self.upto * box.height)
            keep = [k for k, p in enumerate(pts) if p[0 if x_axis else 1] <= end + 0.5]
            pts, labels = [pts[k] for k in keep], [labels[k] for k in keep]
        grid, marks = [], []
        for p in pts:
            if x_axis:
                grid += [(p[0], box.y0), (p[0], box.y1)]
                marks += [(p[0], box.y0), (p[0], box.y0 - length)]
            else:
                grid += [(box.x0, p[1]), (box.x1, p[1])]
                marks += [(box.x0, p[1]), (box.x0 - length, p[1])]
        codes = [MplPath.MOVETO, MplPath.LINETO] * len(pts)
        gc = renderer.new_gc()
        gc.set_linewidth(matplotlib.rcParams["grid.linewidth"])
        gc.set_foreground(matplotlib.rcParams["grid.color"])
        gc.set_alpha(0.3)
        gc.set_clip_rectangle(box)
        if pts:
            renderer.draw_path(gc, MplPath(grid, codes), IdentityTransform())
        gc.restore()
        gc = renderer.new_gc()
        gc.set_linewidth(matplotlib.rcParams["xtick.major.width"])
        gc.set_foreground("black")
        if pts:
            renderer.draw_path(gc, MplPath(marks, codes), IdentityTransform())
        prop = FontProperties(size=matplotlib.rcParams["xtick.labelsize"])
        extent = 0.0  # the largest label height (x) or width (y) [px]
        for p, text in zip(pts, labels if self.labels else [], strict=False):
            if not text:
                continue
            w, h, d = renderer.get_text_width_height_descent(text, prop, ismath=False)
            if x_axis:
                x, y = p[0] - w / 2.0, box.y0 - length - pad - (h - d)
                extent = max(extent, h)
            else:
                x, y = box.x0 - length - pad - w, p[1] - h / 2.0 + d
                extent = max(extent, w)
            _text(renderer, gc, x, y, text, prop)
        offset = self.formatter.get_offset() if self.axis.get_scale() != "log" else ""
        if offset and self.labels:
            w, h, d = renderer.get_text_width_height_descent(offset, prop, ismath=False)
            if x_axis:
                _text(renderer, gc, box.x1 - w, box.y0 - length - pad - 2 * h, offset, prop)
            else:
                _text(renderer, gc, box.x0, box.y1 + 0.4 * h, offset, prop)
        gc.restore()
        # the axis label clears the tick labels (matplotlib measures its own tick labels)
        self.axis.labelpad = (length + pad + extent) / px + 4.0 if self.labels else 4.0
        me.stale = False


#: Unicode superscripts for exponents of log-axis tick labels (plain text, no mathtext)
_SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")
#: Unicode subscripts for indices in plain-text labels (λ₁, e₂)
_SUBSCRIPT = str.maketrans("0123456789", "₀₁₂₃₄₅₆₇₈₉")


def sub(k: int) -> str:
    """``k`` in Unicode subscript digits (λ₁₂)."""
    return str(k).translate(_SUBSCRIPT)


def log_tick_label(value: float, *, decimal: bool = False) -> str:
    """A log-axis tick label as plain text: 10⁻³, 2×10⁻³ (1 to 500 plainly; with
    ``decimal`` every value as a decimal number, 0.05)."""
    if not (np.isfinite(value) and value > 0):
        return ""
    if decimal:
        return f"{value:.6g}"
    e = int(np.floor(np.log10(value) + 1e-9))
    m = value / 10.0**e
    mant = f"{m:.2g}"
    if mant == "10":
        mant, e = "1", e + 1
    if 0 <= e <= 2:
        return f"{float(mant) * 10**e:g}"
    power = "10" + str(e).translate(_SUPERSCRIPT)
    return power if mant == "1" else f"{mant}×{power}"


def log_ticks(lo: float, hi: float) -> list[float]:
    """Major ticks of a log axis from ``lo`` to ``hi`` (> 0): every k-th decade for at
    most 8 labels when the range spans three decades or more, else 1-2-5 (or 1-9) per
    decade, so that at least three ticks carry a label."""
    e0, e1 = int(np.floor(np.log10(lo))), int(np.ceil(np.log10(hi)))
    if e1 - e0 >= 3:
        step = -(-(e1 - e0) // 7)
        ticks = [10.0**e for e in range(e0, e1 + 1) if e % step == 0 and lo <= 10.0**e <= hi]
        if len(ticks) >= 3:
            return ticks
    ticks = []
    for mantissas in ((1, 2, 5), (1, 2, 3, 5), tuple(range(1, 10))):
        ticks = [m * 10.0**e for e in range(e0, e1 + 1) for m in mantissas]
        ticks = [t for t in ticks if lo <= t <= hi]
        if len(ticks) >= 3:
            break
    return ticks


def log_axis(ax: Any, curves: list[np.ndarray], *, axis: str = "y") -> None:
    """Make ``axis`` of ``ax`` logarithmic, fitted to the positive finite values of
    ``curves`` (at most :data:`_LOG_DECADES` decades below their maximum, a factor 2 of
    margin); its ticks are those of :func:`log_ticks`, labelled by :func:`log_tick_label`
    (:class:`_AxisTicks`)."""
    (ax.set_yscale if axis == "y" else ax.set_xscale)("log")
    _no_ticks(ax, axis)
    finite = [c[np.isfinite(c) & (c > 0)] for c in curves]
    values = np.concatenate(finite) if finite else np.zeros(0)
    if values.size:
        top = float(values.max())
        bottom = max(float(values.min()), top * 10.0**-_LOG_DECADES)
        if bottom >= top:
            bottom, top = top / 10.0, top * 10.0
        (ax.set_ylim if axis == "y" else ax.set_xlim)(bottom / 2.0, top * 2.0)


# ------------------------------------------------------------------ labels and units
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


def _plain(sym: str) -> str:
    """A :func:`coordinate_symbol` as plain text: x, θ, q₄."""
    if sym.startswith("q_{"):
        return "q" + sub(int(sym[3:-1]))
    return {r"\theta": "θ"}.get(sym, sym)


def units_by_name(names: list[str], units: list[str]) -> str:
    """Which unit goes with which name, for an axis label: "x, y [m]; θ [rad]"."""
    groups: dict[str, list[str]] = {}
    for name, unit in zip(names, units, strict=True):
        groups.setdefault(unit, []).append(name)
    return "; ".join(f"{', '.join(n)} [{u}]" for u, n in groups.items())


def _positive(values: np.ndarray) -> np.ndarray:
    """``values`` with the non-positive and non-finite entries as NaN (skipped on log axes)."""
    v = np.asarray(values, dtype=float)
    return np.where(np.isfinite(v) & (v > 0.0), v, np.nan)


def _names(results: Results, n: int) -> list[str]:
    names = list(results.meta.get("coordinates", ["x", "y", "theta"]))
    return [names[i] if i < len(names) else f"q{i + 1}" for i in range(n)]


# ------------------------------------------------------------------ what a run recorded
def events(results: Results) -> list[tuple[float, str, str]]:
    """(t [s], label, colour) of what a run recorded along the way: each chart switch
    (``meta["chart_switches"][i]["t"]``, "chart switch") and the failure
    (``meta["failure"]["t"]``, "failed: KIND"), in time order; malformed entries are
    left out."""
    out: list[tuple[float, str, str]] = []
    for sw in results.meta.get("chart_switches") or []:
        t = sw.get("t") if isinstance(sw, dict) else None
        if isinstance(t, int | float) and np.isfinite(t):
            out.append((float(t), "chart switch", "0.45"))
    failure = results.meta.get("failure")
    if isinstance(failure, dict) and isinstance(failure.get("t"), int | float):
        out.append((float(failure["t"]), f"failed: {failure.get('kind', 'error')}", "red"))
    return sorted(out, key=lambda e: e[0])


def _mark_events(axes: list[Any], results: Results) -> None:
    """Vertical lines at the :func:`events` of ``results`` on every time axis in
    ``axes``; each label once, on the first axes (for its legend)."""
    seen: set[str] = set()
    for t, label, colour in events(results):
        for k, ax in enumerate(axes):
            first = k == 0 and label not in seen
            style = "--" if label == "chart switch" else "-"
            ax.axvline(
                t, color=colour, ls=style, lw=1.0, zorder=1.5, label=label if first else None
            )
        seen.add(label)


#: the first part of a run (its share of the duration) whose values may be clipped
_TRANSIENT = 0.02
#: the y axis is clipped when the transient reaches beyond this many times the rest
_CLIP_RATIO = 3.0


def _clip_transient(
    ax: Any, t: np.ndarray, curves: list[np.ndarray], names: list[str], units: list[str]
) -> str | None:
    """Keep an initial spike from hiding the rest of a run: if within the first
    :data:`_TRANSIENT` of the duration the curves reach more than :data:`_CLIP_RATIO`
    times as far from the rest's middle as the rest does, fit the y axis to the rest and
    return the note that states each clipped curve's peak (``names[j]`` in ``units[j]``;
    the figures put it in the legend's title, which takes the emptiest corner)."""
    t = np.asarray(t, dtype=float)
    if t.size < 3 or not curves:
        return None
    rest = t >= t[0] + _TRANSIENT * (t[-1] - t[0])
    vals = np.column_stack(curves)
    tail = vals[rest]
    tail = tail[np.isfinite(tail)]
    if tail.size == 0:
        return None
    lo, hi = float(tail.min()), float(tail.max())
    mid, half = 0.5 * (lo + hi), max(0.5 * (hi - lo), 1e-12 * max(abs(lo), abs(hi), 1.0))
    far = np.abs(np.where(np.isfinite(vals), vals, mid) - mid)
    if float(far.max()) <= _CLIP_RATIO * half:
        return None
    pad = 0.15 * (hi - lo) if hi > lo else 0.5 * half
    ax.set_ylim(lo - pad, hi + pad)
    peaks = []
    for j, name in enumerate(names):
        k = int(np.argmax(far[:, j]))
        if far[k, j] > half * 1.15:
            peaks.append(f"{name} peaks at {vals[k, j]:.3g} {units[j]} (t = {t[k]:.2g} s)")
    return "off scale: " + "; ".join(peaks)


#: the places a legend may take: matplotlib's names and the (x, y) of the legend's anchor
#: corner [axes fraction; 0.5: centred]
_CORNERS = {
    "upper right": (1.0, 1.0),
    "upper left": (0.0, 1.0),
    "lower right": (1.0, 0.0),
    "lower left": (0.0, 0.0),
    "center": (0.5, 0.5),
}
#: a single marker (a start, an end, an event) weighs as many points of a curve
_MARKER_WEIGHT = 1000.0


def _legend(ax: Any, *args: Any, **kw: Any) -> Any:
    """``ax.legend`` at the place (:data:`_CORNERS`) that covers the fewest drawn points
    of its curves (never a lone marker: :data:`_MARKER_WEIGHT`), from a size estimated
    from the entries (matplotlib's ``loc="best"`` measures the legend and tests every
    vertex against nine places: most of a figure's legend cost)."""
    if "loc" not in kw:
        labels = list(args[1]) if len(args) > 1 else ax.get_legend_handles_labels()[1]
        title = str(kw.get("title") or "")
        rows = len(labels) + (title.count("\n") + 1 if title else 0)
        longest = max((len(t) for t in [*labels, *title.split("\n")]), default=0)
        width = min(0.95, 0.012 * longest + 0.08)
        height = min(0.95, 0.075 * rows + 0.04)
        to_axes = ax.transData + ax.transAxes.inverted()
        pts, weights = [], []
        for ln in ax.lines:
            xy = np.column_stack([ln.get_xdata(), ln.get_ydata()]).astype(float)
            if len(xy) and ln.get_transform() is ax.transData:
                pts.append(to_axes.transform(xy))
                lone = _MARKER_WEIGHT if len(xy) <= 2 else 1.0
                if lone > 1.0 and str(ln.get_label()).startswith(("start", "end")):
                    lone *= 10.0  # the path's start and end outweigh its event markers
                weights.append(np.full(len(xy), lone))
        for c in ax.collections:  # scatter markers, at their offsets
            off = np.asarray(c.get_offsets(), dtype=float).reshape(-1, 2)
            if len(off):
                pts.append((c.get_offset_transform() + ax.transAxes.inverted()).transform(off))
                weights.append(np.ones(len(off)))
        xy = np.vstack(pts) if pts else np.zeros((0, 2))
        w = np.concatenate(weights) if weights else np.zeros(0)
        ok = np.all(np.isfinite(xy), axis=1)
        xy, w = xy[ok], w[ok]

        def covered(anchor: tuple[float, float]) -> float:
            lo = [a * (1.0 - size) for a, size in zip(anchor, (width, height), strict=True)]
            inside = (
                (xy[:, 0] >= lo[0])
                & (xy[:, 0] <= lo[0] + width)
                & (xy[:, 1] >= lo[1])
                & (xy[:, 1] <= lo[1] + height)
            )
            return float(w[inside].sum())

        kw["loc"] = min(_CORNERS, key=lambda name: covered(_CORNERS[name]))
    kw.setdefault("fontsize", 9)
    legend = ax.legend(*args, framealpha=0.9, **kw)
    legend.__class__ = _legend_class()  # (the same legend; its boxes measured once a draw)
    return legend


def _once_per_draw(method: Any) -> Any:
    """``method(renderer)``, computed once per renderer (a legend's box, asked for by its
    parent, its own draw and its children's)."""
    known: dict[int, Any] = {}

    def once(renderer: Any) -> Any:
        key = id(renderer)
        if key not in known:
            known[key] = method(renderer)
        return known[key]

    return once


@functools.cache
def _legend_class() -> Any:
    """matplotlib's ``Legend`` whose draw lays out each box of the legend once: matplotlib's
    packers ask every child for its extent in the parent's extent, in the parent's draw
    and in the child's own draw (each text measured 4–6 times a draw, a third of a
    legend's cost).  During a draw the extents do not change, so each box's
    ``get_bbox`` and ``_get_bbox_and_child_offsets`` are kept for that draw only; the
    same numbers, the same pixels."""
    from matplotlib.artist import allow_rasterization
    from matplotlib.legend import Legend
    from matplotlib.offsetbox import OffsetBox

    @allow_rasterization  # (as Legend.draw: a rasterized legend is drawn as matplotlib's)
    def draw(self: Any, renderer: Any) -> None:
        boxes: list[Any] = []
        todo = [self._legend_box]
        while todo:
            box = todo.pop()
            if isinstance(box, OffsetBox):
                boxes.append(box)
                todo.extend(box.get_children())
        names = ("get_bbox", "_get_bbox_and_child_offsets")
        for box in boxes:
            for name in names:
                if hasattr(box, name):
                    box.__dict__[name] = _once_per_draw(getattr(box, name))
        try:
            Legend.draw(self, renderer)
        finally:
            for box in boxes:
                for name in names:
                    box.__dict__.pop(name, None)

    return type("_Legend", (Legend,), {"draw": draw, "set": _plain_set})


# ------------------------------------------------------------------ the figures
def fig3_errors(results: Results) -> Any:
    """Fig. 3: the tracking errors q − q_d against t [s], each coordinate in its unit
    (x, y [m], θ [rad], further joints [rad] if revolute, [m] if prismatic): signed on a
    linear panel as in the paper, and |q − q_d| on a log panel below (where the errors
    span decades: the plateau of the integrator at 7e-4 shows)."""
    err = results.q - results.q_d
    names = _names(results, err.shape[1])
    units = _units(results, names)
    syms = [coordinate_symbol(name, i, units[i])[0] for i, name in enumerate(names)]
    shown = units_by_name([_plain(s) for s in syms], units)
    fig, (lin, log) = _panels(
        (6.4, 5.6), (1.0, 1.0), title="Fig. 3: configuration tracking errors $q - q_d$"
    )
    lin.set_ylabel(f"$q - q_d$: {shown}")
    log.set_ylabel(f"$|q - q_d|$: {shown}")
    curves = []
    for i, name in enumerate(names):
        sym, unit = syms[i], units[i]
        label = f"${sym} - {desired_symbol(sym)}$"
        if name not in _BASE:
            label += f" (${_tex(name)}$)"
        _plot(lin, results.t, err[:, i], color=f"C{i}", label=f"{label} [{unit}]")
        curve = _positive(np.abs(err[:, i]))
        curves.append(curve)
        _plot(log, results.t, curve, color=f"C{i}")
    norm = _positive(np.max(np.abs(err), axis=1))
    _plot(  # a wide pale band under the curves: the largest of them at every t
        log,
        results.t,
        norm,
        color="0.6",
        lw=4.0,
        alpha=0.45,
        zorder=1.9,
        label=r"$\|q - q_d\|_\infty$ (grey band)",
    )
    log_axis(log, [*curves, norm])
    _legend(log, loc="upper right")
    _mark_events([lin, log], results)
    _legend(lin)
    return fig


def constraint_names(results: Results, m: int) -> list[str]:
    """The name of each of the ``m`` constraints (rows of J) of ``results``
    (``meta["constraint_names"]``, e.g. "no side slip"; else "constraint j")."""
    known = [str(s) for s in results.meta.get("constraint_names") or []]
    return [known[j] if j < len(known) else f"constraint {j + 1}" for j in range(m)]


def _lambda_note(results: Results) -> str | None:
    """The Fig. 4 note when λ cannot be controlled, else None."""
    if results.meta.get("lambda_controllable", True) is not False:
        return None
    reach = results.meta.get("reachability") or {}
    m = results.lambda_.shape[1]
    how = ""
    if "reachable" in reach:
        how = f"the inputs reach {reach['reachable']} of the {m} constraint direction(s):\n"
    actuation = str(results.meta.get("actuation", "this"))
    actuation = "wheel" if actuation == "wheels" else actuation
    return (
        f"λ is not controllable with {actuation} actuation;\n{how}"
        r"λ is fixed by the motion, so λ itself is drawn ($\lambda_d - \lambda$ is not driven to 0)"
    )


def fig4_force_error(results: Results) -> Any:
    """Fig. 4: the constraint-force error λ_d − λ [N] against t [s], each λ_j named by
    its constraint; where λ cannot be controlled (``meta["lambda_controllable"]`` is
    False) λ itself and its set point λ_d, with a note saying why.  An initial spike is
    clipped and its peak stated (:func:`_clip_transient`)."""
    note = _lambda_note(results)
    m = results.lambda_.shape[1]
    names = constraint_names(results, m)
    controllable = note is None
    title = (
        r"Fig. 4: constraint-force tracking error $\lambda_d - \lambda$"
        if controllable
        else "Fig. 4: constraint force λ (not controllable)"
    )
    fig, (ax,) = _panels((6.4, 4.0), title=title)
    ax.set_ylabel(r"$\lambda_d - \lambda$ [N]" if controllable else "constraint force λ [N]")
    curves, plain = [], []
    for j in range(m):
        s, sd = (f"_{{{j + 1}}}", f"_{{d,{j + 1}}}") if m > 1 else ("", "_d")
        plain.append(rf"$\lambda{sd} - \lambda{s}$" if controllable else rf"$\lambda{s}$")
        if controllable:
            curve = results.lambda_d[:, j] - results.lambda_[:, j]
            label = rf"$\lambda{sd} - \lambda{s}$ ({names[j]}) [N]"
        else:
            curve = results.lambda_[:, j]
            label = rf"$\lambda{s}$ ({names[j]}) [N]"
        curves.append(curve)
        _plot(ax, results.t, curve, color=f"C{j}", label=label)
        if not controllable:
            lam_d = results.lambda_d[:, j]
            _plot(
                ax,
                results.t,
                lam_d,
                "--",
                lw=1.0,
                color=f"C{j}",
                label=rf"set point $\lambda{sd}$ [N]",
            )
            curves.append(lam_d)
            plain.append("set point λ" + (sub(j + 1) if m > 1 else ""))
    clipped = _clip_transient(ax, results.t, curves, plain, ["N"] * len(curves))
    _mark_events([ax], results)
    if controllable:
        _legend(ax, title=clipped, title_fontsize=8)
        return fig
    # the note is the legend's title, so that the legend's corner keeps it off the curves
    legend = _legend(ax, title="\n".join(filter(None, [note, clipped])), title_fontsize=8)
    legend.get_frame().set_facecolor("lightyellow")
    legend.set_gid("lambda-not-controllable")
    return fig


#: Fig. 5 keeps equal x and y scales while the path's aspect ratio is within these bounds
_ASPECT_RANGE = (0.25, 4.0)


def fig5_path(results: Results) -> Any:
    """Fig. 5: the path y against x [m]; the desired path dashed on top of the actual one,
    the start q(0) and the end q(T) of the actual one marked (and where the run switched
    charts or failed, when it did).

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
    fig, (ax,) = _panels(size, title=title)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    q = results.q
    _plot(ax, q[:, 0], q[:, 1], lw=2.5, color="C0", label="actual $q$: $(x, y)$ [m]")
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
    finite = np.flatnonzero(np.all(np.isfinite(q[:, :2]), axis=1))
    if finite.size:
        a, b = finite[0], finite[-1]
        ax.plot(q[a, 0], q[a, 1], "o", ms=8, color="C2", zorder=4, label="start $q(0)$")
        ax.plot(q[b, 0], q[b, 1], "s", ms=7, color="C3", zorder=4, label="end $q(T)$")
        for t, label, colour in events(results):
            k = finite[min(int(np.searchsorted(results.t[finite], t)), finite.size - 1)]
            mark = "D" if label == "chart switch" else "X"
            ax.plot(q[k, 0], q[k, 1], mark, ms=7, color=colour, zorder=5, label=label)
    pad = 0.05 * span
    ax.set_xlim(lo[0] - pad[0], hi[0] + pad[0])
    ax.set_ylim(lo[1] - pad[1], hi[1] + pad[1])
    if to_scale:
        ax.set_aspect("equal", adjustable="box")
    handles, labels = ax.get_legend_handles_labels()
    once = dict(zip(labels, handles, strict=True))  # each event label once
    _legend(ax, list(once.values()), list(once.keys()))
    return fig


def _force_unit(unit: str) -> str:
    """Unit of the generalized force along a coordinate in ``unit``: N along a length [m],
    N m about an angle [rad]."""
    return "N" if unit == "m" else "N m"


#: how a title names each actuation
_ACTUATION = {"wheels": "wheel", "generalized": "generalized-force"}


def fig_torques(results: Results) -> Any:
    """τ(t): the applied generalized force F_i (n-vector) or the actuator torques τ_j,
    each with its unit; an initial spike is clipped and its peak stated."""
    actuation = str(results.meta.get("actuation", "?"))
    wheels = actuation == "wheels"
    names = results.meta.get("actuators") if wheels else None
    coords = list(results.meta.get("coordinates", []))
    units = _units(results, coords)
    fig, (ax,) = _panels(
        (6.4, 4.0), title=f"inputs τ ({_ACTUATION.get(actuation, actuation)} actuation)"
    )
    plain: list[str] = []
    unit_of: list[str] = []
    for j in range(results.tau.shape[1]):
        if names and j < len(names):
            label = str(names[j])
            if "[" not in label:
                label += " [N m]"
            short = label.rsplit("[", 1)[0].strip()
        elif j < len(coords):
            name = coords[j]
            s = _BASE[name][0] if name in _BASE else f"{j + 1}"
            extra = "" if name in _BASE else f" (${_tex(name)}$)"
            label = f"$F_{{{s}}}${extra} [{_force_unit(units[j])}]"
            short = f"$F_{{{s}}}$"
        else:
            label = f"τ{sub(j + 1)} [N m]"
            short = f"τ{sub(j + 1)}"
        unit_of.append(label.rsplit("[", 1)[-1].rstrip("]"))
        plain.append(short)
        _plot(ax, results.t, results.tau[:, j], color=f"C{j}", label=label)
    if len(set(unit_of)) > 1:
        ax.set_ylabel("τ: " + units_by_name(plain, unit_of))
    else:
        ax.set_ylabel(f"τ [{unit_of[0] if unit_of else 'N m'}]")
    clipped = None
    limits = results.meta.get("torque_limits")
    saturated = limits is not None and np.nanmax(np.abs(results.tau)) >= 0.999 * min(limits)
    if not saturated:  # a saturated start is what the figure must show: never clipped
        taus = [results.tau[:, j] for j in range(results.tau.shape[1])]
        clipped = _clip_transient(ax, results.t, taus, plain, unit_of)
    _mark_events([ax], results)
    _legend(ax, title=clipped, title_fontsize=8)
    return fig


def fig_lyapunov(results: Results) -> Any:
    """V(t) of eq. (24) and V₁(t) of eq. (25) on a log axis (zeros left out).  V sums
    squares of errors of different units (chained-form errors, η, the velocity error),
    so it is a number computed from SI values, not a quantity with one unit."""
    fig, (ax,) = _panels((6.4, 4.0), title="Lyapunov functions V, eq. (24), and V₁, eq. (25)")
    ax.set_ylabel("V, V₁ [–]: sums of squares of SI values")
    curves = [_positive(results.V), _positive(results.V1)]
    _plot(ax, results.t, curves[0], color="C0", label="$V = V_1 + V_2$, eq. (24) [–]")
    _plot(ax, results.t, curves[1], "--", color="C1", label="$V_1$, eq. (25) [–]")
    log_axis(ax, curves)
    _mark_events([ax], results)
    _legend(ax)
    return fig


def chained_units(results: Results, n: int) -> list[str]:
    """The unit of each chained coordinate y_i (``meta["chained_units"]``, recorded
    from :meth:`nhmf.chained.ChainedForm.units`; else "1": unknown)."""
    known = [str(u) for u in results.meta.get("chained_units") or []]
    return [known[i] if i < len(known) else "1" for i in range(n)]


def fig_chained_errors(results: Results) -> Any:
    """|e_i| = |y_i − y_{d,i}| of the chained form (eq. (9)) against t on a log axis, each
    in its unit (zeros, e.g. at t = 0, left out)."""
    err = np.abs(results.y - results.y_d)
    n = err.shape[1]
    units = chained_units(results, n)
    fig, (ax,) = _panels((6.4, 4.0), title="chained-form errors $e = y - y_d$, eq. (9)")
    ax.set_ylabel("|e|: " + units_by_name([f"e{sub(i + 1)}" for i in range(n)], units))
    curves = [_positive(err[:, i]) for i in range(n)]
    for i, curve in enumerate(curves):
        k = i + 1
        label = f"$|e_{{{k}}}| = |y_{{{k}}} - y_{{d,{k}}}|$ [{units[i]}]"
        _plot(ax, results.t, curve, color=f"C{i}", label=label)
    log_axis(ax, curves)
    _mark_events([ax], results)
    _legend(ax)
    return fig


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
#: labels of whole parameter names (not ``BODY.QUANTITY``)
_PARAMETER_NAMES = {
    "friction": "friction coefficient μ [1]",
    "m": "mass $m$ [kg]",
    "I_o": "inertia $I_o$ [kg m²]",
}


def parameter_label(name: str) -> str:
    """An axis label with its unit for a drawn physical parameter ``BODY.QUANTITY`` (as
    named by :attr:`nhmf.uncertainty.ParameterRanges.varied`), e.g. ``base_link.mass`` →
    ``base_link mass $m$ [kg]``, or a whole name (``friction`` → ``friction coefficient
    μ [1]``); other names are returned unchanged."""
    if name in _PARAMETER_NAMES:
        return _PARAMETER_NAMES[name]
    for suffix, (what, unit) in _PARAMETER_UNITS.items():
        if name.endswith("." + suffix):
            return f"{name[: -len(suffix) - 1]} {what} [{unit}]"
    return name


# ------------------------------------------------------------------ side-by-side panels
def _row(
    size: tuple[float, float], n: int, *, title: str = "", legend_room: float = 0.0
) -> tuple[Any, list[Any]]:
    """A figure of ``size`` [in] with ``n`` panels side by side, each with its own fixed
    margins (:data:`_MARGINS`), ``title`` centred over them and ``legend_room`` [in]
    between the title and the panels (for a legend of the whole figure)."""
    fig = _figure(size)
    w, h = size
    m = _MARGINS
    top = m["top"] + (0.15 if title else 0.0) + legend_room
    cell = w / n
    axes = []
    for k in range(n):
        rect = (
            (k * cell + m["left"]) / w,
            m["bottom"] / h,
            (cell - m["left"] - m["right"]) / w,
            (h - top - m["bottom"]) / h,
        )
        ax = fig.add_axes(rect, axes_class=_axes_class())
        _style(ax)
        axes.append(ax)
    if title:
        fig.text(0.5, 1.0 - 0.12 / h, title, ha="center", va="top", fontsize=12)
    return fig, axes


def geometric(values: Any) -> bool:
    """Whether the positive ``values`` are spaced geometrically (a log axis shows them
    evenly): at least three distinct values over a factor of 8 or more whose successive
    ratios vary by less than 10 %, or any spread over two decades."""
    v = np.unique(np.asarray(values, dtype=float))
    v = v[np.isfinite(v)]
    if v.size < 2 or v.min() <= 0:
        return False
    spread = float(v.max() / v.min())
    if spread >= 100.0:
        return True
    if v.size < 3 or spread < 8.0:
        return False
    r = np.log(v[1:] / v[:-1])
    return bool(np.std(r) < 0.1 * np.mean(r))


#: sweep markers, one per controller, hollow and of decreasing size so that equal
#: results are seen as concentric shapes
_SWEEP_MARKERS = (("o", 110.0), ("s", 60.0), ("D", 28.0), ("^", 14.0), ("v", 10.0), ("P", 8.0))
#: the band at the top of a sweep panel where diverged runs are drawn [axes fraction]
_DIVERGED_BAND = 0.9


def sweep_figure(
    rows: Any,
    params: list[str],
    *,
    title: str = "",
    metric: str = "final_error",
    ylabel: str = r"final error $\|q - q_d\|_\infty$: x, y [m]; θ [rad]",
) -> Any:
    """The final error max|q − q_d| (x, y [m]; θ [rad]; or the rows' ``metric``, on the
    axis ``ylabel``: a sweep with an arm draws its ``arm_final_error`` too) of every run of a sweep against
    each drawn parameter in ``params`` (at most four panels; "sample" if none), one
    hollow marker shape per controller; runs that diverged (a non-finite final error)
    drawn in a shaded band at the top and counted in the legend; controllers whose
    results coincide named in the legend's title; log x axes where the values are
    :func:`geometric`."""
    params = list(params[:4]) or ["sample"]
    kinds = list(dict.fromkeys(r["controller"] for r in rows))
    same = _coinciding(rows, kinds, params[0], metric)
    ncol = len(kinds) if len(params) > 1 else min(len(kinds), 2)
    room = 0.2 * -(-len(kinds) // max(ncol, 1)) + (0.2 if same else 0.0) + 0.05
    fig, axes = _row(
        (max(4.4 * len(params), 6.4), 4.2 + room), len(params), title=title, legend_room=room
    )
    err = {k: np.array([float(r[metric]) for r in rows if r["controller"] == k]) for k in kinds}
    ok = [e[np.isfinite(e)] for e in err.values()]
    for ax, name in zip(axes, params, strict=True):
        xs_all = [r[name] for r in rows]
        for i, kind in enumerate(kinds):
            rs = [r for r in rows if r["controller"] == kind]
            x = np.array([float(r[name]) for r in rs])
            y = np.array([float(r[metric]) for r in rs])
            good = np.isfinite(y)
            mark, size = _SWEEP_MARKERS[i % len(_SWEEP_MARKERS)]
            size *= 1.0 if len(rs) <= 50 else 0.4  # many points: smaller shapes
            n_bad = int((~good).sum())
            label = kind if not n_bad else f"{kind}: {n_bad} of {len(rs)} diverged"
            # one hollow marker per controller, for its converged and its diverged runs
            style = {"s": size, "marker": mark, "facecolors": "none", "edgecolors": f"C{i}"}
            style.update(linewidths=1.3, zorder=3)
            ax.scatter(x[good], np.maximum(y[good], 1e-16), label=label, **style)
            if n_bad:
                band = ax.get_xaxis_transform()  # x in data, y in axes fraction
                y_band = np.full(n_bad, 0.5 * (1.0 + _DIVERGED_BAND))
                ax.scatter(x[~good], y_band, transform=band, clip_on=False, **style)
        values = np.concatenate(ok) if ok else np.zeros(0)
        values = values[values > 0]
        if values.size and values.max() > 10.0 * values.min():  # spans decades: log
            log_axis(ax, ok)
            lo, hi = ax.get_ylim()
            grow = lambda lo, hi: lo * (hi / lo) ** (1.0 / _DIVERGED_BAND)  # noqa: E731
        else:  # within a decade: a linear axis tells the controllers apart
            lo, hi = (float(values.min()), float(values.max())) if values.size else (0.0, 1.0)
            pad = 0.08 * (hi - lo) if hi > lo else 0.05 * max(abs(hi), 1e-16)
            lo, hi = lo - pad, hi + pad
            ax.set_ylim(lo, hi)
            grow = lambda lo, hi: lo + (hi - lo) / _DIVERGED_BAND  # noqa: E731
        if any(not np.all(np.isfinite(e)) for e in err.values()):
            ax.set_ylim(lo, grow(lo, hi))  # the band above the data, without ticks
            _axis_ticks(ax, "y").upto = _DIVERGED_BAND
            from matplotlib.patches import Rectangle

            ax.add_patch(
                Rectangle(
                    (0.0, _DIVERGED_BAND),
                    1.0,
                    1.0 - _DIVERGED_BAND,
                    transform=ax.transAxes,
                    facecolor="mistyrose",
                    edgecolor="none",
                    zorder=0,
                )
            )
            ax.text(  # where a tick label would be: never on a marker
                -0.015,
                0.5 * (1.0 + _DIVERGED_BAND),
                "diverged",
                transform=ax.transAxes,
                fontsize=8,
                ha="right",
                va="center",
                color="firebrick",
            )
        if geometric(xs_all):
            log_axis(ax, [np.asarray(xs_all, dtype=float)], axis="x")
            a, b = ax.get_xlim()
            ax.set_xlim(a * 1.4, b / 1.4)  # log_axis' factor-2 margin, narrowed
        ax.set_xlabel(parameter_label(name))
        ax.set_ylabel(ylabel)
    note = "; ".join(f"{a} and {b} coincide (concentric markers)" for a, b in same)
    handles, labels = axes[0].get_legend_handles_labels()
    h = fig.get_figheight()
    fig.legend(  # one legend for every panel, in a row under the title: never on a marker
        handles,
        labels,
        loc="upper center",
        bbox_to_anchor=(0.5, 1.0 - 0.42 / h),
        ncol=ncol,
        fontsize=8,
        frameon=False,
        title=note or None,
        title_fontsize=8,
    )
    return fig


def _coinciding(
    rows: Any, kinds: list[str], name: str, metric: str = "final_error"
) -> list[tuple[str, str]]:
    """Pairs of controllers whose final errors (``metric``) agree to 1 % at every
    parameter set."""
    by = {
        k: {
            r["sample"] if "sample" in r else r[name]: float(r[metric])
            for r in rows
            if r["controller"] == k
        }
        for k in kinds
    }
    pairs = []
    for i, a in enumerate(kinds):
        for b in kinds[i + 1 :]:
            keys = by[a].keys() & by[b].keys()
            va = np.array([by[a][k] for k in keys])
            vb = np.array([by[b][k] for k in keys])
            both = np.isfinite(va) & np.isfinite(vb)
            if keys and both.any() and np.array_equal(np.isfinite(va), np.isfinite(vb)):
                if np.all(np.abs(va[both] - vb[both]) <= 0.01 * np.abs(va[both]) + 1e-300):
                    pairs.append((a, b))
    return pairs


def plants_overlay(native: Any, results: Any) -> Any:
    """The MuJoCo plant next to nhmf's on the same scenario, three panels: the path
    (x, y) [m] of both with the desired one (start and end marked); the lateral force
    λ(t) [N] of both (nhmf's: the constraint force; MuJoCo's: the contact forces along
    the same axis); the MuJoCo plant's slip speeds |slip| [m/s] on a log axis (the
    lateral one at Q, the axle middle, and each wheel's longitudinal one; nhmf's plant
    has none)."""
    from .plants.mujoco.loop import series

    meta = results.meta
    fig, (path, lam, slip) = _row(
        (15.0, 4.6),
        3,
        title=f"{meta.get('system')} on {meta.get('trajectory')}: nhmf's plant vs MuJoCo "
        f"(friction coefficient μ = {meta['mujoco']['settings']['friction']:g})",
    )
    _plot(path, native.q[:, 0], native.q[:, 1], color="C0", label="nhmf plant [m]")
    _plot(path, results.q[:, 0], results.q[:, 1], "--", color="C3", label="MuJoCo plant [m]")
    _plot(
        path,
        results.q_d[:, 0],
        results.q_d[:, 1],
        ":",
        color="k",
        lw=1.2,
        label="desired [m]",
        zorder=5,
    )
    path.plot(results.q[0, 0], results.q[0, 1], "o", color="C2", ms=7, zorder=6, label="start")
    path.plot(
        results.q[-1, 0], results.q[-1, 1], "s", color="C3", ms=6, zorder=6, label="end (MuJoCo)"
    )
    path.set_aspect("equal", adjustable="datalim")
    path.set_xlabel("x [m]")
    path.set_ylabel("y [m]")
    path.set_title("path", y=1.0)
    _plot(lam, native.t, native.lambda_[:, 0], color="C0", label="λ nhmf (constraint) [N]")
    _plot(lam, results.t, results.lambda_[:, 0], "--", color="C3", label="λ MuJoCo (contacts) [N]")
    clipped = _clip_transient(lam, results.t, [results.lambda_[:, 0]], ["λ MuJoCo"], ["N"])
    lam.set_xlabel("time t [s]")
    lam.set_ylabel("lateral force λ [N]")
    lam.set_title("lateral force λ(t)", y=1.0)
    s = series(results)["slip"]
    curves = []
    for i, name in enumerate(meta["mujoco"]["slip_rows"]):
        name = str(name).replace("at Q", "at Q (axle middle)")
        curve = _positive(np.abs(s[:, i]))
        curves.append(curve)
        _plot(
            slip, results.t, curve, lw=1.6 if i == 0 else 1.0, color=f"C{i}", label=f"{name} [m/s]"
        )
    log_axis(slip, curves)
    lo, hi = slip.get_ylim()
    slip.set_ylim(max(lo, hi * 1e-5), hi)  # five decades: the creep and its transient
    slip.set_xlabel("time t [s]")
    slip.set_ylabel("|slip velocity| [m/s] (log)")
    slip.set_title("MuJoCo: slip speeds (nhmf's plant: 0)", y=1.0)
    for ax in (path, lam, slip):
        _legend(ax, fontsize=8, title=clipped if ax is lam else None, title_fontsize=8)
    return fig


def fig_arm_errors(results: Results) -> Any:
    """|q_a − q_a,d|(t) of each free arm joint (``meta["arm"]``, :mod:`nhmf.arm`), log
    scale [rad; m for a prismatic joint]."""
    arm = results.meta["arm"]
    fig, (ax,) = _panels((6.4, 4.0), title=f"arm joint errors (arm on {arm['trajectory']})")
    kinds = set(arm["type"])
    unit = "m" if kinds == {"prismatic"} else "rad" if "prismatic" not in kinds else "rad, m"
    ax.set_ylabel(f"$|q_a - q_{{a,d}}|$ [{unit}]")
    curves = []
    for k, name, kind in zip(arm["index"], arm["joints"], arm["type"], strict=True):
        err = _positive(np.abs(results.q[:, k] - results.q_d[:, k]))
        curves.append(err)
        _plot(ax, results.t, err, label=f"{name} [{'m' if kind == 'prismatic' else 'rad'}]")
    log_axis(ax, curves)
    _mark_events([ax], results)
    _legend(ax, fontsize=7)
    return fig


#: figures written only for a run with an arm (``meta["arm"]``)
ARM_FIGURES = {"arm_errors": fig_arm_errors}


#: file stem -> figure function, as written by :func:`write_figures`
FIGURES = {
    "fig3_errors": fig3_errors,
    "fig4_force_error": fig4_force_error,
    "fig5_path": fig5_path,
    "inputs": fig_torques,
    "lyapunov": fig_lyapunov,
    "chained_errors": fig_chained_errors,
}


#: formats every command can write its figures in (PNG by default, SVG on request)
FORMATS = ("png", "svg")


def check_formats(formats: tuple[str, ...]) -> tuple[str, ...]:
    """``formats`` if it is a non-empty tuple of :data:`FORMATS`, else
    :class:`~nhmf.errors.SettingError` naming the bad value and the valid ones."""
    from .errors import SettingError

    bad = [f for f in formats if f not in FORMATS] if isinstance(formats, tuple) else [formats]
    if bad or not formats:
        raise SettingError(
            f"formats must be a non-empty tuple of {', '.join(FORMATS)}, got {formats!r}"
        )
    return formats


def save_figure(
    fig: Any, stem: str | Path, *, formats: tuple[str, ...] = ("png",), layouts: Any = None
) -> list[Path]:
    """Write ``fig`` as ``stem.FMT`` for each of ``formats`` (of :data:`FORMATS`), each
    file atomically (a killed run leaves the previous file, never a torn one); PNG from
    one draw of the canvas (:func:`_save_png`), with the mathtext ``layouts`` of earlier
    runs if given.  Returns the paths."""
    from ._files import atomic_file

    check_formats(formats)
    stem = Path(stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    if layouts is None and "png" in formats:
        layouts = _MathtextLayouts()
        own = True
    else:
        own = False
    if layouts is not None:
        _use_layouts(fig, layouts)
    paths = []
    for fmt in formats:
        path = stem.with_name(f"{stem.name}.{fmt}")
        with atomic_file(path) as fh:
            if fmt == "png":
                _save_png(fig, fh)
            else:
                fig.savefig(fh, dpi=DPI, format=fmt)
        paths.append(path)
    if own:
        layouts.save()
    return paths


def write_figures(
    results: Results, out: str | Path, *, formats: tuple[str, ...] = ("png",)
) -> list[Path]:
    """Write every figure of :data:`FIGURES` (and, for a run with an arm, of
    :data:`ARM_FIGURES`) into the folder ``out`` in each of ``formats``
    (of :data:`FORMATS`; default PNG only), each file atomically (a killed run leaves the
    previous file, never a torn one)."""
    check_formats(formats)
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
        paths += save_figure(fig, folder / stem, formats=formats, layouts=layouts)
    if layouts is not None:
        layouts.save()
    return paths

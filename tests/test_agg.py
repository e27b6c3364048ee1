"""nhmf's Agg canvas (nhmf._agg): matplotlib's pixels, bit for bit, drawn with fewer
FreeType calls: every figure, and texts that take each branch of the glyph loop (rotated,
mathtext with its boxes, not antialiased, a glyph from a fallback font, a changed font
family on the same renderer)."""

from __future__ import annotations

import functools
import warnings

import numpy as np
import pytest

from nhmf import _agg, paper, plots

pytest.importorskip("matplotlib")


@functools.cache
def results():
    return paper.simulate(t_end=1.0)


def pixels(fig, *, stock: bool) -> np.ndarray:
    """``fig`` drawn on matplotlib's own canvas (``stock``) or on nhmf's."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    (FigureCanvasAgg if stock else _agg.canvas_class())(fig)
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba()).copy()


def test_the_canvas_renders_text_glyph_by_glyph_where_matplotlib_does():
    from matplotlib.backends.backend_agg import FigureCanvasAgg, RendererAgg

    if _agg.supported():
        assert issubclass(_agg.renderer_class(), RendererAgg)
        assert _agg.renderer_class() is not RendererAgg
        assert issubclass(_agg.canvas_class(), FigureCanvasAgg)
    else:  # pragma: no cover - another matplotlib
        assert _agg.canvas_class() is FigureCanvasAgg


@pytest.mark.parametrize("name", list(plots.FIGURES))
def test_every_figure_has_matplotlibs_pixels(name):
    make = plots.FIGURES[name]
    fast, stock = pixels(make(results()), stock=False), pixels(make(results()), stock=True)
    assert fast.shape == stock.shape
    assert np.array_equal(fast, stock), f"{int(np.sum(fast != stock))} bytes differ"


def _texts(font_family: str | None = None):
    """A figure with a text for each branch of the glyph loop."""
    import matplotlib
    from matplotlib.figure import Figure

    fig = Figure(figsize=(4.0, 3.0), dpi=plots.DPI)
    with matplotlib.rc_context({"font.family": font_family} if font_family else {}):
        fig.text(0.05, 0.9, "plain text, then again: plain text", fontsize=9)
        fig.text(0.05, 0.8, "plain text, then again: plain text", fontsize=9)  # kept layout
        fig.text(0.3, 0.3, "rotated 33°", rotation=33.0, fontsize=11)
        fig.text(0.6, 0.5, "vertical", rotation=90.0)
        fig.text(0.05, 0.6, r"$\frac{\lambda_d - \lambda}{\sqrt{x^2}}$", fontsize=12)
        fig.text(0.05, 0.45, "not antialiased", antialiased=False)
        fig.text(0.05, 0.15, "two\nlines", fontsize=8, fontweight="bold")
        fig.text(0.5, 0.1, "fallback: \u4e2d", fontsize=9)  # not in DejaVu Sans
    return fig


@pytest.mark.parametrize("family", [None, "serif", "monospace"])
def test_texts_of_every_kind_have_matplotlibs_pixels(family):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "Glyph 20013 missing from font(s)"
        fast, stock = pixels(_texts(family), stock=False), pixels(_texts(family), stock=True)
    assert np.array_equal(fast, stock), f"{int(np.sum(fast != stock))} bytes differ"
    assert np.sum(stock[..., :3] < 128) > 500  # the texts are drawn


@pytest.mark.parametrize(
    "rc",
    [
        {"text.hinting": "no_hinting"},
        {"text.hinting": "force_autohint"},
        {"text.hinting": "no_autohint"},
        {"text.kerning_factor": 6},
        {"font.enable_last_resort": False},
        {"text.antialiased": False},
        {"mathtext.fontset": "stix"},
    ],
    ids=lambda rc: "-".join(f"{k}={v}" for k, v in rc.items()),
)
def test_texts_under_other_text_settings_have_matplotlibs_pixels(rc):
    """Hinting, kerning, the Last Resort fallback, antialiasing and a mathtext font set
    are in what the renderer keeps (the same texts drawn first under the defaults)."""
    import matplotlib

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        pixels(_texts(), stock=False)  # layouts kept under the defaults
        with matplotlib.rc_context(rc):
            fast, stock = pixels(_texts(), stock=False), pixels(_texts(), stock=True)
    assert np.array_equal(fast, stock), f"{int(np.sum(fast != stock))} bytes differ"


def test_a_missing_glyph_is_reported_at_every_draw_as_by_matplotlib():
    """A text that needs a fallback face is laid out at every draw (not kept), so
    matplotlib's warning of a missing glyph comes as often as on its own canvas."""
    counts = {}
    for stock in (False, True):
        with warnings.catch_warnings(record=True) as seen:
            warnings.simplefilter("always")
            for _ in range(3):
                pixels(_texts(), stock=stock)
        counts[stock] = sum("missing from font" in str(w.message) for w in seen)
    assert counts[False] == counts[True] >= 3


def test_a_memory_font_asked_for_from_another_thread_is_itself():
    """_in_memory gives a font read from memory back as it is, in any thread (a memory
    font has no file to read a twin from)."""
    import threading

    from matplotlib.font_manager import FontProperties, fontManager

    font = _agg.memory_font(fontManager._find_fonts_by_props(FontProperties()))
    got = []
    thread = threading.Thread(target=lambda: got.append(_agg._in_memory(font)))
    thread.start()
    thread.join()
    assert got == [font] and _agg._in_memory(font) is font


def test_a_font_family_changed_between_draws_is_not_taken_from_the_kept_layouts():
    """The layouts and extents are kept per matplotlib font object: the same text in
    another family (rcParams changed between two draws of one canvas) is laid out anew."""
    import matplotlib
    from matplotlib.figure import Figure

    def figure():
        fig = Figure(figsize=(3.0, 1.0), dpi=plots.DPI)
        fig.text(0.05, 0.4, "the same words", fontsize=14)
        return fig

    fig = figure()
    _agg.canvas_class()(fig)
    first = pixels(fig, stock=False)
    with matplotlib.rc_context({"font.family": "serif"}):
        again = figure()
        fig.canvas.figure = again
        again.set_canvas(fig.canvas)
        again.canvas.draw()
        serif = np.asarray(again.canvas.buffer_rgba()).copy()
        stock = pixels(figure(), stock=True)
    assert not np.array_equal(first, serif)
    assert np.array_equal(serif, stock)


def test_the_kept_layouts_stay_bounded_and_the_pixels_the_same(monkeypatch):
    """At most _agg.KEPT_TEXTS layouts and extents are kept (emptied when full), and a
    renderer that keeps almost nothing draws the same pixels."""
    monkeypatch.setattr(_agg, "KEPT_TEXTS", 3)
    kept = _agg.renderer_class()._kept
    for known in kept.values():  # (what earlier tests laid out)
        known.clear()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "Glyph 20013 missing from font(s)"
        fast, stock = pixels(_texts(), stock=False), pixels(_texts(), stock=True)
    assert np.array_equal(fast, stock)
    assert 0 < len(kept["layouts"]) <= 3 and 0 < len(kept["extents"]) <= 3


def test_without_the_glyph_loop_the_canvas_is_matplotlibs(monkeypatch):
    from matplotlib.backends.backend_agg import FigureCanvasAgg, RendererAgg

    monkeypatch.setattr(_agg, "supported", lambda: False)
    assert _agg.renderer_class.__wrapped__() is RendererAgg
    monkeypatch.setattr(_agg, "renderer_class", lambda: RendererAgg)
    assert _agg.canvas_class.__wrapped__() is FigureCanvasAgg


@pytest.mark.parametrize("family", ["sans-serif", "serif", "monospace"])
def test_a_memory_font_is_matplotlibs_font_of_the_same_files(family):
    """memory_font follows font_manager.get_font: the same face, the same fallbacks (a
    character missing from the first font comes from the same fallback face), the same
    layout and extent of a text."""
    from matplotlib.font_manager import FontProperties, fontManager, get_font
    from matplotlib.ft2font import LoadFlags

    paths = fontManager._find_fonts_by_props(FontProperties(family=[family]))
    ours, theirs = _agg.memory_font(paths), get_font(paths)
    assert ours is _agg.memory_font(paths) and ours is not theirs
    assert (ours.family_name, ours.style_name, ours.num_glyphs) == (
        theirs.family_name,
        theirs.style_name,
        theirs.num_glyphs,
    )
    for font in (ours, theirs):
        font.clear()
        font.set_size(10.0, plots.DPI)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the Last Resort font's glyph
        a = ours._layout("Tx \u4e2d", flags=LoadFlags.DEFAULT)
        b = theirs._layout("Tx \u4e2d", flags=LoadFlags.DEFAULT)
    assert [(i.glyph_index, i.x, i.y, i.ft_object.family_name) for i in a] == [
        (i.glyph_index, i.x, i.y, i.ft_object.family_name) for i in b
    ]
    assert a[-1].ft_object is not ours  # from a fallback face
    ours.set_text("a text", 0.0, flags=LoadFlags.DEFAULT)
    theirs.set_text("a text", 0.0, flags=LoadFlags.DEFAULT)
    assert ours.get_width_height() == theirs.get_width_height()
    assert ours.get_descent() == theirs.get_descent()


def test_a_font_read_into_memory_renders_the_glyphs_of_its_file():
    from matplotlib.font_manager import FontProperties, findfont, get_font
    from matplotlib.ft2font import LoadFlags, RenderMode

    font = get_font(findfont(FontProperties()))
    twin = _agg._in_memory(font)
    assert twin is _agg._in_memory(font) and twin is not font
    assert twin.num_glyphs == font.num_glyphs and twin.face_index == font.face_index
    for face in (font, twin):
        face.set_size(10.0, plots.DPI)
        face._set_transform([[0x10000, 0], [0, 0x10000]], [17, 33])
    index = font.get_char_index(ord("g"))
    a = font._render_glyph(index, LoadFlags.DEFAULT, RenderMode.NORMAL)
    b = twin._render_glyph(index, LoadFlags.DEFAULT, RenderMode.NORMAL)
    assert (a.left, a.top) == (b.left, b.top)
    assert np.array_equal(np.asarray(a.buffer), np.asarray(b.buffer))
    assert np.asarray(a.buffer).any()

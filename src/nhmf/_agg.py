"""The Agg canvas of nhmf's figures: matplotlib's ``FigureCanvasAgg`` and its pixels,
with text drawn in fewer and cheaper FreeType calls (issue #30: the command with figures
at most twice the command without).

Matplotlib 3.11's Agg renderer lays out and draws a text glyph by glyph
(``RendererAgg._draw_text_glyphs_and_boxes``).  :class:`_GlyphRenderer` makes the same
FreeType calls with the same arguments, except that

- its fonts read the font files from memory (:func:`memory_font`, :func:`_in_memory`):
  matplotlib opens a font as a Python file, so each of FreeType's reads (several for each
  glyph it loads) is a ``seek`` and a ``read`` call on that file; from a ``BytesIO`` a
  text is laid out five times, a glyph rendered twice as fast;
- a font's size is set once per run of glyphs of that font and size, not for each glyph
  (setting a face to the size it has changes nothing it renders);
- a glyph's fixed-point transform is computed once per (angle, slant, extend);
- the layout and the extent of a text are kept (per font, size, resolution and hinting;
  at most :data:`KEPT_TEXTS`; not for a text that needs a fallback face, so matplotlib's
  warning of a missing glyph comes at every draw), and the font of a ``FontProperties``
  is looked up once per draw of a figure and thread (so it follows ``rcParams`` as
  matplotlib's lookup does).

The pixels are matplotlib's, bit for bit (``tests/test_agg.py`` draws every figure, and
texts that take every branch, on both canvases).  With another matplotlib than 3.11
(3.10 and older render a whole string at once) the canvas is matplotlib's own.
"""

from __future__ import annotations

import functools
import math
import os
import threading
from typing import Any, ClassVar


def _glyph_matrix(angle: float, slant: float, extend: float) -> Any:
    """FreeType's 16.16 fixed-point matrix of a glyph at ``angle`` [deg] with ``slant``
    and ``extend``, as matplotlib computes it (rotation times shear/stretch, rounded)."""
    import numpy as np

    cos, sin = math.cos(math.radians(angle)), math.sin(math.radians(angle))
    return (
        (0x10000 * np.array([[cos, -sin], [sin, cos]]) @ [[extend, extend * slant], [0, 1]])
        .round()
        .astype(int)
    )


def supported() -> bool:
    """Whether the installed matplotlib is the one :class:`_GlyphRenderer` follows
    (3.11: text drawn glyph by glyph in ``_draw_text_glyphs_and_boxes``, fonts from
    ``font_manager._get_font``)."""
    import matplotlib
    from matplotlib import font_manager
    from matplotlib.backends import backend_agg
    from matplotlib.ft2font import FT2Font

    return matplotlib.__version__.startswith("3.11.") and all(
        (
            hasattr(backend_agg.RendererAgg, "_draw_text_glyphs_and_boxes"),
            hasattr(backend_agg.RendererAgg, "_prepare_font"),
            hasattr(getattr(backend_agg, "_fontManager", None), "_find_fonts_by_props"),
            hasattr(font_manager, "_get_font"),
            hasattr(FT2Font, "_set_transform"),
            hasattr(FT2Font, "_render_glyph"),
            hasattr(FT2Font, "_layout"),
        )
    )


@functools.lru_cache(maxsize=32)
def _file_bytes(path: str) -> bytes:
    """The bytes of the font file ``path``."""
    with open(path, "rb") as fh:
        return fh.read()


def _face(path: str, index: int, **kwargs: Any) -> Any:
    """``FT2Font`` of face ``index`` of the font file ``path``, read from memory."""
    import io

    from matplotlib.ft2font import FT2Font

    return FT2Font(io.BytesIO(_file_bytes(path)), face_index=index, **kwargs)


@functools.lru_cache(maxsize=64)
def _memory_font(
    paths: tuple[tuple[str, int], ...], kerning: Any, last_resort: bool, thread: int
) -> Any:
    """matplotlib 3.11's ``font_manager._get_font(paths, ...)`` with every font read from
    memory: the first font with the others as its fallbacks, then the Last Resort font
    (unless listed or ``last_resort`` is false), which uses its first charmap.  Kept per
    ``thread``, as matplotlib keeps its fonts (an FT2Font is not thread-safe)."""
    from matplotlib import cbook

    (first, first_index), *rest = paths
    fallbacks = [_face(path, index, _kerning_factor=kerning) for path, index in rest]
    last_path = os.path.realpath(cbook._get_data_path("fonts", "ttf", "LastResortHE-Regular.ttf"))
    try:
        last = paths.index((last_path, 0))
    except ValueError:
        last = -1
        if last_resort:
            fallbacks.append(_face(last_path, 0, _kerning_factor=kerning, _warn_if_used=True))
            last = len(fallbacks)
    font = _face(first, first_index, _fallback_list=fallbacks, _kerning_factor=kerning)
    if last == 0:
        font.set_charmap(0)
    elif last > 0:
        fallbacks[last - 1].set_charmap(0)
    return font


def memory_font(font_paths: Any) -> Any:
    """``matplotlib.font_manager.get_font(font_paths)``, its fonts read from memory."""
    import matplotlib
    from matplotlib import font_manager

    fm: Any = font_manager  # (FontPath and _cached_realpath: not in its stubs)
    if isinstance(font_paths, (str, bytes, os.PathLike, fm.FontPath)):
        font_paths = [font_paths]
    paths = tuple(
        (fm._cached_realpath(p.path), p.face_index)
        if isinstance(p, fm.FontPath)
        else (fm._cached_realpath(p), 0)
        for p in font_paths
    )
    font = _memory_font(
        paths,
        matplotlib.rcParams["text.kerning_factor"],
        bool(matplotlib.rcParams["font.enable_last_resort"]),
        threading.get_ident(),
    )
    font._set_transform([[0x10000, 0], [0, 0x10000]], [0, 0])  # as get_font does
    return font


#: (id of a font, thread) -> (that font, its twin read from memory; see _in_memory)
_TWINS: dict[tuple[int, int], tuple[Any, Any]] = {}
#: at most this many twins are kept (emptied when full)
KEPT_TWINS = 256


def _in_memory(font: Any) -> Any:
    """``font`` if it reads from memory (a font of :func:`memory_font`, or any font not
    opened from a file), else its twin (same file, same face) that does: for rendering
    glyphs by index, as mathtext's glyphs come in matplotlib's own fonts (the twin has no
    fallback fonts: a glyph is rendered from the face it was laid out in).  Per thread,
    as :func:`_memory_font`."""
    key = (id(font), threading.get_ident())
    seen = _TWINS.get(key)
    if seen is None or seen[0] is not font:
        if not isinstance(font.fname, (str, bytes, os.PathLike)):  # from memory already
            return font
        if len(_TWINS) >= KEPT_TWINS:
            _TWINS.clear()
        seen = _TWINS[key] = (font, _face(os.fsdecode(font.fname), int(font.face_index)))
    return seen[1]  # (font kept in the entry: its id is not reused)


def _forget_fonts() -> None:
    """Drop the fonts and what was laid out with them in a forked child (FreeType's
    objects are not shared across a fork, as matplotlib drops its own)."""
    _TWINS.clear()
    _memory_font.cache_clear()
    if renderer_class.cache_info().currsize:
        for kept in getattr(renderer_class(), "_kept", {}).values():
            kept.clear()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_fonts)


#: at most this many text layouts and as many extents are kept (matplotlib keeps 4096 of
#: its texts' metrics)
KEPT_TEXTS = 4096


@functools.cache
def renderer_class() -> Any:
    """:class:`_GlyphRenderer` (a subclass of matplotlib's ``RendererAgg``), or
    ``RendererAgg`` itself where :func:`supported` is false."""
    from matplotlib.backends import backend_agg
    from matplotlib.backends.backend_agg import RendererAgg, get_hinting_flag
    from matplotlib.ft2font import RenderMode

    if not supported():
        return RendererAgg
    matrix = functools.lru_cache(maxsize=64)(_glyph_matrix)
    #: (text, font, size [pt], dpi, hinting, features, language) -> glyphs (font, index, x, y)
    layouts: dict[tuple[Any, ...], list[tuple[Any, int, float, float]]] = {}
    #: (text, font, size [pt], dpi, hinting) -> (width, height, descent) [px]
    extents: dict[tuple[Any, ...], tuple[float, float, float]] = {}

    def own_glyphs(font: Any, s: str) -> bool:
        """Whether ``font`` itself has a glyph for every character of ``s``: only such a
        text's layout and extent are kept, so that one needing a fallback face is laid
        out each time, with matplotlib's warning of a missing glyph each time."""
        return all(font.get_char_index(ord(c)) for c in s if c not in "\n\r\t")

    def keep(kept: dict[Any, Any], key: Any, value: Any) -> Any:
        """``kept[key] = value``, the dict emptied first when it holds :data:`KEPT_TEXTS`
        (a long-lived process drawing many different texts stays bounded)."""
        if len(kept) >= KEPT_TEXTS:
            kept.clear()
        kept[key] = value
        return value

    class _GlyphRenderer(RendererAgg):
        """``RendererAgg`` with fonts read from memory, which sets a font's size once per
        run of glyphs and keeps the layout and the extent of each text (see the module's
        docstring); the pixels are the same."""

        _kept: ClassVar[dict[str, dict[Any, Any]]] = {"layouts": layouts, "extents": extents}

        def _font_of(self, prop: Any) -> Any:
            """The font of ``prop`` (as ``_prepare_font``'s, read from memory, neither
            cleared nor sized), looked up once per draw of a figure (the canvas starts a
            new memo for each) and thread."""
            memo = self.__dict__.setdefault("_fonts", {})
            key = (hash(prop), threading.get_ident())  # (FontProperties: equal by hash)
            font = memo.get(key)
            if font is None:
                paths = backend_agg._fontManager._find_fonts_by_props(prop)
                font = memo[key] = memory_font(paths)
            return font

        def _prepare_font(self, font_prop: Any) -> Any:
            font = self._font_of(font_prop)
            font.clear()
            font.set_size(font_prop.get_size_in_points(), self.dpi)
            return font

        def draw_text(
            self,
            gc: Any,
            x: float,
            y: float,
            s: str,
            prop: Any,
            angle: float,
            ismath: Any = False,
            mtext: Any = None,
        ) -> None:
            if ismath:
                return super().draw_text(gc, x, y, s, prop, angle, ismath, mtext)
            size = prop.get_size_in_points()
            features = mtext.get_fontfeatures() if mtext is not None else None
            language = mtext.get_language() if mtext is not None else None
            flags = get_hinting_flag()
            key: Any = (s, self._font_of(prop), size, self.dpi, flags, features, language)
            try:
                items = layouts.get(key)
            except TypeError:  # an unhashable language or features: not kept
                key, items = None, None
            if items is None:
                font = self._prepare_font(prop)
                laid = font._layout(s, flags=flags, features=features, language=language)
                items = [(item.ft_object, item.glyph_index, item.x, item.y) for item in laid]
                if key is not None and own_glyphs(font, s):
                    keep(layouts, key, items)
            self._draw_text_glyphs_and_boxes(
                gc, x, y, angle, ((f, size, g, 0, 1, gx, gy) for f, g, gx, gy in items), []
            )

        def get_text_width_height_descent(
            self, s: str, prop: Any, ismath: Any
        ) -> tuple[float, float, float]:
            if ismath:
                return super().get_text_width_height_descent(s, prop, ismath)
            font = self._font_of(prop)
            key = (s, font, prop.get_size_in_points(), self.dpi, get_hinting_flag())
            known = extents.get(key)
            if known is None:
                known = super().get_text_width_height_descent(s, prop, ismath)
                if own_glyphs(font, s):
                    keep(extents, key, known)
            return known

        def _draw_text_glyphs_and_boxes(
            self, gc: Any, x: float, y: float, angle: float, glyphs: Any, boxes: Any
        ) -> None:
            cos, sin = math.cos(math.radians(angle)), math.sin(math.radians(angle))
            load_flags = get_hinting_flag()
            antialiased = gc.get_antialiased()
            mode = RenderMode.NORMAL if antialiased else RenderMode.MONO
            height, dpi = self.height, self.dpi
            draw = self._renderer.draw_text_image
            current: tuple[Any, float, Any] | None = None
            for font, size, glyph_index, slant, extend, dx, dy in glyphs:  # dy is upwards
                if current is None or current[0] is not font or current[1] != size:
                    current = (font, size, _in_memory(font))
                    current[2].set_size(size, dpi)
                face = current[2]
                face._set_transform(
                    matrix(angle, slant, extend),
                    [
                        round(0x40 * (x + dx * cos - dy * sin)),
                        round(0x40 * (height - y + dx * sin + dy * cos)),  # FreeType's y: up
                    ],
                )
                bitmap = face._render_glyph(glyph_index, load_flags, mode)
                buffer = bitmap.buffer
                if not antialiased:
                    buffer *= 0xFF
                # draw_text_image's y is downwards & the bitmap bottom side
                draw(buffer, bitmap.left, int(height) - bitmap.top + buffer.shape[0], 0, gc)
            super()._draw_text_glyphs_and_boxes(gc, x, y, angle, (), boxes)  # the boxes

    return _GlyphRenderer


@functools.cache
def canvas_class() -> Any:
    """The canvas of nhmf's figures: matplotlib's ``FigureCanvasAgg`` whose renderer is
    :func:`renderer_class`'s (everything else, saving included, is matplotlib's)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg, RendererAgg

    renderer = renderer_class()
    if renderer is RendererAgg:
        return FigureCanvasAgg

    class _Canvas(FigureCanvasAgg):
        """``FigureCanvasAgg`` drawing with :func:`renderer_class`."""

        def get_renderer(self) -> Any:
            made = super().get_renderer()
            if type(made) is RendererAgg:  # a new one (same state, the methods above)
                made.__class__ = renderer
            made._fonts = {}  # (a draw's fonts: see _font_of)
            return made

    return _Canvas

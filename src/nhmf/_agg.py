"""The Agg canvas of nhmf's figures: matplotlib's ``FigureCanvasAgg`` and its pixels,
with text drawn in fewer FreeType calls (issue #30: the command with figures at most
twice the command without).

Matplotlib 3.11's Agg renderer draws a text glyph by glyph
(``RendererAgg._draw_text_glyphs_and_boxes``): for every glyph it sets the font's size
again (``FT2Font.set_size``, which makes FreeType rescale the face), builds the glyph's
2×2 transform with NumPy, and renders it.  :class:`_GlyphRenderer` does the same calls
in the same order with the same arguments, except that

- the size is set only when the font or the size differs from the previous glyph's
  (setting a face to the size it has changes nothing it renders), and
- the transform's fixed-point matrix is computed once per (angle, slant, extend).

It halves the cost of a figure's text (~855 glyphs in ``nhmf paper``'s six figures:
0.36 s → 0.20 s of CPU to draw them, ``benchmarks/bench_command.py``), and the pixels
are matplotlib's, bit for bit (``tests/test_agg.py`` draws every figure on both).
Where matplotlib draws text otherwise (3.10 and older render a whole string at once)
the canvas is matplotlib's own.
"""

from __future__ import annotations

import functools
import math
import threading
from typing import Any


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
    """Whether the installed matplotlib draws text glyph by glyph, as
    :class:`_GlyphRenderer` expects (matplotlib 3.11: ``_draw_text_glyphs_and_boxes``
    and ``FT2Font._set_transform`` / ``_render_glyph``)."""
    from matplotlib.backends.backend_agg import RendererAgg
    from matplotlib.ft2font import FT2Font

    return all(
        (
            hasattr(RendererAgg, "_draw_text_glyphs_and_boxes"),
            hasattr(FT2Font, "_set_transform"),
            hasattr(FT2Font, "_render_glyph"),
        )
    )


#: (font file, face index, thread) -> the font read into memory (see :func:`_in_memory`)
_MEMORY: dict[tuple[str, int, int], Any] = {}


def _in_memory(font: Any) -> Any:
    """A twin of the ``FT2Font`` ``font`` (same file, same face) whose FreeType stream
    reads from memory: matplotlib opens a font as a Python file, so FreeType's every read
    of a glyph is a ``seek`` and a ``read`` call on it (~45 µs a glyph, 2.5 times the
    cost from a ``BytesIO``).  Only for rendering glyphs by index (the twin has no
    fallback fonts: a glyph is rendered from the face it was laid out in).  Kept per
    thread, as matplotlib keeps its fonts (an FT2Font is not thread-safe), and dropped in
    a forked child."""
    seen = _TWINS.get((id(font), threading.get_ident()))
    if seen is not None and seen[0] is font:
        return seen[1]
    import io

    from matplotlib.ft2font import FT2Font

    key = (str(font.fname), int(font.face_index), threading.get_ident())
    twin = _MEMORY.get(key)
    if twin is None:
        with open(key[0], "rb") as fh:
            data = io.BytesIO(fh.read())
        twin = _MEMORY[key] = FT2Font(data, face_index=key[1])
    _TWINS[(id(font), key[2])] = (font, twin)  # (font kept: its id is not reused)
    return twin


#: (id of a matplotlib font, thread) -> (that font, its twin): the lookup of each glyph run
_TWINS: dict[tuple[int, int], tuple[Any, Any]] = {}


def _forget_fonts() -> None:
    _MEMORY.clear()
    _TWINS.clear()


if hasattr(__import__("os"), "register_at_fork"):
    __import__("os").register_at_fork(after_in_child=_forget_fonts)


@functools.cache
def renderer_class() -> Any:
    """:class:`_GlyphRenderer` (a subclass of matplotlib's ``RendererAgg``), or
    ``RendererAgg`` itself where :func:`supported` is false."""
    from matplotlib.backends.backend_agg import RendererAgg, get_hinting_flag
    from matplotlib.ft2font import RenderMode

    if not supported():
        return RendererAgg
    matrix = functools.lru_cache(maxsize=64)(_glyph_matrix)
    #: (text, font, size [pt], dpi, hinting, features, language) -> glyphs (font, index, x, y)
    layouts: dict[tuple[Any, ...], list[tuple[Any, int, float, float]]] = {}
    #: (text, font, size [pt], dpi, hinting) -> (width, height, descent) [px]
    extents: dict[tuple[Any, ...], tuple[float, float, float]] = {}

    class _GlyphRenderer(RendererAgg):
        """``RendererAgg`` whose glyph loop sets a font's size once per run of glyphs of
        that font and size and reads the glyphs from memory, and which keeps the layout
        and the extent of each text it laid out (see the module's docstring); the pixels
        are the same."""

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
            font = self._prepare_font(prop)  # matplotlib's font for prop, at its size
            size = prop.get_size_in_points()
            features = mtext.get_fontfeatures() if mtext is not None else None
            language = mtext.get_language() if mtext is not None else None
            flags = get_hinting_flag()
            key: tuple[Any, ...] | None = (s, font, size, self.dpi, flags, features, language)
            try:
                items = layouts.get(key)  # type: ignore[arg-type]
            except TypeError:  # an unhashable language or features: not kept
                key, items = None, None
            if items is None:
                laid = font._layout(s, flags=flags, features=features, language=language)
                items = [(item.ft_object, item.glyph_index, item.x, item.y) for item in laid]
                if key is not None:
                    layouts[key] = items
            self._draw_text_glyphs_and_boxes(
                gc, x, y, angle, ((f, size, g, 0, 1, gx, gy) for f, g, gx, gy in items), []
            )

        def get_text_width_height_descent(
            self, s: str, prop: Any, ismath: Any
        ) -> tuple[float, float, float]:
            if ismath:
                return super().get_text_width_height_descent(s, prop, ismath)
            font = self._prepare_font(prop)
            key = (s, font, prop.get_size_in_points(), self.dpi, get_hinting_flag())
            known = extents.get(key)
            if known is None:
                known = extents[key] = super().get_text_width_height_descent(s, prop, ismath)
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
            if type(made) is RendererAgg:  # a new one (same state, the glyph loop above)
                made.__class__ = renderer
            return made

    return _Canvas

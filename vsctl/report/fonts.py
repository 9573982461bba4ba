"""Text in the report's PDF at less cost, the same on the page.

matplotlib's PDF backend measures every text with FreeType (``FT2Font.set_text``) once per
page, and lays it out again glyph by glyph (``_text_helpers.layout``: shaping, then each glyph
loaded) each time it draws it. FreeType reads the font file through Python for each glyph, so
a glyph costs 40–80 µs and a tick label about 1 ms to measure and draw; and the same labels
("0", "10", "t (s)", the footer) recur on every page. :func:`text_cache` keeps each measurement
and each layout for the process, keyed by everything they depend on. The embedded fonts leave
out the layout tables no PDF viewer reads (:func:`layout_free_font_subsets`).
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from types import SimpleNamespace
from typing import Any

# OpenType layout tables: a PDF viewer never reads them from an embedded TrueType font (the
# glyphs and their positions are in the page's text operators, shaped when matplotlib laid the
# text out), but fontTools spends most of a font's subsetting in them (DejaVu Sans: 0.33 →
# 0.09 s a font, and a report embeds three)
LAYOUT_TABLES = ("GSUB", "GPOS", "GDEF", "kern", "MATH")

# kept for the process (a drawing process draws one report); emptied beyond this many entries
CACHE_LIMIT = 20_000
_extents: dict[tuple[Any, ...], tuple[float, float, float]] = {}
_layouts: dict[tuple[Any, ...], list[tuple[str, int, float, float, float]]] = {}


@contextmanager
def layout_free_font_subsets() -> Iterator[None]:
    """While open, the fonts matplotlib subsets for a PDF (at ``PdfPages`` close) leave out
    :data:`LAYOUT_TABLES`: the same glyphs, outlines, hinting, metrics and text, drawn the same
    (checked page by page as PNG, docs/report.md). fontTools takes the tables to drop from
    ``subset.Options._drop_tables_default`` (fontTools ≥ 3; checked by the tests)."""
    from fontTools import subset  # type: ignore[import-untyped]

    options = subset.Options
    saved = list(options._drop_tables_default)
    options._drop_tables_default = saved + [t for t in LAYOUT_TABLES if t not in saved]
    try:
        yield
    finally:
        options._drop_tables_default = saved


class _Glyph:
    """A laid-out glyph as ``_text_helpers.layout`` yields it (the fields the PDF renderer
    reads), of the font it was laid out with: plain values, so a cached layout never holds
    matplotlib's FT2Font or its layout buffers, which a fork or the font cache may free."""

    __slots__ = ("char", "ft_object", "glyph_index", "prev_kern", "x", "y")

    def __init__(self, ft_object: Any, char: str, glyph_index: int, x: float, y: float,
                 prev_kern: float) -> None:
        self.ft_object, self.char, self.glyph_index = ft_object, char, glyph_index
        self.x, self.y, self.prev_kern = x, y, prev_kern


@contextmanager
def text_cache() -> Iterator[None]:
    """While open, matplotlib's PDF renderer measures each distinct text once per process
    and lays each out once: ``get_text_width_height_descent`` keyed by the text, a copy of
    its font properties and whether it is math (the renderer's own per-page cache keys on
    the same), and the layout its ``draw_text`` asks ``_text_helpers.layout`` for keyed by
    the font file, face, size (the size the renderer set from the text's properties just
    before), text, features and language. That layout is FreeType's shaping alone: the
    glyphs ``_text_helpers.layout`` also loads one by one are read only by text drawn as
    paths, never by the PDF renderer's text (which names glyphs; the fonts are embedded
    from their files). A text with a glyph from a fallback font is laid out as matplotlib
    does. The PDF is the same (tested). Outside the block matplotlib is as it was."""
    from matplotlib.backends import _backend_pdf_ps, backend_pdf
    from matplotlib.ft2font import LoadFlags

    base = _backend_pdf_ps.RendererPDFPSBase
    measure: Any = base.get_text_width_height_descent
    font_ttf: Any = base._get_font_ttf
    names = vars(backend_pdf)  # its globals: _text_helpers is the module, as it names it
    helpers: Any = names["_text_helpers"]
    layout: Any = helpers.layout
    sizes: dict[Any, float] = {}  # font → the size its last _get_font_ttf set

    def cached_measure(self: Any, s: str, prop: Any, ismath: Any) -> tuple[float, float, float]:
        if ismath:
            return measure(self, s, prop, ismath)  # type: ignore[no-any-return]
        key = (type(self), s, prop.copy())
        got = _extents.get(key)
        if got is None:
            got = _extents[key] = measure(self, s, prop, ismath)
        return got

    def cached_font_ttf(self: Any, prop: Any) -> Any:
        font = font_ttf(self, prop)
        sizes[font] = prop.get_size_in_points()
        return font

    def cached_layout(string: str, font: Any, *, features: Any = None, language: Any = None
                      ) -> Iterator[Any]:
        size = sizes.get(font)
        if size is None:  # a font the renderer did not size: as matplotlib does
            yield from layout(string, font, features=features, language=language)
            return
        key = (font.fname, font.face_index, size, string, features, language)
        got = _layouts.get(key)
        if got is None:
            items = font._layout(string, LoadFlags.NO_HINTING, features=features,
                                 language=language)
            if any(i.ft_object is not font for i in items):  # a fallback font's glyph
                yield from layout(string, font, features=features, language=language)
                return
            got = _layouts[key] = [(i.char, i.glyph_index, i.x, i.y, i.prev_kern)
                                   for i in items]
        for char, glyph, x, y, kern in got:
            yield _Glyph(font, char, glyph, x, y, kern)

    if len(_extents) + len(_layouts) > CACHE_LIMIT:
        _extents.clear()
        _layouts.clear()
    base.get_text_width_height_descent = cached_measure  # type: ignore[method-assign]
    base._get_font_ttf = cached_font_ttf  # type: ignore[method-assign]
    names["_text_helpers"] = SimpleNamespace(layout=cached_layout)
    try:
        yield
    finally:
        base.get_text_width_height_descent = measure  # type: ignore[method-assign]
        base._get_font_ttf = font_ttf  # type: ignore[method-assign]
        names["_text_helpers"] = helpers

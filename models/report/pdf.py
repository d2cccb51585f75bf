"""The PDF report on uniform A4 landscape pages: figures at a fixed A4 layout, tables laid out by hand so
that every cell wraps (at spaces) instead of being cut, rows flowing onto further pages with the header
repeated.  matplotlib's own table artist has fixed cell sizes and clips long text, hence this small
layout (column widths by content, water-filled to the page width).  The cells of a page are drawn by one
artist (`_Cells`, one renderer call per line) and its rules by one LineCollection: a matplotlib Text artist
per cell (its properties, layout and metrics) was most of the PDF's time.

Fonts are embedded as TrueType (pdf.fonttype 42) so the text can be extracted and searched.
"""

from __future__ import annotations

import textwrap
from pathlib import Path

from models.report.table import Table, display

A4_LANDSCAPE = (11.69, 8.27)  # inches (297 × 210 mm)
PT = 72.0  # points per inch
MARGIN = 36.0  # pt
FONT = 6.8  # pt, table cells
CHAR = 0.62 * FONT  # pt, a generous mean glyph width of DejaVu Sans at FONT
LINE = 1.25 * FONT  # pt, line pitch in a cell
PAD = 3.0  # pt, cell padding
MIN_CHARS = 6


def new_page(title: str = ""):
    """An empty A4 landscape matplotlib Figure with the page title."""
    from matplotlib.figure import Figure as MplFigure

    fig = MplFigure(figsize=A4_LANDSCAPE)
    if title:
        fig.text(
            MARGIN / (A4_LANDSCAPE[0] * PT),
            1 - 24 / (A4_LANDSCAPE[1] * PT),
            title,
            fontsize=11,
            fontweight="bold",
            va="top",
            ha="left",
            parse_math=False,
        )
    return fig


def column_chars(header: list[str], rows: list[list[str]], total: int) -> list[int]:
    """Characters per column: each column's longest line, the widest capped (water-filling) so that the
    sum fits `total`."""
    nat = [max([len(str(h))] + [len(str(r[i])) for r in rows if i < len(r)]) + 1 for i, h in enumerate(header)]
    nat = [max(MIN_CHARS, n) for n in nat]
    if sum(nat) <= total:
        return nat
    lo, hi = MIN_CHARS, max(nat)
    while lo < hi:  # largest cap with sum(min(n, cap)) ≤ total
        cap = (lo + hi + 1) // 2
        if sum(min(n, cap) for n in nat) <= total:
            lo = cap
        else:
            hi = cap - 1
    return [min(n, lo) for n in nat]


def wrap(text: str, chars: int) -> list[str]:
    """Lines of a cell: wrapped at spaces; a word longer than the column is broken only then."""
    out: list[str] = []
    for para in str(text).split("\n"):
        out += textwrap.wrap(para, chars, break_long_words=True, break_on_hyphens=False) or [""]
    return out


def _cells_artist():
    """A matplotlib Artist drawing many plain-text cells (lines at a fixed pitch from a top-left corner, in pt
    on the page) with one renderer call per line."""
    from matplotlib.artist import Artist
    from matplotlib.font_manager import FontProperties

    class _Cells(Artist):
        def __init__(self):
            super().__init__()
            self.items: list[tuple[float, float, list[str], bool]] = []
            self.props = {b: FontProperties(size=FONT, weight="bold" if b else "normal") for b in (False, True)}

        def add(self, x: float, top: float, lines: list[str], bold: bool = False):
            self.items.append((x, top, lines, bold))

        def draw(self, renderer):
            if not self.get_visible():
                return
            px = renderer.points_to_pixels(1.0)
            height = renderer.get_canvas_width_height()[1] if renderer.flipy() else None  # Agg: y from the top
            gc = renderer.new_gc()
            gc.set_foreground("black")
            ascent = {}
            for b, prop in self.props.items():  # baseline below the top: the "lp" ascent, as a va="top" Text
                _, h, d = renderer.get_text_width_height_descent("lp", prop, ismath=False)
                ascent[b] = (h - d) / px
            for x, top, lines, bold in self.items:
                for k, line in enumerate(lines):
                    if line:
                        y = (top - ascent[bold] - k * LINE) * px
                        renderer.draw_text(gc, x * px, y if height is None else height - y, line, self.props[bold], 0.0)
            gc.restore()

    return _Cells()


class _Pages:
    """Flows titled tables down A4 pages."""

    def __init__(self, title: str):
        self.title = title
        self.pages: list = []
        self.w, self.h = A4_LANDSCAPE[0] * PT, A4_LANDSCAPE[1] * PT
        self.rules: list = []
        self._new(first=True)

    def _new(self, first: bool = False):
        self.finish()
        self.fig = new_page(self.title if first else f"{self.title} (continued)")
        self.cells = _cells_artist()
        self.fig.add_artist(self.cells)
        self.pages.append(self.fig)
        self.y = self.h - 48.0  # pt from the bottom

    def finish(self):
        """The current page's rules as one LineCollection."""
        from matplotlib.collections import LineCollection

        if self.rules:
            segs, lws, colors = zip(*self.rules)
            self.fig.add_artist(LineCollection(segs, linewidths=lws, colors=colors, transform=self.fig.transFigure))
        self.rules = []

    def _text(self, x: float, y: float, s: str, **kw):
        self.fig.text(x / self.w, y / self.h, s, va="top", ha="left", parse_math=False, **kw)

    def _cell(self, x: float, y: float, lines: list[str], bold: bool = False):
        self.cells.add(x, y, lines, bold)

    def _rule(self, y: float, x0: float, x1: float, lw: float = 0.4, color: str = "#999999"):
        self.rules.append((((x0 / self.w, y / self.h), (x1 / self.w, y / self.h)), lw, color))

    def table(self, t: Table):
        width = self.w - 2 * MARGIN
        header = [str(h) for h in t.header]
        cells = [[display(c) for c in r] for r in t.rows]
        chars = column_chars(header, cells, int(width / CHAR))
        xs = [MARGIN]
        for c in chars:
            xs.append(xs[-1] + c * CHAR)
        head = [wrap(h, c - 2) for h, c in zip(header, chars)]  # bold: a little wider
        body = [[wrap(v, c - 1) for v, c in zip(r, chars)] for r in cells]
        h_head = max(len(x) for x in head) * LINE + 2 * PAD

        def rowh(r):
            return max([len(x) for x in r] + [1]) * LINE + 2 * PAD

        title = wrap(t.title, int(width / (0.62 * 8.5)))
        title_h = 11.0 * len(title) + 5.0
        first = rowh(body[0]) if body else LINE + 2 * PAD
        if self.y - title_h - h_head - first < MARGIN:
            self._new()
        self._text(MARGIN, self.y, "\n".join(title), fontsize=8.5, fontweight="bold", linespacing=1.2)
        self.y -= title_h
        self._header(head, xs, h_head)
        if not body:
            self._text(MARGIN + PAD, self.y - PAD, "(none)", fontsize=FONT)
            self.y -= LINE + 2 * PAD
        for r in body:
            h = rowh(r)
            if self.y - h < MARGIN:
                self._new()
                self._text(
                    MARGIN,
                    self.y,
                    "\n".join(title[:-1] + [title[-1] + " (continued)"]),
                    fontsize=8.5,
                    fontweight="bold",
                    linespacing=1.2,
                )
                self.y -= title_h
                self._header(head, xs, h_head)
            for x, lines in zip(xs, r):
                self._cell(x + PAD, self.y - PAD, lines)
            self.y -= h
            self._rule(self.y, xs[0], xs[-1])
        self.y -= 14.0

    def _header(self, head, xs, h):
        self._rule(self.y, xs[0], xs[-1], lw=0.8, color="#333333")
        for x, lines in zip(xs, head):
            self._cell(x + PAD, self.y - PAD, lines, bold=True)
        self.y -= h
        self._rule(self.y, xs[0], xs[-1], lw=0.8, color="#333333")


def table_pages(tables: list[Table], title: str) -> list:
    """A4 pages holding `tables` one after the other, every cell complete (wrapped), long tables continued."""
    p = _Pages(title)
    for t in tables:
        p.table(t)
    p.finish()
    return p.pages


def add_caption(fig, caption: str, bottom: float = 0.055):
    """The caption under a figure page, wrapped to the page width."""
    if caption:
        chars = int((A4_LANDSCAPE[0] * PT - 2 * MARGIN) / (0.55 * 8.0))
        fig.text(
            MARGIN / (A4_LANDSCAPE[0] * PT),
            bottom,
            "\n".join(wrap(caption, chars)),
            fontsize=8,
            va="top",
            ha="left",
            parse_math=False,
        )


def write_pages(path: Path, pages: list, title: str) -> int:
    """Every page into one PDF (all A4 landscape); the page count."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib import rc_context
    from matplotlib.backends.backend_pdf import PdfPages

    with rc_context({"pdf.fonttype": 42}), PdfPages(path, metadata={"Title": title, "Creator": "aclab"}) as pdf:
        for fig in pages:
            if tuple(fig.get_size_inches()) != A4_LANDSCAPE:
                raise ValueError(f"a PDF page is {fig.get_size_inches()} in, not A4 landscape")
            pdf.savefig(fig)  # no bbox_inches="tight": the page keeps its size
        return pdf.get_pagecount()

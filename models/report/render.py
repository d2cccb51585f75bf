"""Renderers of the neutral figure specs: plotly (interactive HTML) and matplotlib (PDF pages)."""

from __future__ import annotations

import json
import math
from functools import lru_cache

import numpy as np

from models.report.figures import Figure

SIGNIFICANT = 6  # digits of a plotted number in the HTML (the CSVs keep every digit)


def plot_numbers(a) -> list:
    """A trace's numbers for the page: 6 significant digits, NaN/±inf as null (a gap in the line)."""
    v = np.asarray(a, dtype=float).ravel()
    ok = np.isfinite(v)
    out: list = [None] * len(v)
    for i in np.flatnonzero(ok).tolist():
        out[i] = float(f"{v[i]:.{SIGNIFICANT}g}")
    return out


@lru_cache(maxsize=32)
def _grid(nrows: int, ncols: int, titled: tuple[bool, ...]) -> str:
    """The subplot grid's layout (axes, domains, title annotations) as plotly's make_subplots lays it out."""
    from plotly.subplots import make_subplots

    grid = make_subplots(
        rows=nrows,
        cols=ncols,
        subplot_titles=["t" if t else "" for t in titled],
        horizontal_spacing=0.08,
        vertical_spacing=0.12 if nrows > 1 else 0.1,
    )
    return json.dumps(grid.layout.to_plotly_json())


def _axis(k: int) -> str:
    return "" if k == 0 else str(k + 1)


def to_plotly(fig: Figure) -> dict:
    """The plotly figure (data + layout, the template left to the page) with one subplot per panel.

    Built as plain JSON-ready dicts: plotly's graph objects validate every property on assignment, which was
    most of the HTML's cost; tests/unit/test_report_plotly.py holds it equal to the graph objects figure.
    """
    ncols = min(fig.ncols, len(fig.panels))
    nrows = math.ceil(len(fig.panels) / ncols)
    layout = json.loads(_grid(nrows, ncols, tuple(bool(p.title) for p in fig.panels)))
    titles = iter(p.title for p in fig.panels if p.title)
    for a in layout.get("annotations", []):
        a["text"] = next(titles)
    data, shapes, shown = [], [], set()
    for k, p in enumerate(fig.panels):
        ax = _axis(k)
        for tr in p.traces:
            legend = bool(tr.name) and tr.name not in shown
            shown.add(tr.name)
            data.append(
                {
                    "type": "scatter",
                    "x": plot_numbers(tr.x),
                    "y": plot_numbers(tr.y),
                    "name": tr.name,
                    "mode": "markers" if tr.markers else "lines",
                    "line": {"color": tr.color, "dash": "dash" if tr.dash else "solid"},
                    "marker": {"color": tr.color, "size": 8},
                    "showlegend": legend,
                    "legendgroup": tr.name,
                    "xaxis": f"x{ax}",
                    "yaxis": f"y{ax}",
                }
            )
        for x0, x1, c in p.spans:
            shapes.append(
                {
                    "type": "rect",
                    "x0": x0,
                    "x1": x1,
                    "xref": f"x{ax}",
                    "y0": 0,
                    "y1": 1,
                    "yref": f"y{ax} domain",
                    "fillcolor": c,
                    "opacity": 0.18,
                    "line": {"width": 0},
                }
            )
        for cx, cy, r, c in p.circles:
            shapes.append(
                {
                    "type": "circle",
                    "x0": cx - r,
                    "y0": cy - r,
                    "x1": cx + r,
                    "y1": cy + r,
                    "xref": f"x{ax}",
                    "yref": f"y{ax}",
                    "line": {"color": c},
                }
            )
        layout[f"xaxis{ax}"]["title"] = {"text": p.xlabel}
        yaxis = layout[f"yaxis{ax}"]
        yaxis["title"] = {"text": p.ylabel}
        if p.ylim:
            yaxis["range"] = list(p.ylim)
        if p.equal_aspect:
            yaxis.update(scaleanchor=f"x{ax}", scaleratio=1)
    if shapes:
        layout["shapes"] = shapes
    layout.update(title={"text": fig.title}, height=360 * nrows + 80, margin={"l": 60, "r": 20, "t": 80, "b": 50})
    return {"data": data, "layout": layout}


def plotly_template() -> dict:
    """plotly's "plotly_white" template, once per page (every figure's layout takes it there)."""
    import plotly.io as pio

    return pio.templates["plotly_white"].to_plotly_json()


def to_matplotlib(fig: Figure):
    """A matplotlib Figure on an A4 landscape page (fixed size and margins) with one axes per panel and the
    figure's caption under it."""
    from matplotlib.patches import Circle

    from models.report.pdf import add_caption, new_page

    ncols = min(fig.ncols, len(fig.panels))
    nrows = math.ceil(len(fig.panels) / ncols)
    out = new_page(fig.title)
    axes = out.subplots(nrows, ncols, squeeze=False)
    for k, ax in enumerate(axes.flat):
        if k >= len(fig.panels):
            ax.set_visible(False)
            continue
        p = fig.panels[k]
        for tr in p.traces:
            style = "o" if tr.markers else ("--" if tr.dash else "-")
            ax.plot(tr.x, tr.y, style, color=tr.color, label=tr.name or None, lw=1.2, ms=4)
        for x0, x1, c in p.spans:
            ax.axvspan(x0, x1, color=c, alpha=0.18, lw=0)
        for cx, cy, r, c in p.circles:
            ax.add_patch(Circle((cx, cy), r, fill=False, color=c))
        ax.set_title(p.title, fontsize=9)
        ax.set_xlabel(p.xlabel, fontsize=8)
        ax.set_ylabel(p.ylabel, fontsize=8)
        ax.tick_params(labelsize=7)
        if p.ylim:
            ax.set_ylim(*p.ylim)
        if p.equal_aspect:
            ax.set_aspect("equal", adjustable="datalim")
        if any(tr.name for tr in p.traces):
            ax.legend(fontsize=6, loc="best")
    # fixed margins (tight_layout measured every tick label and was most of the PDF's cost); room for the
    # caption at the bottom when there is one
    out.subplots_adjust(left=0.07, right=0.98, bottom=0.17 if fig.caption else 0.08, top=0.88, hspace=0.55, wspace=0.22)
    add_caption(out, fig.caption)
    return out

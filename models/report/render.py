"""Renderers of the neutral figure specs: plotly (interactive HTML) and matplotlib (PDF pages)."""

from __future__ import annotations

import math

import numpy as np

from models.report.figures import Figure


def to_plotly(fig: Figure):
    """A plotly Figure with one subplot per panel."""
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    ncols = min(fig.ncols, len(fig.panels))
    nrows = math.ceil(len(fig.panels) / ncols)
    out = make_subplots(
        rows=nrows,
        cols=ncols,
        subplot_titles=[p.title for p in fig.panels],
        horizontal_spacing=0.08,
        vertical_spacing=0.12 if nrows > 1 else 0.1,
    )
    shown: set[str] = set()
    for k, p in enumerate(fig.panels):
        row, col = k // ncols + 1, k % ncols + 1
        for tr in p.traces:
            line = {"color": tr.color, "dash": "dash" if tr.dash else "solid"}
            legend = bool(tr.name) and tr.name not in shown
            shown.add(tr.name)
            out.add_trace(
                go.Scatter(
                    x=np.asarray(tr.x).tolist(),
                    y=np.asarray(tr.y).tolist(),
                    name=tr.name,
                    mode="markers" if tr.markers else "lines",
                    line=line,
                    marker={"color": tr.color, "size": 8},
                    showlegend=legend,
                    legendgroup=tr.name,
                ),
                row=row,
                col=col,
            )
        for x0, x1, c in p.spans:
            out.add_vrect(x0=x0, x1=x1, fillcolor=c, opacity=0.18, line_width=0, row=row, col=col)
        for cx, cy, r, c in p.circles:
            out.add_shape(type="circle", x0=cx - r, y0=cy - r, x1=cx + r, y1=cy + r, line_color=c, row=row, col=col)
        out.update_xaxes(title_text=p.xlabel, row=row, col=col)
        out.update_yaxes(title_text=p.ylabel, row=row, col=col)
        if p.ylim:
            out.update_yaxes(range=list(p.ylim), row=row, col=col)
        if p.equal_aspect:
            axis = "x" if k == 0 else f"x{k + 1}"
            out.update_yaxes(scaleanchor=axis, scaleratio=1, row=row, col=col)
    out.update_layout(
        title=fig.title, height=360 * nrows + 80, margin={"l": 60, "r": 20, "t": 80, "b": 50}, template="plotly_white"
    )
    return out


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

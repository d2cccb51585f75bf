"""models.report.render.to_plotly builds the plotly figure as plain dicts (plotly's graph objects validated every
property on assignment, most of the HTML's time).  Held against plotly itself: the dict passes plotly's own
validation (go.Figure raises on an unknown or ill-typed property) and equals, after plotly's normalisation,
the figure built the old way with make_subplots and add_trace (the reference below), the plotted numbers to the
6 significant digits the page keeps."""

from __future__ import annotations

import math

import numpy as np
import plotly.graph_objects as go
import pytest
from plotly.subplots import make_subplots

from models.report import Study
from models.report.figures import all_figures
from models.report.online import online_figures
from models.report.render import plot_numbers, to_plotly
from tests.unit.test_report import synthetic_task


def _reference(fig):
    """The figure as models/report/render.py built it before (plotly's graph objects)."""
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
            legend = bool(tr.name) and tr.name not in shown
            shown.add(tr.name)
            out.add_trace(
                go.Scatter(
                    x=np.asarray(tr.x).tolist(),
                    y=np.asarray(tr.y).tolist(),
                    name=tr.name,
                    mode="markers" if tr.markers else "lines",
                    line={"color": tr.color, "dash": "dash" if tr.dash else "solid"},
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
            out.update_yaxes(scaleanchor="x" if k == 0 else f"x{k + 1}", scaleratio=1, row=row, col=col)
    out.update_layout(title=fig.title, height=360 * nrows + 80, margin={"l": 60, "r": 20, "t": 80, "b": 50})
    return out.to_plotly_json()


def _same(a, b, path=""):
    if isinstance(a, dict):
        assert isinstance(b, dict) and set(a) == set(b), (path, sorted(set(a) ^ set(b)))
        for k in a:
            _same(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, (list, tuple)) or isinstance(b, (list, tuple)):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            _same(x, y, f"{path}[{i}]")
    elif isinstance(a, float) or isinstance(b, float):
        assert a == pytest.approx(b, rel=1e-12, abs=1e-12), path
    else:
        assert a == b, path


@pytest.fixture(scope="module")
def figures():
    study = Study("s", [synthetic_task("path", 1), synthetic_task("target", 2, with_analysis=False)], {})
    figs = all_figures(study)
    for task in study.tasks:
        figs += online_figures(task)
    return figs


def test_every_figure_is_valid_plotly_and_equals_the_graph_objects_figure(figures):
    kinds = {"spans": 0, "circles": 0, "equal": 0, "ylim": 0}
    for f in figures:
        spec = go.Figure(to_plotly(f)).to_plotly_json()  # validates every property
        want = _reference(f)
        for d in (spec, want):  # the page gives every figure one shared template instead
            d["layout"].pop("template", None)
        for tr in want["data"]:  # the page keeps 6 significant digits (the CSVs every digit)
            tr["x"], tr["y"] = plot_numbers(tr["x"]), plot_numbers(tr["y"])
        _same(spec, want, f.key)
        for p in f.panels:
            kinds["spans"] += len(p.spans)
            kinds["circles"] += len(p.circles)
            kinds["equal"] += bool(p.equal_aspect)
            kinds["ylim"] += bool(p.ylim)
    assert all(kinds.values()), kinds  # every kind of layout property was compared


def test_plot_numbers_keep_six_significant_digits_and_gaps():
    assert plot_numbers([1.23456789, np.nan, -np.inf, 1e-9 / 3, 12345678.9]) == [
        1.23457,
        None,
        None,
        3.33333e-10,
        12345700.0,
    ]

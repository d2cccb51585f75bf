"""The report's figures as renderer-neutral specs (panels of traces), drawn by plotly (HTML) and matplotlib
(PDF) from the same spec: example trial (path + tip trace, |f|(t) with segments), score traces, ROC curves at
the ROC times, AUC(t), the five sensitivity profiles (Fig. 3.2–3.17 of the thesis)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from models.evaluation import SE_TARGET
from models.report.study import Study, TaskStudy

MM = 1e3
COLOURS = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#17becf"]
LABEL_COLOURS = {1: "#d62728", -1: "#1f77b4"}
LABEL_NAMES = {1: "intentional", -1: "unintentional"}


@dataclass
class Trace:
    x: np.ndarray
    y: np.ndarray
    name: str = ""
    color: str | None = None
    dash: bool = False
    markers: bool = False


@dataclass
class Panel:
    title: str
    xlabel: str
    ylabel: str
    traces: list[Trace] = field(default_factory=list)
    spans: list[tuple[float, float, str]] = field(default_factory=list)  # x0, x1, colour
    circles: list[tuple[float, float, float, str]] = field(default_factory=list)  # cx, cy, r, colour
    equal_aspect: bool = False
    ylim: tuple[float, float] | None = None


@dataclass
class Figure:
    key: str
    title: str
    section: str
    panels: list[Panel]
    ncols: int = 2
    caption: str = ""  # under the figure (HTML and PDF), e.g. the segment counts over time


def _tube_edges(path: np.ndarray, r: float) -> tuple[np.ndarray, np.ndarray]:
    d = np.gradient(path, axis=0)
    n = np.c_[-d[:, 1], d[:, 0]] / np.maximum(np.linalg.norm(d, axis=1), 1e-12)[:, None]
    return path + r * n, path - r * n


def example_trial_figure(task: TaskStudy) -> Figure | None:
    ex = task.example_trial
    if ex is None:
        return None
    g = ex.geometry
    geo = Panel(f"trial {ex.trial_id}: tip trace", "x mm", "y mm", equal_aspect=True)
    if "path" in g:
        path = np.asarray(g["path"], float)
        geo.traces.append(Trace(path[:, 0] * MM, path[:, 1] * MM, "path", "#444444", dash=True))
        if g.get("tube_radius"):
            for i, e in enumerate(_tube_edges(path, float(g["tube_radius"]))):
                geo.traces.append(Trace(e[:, 0] * MM, e[:, 1] * MM, "tube" if i == 0 else "", "#aaaaaa"))
        for c in g.get("obstacles", []):
            geo.circles.append((c[0] * MM, c[1] * MM, float(g.get("obstacle_radius", 0)) * MM, "#ff7f0e"))
    if "targets" in g:
        tg = np.asarray(g["targets"], float)
        cx, cy = g.get("centre", [0.0, 0.0])
        geo.traces.append(Trace(np.array([cx]) * MM, np.array([cy]) * MM, "centre", "#444444", markers=True))
        geo.traces.append(Trace(tg[:, 0] * MM, tg[:, 1] * MM, "targets", "#2ca02c", markers=True))
        for w in g.get("walls", []):
            a, b, helpful = np.asarray(w["a"], float), np.asarray(w["b"], float), bool(w["helpful"])
            geo.traces.append(
                Trace(
                    np.array([a[0], b[0]]) * MM,
                    np.array([a[1], b[1]]) * MM,
                    "helpful wall" if helpful else "not-helpful wall",
                    "#2ca02c" if helpful else "#d62728",
                    dash=helpful,
                )
            )
    geo.traces.append(Trace(ex.x * MM, ex.y * MM, "tip", "#1f77b4"))
    force = Panel(
        "|f|(t) with segments (red intentional, blue unintentional)",
        "t s",
        "|f| N",
        [Trace(ex.t, ex.force, "|f|", "#000000")],
        spans=[(a, b, LABEL_COLOURS.get(int(lab), "#888888")) for a, b, lab in ex.segments],
    )
    return Figure(
        f"{task.task_kind}_example_trial", f"{task.title}: example trial", f"{task.task_kind}-example", [geo, force]
    )


def score_trace_figure(task: TaskStudy) -> Figure | None:
    if not task.score_traces:
        return None
    names = list(dict.fromkeys(s.classifier for s in task.score_traces))
    panels = []
    for n in names:
        p = Panel(n, "t since violation start s", "score")
        for s in task.score_traces:
            if s.classifier == n:
                p.traces.append(
                    Trace(
                        s.times,
                        s.scores,
                        f"{LABEL_NAMES.get(s.label, s.label)} ({s.segment})",
                        LABEL_COLOURS.get(s.label),
                    )
                )
        panels.append(p)
    return Figure(
        f"{task.task_kind}_score_traces",
        f"{task.title}: score over time, one segment of each class",
        f"{task.task_kind}-scores",
        panels,
    )


def roc_figure(task: TaskStudy) -> Figure:
    times = sorted({t for e in task.evaluations for t in e.roc})
    panels = []
    for t in times:
        p = Panel(f"ROC at {t * 1000:g} ms", "1 − Sp", "Se", ylim=(0, 1.02))
        p.traces.append(Trace(np.array([0, 1]), np.array([0, 1]), "chance", "#bbbbbb", dash=True))
        for i, e in enumerate(task.evaluations):
            if t in e.roc:  # one legend entry per classifier; the AUC at each time is in the table beside
                fpr, tpr, _ = e.roc[t]
                p.traces.append(Trace(fpr, tpr, e.name, COLOURS[i % len(COLOURS)]))
        panels.append(p)
    return Figure(f"{task.task_kind}_roc", f"{task.title}: ROC curves", f"{task.task_kind}-roc", panels, ncols=3)


def auc_figure(task: TaskStudy) -> Figure:
    p = Panel("AUC over time", "t since violation start s", "AUC", ylim=(0, 1.02))
    for i, e in enumerate(task.evaluations):
        p.traces.append(Trace(e.times, e.auc, e.name, COLOURS[i % len(COLOURS)]))
    return Figure(f"{task.task_kind}_auc", f"{task.title}: AUC(t)", f"{task.task_kind}-auc", [p], ncols=1)


def sensitivity_figure(task: TaskStudy) -> Figure:
    panels = []
    for e in task.evaluations:
        p = Panel(f"{e.name}: Se(t) at fixed Sp", "t since violation start s", "Se", ylim=(0, 1.02))
        for i, level in enumerate(e.levels):
            p.traces.append(Trace(e.times, e.sensitivity[i], f"Sp ≥ {100 * level:g} %", COLOURS[i % len(COLOURS)]))
        p.traces.append(Trace(e.times[[0, -1]], np.array([SE_TARGET, SE_TARGET]), "Se = 90 %", "#888888", dash=True))
        panels.append(p)
    return Figure(
        f"{task.task_kind}_sensitivity", f"{task.title}: sensitivity profiles", f"{task.task_kind}-sensitivity", panels
    )


COUNT_TIMES = (0.1, 0.25, 0.5, 1.0, 2.0)


def counts_caption(task: TaskStudy) -> str:
    """Segments of each class still in contact at the ROC times (the survival counts of the validation set),
    or the validation totals when the study has no contact durations."""
    s = (task.analysis or {}).get("survival")
    if not s or not s.get("times"):
        e = task.evaluations[0] if task.evaluations else None
        return (
            ""
            if e is None
            else f"Validation segments: {e.n_pos} intentional, {e.n_neg} unintentional "
            "(an ended segment keeps its final score in the thesis convention)."
        )
    times = np.asarray(s["times"], float)
    idx = [int(np.argmin(np.abs(times - t))) for t in COUNT_TIMES]
    at = " / ".join(f"{times[j]:g}" for j in idx)
    n_i = " / ".join(str(s["n_intentional"][j]) for j in idx)
    n_u = " / ".join(str(s["n_unintentional"][j]) for j in idx)
    return (
        f"Segments still in contact at t = {at} s: intentional {n_i}; unintentional {n_u} "
        f"(of {s['n_intentional'][0]} and {s['n_unintentional'][0]} at the first time)."
    )


def all_figures(study: Study) -> list[Figure]:
    out = []
    for task in study.tasks:
        caption = counts_caption(task)
        for f in (
            example_trial_figure(task),
            score_trace_figure(task),
            roc_figure(task),
            auc_figure(task),
            sensitivity_figure(task),
        ):
            if f is not None:
                if f.key.endswith(("_roc", "_auc", "_sensitivity")):
                    f.caption = caption
                out.append(f)
    return out

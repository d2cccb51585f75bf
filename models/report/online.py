"""The report's sections on the conventions (TaskStudy.analysis, built by models.evaluation.summary.analyse_heldout):
the conventions in one sentence each, survival curves, the online trigger at held-out operating points (Γ from
one half of the validation subjects, figures on the other half, and the reverse) with cluster-bootstrap
intervals, the in-sample diagnostic beside it, the active convention with its counts, paired comparisons, the
verdicts against the two simple rules and the thesis's findings.  CSV columns stay numeric (value, lo, hi)."""

from __future__ import annotations

import numpy as np

from models.report.figures import COLOURS, LABEL_COLOURS, Figure, Panel, Trace, counts_caption
from models.report.study import TaskStudy
from models.report.table import Table

LEVEL = 0.9
BASELINES = ("baseline", "contact time")


def _n(x):
    return "" if x is None else x


def heldout_rows(task: TaskStudy, against: str = "labels") -> dict:
    """The held-out figure rows of a task, indexed by (who, figure, level, at)."""
    h = (task.analysis.get("heldout") or {}).get(against) or {}
    return {(r["who"], r["figure"], r["level"], r["at"]): r for r in h.get("rows", [])}


def _names(task: TaskStudy) -> list[str]:
    return [a["name"] for a in task.analysis.get("active", [])]


def conventions_table(task: TaskStudy) -> Table:
    a = task.analysis
    b = ((a.get("heldout") or {}).get("labels") or {}).get("settings", {}).get("bootstrap", {})
    rows = [[k, v] for k, v in a.get("conventions", {}).items()]
    rows.append(["operating points", a.get("protocol", "")])
    rows.append(
        [
            "intervals",
            f"95 % percentile intervals of a cluster bootstrap over subjects, calibration and test subjects "
            f"resampled apart (B = {b.get('B')}, seed {b.get('seed')}); a verdict needs the whole interval on one "
            "side of 0",
        ]
    )
    return Table(
        f"{task.task_kind}_conventions",
        f"{task.title} — what the figures mean",
        ["convention", "meaning"],
        rows,
        f"{task.task_kind}-conventions",
    )


def _triple(r: dict | None) -> list:
    r = r or {}
    return [_n(r.get("value")), _n(r.get("lo")), _n(r.get("hi"))]


def trigger_table(task: TaskStudy, against: str = "labels") -> Table:
    ix = heldout_rows(task, against)
    insample = {tr["name"]: tr for tr in task.analysis.get("insample", [])}
    rows = []
    for n in _names(task):
        for i, lv in enumerate(
            (task.analysis.get("heldout") or {}).get(against, {}).get("settings", {}).get("levels", [])
        ):
            ins = insample.get(n, {}).get("false_alarm", [None] * (i + 1))[i]
            rows.append(
                [n, lv, 1 - lv]
                + _triple(ix.get((n, "false_alarm", lv, None)))
                + [_n(ins)]
                + _triple(ix.get((n, "latency_median", lv, None)))
                + _triple(ix.get((n, "latency_rmst", lv, None)))
                + _triple(ix.get((n, "se", lv, 0.5)))
                + _triple(ix.get((n, "before_peak", lv, None)))
                + [_n((ix.get((n, "tmin", lv, None)) or {}).get("value"))]
            )
    what = "the automatic labels" if against == "labels" else "the recorded intent"
    return Table(
        f"{task.task_kind}_trigger" + ("" if against == "labels" else "_truth"),
        f"{task.title} — online trigger at held-out operating points, against {what}: realised false-alarm share "
        "(nominal 1 − Sp; in-sample = Γ chosen on the scored segments, a diagnostic), detection latency "
        "(Kaplan–Meier, capped at 4 s), Se at 0.5 s, share detected before the own penetration peak, t_min",
        [
            "classifier",
            "Sp level",
            "nominal false alarms",
            "false alarms",
            "fa lo",
            "fa hi",
            "in-sample false alarms",
            "median latency s",
            "median lo",
            "median hi",
            "restricted mean latency s",
            "rmst lo",
            "rmst hi",
            "Se at 0.5 s",
            "se lo",
            "se hi",
            "before own peak",
            "bp lo",
            "bp hi",
            "t_min s (4 = never)",
        ],
        rows,
        f"{task.task_kind}-trigger",
    )


def active_table(task: TaskStudy) -> Table:
    ix = heldout_rows(task)
    rows = []
    for a in task.analysis.get("active", []):
        times = np.asarray(a["times"])
        for t in (0.1, 0.25, 0.5, 1.0, 2.0):
            j = int(np.argmin(np.abs(times - t)))
            r = ix.get((a["name"], "auc", None, t), {})
            rows.append([a["name"], t, _n(a["auc"][j]), _n(r.get("lo")), _n(r.get("hi")), a["n_pos"][j], a["n_neg"][j]])
    return Table(
        f"{task.task_kind}_active_auc",
        f"{task.title} — AUC over the segments still in contact (empty = "
        f"too few: under {task.analysis.get('active', [{}])[0].get('min_active', 10)} of a class)",
        ["classifier", "t s", "AUC", "lo", "hi", "intentional in contact", "unintentional in contact"],
        rows,
        f"{task.task_kind}-active",
    )


def comparisons_table(task: TaskStudy) -> Table:
    rows = []
    for (who, fig, lv, at), r in heldout_rows(task).items():
        if "|" in who:
            a, b = who.split("|")
            rows.append([a, b, fig, _n(lv), _n(at)] + _triple(r))
    return Table(
        f"{task.task_kind}_comparisons",
        f"{task.title} — paired differences a − b at held-out operating points (Sp 90 %) and of the active AUC",
        ["a", "b", "figure", "Sp level", "t s", "a − b", "lo", "hi"],
        rows,
        f"{task.task_kind}-comparisons",
    )


def flags_table(task: TaskStudy) -> Table:
    rows = []
    for f in task.analysis.get("verdicts", []):
        v = [f["against"].get(b) for b in BASELINES]
        rows.append(
            [f["recogniser"], LEVEL]
            + [x["verdict"] if x else "" for x in v]
            + ["beats both" if f["beats_both"] else "flagged: does not beat both"]
        )
    return Table(
        f"{task.task_kind}_baseline_flags",
        f"{task.title} — every classifier against the two simple rules (restricted mean detection latency at "
        "Sp 90 %, held-out operating points, paired)",
        ["classifier", "Sp level", "vs force now", "vs contact time so far", "verdict"],
        rows,
        f"{task.task_kind}-comparisons",
    )


def analysis_findings_table(task: TaskStudy) -> Table:
    ix = heldout_rows(task)
    rows = []
    for n in _names(task):
        r = ix.get((n, "auc_gain", None, None)) or {}
        lo, hi = r.get("lo"), r.get("hi")
        status = "undecided" if lo is None or hi is None else "holds" if lo > 0 else "fails" if hi < 0 else "undecided"
        rows.append([f"{n}: AUC grows with time (active AUC 0.25 s − 0.1 s > 0)", *_triple(r), status])
    rows.append(["a higher Sp delays the profile (Γ grows with Sp)", "", "", "", "by construction"])
    return Table(
        f"{task.task_kind}_findings",
        f"{task.title} — the thesis's qualitative findings on this run (holds / fails / undecided from the intervals)",
        ["finding", "value", "lo", "hi", "status"],
        rows,
        f"{task.task_kind}-findings",
    )


def survival_table(task: TaskStudy) -> Table:
    s = task.analysis.get("survival", {})
    rows = [
        [t, a, b, c, d]
        for t, a, b, c, d in zip(
            s.get("times", []),
            s.get("intentional", []),
            s.get("unintentional", []),
            s.get("n_intentional", []),
            s.get("n_unintentional", []),
        )
    ]
    return Table(
        f"{task.task_kind}_curve_survival",
        "Share of each class still in contact",
        ["t s", "intentional", "unintentional", "n intentional", "n unintentional"],
        rows,
        f"{task.task_kind}-survival",
    )


def online_tables(task: TaskStudy) -> list[Table]:
    if not task.analysis:
        return []
    out = [conventions_table(task)]
    if task.analysis.get("heldout"):
        out.append(trigger_table(task))
        if "truth" in task.analysis["heldout"]:
            out.append(trigger_table(task, "truth"))
    out += [active_table(task)]
    if task.analysis.get("heldout"):
        out += [flags_table(task), comparisons_table(task), analysis_findings_table(task)]
    return out


def _se_panels(task: TaskStudy) -> list[Panel]:
    h = (task.analysis.get("heldout") or {}).get("labels")
    if not h:
        return []
    c = h["curves"]
    t, ceiling, levels = np.asarray(c["times"]), np.asarray(c["ceiling"]), h["settings"]["levels"]
    ix = heldout_rows(task)
    out = []
    for name, se in c["se"].items():
        p = Panel(
            f"{name}: share of intentional segments flagged by t", "t since violation start s", "Se(t)", ylim=(0, 1.02)
        )
        p.traces.append(Trace(t, ceiling, "ceiling: still in contact", "#7f7f7f", dash=True))
        for i, lv in enumerate(levels):
            fa = (ix.get((name, "false_alarm", lv, None)) or {}).get("value")
            tail = "" if fa is None else f" (false alarms {100 * fa:.1f} % held out)"
            p.traces.append(Trace(t, np.asarray(se[i]), f"Sp ≥ {100 * lv:g} %{tail}", COLOURS[i % len(COLOURS)]))
        out.append(p)
    return out


def online_figures(task: TaskStudy) -> list[Figure]:
    a = task.analysis
    if not a:
        return []
    s = a["survival"]
    t = np.asarray(s["times"])
    surv = Panel(
        "share still in contact",
        "t since violation start s",
        "share",
        ylim=(0, 1.02),
        traces=[
            Trace(t, np.asarray(s["intentional"]), "intentional", LABEL_COLOURS[1]),
            Trace(t, np.asarray(s["unintentional"]), "unintentional", LABEL_COLOURS[-1]),
        ],
    )
    auc = Panel(
        "AUC of the segments still in contact (gaps: too few)", "t since violation start s", "AUC", ylim=(0, 1.02)
    )
    for i, e in enumerate(a["active"]):
        y = np.array([np.nan if v is None else v for v in e["auc"]], float)
        auc.traces.append(Trace(np.asarray(e["times"]), y, e["name"], COLOURS[i % len(COLOURS)]))
    k, caption = task.task_kind, counts_caption(task)
    out = [
        Figure(
            f"{k}_survival",
            f"{task.title}: survival curves and the active convention",
            f"{k}-survival",
            [surv, auc],
            caption=caption,
        )
    ]
    se = _se_panels(task)
    if se:
        out.append(
            Figure(
                f"{k}_trigger",
                f"{task.title}: online trigger at held-out operating points, Se(t) beside the ceiling",
                f"{k}-trigger",
                se,
                caption=caption,
            )
        )
    return out

"""The report's sections on the three conventions (TaskStudy.analysis, built by
backend.analysis.reports.conventions_analysis): the conventions in one sentence each, survival curves,
the trigger convention with cluster-bootstrap intervals, the active convention with its counts, paired
comparisons, the baseline flags and the findings.  CSV columns stay numeric (value, lo, hi)."""

from __future__ import annotations

import numpy as np

from models.report.figures import COLOURS, LABEL_COLOURS, Figure, Panel, Trace, counts_caption
from models.report.study import TaskStudy
from models.report.table import Table

MM = 1e3


def _n(x):
    return "" if x is None else x


def _boot(task: TaskStudy) -> dict:
    rows = (task.analysis.get("bootstrap") or {}).get("rows", [])
    return {(r["who"], r["figure"], r["at"]): r for r in rows}


def conventions_table(task: TaskStudy) -> Table:
    conv = task.analysis.get("conventions", {})
    b = task.analysis.get("bootstrap") or {}
    rows = [[k, v] for k, v in conv.items()]
    rows.append(
        [
            "intervals",
            f"95 % percentile intervals of a cluster bootstrap over subjects (B = {b.get('B')}, "
            f"seed {b.get('seed')}); a verdict needs the whole interval on one side of 0",
        ]
    )
    return Table(
        f"{task.task_kind}_conventions",
        f"{task.title} — what the figures mean",
        ["convention", "meaning"],
        rows,
        f"{task.task_kind}-conventions",
    )


def trigger_table(task: TaskStudy) -> Table:
    ix = _boot(task)
    rows = []
    for tr in task.analysis.get("trigger", []):
        n = tr["name"]
        for i, lv in enumerate(tr["levels"]):
            t, fa, lat = ix.get((n, "tmin", lv), {}), ix.get((n, "false_alarm", lv), {}), ix.get((n, "latency", lv), {})
            pen = tr["penetration"][i]
            rows.append(
                [
                    n,
                    lv,
                    _n(tr["tmin"][i]),
                    _n(t.get("lo")),
                    _n(t.get("hi")),
                    "" if pen is None else round(pen * MM, 4),
                    tr["false_alarm"][i],
                    _n(fa.get("lo")),
                    _n(fa.get("hi")),
                    _n(tr["latency_median"][i]),
                    _n(lat.get("lo")),
                    _n(lat.get("hi")),
                    _n(tr["latency_p90"][i]),
                    _n(tr["thresholds"][i]),
                ]
            )
    return Table(
        f"{task.task_kind}_trigger",
        f"{task.title} — online trigger: t_min (Se > 90 %), false alarms, "
        "detection latency (empty t_min = never; interval bounds at the grid end = censored)",
        [
            "classifier",
            "Sp level",
            "t_min s",
            "t_min lo",
            "t_min hi",
            "penetration mm at t_min",
            "false-alarm share",
            "fa lo",
            "fa hi",
            "median latency s",
            "latency lo",
            "latency hi",
            "p90 latency s",
            "Γ",
        ],
        rows,
        f"{task.task_kind}-trigger",
    )


def active_table(task: TaskStudy) -> Table:
    ix = _boot(task)
    rows = []
    for a in task.analysis.get("active", []):
        times = np.asarray(a["times"])
        for t in (0.1, 0.25, 0.5, 1.0, 2.0):
            j = int(np.argmin(np.abs(times - t)))
            r = ix.get((a["name"], "auc", t), {})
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
    rows = [
        [c["a"], c["b"], c["figure"], c["at"], _n(c["value"]), _n(c["lo"]), _n(c["hi"]), c["verdict"]]
        for c in task.analysis.get("comparisons", [])
    ]
    return Table(
        f"{task.task_kind}_comparisons",
        f"{task.title} — paired comparisons a − b (t_min: trigger; AUC: active), verdict from the bootstrap interval",
        ["a", "b", "figure", "at", "a − b", "lo", "hi", "verdict"],
        rows,
        f"{task.task_kind}-comparisons",
    )


def flags_table(task: TaskStudy) -> Table:
    rows = [
        [
            f["classifier"],
            f["sp_level"],
            f["against"].get("baseline", ""),
            f["against"].get("contact time", ""),
            "flagged: does not beat both" if f["flagged"] else "beats both",
        ]
        for f in task.analysis.get("flags", [])
    ]
    return Table(
        f"{task.task_kind}_baseline_flags",
        f"{task.title} — every classifier against the two trivial baselines (t_min at Sp 90 %, trigger)",
        ["classifier", "Sp level", "vs force now", "vs contact time so far", "verdict"],
        rows,
        f"{task.task_kind}-comparisons",
    )


def analysis_findings_table(task: TaskStudy) -> Table:
    rows = [
        [f["finding"], _n(f.get("value")), _n(f.get("lo")), _n(f.get("hi")), f.get("detail", ""), f["status"]]
        for f in task.analysis.get("findings", [])
    ]
    return Table(
        f"{task.task_kind}_findings",
        f"{task.title} — the thesis's qualitative findings on this run (holds / fails / undecided from the intervals)",
        ["finding", "value", "lo", "hi", "detail", "status"],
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
    return [
        conventions_table(task),
        trigger_table(task),
        active_table(task),
        flags_table(task),
        comparisons_table(task),
        analysis_findings_table(task),
    ]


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
    se = []
    for tr in a["trigger"]:
        p = Panel(
            f"{tr['name']}: share of intentional segments flagged by t",
            "t since violation start s",
            "Se(t)",
            ylim=(0, 1.02),
        )
        for i, lv in enumerate(tr["levels"]):
            p.traces.append(
                Trace(
                    np.asarray(tr["times"]),
                    np.asarray(tr["sensitivity"][i]),
                    f"Sp ≥ {100 * lv:g} % (false alarms {100 * tr['false_alarm'][i]:.1f} %)",
                    COLOURS[i % len(COLOURS)],
                )
            )
        se.append(p)
    k, caption = task.task_kind, counts_caption(task)
    return [
        Figure(
            f"{k}_survival",
            f"{task.title}: survival curves and the active convention",
            f"{k}-survival",
            [surv, auc],
            caption=caption,
        ),
        Figure(
            f"{k}_trigger",
            f"{task.title}: online trigger, Se(t) at event-level Sp",
            f"{k}-trigger",
            se,
            caption=caption,
        ),
    ]

"""The report's tables per task kind as plain rows (one source for HTML, PDF and CSV).

APP/ATP (Tables 3.1, 3.5), dataset sizes, AUC at the ROC times, labeller agreement, confusion matrices and
the thesis's qualitative findings; `all_tables` gathers them with the t_min and headline tables
(models/report/tmin_tables.py).  The Table type and cell formatting: models/report/table.py; the curves:
models/report/curves.py; reproducibility: models/report/repro.py.
"""

from __future__ import annotations

from typing import Any

from models import thesis
from models.report.study import Study, TaskStudy
from models.report.table import MM, Table, csv_num, pct
from models.report.tmin_tables import headline_table, thesis_table, tmin_table


def app_atp_table(task: TaskStudy) -> Table:
    ref_app, ref_atp = thesis.APP_ATP.get(task.task_kind, (float("nan"), float("nan")))
    return Table(
        f"{task.task_kind}_app_atp",
        f"{task.title} — average penetration peak and time peak (cf. thesis Table "
        f"{thesis.APP_TABLES.get(task.task_kind, '?')})",
        ["quantity", "this run", "thesis (human)"],
        [["APP mm", f"{task.app * MM:.3f}", f"{ref_app * MM:.2f}"], ["ATP s", f"{task.atp:.3f}", f"{ref_atp:.2f}"]],
        f"{task.task_kind}-app",
        ["quantity", "this_run", "thesis"],
        [["APP_mm", csv_num(task.app * MM), csv_num(ref_app * MM)], ["ATP_s", csv_num(task.atp), csv_num(ref_atp)]],
    )


def dataset_table(task: TaskStudy) -> Table:
    sizes = task.dataset.get("sizes", {})
    rows: list[list[Any]] = []
    for part in ("train", "validation"):
        s = sizes.get(part, {})
        n_i, n_u = int(s.get("intentional", 0)), int(s.get("unintentional", 0))
        rows.append([part, n_i, n_u, n_i + n_u])
    rows.append(["total", rows[0][1] + rows[1][1], rows[0][2] + rows[1][2], rows[0][3] + rows[1][3]])
    return Table(
        f"{task.task_kind}_dataset",
        f"{task.title} — dataset sizes (segments)",
        ["part", "intentional", "unintentional", "total"],
        rows,
        f"{task.task_kind}-dataset",
    )


def auc_table(task: TaskStudy) -> Table:
    times = sorted({t for e in task.evaluations for t in e.roc})
    rows = []
    for e in task.evaluations:
        row = [e.name]
        for t in times:
            j = int(abs(e.times - t).argmin())
            row.append(f"{e.auc[j]:.3f}")
        rows.append(row)
    return Table(
        f"{task.task_kind}_auc",
        f"{task.title} — AUC at the ROC times",
        ["classifier"] + [f"AUC @ {t:g} s" for t in times],
        rows,
        f"{task.task_kind}-roc",
    )


def labeller_table(task: TaskStudy) -> Table:
    a = task.labeller
    data = (
        [["n", a["n"]], ["accuracy", csv_num(a["accuracy"])], ["kappa", csv_num(a["kappa"])]]
        + [
            [f"truth_{t}_label_{lab}", a["confusion"][i][j]]
            for i, t in enumerate((-1, 1))
            for j, lab in enumerate((-1, 1))
        ]
        if a and a.get("n")
        else [["n", 0]]
    )
    if not a or not a.get("n"):
        rows: list[list[Any]] = [
            ["segments with ground truth", 0],
            ["agreement", "no ground truth (no virtual subjects)"],
        ]
    else:
        cm = a["confusion"]
        rows = [
            ["segments with ground truth", f"{a['n']}"],
            ["agreement", f"{100 * a['accuracy']:.1f} %"],
            ["Cohen's kappa", f"{a['kappa']:.3f}"],
            ["truth −1 → label −1 / +1", f"{cm[0][0]} / {cm[0][1]}"],
            ["truth +1 → label −1 / +1", f"{cm[1][0]} / {cm[1][1]}"],
        ]
    return Table(
        f"{task.task_kind}_labeller",
        f"{task.title} — automatic labels against ground truth",
        ["quantity", "value"],
        rows,
        f"{task.task_kind}-labeller",
        ["quantity", "value"],
        data,
    )


def confusion_table(task: TaskStudy) -> Table:
    rows = [
        [
            c["classifier"],
            f"{c['t']:g}",
            pct(c["sp_level"]),
            f"{c['threshold']:.4g}",
            c["matrix"][0][0],
            c["matrix"][0][1],
            c["matrix"][1][0],
            c["matrix"][1][1],
        ]
        for c in task.confusion
    ]
    data = [
        [
            c["classifier"],
            csv_num(c["t"]),
            c["sp_level"],
            csv_num(c["threshold"], 9),
            c["matrix"][0][0],
            c["matrix"][0][1],
            c["matrix"][1][0],
            c["matrix"][1][1],
        ]
        for c in task.confusion
    ]
    return Table(
        f"{task.task_kind}_confusion",
        f"{task.title} — confusion matrices (intentional iff score > Γ)",
        ["classifier", "t s", "Sp level", "Γ", "TN", "FP", "FN", "TP"],
        rows,
        f"{task.task_kind}-confusion",
        ["classifier", "t_s", "sp_level", "threshold", "TN", "FP", "FN", "TP"],
        data,
    )


def findings_table(task: TaskStudy) -> Table:
    """The thesis's qualitative findings (listed in docs/results.md) checked on this run: yes / no per row."""
    by = {e.name: e for e in task.evaluations}
    rows = []

    def auc_at(e, t):
        return float(e.auc[int(abs(e.times - t).argmin())])

    for e in task.evaluations:
        a0, a1 = auc_at(e, 0.1), auc_at(e, 1.0)
        rows.append(
            [f"{e.name}: AUC grows with time (AUC 0.1 s → 1 s)", f"{a0:.3f} → {a1:.3f}", "yes" if a1 > a0 else "no"]
        )
    for e in task.evaluations:  # nested thresholds: it cannot fail, so it is no evidence
        ts = [r.t if r.reached else float("inf") for r in e.tmin]
        rows.append(
            [
                f"{e.name}: a higher Sp delays the profile (t_min non-decreasing in Sp)",
                ", ".join("never" if t == float("inf") else f"{t:.3f}" for t in ts),
                "by construction",
            ]
        )
    if all(n in by for n in ("StNN", "HMM", "SpNN")):
        i = list(by["HMM"].levels).index(0.9) if 0.9 in by["HMM"].levels else 0

        def t90(n):
            r = by[n].tmin[i]
            return r.t if r.reached else float("inf")

        order = sorted(("StNN", "HMM", "SpNN"), key=t90)
        rows.append(
            [
                "fastest at Sp 90 %: StNN, then HMM, then SpNN (thesis)",
                " < ".join(order),
                "yes" if order == ["StNN", "HMM", "SpNN"] else "no",
            ]
        )
    return Table(
        f"{task.task_kind}_findings",
        f"{task.title} — the thesis's qualitative findings on this run",
        ["finding", "this run", "holds"],
        rows,
        f"{task.task_kind}-findings",
    )


def all_tables(study: Study) -> list[Table]:
    """Every table but the reproducibility ones (models.report.repro)."""
    out = [headline_table(study), thesis_table(study)]
    for task in study.tasks:
        out += [dataset_table(task), app_atp_table(task)]
        out += [tmin_table(task, e) for e in task.evaluations]
        out += [auc_table(task), confusion_table(task), labeller_table(task)]
        if not task.analysis:  # else the findings come with the intervals (models.report.online)
            out.append(findings_table(task))
    return out

"""The report's tables and curves as plain rows (one source for HTML, PDF and CSV).

Tables: t_min per classifier in the format of Tables 3.2–3.8 (this run beside the thesis's human data),
APP/ATP (Tables 3.1, 3.5), dataset sizes, AUC at the ROC times, labeller agreement, confusion matrices,
reproducibility, and the headline table (t_min per classifier and Sp level).  Curves: AUC(t), the five
sensitivity profiles, ROC curves, score traces and the example trial, in long CSV format.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from typing import Any

from models import thesis
from models.report.study import Study, TaskStudy

MM = 1e3


@dataclass
class Table:
    key: str  # file stem of its CSV, e.g. "path_tmin_hmm"
    title: str
    header: list[str]
    rows: list[list]
    section: str  # HTML section id it belongs to
    csv_header: list[str] | None = None  # the CSV's own numeric columns (value, flag …), when the display
    csv_rows: list[list] | None = None  # rows hold formatted text ("0.350* (0.66)", "80 %")

    def to_csv(self) -> str:
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(self.csv_header if self.csv_header is not None else self.header)
        w.writerows(
            ["" if c is None else c for c in r] for r in (self.csv_rows if self.csv_rows is not None else self.rows)
        )
        return buf.getvalue()


def display(c) -> str:
    """A cell as shown in the HTML and the PDF: floats to 4 significant digits, None empty."""
    if c is None:
        return ""
    if isinstance(c, float):
        return f"{c:.4g}"
    return str(c)


def _num(x, digits: int = 6):
    """A CSV number (rounded, no formatting) or None (empty) when missing / not finite."""
    if x is None:
        return None
    x = float(x)
    return round(x, digits) if x == x and abs(x) != float("inf") else None


def _tmin_csv(task_kind: str, sp_level: float, name: str, source: str, r) -> list:
    """One long-format CSV row of a t_min result: numbers and 0/1 flags only."""
    se = getattr(r, "se", None)
    reached = getattr(r, "reached", se is None)
    return [
        task_kind,
        sp_level,
        name,
        source,
        _num(r.t, 4),
        _num(r.penetration * MM, 4),
        _num(se, 4),
        int(bool(reached)),
        int(bool(r.marked)),
    ]


TMIN_CSV = ["task", "sp_level", "classifier", "source", "t_s", "penetration_mm", "se", "reached", "marked"]


def _pct(x: float) -> str:
    return f"{100 * x:g} %"


def tmin_table(task: TaskStudy, evaluation) -> Table:
    """Tables 3.2–3.8: for each Sp level, t_min and the penetration then; thesis reference columns."""
    num = thesis.TABLE_NUMBERS.get((task.task_kind, evaluation.name), None)
    ref_title = f" (cf. thesis Table {num})" if num else ""
    header = [
        "Sp level",
        "t_min s (this run)",
        "penetration mm (this run)",
        "Se at t_min",
        "before ATP",
        "thesis t s (human)",
        "thesis mm (human)",
    ]
    rows, data = [], []
    for r in evaluation.tmin:
        ref = thesis.reference_row(task.task_kind, evaluation.name, r.sp_level)
        data.append(
            _tmin_csv(task.task_kind, r.sp_level, evaluation.name, "this run", r)
            + [
                int(r.before_atp) if r.reached and r.before_atp is not None else None,
                _num(ref.t, 4) if ref else None,
                _num(ref.penetration * MM, 4) if ref else None,
                int(ref.marked) if ref else None,
            ]
        )
        pen = f"{r.penetration * MM:.3f}" + ("*" if r.marked else "")
        rows.append(
            [
                _pct(r.sp_level),
                r.label(),
                pen,
                f"{100 * r.se:.1f} %",
                "—" if r.before_atp is None or not r.reached else ("yes" if r.before_atp else "no"),
                ref.label() if ref else "—",
                (f"{ref.penetration * MM:.3g}" + ("*" if ref.marked else "")) if ref else "—",
            ]
        )
    return Table(
        f"{task.task_kind}_tmin_{evaluation.name.lower()}",
        f"{task.title} — {evaluation.name}: time and penetration at Se > 90 %{ref_title}",
        header,
        rows,
        f"{task.task_kind}-tmin",
        TMIN_CSV + ["before_atp", "thesis_t_s", "thesis_penetration_mm", "thesis_marked"],
        data,
    )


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
        [["APP_mm", _num(task.app * MM), _num(ref_app * MM)], ["ATP_s", _num(task.atp), _num(ref_atp)]],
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
        [["n", a["n"]], ["accuracy", _num(a["accuracy"])], ["kappa", _num(a["kappa"])]]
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
            _pct(c["sp_level"]),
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
            _num(c["t"]),
            c["sp_level"],
            _num(c["threshold"], 9),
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
    """The thesis's qualitative findings (4-thesis-results.md) checked on this run: yes / no per row."""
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


def headline_table(study: Study) -> Table:
    """t_min (penetration) per classifier and Sp level for both task kinds, beside the thesis."""
    header, rows = ["task", "Sp level"], []
    names = []
    for task in study.tasks:
        for e in task.evaluations:
            if e.name not in names:
                names.append(e.name)
    has_ref = {
        n: any(thesis.reference_row(t.task_kind, n, lv) for t in study.tasks for lv in thesis.SP_LEVELS) for n in names
    }
    for n in names:
        header += [f"{n} s (mm)"] + ([f"{n} thesis s (mm)"] if has_ref[n] else [])
    data = []
    for task in study.tasks:
        by_name = {e.name: e for e in task.evaluations}
        for i, level in enumerate(thesis.SP_LEVELS):
            row = [task.task_kind, _pct(level)]
            for n in names:
                found = by_name.get(n)
                r = found.tmin[i] if found is not None and i < len(found.tmin) else None
                row.append(f"{r.label()} ({r.penetration * MM:.2f})" if r else "—")
                if r:
                    data.append(_tmin_csv(task.task_kind, level, n, "this run", r))
                if has_ref[n]:
                    ref = thesis.reference_row(task.task_kind, n, level)
                    row.append(f"{ref.label()} ({ref.penetration * MM:.2f})" if ref else "—")
                    if ref:
                        data.append(_tmin_csv(task.task_kind, level, n, "thesis", ref))
            rows.append(row)
    return Table(
        "headline_tmin",
        "Headline: t_min at Se > 90 % per classifier and Sp level (* = not met)",
        header,
        rows,
        "headline",
        TMIN_CSV,
        data,
    )


def all_tables(study: Study) -> list[Table]:
    """Every table but the reproducibility ones (models.report.repro)."""
    out = [headline_table(study)]
    for task in study.tasks:
        out += [dataset_table(task), app_atp_table(task)]
        out += [tmin_table(task, e) for e in task.evaluations]
        out += [auc_table(task), confusion_table(task), labeller_table(task)]
        if not task.analysis:  # else the findings come with the intervals (models.report.online)
            out.append(findings_table(task))
    return out


def curve_tables(study: Study) -> list[Table]:
    """Every curve as a long-format CSV table."""
    out = []
    for task in study.tasks:
        k = task.task_kind
        out.append(
            Table(
                f"{k}_curve_auc",
                "AUC(t)",
                ["classifier", "t s", "auc"],
                [[e.name, f"{t:.3f}", f"{a:.6f}"] for e in task.evaluations for t, a in zip(e.times, e.auc)],
                f"{k}-auc",
            )
        )
        out.append(
            Table(
                f"{k}_curve_sensitivity",
                "Sensitivity profiles",
                ["classifier", "Sp level", "t s", "threshold", "Se", "Sp achieved"],
                [
                    [
                        e.name,
                        e.levels[i],
                        f"{t:.3f}",
                        f"{e.thresholds[i, j]:.6g}",
                        f"{e.sensitivity[i, j]:.6f}",
                        f"{e.specificity[i, j]:.6f}",
                    ]
                    for e in task.evaluations
                    for i in range(len(e.levels))
                    for j, t in enumerate(e.times)
                ],
                f"{k}-sensitivity",
            )
        )
        out.append(
            Table(
                f"{k}_curve_roc",
                "ROC curves",
                ["classifier", "t s", "fpr", "tpr", "threshold"],
                [
                    [e.name, f"{t:g}", f"{f:.6f}", f"{p:.6f}", f"{th:.6g}"]
                    for e in task.evaluations
                    for t, (fpr, tpr, ths) in e.roc.items()
                    for f, p, th in zip(fpr, tpr, ths)
                ],
                f"{k}-roc",
            )
        )
        out.append(
            Table(
                f"{k}_curve_scores",
                "Example score traces",
                ["classifier", "label", "segment", "t s", "score"],
                [
                    [s.classifier, s.label, s.segment, f"{t:.3f}", f"{v:.6g}"]
                    for s in task.score_traces
                    for t, v in zip(s.times, s.scores)
                ],
                f"{k}-scores",
            )
        )
        ex = task.example_trial
        if ex is not None:
            out.append(
                Table(
                    f"{k}_curve_example_trial",
                    f"Example trial {ex.trial_id}",
                    ["t s", "x m", "y m", "force N"],
                    [
                        [f"{a:.3f}", f"{b:.6g}", f"{c:.6g}", f"{d:.6g}"]
                        for a, b, c, d in zip(ex.t, ex.x, ex.y, ex.force)
                    ],
                    f"{k}-example",
                )
            )
    return out

"""The t_min tables of the report: per classifier Tables 3.2–3.8 (this run beside the thesis's human data)
and the headline table (t_min per classifier and Sp level for both task kinds); long-format CSV rows of
numbers and 0/1 flags (TMIN_CSV).
"""

from __future__ import annotations

from models import thesis
from models.report.study import Study, TaskStudy
from models.report.table import MM, Table, csv_num, pct


def _tmin_csv(task_kind: str, sp_level: float, name: str, source: str, r) -> list:
    """One long-format CSV row of a t_min result: numbers and 0/1 flags only."""
    se = getattr(r, "se", None)
    reached = getattr(r, "reached", se is None)
    return [
        task_kind,
        sp_level,
        name,
        source,
        csv_num(r.t, 4),
        csv_num(r.penetration * MM, 4),
        csv_num(se, 4),
        int(bool(reached)),
        int(bool(r.marked)),
    ]


TMIN_CSV = ["task", "sp_level", "classifier", "source", "t_s", "penetration_mm", "se", "reached", "marked"]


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
                csv_num(ref.t, 4) if ref else None,
                csv_num(ref.penetration * MM, 4) if ref else None,
                int(ref.marked) if ref else None,
            ]
        )
        pen = f"{r.penetration * MM:.3f}" + ("*" if r.marked else "")
        rows.append(
            [
                pct(r.sp_level),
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
            row = [task.task_kind, pct(level)]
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

"""The t_min tables of the report and its headline: per classifier Tables 3.2–3.8 (this run beside the
thesis's human data, thesis convention), the thesis-convention summary table (`thesis_table`: t_min per
classifier and Sp level for both task kinds, as the thesis computed it) and the report's headline
(`headline_table`: the trigger convention at held-out operating points, from TaskStudy.analysis); long-format
CSV rows of numbers and 0/1 flags.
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


def thesis_table(study: Study) -> Table:
    """The thesis convention: t_min (penetration) per classifier and Sp level for both task kinds, beside the
    thesis's human-data figures (Tables 3.2–3.8)."""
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
        "thesis_tmin",
        "Thesis convention (the thesis's Tables 3.2–3.8): t_min at Se > 90 % per classifier and Sp level, Γ(t) "
        "chosen on the scored segments at each t, an ended segment keeping its score (* = not met)",
        header,
        rows,
        "headline",
        TMIN_CSV,
        data,
    )


HEADLINE_CSV = [
    "task",
    "sp_level",
    "classifier",
    "against",
    "median_latency_s",
    "median_lo",
    "median_hi",
    "false_alarm",
    "fa_lo",
    "fa_hi",
    "se_0.5s",
    "se_lo",
    "se_hi",
]


def _against(task: TaskStudy) -> str | None:
    h = task.analysis.get("heldout") or {}
    return "truth" if "truth" in h else "labels" if "labels" in h else None


def headline_table(study: Study) -> Table:
    """The headline, in the trigger convention at held-out operating points: per task, Sp level and classifier,
    the median detection latency (Kaplan–Meier) with the false-alarm share realised on held-out subjects."""
    names: list[str] = []
    for task in study.tasks:
        for e in task.evaluations:
            if e.name not in names:
                names.append(e.name)
    header = ["task", "Sp level"] + [f"{n} median latency s (false alarms)" for n in names]
    rows, data, which = [], [], set()
    for task in study.tasks:
        against = _against(task)
        h = (task.analysis.get("heldout") or {}).get(against) if against else None
        ix = {(r["who"], r["figure"], r["level"], r["at"]): r for r in (h or {}).get("rows", [])}
        which.add(against or "none")
        for level in thesis.SP_LEVELS:
            row = [task.task_kind, pct(level)]
            for n in names:
                med, fa = ix.get((n, "latency_median", level, None)), ix.get((n, "false_alarm", level, None))
                se = ix.get((n, "se", level, 0.5))
                if not med or med["value"] is None or not fa or fa["value"] is None:
                    row.append("—")
                    continue
                v = med["value"]
                row.append(("≥ 4" if v >= 4.0 - 1e-9 else f"{v:.3f}") + f" ({fa['value']:.2f})")
                data.append(
                    [task.task_kind, level, n, against]
                    + [csv_num(r.get(k), 4) if r else None for r in (med, fa, se) for k in ("value", "lo", "hi")]
                )
            rows.append(row)
    scored = (
        " and ".join(
            sorted("the recorded intent" if w == "truth" else "the automatic labels" for w in which if w != "none")
        )
        or "nothing (one validation subject)"
    )
    return Table(
        "headline_trigger",
        "Headline (trigger convention, held-out operating points: Γ from other validation subjects than those "
        f"scored; against {scored}): median detection latency s (Kaplan–Meier, ≥ 4 = never half detected) with "
        "the realised false-alarm share",
        header,
        rows,
        "headline",
        HEADLINE_CSV,
        data,
    )

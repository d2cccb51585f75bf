"""The report section "adaptive vs fixed" (models/adaptive_figures.py `compare`): one table of the figures
with each block's mean over subjects and the paired difference (95 % intervals over subjects), one of the
per-subject values, written as HTML (the report's CSS) and CSV files with numeric columns."""

from __future__ import annotations

import html
import json
from pathlib import Path

from models.report.html import CSS, _table_html  # the report's table markup (its CSV link: csv/<key>.csv)
from models.report.table import MM, Table, csv_num

SECTION = "adaptive-vs-fixed"
_SHOWN = {"m": ("mm", MM)}  # figures in m are shown in mm


def _shown(unit: str) -> tuple[str, float]:
    return _SHOWN.get(unit, (unit, 1.0))


def _cell(part: dict, k: float) -> str:
    """value [lo, hi] in display units (× k)."""
    if part["value"] is None:
        return "—"
    ci = f" [{k * part['lo']:.3g}, {k * part['hi']:.3g}]" if part["lo"] is not None and part["hi"] is not None else ""
    return f"{k * part['value']:.3g}{ci}"


def figures_table(result: dict) -> Table:
    """Each figure: fixed, adaptive and adaptive − fixed with their intervals (display units; CSV in SI)."""
    rows, csv_rows = [], []
    for name, f in result["figures"].items():
        unit, k = _shown(f["unit"])
        rows.append([name, unit] + [_cell(f[p], k) for p in ("fixed", "adaptive", "difference")])
        csv_rows.append(
            [name, f["unit"]]
            + [csv_num(f[p][q]) for p in ("fixed", "adaptive", "difference") for q in ("value", "lo", "hi")]
        )
    head = ["figure", "unit", "fixed", "adaptive", "adaptive − fixed"]
    csv_head = ["figure", "unit"] + [
        f"{p}_{q}" for p in ("fixed", "adaptive", "difference") for q in ("value", "lo", "hi")
    ]
    return Table("adaptive_vs_fixed", "Adaptive vs fixed (mean over subjects [95 % interval])", head, rows, SECTION,
                 csv_head, csv_rows)  # fmt: skip


def subjects_table(result: dict) -> Table:
    """One row per subject and block: its order and every figure (SI)."""
    names = list(result["figures"])
    rows = []
    for block, per in result["per_subject"].items():
        for i, order in enumerate(result["orders"]):
            rows.append([i, order, block] + [csv_num(per[n][i]) for n in names])
    return Table("adaptive_subjects", "Per subject (SI units)", ["subject", "order", "block"] + names, rows, SECTION)


def render_section(result: dict) -> str:
    """The HTML section: settings, verdicts and the two tables."""
    s = result["settings"]
    margin_mm = result["margin"] * MM
    lines = [
        f"{s['subjects']} virtual subjects ({s['population']}), seed {s['seed']}; recogniser {s['model']} fitted on "
        f"{s['train_subjects']} other subjects (seed {s['train_seed']}), Γ at Sp {s['sp']:g} (trigger convention); "
        f"adaptive block: policy {s['policy']} {s['policy_params'] or ''}.",
        "Block order counterbalanced by a seeded balanced assignment: "
        + ", ".join(f"{o}: {result['orders'].count(o)}" for o in sorted(set(result["orders"])))
        + f". Incomplete trials: {result['incomplete']}.",
        f"Intentional push force lowered (interval of the difference below 0): {result['push_lowered']}. "
        f"Accidental penetration within the margin (+{margin_mm:g} mm on the interval's upper bound): "
        f"{result['accidental_within_margin']}.",
        f"Intervals: 95 % percentile bootstrap over subjects, paired (B = {result['bootstrap']['B']}).",
    ]
    body = "".join(f"<p>{html.escape(x)}</p>" for x in lines)
    tables = "".join(_table_html(t) for t in (figures_table(result), subjects_table(result)))
    return f'<section id="{SECTION}"><h2>Adaptive vs fixed</h2>{body}{tables}</section>'


def write_report(result: dict, out: Path) -> dict[str, Path]:
    """Write adaptive.html, adaptive.json and csv/<table>.csv into `out`; returns their paths."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    files = {"html": out / "adaptive.html", "json": out / "adaptive.json"}
    page = f"<!doctype html><meta charset='utf-8'><title>Adaptive vs fixed</title><style>{CSS}</style>"
    files["html"].write_text(page + render_section(result), encoding="utf-8")
    files["json"].write_text(json.dumps(result, indent=1), encoding="utf-8")
    for t in (figures_table(result), subjects_table(result)):
        (out / "csv").mkdir(exist_ok=True)
        files[t.key] = out / "csv" / f"{t.key}.csv"
        files[t.key].write_text(t.to_csv(), encoding="utf-8")
    return files

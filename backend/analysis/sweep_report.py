"""The figures of a sweep point and the sweep report (backend/sweeps.py).

Per point, task kind and classifier, from the stored evaluation of its validation half at held-out operating
points (models.evaluation.heldout: Γ chosen on one half of the validation subjects and applied to the other,
and the reverse; cluster bootstrap over subjects, percentile 95 %):

- `latency`: Kaplan–Meier median detection latency of the online trigger at specificity SWEEP_LEVEL (s, capped
  at 4 s, the grid's end);
- `false_alarm`: the false-alarm share realised at that operating point (nominal 1 − SWEEP_LEVEL);
- `auc`: AUC of the active convention at SWEEP_AUC_T after contact start (segments still in contact then;
  None when fewer than MIN_ACTIVE of a class remain).
A point whose validation half holds a single subject has no held-out operating point: its figures are None.

The report (`write_sweep_report`, into <data dir>/sweeps/<id>/): sweep.csv (one row per point × task kind ×
classifier: the point's parameters in SI units, each figure with its interval), sweep.json (the same rows plus
the grid and settings) and sweep.html (per varied parameter, latency and AUC against it with interval bars,
drawn as inline SVG, and the table; radii shown in mm).
"""

from __future__ import annotations

import csv
import html
import io
import json
from pathlib import Path
from typing import Any

import numpy as np
from sqlalchemy import select

from backend.analysis.datasets import load_dataset
from backend.analysis.evaluation_store import latest_evaluation, unpack
from backend.db.engine import Store
from backend.db.models import FittedModel, Sweep, SweepPoint
from models.evaluation.heldout import ScoredPool, cross_calibrated, evaluate_cohorts, segment_arrays

SWEEP_LEVEL = 0.90  # specificity of the trigger whose latency is reported
SWEEP_AUC_T = 0.25  # s after contact start: the active-convention AUC reported
FIGURES = (
    ("latency", "median detection latency (s)"),
    ("false_alarm", f"realised false-alarm share (nominal {1 - SWEEP_LEVEL:.2g})"),
    ("auc", f"AUC at {SWEEP_AUC_T:g} s (active)"),
)
_KEYS: dict[str, tuple[str, float | None, float | None]] = {
    "latency": ("latency_median", SWEEP_LEVEL, None),
    "false_alarm": ("false_alarm", SWEEP_LEVEL, None),
}
_KEYS["auc"] = ("auc", None, SWEEP_AUC_T)
AXES = (
    ("tube_radius", "tube radius", "m"),
    ("stiffness", "stiffness", "N/m"),
    ("preset", "preset", ""),
    ("seed", "seed", ""),
)
COLUMNS = [
    "point",
    "tube_radius [m]",
    "stiffness [N/m]",
    "preset",
    "seed",
    "subjects",
    "cohort_id",
    "status",
    "task_kind",
    "classifier",
    "n_validation",
    "latency [s]",
    "latency_lo [s]",
    "latency_hi [s]",
    "false_alarm",
    "false_alarm_lo",
    "false_alarm_hi",
    "auc",
    "auc_lo",
    "auc_hi",
]


def point_figures(
    store: Store, dataset_id: int, model_ids: list[int], cache: dict, *, n_boot: int, boot_seed: int
) -> dict:
    """{n_validation, n_subjects, classifiers: {name: {latency | false_alarm | auc: {value, lo, hi}}}} of one
    dataset (all None with a single validation subject)."""
    if dataset_id not in cache:
        cache[dataset_id] = load_dataset(store, dataset_id)
    _, _, validation = cache[dataset_id]
    names, scores, times = [], [], None
    with store.session() as s:
        rows = [s.get(FittedModel, int(m)) for m in model_ids]
    for mid, row in zip(model_ids, rows, strict=True):
        if row is None:
            raise ValueError(f"model_ids: no fitted model {mid}")
        ev = latest_evaluation(store, row.id)
        if ev is None or ev.data is None:
            raise ValueError(f"model {row.id} has no stored evaluation")
        e, sc, _, keys = unpack(ev.data)
        if keys != [seg.key for seg in validation]:
            raise ValueError(f"evaluation of model {row.id} was scored on other segments")
        names.append(row.name)
        scores.append(sc)
        times = e.times
    out: dict = {name: {} for name in names}
    if len({seg.subject for seg in validation}) >= 2:
        if times is None:
            raise ValueError("model_ids: no models to report on")
        pool = ScoredPool(names, scores, times=times, **segment_arrays(validation, "labels"))
        res = evaluate_cohorts([cross_calibrated("point", pool)], levels=(SWEEP_LEVEL,), n_boot=n_boot, seed=boot_seed)
        ix = {(r["who"], r["figure"], r["level"], r["at"]): r for r in res.rows()}
        for name in names:
            for fig, key in _KEYS.items():
                r = ix.get((name, *key)) or {}
                out[name][fig] = {k: r.get(k) for k in ("value", "lo", "hi")}
    return {
        "n_validation": len(validation),
        "n_subjects": len({seg.subject for seg in validation}),
        "level": SWEEP_LEVEL,
        "auc_t": SWEEP_AUC_T,
        "classifiers": out,
    }


def sweep_rows(store: Store, sweep_id: int) -> tuple[dict, list[dict]]:
    """(sweep {id, name, params, meta}, one row dict per point × task kind × classifier, COLUMNS keys)."""
    with store.session() as s:
        sw = s.get(Sweep, int(sweep_id))
        if sw is None:
            raise KeyError(sweep_id)
        head: dict[str, Any] = {"id": sw.id, "name": sw.name, "params": dict(sw.params), "meta": dict(sw.meta or {})}
        points = list(s.scalars(select(SweepPoint).where(SweepPoint.sweep_id == sw.id).order_by(SweepPoint.position)))
    rows = []
    for p in points:
        base = {
            "point": p.position + 1,
            "tube_radius [m]": p.params.get("tube_radius"),
            "stiffness [N/m]": p.params.get("stiffness"),
            "preset": p.params.get("preset"),
            "seed": p.params.get("seed"),
            "subjects": head["params"].get("subjects"),
            "cohort_id": p.cohort_id,
            "status": p.status,
        }
        kinds = (p.results or {}).get("kinds") or {}
        if not kinds:
            rows.append({**base, **{c: None for c in COLUMNS if c not in base}})
        for kind, fig in sorted(kinds.items()):
            for name, f in fig["classifiers"].items():
                lat, auc, fa = f.get("latency") or {}, f.get("auc") or {}, f.get("false_alarm") or {}
                rows.append(
                    {
                        **base,
                        "task_kind": kind,
                        "classifier": name,
                        "n_validation": fig["n_validation"],
                        "latency [s]": lat.get("value"),
                        "latency_lo [s]": lat.get("lo"),
                        "latency_hi [s]": lat.get("hi"),
                        "false_alarm": fa.get("value"),
                        "false_alarm_lo": fa.get("lo"),
                        "false_alarm_hi": fa.get("hi"),
                        "auc": auc.get("value"),
                        "auc_lo": auc.get("lo"),
                        "auc_hi": auc.get("hi"),
                    }
                )
    return head, rows


def _fmt(v, lo=None, hi=None, scale=1.0, digits=3) -> str:
    if v is None:
        return "—"
    s = f"{v * scale:.{digits}g}"
    return s + (f" [{lo * scale:.{digits}g}, {hi * scale:.{digits}g}]" if lo is not None and hi is not None else "")


def _svg(rows: list[dict], axis: str, unit: str, figure: str, label: str) -> str:
    """Value with its interval against one parameter, one colour per (task kind, classifier)."""
    col = {"latency": "latency [s]", "auc": "auc", "false_alarm": "false_alarm"}[figure]
    lo_c, hi_c = {
        "latency": ("latency_lo [s]", "latency_hi [s]"),
        "auc": ("auc_lo", "auc_hi"),
        "false_alarm": ("false_alarm_lo", "false_alarm_hi"),
    }[figure]
    key = f"{axis} [{unit}]" if unit else axis
    xs = sorted({r[key] for r in rows if r[key] is not None}, key=lambda v: (isinstance(v, str), v))
    pts = [r for r in rows if r[col] is not None and r[key] is not None]
    if not xs or not pts:
        return "<p>no figures to plot</p>"
    series = sorted({(r["task_kind"], r["classifier"]) for r in pts})
    ys = [v for r in pts for v in (r[col], r[lo_c], r[hi_c]) if v is not None]
    y0, y1 = min(ys), max(ys)
    y0, y1 = (y0 - 0.5, y1 + 0.5) if y1 - y0 < 1e-12 else (y0 - 0.05 * (y1 - y0), y1 + 0.05 * (y1 - y0))
    W, H, L, B = 560, 260, 60, 40
    colours = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b"]

    def X(i, j):  # noqa: E306  category position, series offset
        return L + (i + 0.5) * (W - L - 10) / len(xs) + (j - (len(series) - 1) / 2) * 8

    def Y(v):  # noqa: E306
        return 10 + (H - B - 10) * (1 - (v - y0) / (y1 - y0))

    shown = [
        f"{v * 1e3:g} mm" if axis == "tube_radius" else (f"{v:g} N/m" if axis == "stiffness" else str(v)) for v in xs
    ]
    out = [
        f'<svg class="sweep-plot" width="{W}" height="{H}" viewBox="0 0 {W} {H}" role="img" '
        f'aria-label="{html.escape(label)} against {axis}">',
        f'<line x1="{L}" y1="{H - B}" x2="{W - 10}" y2="{H - B}" stroke="#333"/>',
        f'<line x1="{L}" y1="10" x2="{L}" y2="{H - B}" stroke="#333"/>',
    ]
    for v in np.linspace(y0, y1, 5):
        out.append(f'<text x="{L - 4}" y="{Y(v) + 4:.1f}" font-size="10" text-anchor="end">{v:.3g}</text>')
    for i, s in enumerate(shown):
        out.append(
            f'<text x="{X(i, (len(series) - 1) / 2):.1f}" y="{H - B + 14}" font-size="11" '
            f'text-anchor="middle">{html.escape(s)}</text>'
        )
    for j, (kind, name) in enumerate(series):
        c = colours[j % len(colours)]
        for r in pts:
            if (r["task_kind"], r["classifier"]) != (kind, name):
                continue
            x = X(xs.index(r[key]), j)
            if r[lo_c] is not None and r[hi_c] is not None:
                out.append(
                    f'<line x1="{x:.1f}" y1="{Y(r[lo_c]):.1f}" x2="{x:.1f}" y2="{Y(r[hi_c]):.1f}" stroke="{c}"/>'
                )
            out.append(f'<circle cx="{x:.1f}" cy="{Y(r[col]):.1f}" r="3" fill="{c}"/>')
        out.append(
            f'<text x="{L + 6 + 150 * (j % 3)}" y="{H - 6 - 12 * (j // 3)}" font-size="11" fill="{c}">'
            f"{html.escape(kind)} · {html.escape(name)}</text>"
        )
    out.append("</svg>")
    return "".join(out)


def render_html(head: dict, rows: list[dict], links: tuple[str, str] = ("sweep.csv", "sweep.json")) -> str:
    p = head["params"]
    title = f"Sweep {head['id']}: {head['name']}"
    parts = [
        f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title><style>"
        "body{font-family:system-ui,sans-serif;margin:1.5em;max-width:1200px}table{border-collapse:collapse}"
        "td,th{border:1px solid #ccc;padding:2px 6px;font-size:13px}th{background:#f2f2f2}</style></head><body>",
        f"<h1>{html.escape(title)}</h1>",
        f"<p>{len({r['point'] for r in rows})} points × {p.get('subjects')} virtual subjects; classifiers "
        f"{html.escape(', '.join(p.get('classifiers') or []))}; split {html.escape(str(p.get('method')))} "
        f"(the point's seed); cluster bootstrap over subjects B = {p.get('n_boot')}, seed {p.get('boot_seed')}, "
        f"95 % percentile intervals. Latency: median detection latency of the online trigger at specificity "
        f"{SWEEP_LEVEL:g} (a latency at the end of the evaluation grid, ≈ 4 s, means not detected: censored); "
        f"AUC: active convention at {SWEEP_AUC_T:g} s (none: too few segments still in contact). "
        "'own': the protocol's own value. Command: "
        f"<code>{html.escape(p.get('command') or 'API job')}</code></p>",
    ]
    varied = [(a, lab, u) for a, lab, u in AXES if len({r[f"{a} [{u}]" if u else a] for r in rows}) > 1]
    for axis, lab, unit in varied or AXES[:1]:
        parts.append(f'<h2 id="by-{axis}">Against {lab}</h2>')
        for fig, flabel in FIGURES:
            parts.append(f"<h3>{html.escape(flabel)}</h3>" + _svg(rows, axis, unit, fig, flabel))
    parts.append('<h2 id="points">Every point</h2><table><thead><tr>')
    head_cols = [
        "point",
        "tube radius (mm)",
        "stiffness (N/m)",
        "preset",
        "seed",
        "status",
        "task",
        "classifier",
        "n validation",
        "latency s [95 % CI]",
        "AUC [95 % CI]",
    ]
    parts.append("".join(f"<th>{html.escape(h)}</th>" for h in head_cols) + "</tr></thead><tbody>")
    for r in rows:
        cells = [
            r["point"],
            "own" if r["tube_radius [m]"] is None else _fmt(r["tube_radius [m]"], scale=1e3),
            "own" if r["stiffness [N/m]"] is None else _fmt(r["stiffness [N/m]"]),
            r["preset"],
            r["seed"],
            r["status"],
            r["task_kind"] or "—",
            r["classifier"] or "—",
            r["n_validation"],
            _fmt(r["latency [s]"], r["latency_lo [s]"], r["latency_hi [s]"]),
            _fmt(r["auc"], r["auc_lo"], r["auc_hi"]),
        ]
        parts.append("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in cells) + "</tr>")
    parts.append(
        f"</tbody></table><p>Files: <a href='{links[0]}'>CSV</a>, <a href='{links[1]}'>JSON</a></p></body></html>"
    )
    return "".join(parts)


def sweep_csv(rows: list[dict]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=COLUMNS, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: ("" if r.get(k) is None else r[k]) for k in COLUMNS})
    return buf.getvalue()


def write_sweep_report(store: Store, sweep_id: int, data_dir: str | Path, out: str | Path | None = None) -> dict:
    """Write sweep.csv, sweep.json and sweep.html; record the files in the sweep's meta; return the paths."""
    head, rows = sweep_rows(store, sweep_id)
    folder = Path(out) if out else Path(data_dir) / "sweeps" / str(int(sweep_id))
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "sweep.csv").write_text(sweep_csv(rows), encoding="utf-8")
    doc = {"sweep": head, "level": SWEEP_LEVEL, "auc_t": SWEEP_AUC_T, "columns": COLUMNS, "rows": rows}
    (folder / "sweep.json").write_text(json.dumps(doc, indent=1, default=str), encoding="utf-8")
    (folder / "sweep.html").write_text(render_html(head, rows), encoding="utf-8")
    files = {"folder": str(folder), **{k: str(folder / f"sweep.{k}") for k in ("csv", "json", "html")}}
    with store.session() as s, s.begin():
        sw = s.get(Sweep, int(sweep_id))
        if sw is None:  # deleted while its report was written
            raise KeyError(sweep_id)
        sw.meta = {**(sw.meta or {}), "files": files}
    return files

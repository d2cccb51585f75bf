"""The calibration table of a virtual cohort against what people do (issue "human-like virtual subjects").

Every row is measured per task kind against the recorded ground-truth intent (majority of the `intent`
channel over a segment, models.segments), with a 95 % bootstrap interval over subjects (subjects resampled
with replacement, BOOTSTRAP rounds, seed BOOTSTRAP_SEED) and a target band.  The verdict looks at the
interval, not the point (`verdict`): PASS when the whole interval lies inside the band, FAIL when it lies
wholly outside, "undecided" when it straddles a bound (or there is no interval); `meets` says whether the
point value lies inside.  backend/calibration_pool.py pools several cohorts (an interval over cohorts, then
subjects).  Rows and their bands:

- APP / ATP of intentional segments within ±20 % of the thesis (1.28 mm / 1.1 s path; 0.75 mm / 2.03 s target);
- share of unintentional segments still in contact at 0.5 s (≥ 20 %) and at 1 s (≥ 10 %);
- AUC of the current force at 100 ms among segments still in contact then within [0.35, 0.65] (the thesis saw
  the 100 ms ROC on the diagonal: early force alone tells the classes apart neither way round);
- AUC of the total segment duration within [0.15, 0.85] (duration alone does not give the class away, in
  either direction: an AUC of 0.1 separates as well as 0.9);
- automatic labeller (models.labels) vs truth: agreement ≥ 90 %, Cohen's κ ≥ 0.8;
- still learnable: the best of three simple scores at 1 s in the active convention (only segments still in
  contact at 1 s, each scored on its first second) — the force at 1 s, the penetration at 1 s and a
  logistic regression on eight first-second features, out-of-fold over subjects (GroupKFold) — AUC ≥ 0.85.
  "In contact" and the AUC are models.evaluation.active's (active_mask, active_auc), with a minimum of one
  segment per class (the interval over subjects shows how little a small sample says); the best-of-three
  is slightly optimistic (a maximum over three);
- cohort speed: simulated seconds per CPU second of the trials (≥ 60× real time per core).
The other ROC AUCs are scikit-learn's roc_auc_score; κ is cohen_kappa_score; the thesis's APP/ATP are
models.thesis.APP_ATP.

`intent_room` measures what the task leaves an accidental contact: the runs of the recorded intent channel
(planned pushes, the gaps between two pushes, the stretches before the first and after the last), and the
duration AUC of pushes against gaps — the AUC the duration row would have if every gap were one contact.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable
from typing import Any

import numpy as np
from sklearn.linear_model import LogisticRegression
from sklearn.metrics import cohen_kappa_score, roc_auc_score
from sklearn.model_selection import GroupKFold
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from device.contract import FS, T
from device.json_safe import json_safe
from models.evaluation.active import active_auc, active_mask
from models.labels import labelled_segments
from models.thesis import APP_ATP

THESIS = {k: {"APP_mm": round(app * 1e3, 9), "ATP_s": atp} for k, (app, atp) in APP_ATP.items()}
ACTIVE_AT = 1.0  # s: the "still learnable" row's time (active convention)
BOOTSTRAP, BOOTSTRAP_SEED = 200, 0
SPEED_TARGET = 60.0
# (row key, description, comparison, target; "±" = within 20 % of the thesis's figure, "within" = (lo, hi))
ROWS: list[tuple[str, str, str, Any]] = [  # (key, description, comparison, target: a value or a (lo, hi))
    ("APP_mm", "APP mm (intentional)", "±", 0.20),
    ("ATP_s", "ATP s (intentional)", "±", 0.20),
    ("unint_in_contact_0.5s", "unintentional still in contact at 0.5 s", ">=", 0.20),
    ("unint_in_contact_1s", "unintentional still in contact at 1 s", ">=", 0.10),
    ("force_auc_100ms", "force AUC at 100 ms (in contact then)", "within", (0.35, 0.65)),
    ("duration_auc", "total-duration AUC", "within", (0.15, 0.85)),
    ("labeller_agreement", "labeller vs truth: agreement", ">=", 0.90),
    ("labeller_kappa", "labeller vs truth: kappa", ">=", 0.80),
    ("best_auc_1s", "best simple score AUC at 1 s (active)", ">=", 0.85),
]


def _auc(y: np.ndarray, s: np.ndarray) -> float:
    return float(roc_auc_score(y, s)) if 0 < y.sum() < len(y) else math.nan


def _active_auc(y: np.ndarray, n: np.ndarray, s: np.ndarray) -> float:
    """AUC at ACTIVE_AT over the segments still in contact then (models.evaluation.active), NaN-scored
    segments left out; NaN when a class has none."""
    ok = active_mask(n, np.array([ACTIVE_AT]))[:, 0] & np.isfinite(s)
    auc, _, _ = active_auc(s[ok, None], np.where(y[ok], 1, -1), np.ones((int(ok.sum()), 1), bool), min_active=1)
    return float(auc[0])


def _at(x: np.ndarray, t: float) -> float:
    return float(x[min(int(round(t * FS)), len(x)) - 1])


def _features(seg) -> list[float]:
    f, p = seg.force[:1000], seg.penetration[:1000]
    return [
        _at(f, 0.1),
        _at(f, 0.25),
        _at(f, 0.5),
        _at(f, 1.0),
        float(f.mean()),
        float(f.max()),
        _at(p, 1.0),
        float(p.max()),
    ]


def segment_table(segs: list) -> dict:
    """Per-segment arrays the rows are computed from (one entry per segment with a truth): no sample array
    is kept, so the tables of several cohorts fit in memory (backend/calibration_pool.py)."""
    segs = [s for s in segs if s.truth is not None and s.n > 0]
    peak = [int(np.argmax(s.penetration)) for s in segs]  # models.segments.penetration_peaks, per segment
    return {
        "subject": np.array([s.subject for s in segs]),
        "y": np.array([s.truth == 1 for s in segs], dtype=bool),
        "label": np.array([s.label for s in segs]),
        "truth": np.array([s.truth for s in segs]),
        "n": np.array([s.n for s in segs]),
        "f100": np.array([_at(s.force, 0.1) for s in segs]),
        "f1s": np.array([_at(s.force, 1.0) for s in segs]),
        "p1s": np.array([_at(s.penetration, 1.0) for s in segs]),
        "feat": np.array([_features(s) for s in segs]).reshape(len(segs), 8),
        "peak_m": np.array([float(s.penetration[k]) for s, k in zip(segs, peak)]),
        "peak_s": np.array([k / FS for k in peak]),
    }


def _oof_scores(tab: dict) -> np.ndarray:
    """Out-of-fold logistic-regression scores at 1 s (GroupKFold over subjects) for segments ≥ 1 s long."""
    out = np.full(len(tab["y"]), np.nan)
    live = active_mask(tab["n"], np.array([ACTIVE_AT]))[:, 0]
    X, y, g = tab["feat"][live], tab["y"][live], tab["subject"][live]
    k = min(5, len(set(g.tolist())))
    if k < 2 or not 0 < y.sum() < len(y):
        return out
    scores = np.full(len(y), np.nan)
    for tr, te in GroupKFold(n_splits=k).split(X, y, g):
        if 0 < y[tr].sum() < len(tr):
            model = make_pipeline(StandardScaler(), LogisticRegression(max_iter=1000)).fit(X[tr], y[tr])
            scores[te] = model.decision_function(X[te])
    out[np.flatnonzero(live)] = scores
    return out


def rows_of(tab: dict, idx: np.ndarray) -> dict:
    """Every row's value on the segments `idx` of a segment table."""
    y, n = tab["y"][idx], tab["n"][idx]
    # APP / ATP as models.segments.penetration_peaks(use_truth=True): means over the intentional segments
    app, atp = (float(tab[k][idx][y].mean()) for k in ("peak_m", "peak_s")) if y.any() else (math.nan, math.nan)
    un = n[~y]
    live100 = n >= 100
    truth, label = tab["truth"][idx], tab["label"][idx]
    kappa = float(cohen_kappa_score(truth, label)) if len(set(truth.tolist()) | set(label.tolist())) > 1 else math.nan
    best = np.nanmax([_active_auc(y, n, tab[k][idx]) for k in ("f1s", "p1s", "oof")] + [-math.inf])
    return {
        "APP_mm": app * 1e3,
        "ATP_s": atp,
        "unint_in_contact_0.5s": float(np.mean(un >= 500)) if len(un) else math.nan,
        "unint_in_contact_1s": float(np.mean(un >= 1000)) if len(un) else math.nan,
        "force_auc_100ms": _auc(y[live100], tab["f100"][idx][live100]),
        "duration_auc": _auc(y, n.astype(float)),
        "labeller_agreement": float(np.mean(truth == label)) if len(idx) else math.nan,
        "labeller_kappa": kappa,
        "best_auc_1s": float(best) if math.isfinite(best) else math.nan,
    }


def intent_runs(intent: np.ndarray) -> dict[str, list[float]]:
    """Durations (s) of the runs of an intent channel: "push" (+1), "gap" (−1 between two pushes) and
    "edge" (−1 before the first push or after the last; the whole trial when there is no push)."""
    x = np.sign(np.asarray(intent, dtype=float))
    cut = np.concatenate([[0], np.flatnonzero(np.diff(x)) + 1, [len(x)]])
    out: dict[str, list[float]] = {"push": [], "gap": [], "edge": []}
    for i, (a, b) in enumerate(zip(cut[:-1], cut[1:])):
        if b > a:
            kind = "push" if x[a] > 0 else ("gap" if 0 < i < len(cut) - 2 else "edge")
            out[kind].append((b - a) / FS)
    return out


def intent_room(channels: Iterable[np.ndarray]) -> dict:
    """Pooled intent runs of trials (`intent_runs`) with their quantiles and the push-vs-gap duration AUC."""
    runs: dict[str, list[float]] = {"push": [], "gap": [], "edge": []}
    for intent in channels:
        for k, v in intent_runs(intent).items():
            runs[k].extend(v)
    out: dict = {}
    for k, v in runs.items():
        a = np.asarray(v)
        q = np.percentile(a, [10, 50, 90]).tolist() if len(a) else [math.nan] * 3
        share = float(np.mean(a >= 1.0)) if len(a) else math.nan
        out[k] = {"n": len(a), "q10": q[0], "median": q[1], "q90": q[2], "share_ge_1s": share}
    y = np.r_[np.ones(len(runs["push"])), np.zeros(len(runs["gap"]))]
    out["push_vs_gap_duration_auc"] = _auc(y, np.r_[runs["push"], runs["gap"]])
    return out


UNDECIDED = "undecided"


def band(key: str, cmp: str, target, kind: str) -> tuple[float, float]:
    """The target band [lo, hi] of a row (±inf on the open side of a one-sided target)."""
    if cmp == "±":
        v = THESIS[kind][key]
        return v * (1.0 - target), v * (1.0 + target)
    if cmp == ">=":
        return float(target), math.inf
    if cmp == "<=":
        return -math.inf, float(target)
    return float(target[0]), float(target[1])


def meets(value: float, b: tuple[float, float]) -> bool:
    """The point value lies inside the band."""
    return math.isfinite(value) and b[0] <= value <= b[1]


def verdict(lo: float, hi: float, b: tuple[float, float]) -> str:
    """PASS when the interval [lo, hi] lies inside the band, FAIL when wholly outside, else UNDECIDED (also
    without an interval: a point value alone decides nothing)."""
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return UNDECIDED
    if b[0] <= lo and hi <= b[1]:
        return "PASS"
    return "FAIL" if hi < b[0] or lo > b[1] else UNDECIDED


def percentile_interval(values: Iterable[float]) -> tuple[float, float]:
    """95 % percentile interval of the finite bootstrap values (NaN, NaN when there are none)."""
    b = np.asarray(list(values), dtype=float)
    b = b[np.isfinite(b)]
    return (float(np.percentile(b, 2.5)), float(np.percentile(b, 97.5))) if len(b) else (math.nan, math.nan)


def row_cells(kind: str, value: dict, boots: list[dict]) -> dict:
    """Every row of one task kind: {row: {value, lo, hi, target, band, meets, verdict}}."""
    out = {}
    for key, _desc, cmp, target in ROWS:
        lo, hi = percentile_interval(r[key] for r in boots)
        b = band(key, cmp, target, kind)
        tgt = {
            "cmp": cmp,
            "value": THESIS[kind][key] if cmp == "±" else (list(target) if cmp == "within" else target),
            "tolerance": target if cmp == "±" else None,
        }
        out[key] = {
            "value": value[key],
            "lo": lo,
            "hi": hi,
            "target": tgt,
            "band": json_safe([b[0], b[1]]),  # JSON has no infinity
            "meets": meets(value[key], b),
            "verdict": verdict(lo, hi, b),
        }
    return out


def cohort_tables(trials: Iterable[tuple[np.ndarray, dict]], preset: str | None = None) -> dict:
    """One cohort's segment tables per task kind (with the out-of-fold scores), its preset and the CPU time
    of its trials: {"preset", "tables": {kind: segment_table}, "sim_s", "cpu_s"}."""
    by_kind: dict[str, list] = {"path": [], "target": []}
    sim_s = cpu_s = 0.0
    for samples, meta in trials:
        kind: Any = meta.get("task_kind")
        by_kind.setdefault(kind, []).extend(labelled_segments(samples, meta))
        stored: dict = meta["params"] if isinstance(meta.get("params"), dict) else {}
        cpu = meta.get("cpu_time") or stored.get("cpu_time")  # fresh trials / stored trials
        if cpu:
            sim_s, cpu_s = sim_s + len(samples) * T, cpu_s + float(cpu)
        found = meta.get("preset") or stored.get("preset")
        preset = preset or (found if isinstance(found, str) else None)
    tables = {}
    for kind, segs in by_kind.items():
        tables[kind] = tab = segment_table(segs)
        tab["oof"] = _oof_scores(tab)
    return {"preset": preset, "tables": tables, "sim_s": sim_s, "cpu_s": cpu_s}


def kind_table(tab: dict, kind: str, bootstrap: int, rng: np.random.Generator) -> dict:
    """The rows of one task kind of one cohort with their intervals over subjects (`bootstrap` rounds)."""
    subjects = sorted(set(tab["subject"].tolist()))
    members = {s: np.flatnonzero(tab["subject"] == s) for s in subjects}
    value = rows_of(tab, np.arange(len(tab["y"])))
    boots = []
    for _ in range(int(bootstrap) if len(subjects) > 1 else 0):
        pick = rng.choice(len(subjects), len(subjects), replace=True)
        boots.append(rows_of(tab, np.concatenate([members[subjects[i]] for i in pick])))
    counts = {"n_intentional": int(tab["y"].sum()), "n_unintentional": int((~tab["y"]).sum())}
    return {**counts, "n_subjects": len(subjects), **row_cells(kind, value, boots)}


def speed_row(sim_s: float, cpu_s: float) -> dict:
    """Cohort speed: simulated seconds per CPU second of the trials, with the machine's load (1, 5, 15 min)."""
    x = sim_s / cpu_s if cpu_s > 0 else math.nan
    ok = bool(x >= SPEED_TARGET)
    return {
        "x_real_time_per_core": x,
        "target": SPEED_TARGET,
        "pass": ok,
        "verdict": "PASS" if ok else "FAIL",  # a benchmark figure: its point value decides
        "load": [round(v, 2) for v in os.getloadavg()],
    }


def calibrate(
    trials: Iterable[tuple[np.ndarray, dict]],
    preset: str | None = None,
    bootstrap: int = BOOTSTRAP,
    seed: int = BOOTSTRAP_SEED,
) -> dict:
    """The calibration table {"preset", "bootstrap", "kinds": {kind: {row: {value, lo, hi, target, band, meets,
    verdict}}}, "speed"} of one cohort."""
    ct = cohort_tables(trials, preset)
    rng = np.random.default_rng(seed)
    return {
        "preset": ct["preset"],
        "bootstrap": {"rounds": int(bootstrap), "seed": int(seed), "over": "subjects"},
        "kinds": {kind: kind_table(tab, kind, bootstrap, rng) for kind, tab in ct["tables"].items()},
        "speed": speed_row(ct["sim_s"], ct["cpu_s"]),
    }


def target_text(t: dict) -> str:
    """The target of a row as text: "1.28 ± 20%", "≥ 0.2", "≤ 0.7", "0.35–0.65"."""
    if t["cmp"] == "±":
        return f"{t['value']:g} ± {t['tolerance']:.0%}"
    if t["cmp"] == "within":
        return f"{t['value'][0]:g}–{t['value'][1]:g}"
    return f"{'≥' if t['cmp'] == '>=' else '≤'} {t['value']:g}"


def format_calibrate(cal: dict) -> str:
    """Plain-text table: row, task, value [95 % interval], target, verdict (PASS / FAIL / undecided)."""
    lines = [
        f"preset: {cal.get('preset') or '?'}   (95 % bootstrap interval over subjects, "
        f"{cal['bootstrap']['rounds']} rounds, seed {cal['bootstrap']['seed']}; PASS: the interval inside the "
        "target, FAIL: wholly outside, undecided: across a bound)",
        f"{'row':42} {'task':7} {'value':>7} {'interval':>17} {'target':>12}  result",
    ]
    for key, desc, _cmp, _t in ROWS:
        for kind, tab in cal["kinds"].items():
            r = tab[key]
            lines.append(
                f"{desc:42} {kind:7} {r['value']:7.3f} [{r['lo']:7.3f}, {r['hi']:7.3f}] "
                f"{target_text(r['target']):>12}  {r['verdict']}"
            )
    sp = cal["speed"]
    lines.append(
        f"{'cohort speed (x real time per core)':42} {'both':7} {sp['x_real_time_per_core']:7.1f} "
        f"{'':19} {'≥ ' + format(sp['target'], 'g'):>12}  {'PASS' if sp['pass'] else 'FAIL'}"
    )
    counts = ", ".join(
        f"{k}: {t['n_intentional']} intentional / {t['n_unintentional']} unintentional "
        f"segments, {t['n_subjects']} subjects"
        for k, t in cal["kinds"].items()
    )
    lines.append(counts)
    return "\n".join(lines)

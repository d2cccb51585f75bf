"""docs/recognisers.md from the committed docs/recognisers/study.json (docs/recognisers/study.py) and, when present,
docs/recognisers/adaptive.json (`docs/adaptive/findings.py --models M > docs/recognisers/adaptive.json`, the new
recogniser over the adaptive findings' seeds) beside docs/adaptive/findings.json: every figure on the page is
read from those files, none typed.

    .venv/bin/python docs/recognisers/render.py [--json docs/recognisers/study.json] [--out docs/recognisers.md]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
BASE = ("baseline", "contact time")
NOMINAL_SLACK = 0.03  # the goal's allowance: realised false alarms within nominal + 0.03
KINDS = ("path", "target")


def index(rows: list[dict]) -> dict:
    return {(r["who"], r["figure"], r["level"], r["at"]): r for r in rows}


def pair(ix: dict, a: str, b: str, fig: str, level=None, at=None) -> dict | None:
    """a − b (the stored pair may be b|a: flipped)."""
    r = ix.get((f"{a}|{b}", fig, level, at))
    if r is not None:
        return r
    r = ix.get((f"{b}|{a}", fig, level, at))
    if r is None:
        return None
    neg = lambda x: None if x is None else -x  # noqa: E731
    return {"value": neg(r["value"]), "lo": neg(r["hi"]), "hi": neg(r["lo"]), "cohorts_lo": [neg(x) for x in r["cohorts_hi"]],
            "cohorts_hi": [neg(x) for x in r["cohorts_lo"]]}  # fmt: skip


def fmt(r: dict | None, digits: int = 2, signed: bool = False) -> str:
    if r is None or r["value"] is None:
        return "—"
    s = f"{r['value']:+.{digits}f}" if signed else f"{r['value']:.{digits}f}"
    if r.get("lo") is not None and r.get("hi") is not None:
        s += f" [{r['lo']:.{digits}f}, {r['hi']:.{digits}f}]"
    return s


def names_of(rows: list[dict]) -> list[str]:
    seen: dict[str, None] = {}
    for r in rows:
        if "|" not in r["who"] and r["who"] != "contacts":
            seen.setdefault(r["who"], None)
    return list(seen)


def excludes_zero_below(d: dict | None) -> bool:
    return d is not None and d.get("hi") is not None and d["hi"] < 0


def holds(d: dict | None) -> int:
    """Cohorts whose own interval of a difference lies below 0."""
    return 0 if d is None else sum(h is not None and h < 0 for h in d["cohorts_hi"])


def goal(main: dict) -> tuple[list[str], list[dict]]:
    """The goal table: at Sp 0.9, median latency a − rule on both tasks, realised false alarms."""
    out, summary = [], []
    ix = {k: index(main[f"{k} truth"]["rows"]) for k in KINDS}
    names = [n for n in names_of(main["path truth"]["rows"]) if n not in BASE]
    out.append("| recogniser | " + " | ".join(f"{k}: − {b}" for k in KINDS for b in BASE)
               + " | " + " | ".join(f"{k}: false alarms" for k in KINDS) + " | goal |")  # fmt: skip
    out.append("|" + " --- |" * (2 + 2 * len(KINDS) + len(KINDS)))
    for n in names:
        cells, ok, n_ex = [], True, 0
        for k in KINDS:
            for b in BASE:
                d = pair(ix[k], n, b, "latency_median", 0.9)
                n_ex += excludes_zero_below(d)
                ok &= excludes_zero_below(d)
                cells.append(f"{fmt(d, 2, True)} s ({holds(d)}/{len(d['cohorts_hi']) if d else 0})")
        fas, fa_hi = [], []
        for k in KINDS:
            fa = ix[k].get((n, "false_alarm", 0.9, None))
            ok &= fa is not None and fa["value"] is not None and fa["value"] <= 0.1 + NOMINAL_SLACK
            fas.append(fmt(fa, 3))
            fa_hi.append(fa["hi"] if fa and fa.get("hi") is not None else None)
        out.append(f"| {n} | " + " | ".join(cells + fas) + f" | {'**met**' if ok else 'no'} |")
        summary.append({"name": n, "met": ok, "excluded": n_ex, "fa_hi": fa_hi})
    return out, summary


def main_table(res: dict, level: float) -> list[str]:
    rows = res["rows"]
    ix = index(rows)
    head = ["recogniser", "false alarms", "median latency (s)", "Se 0.25 s", "Se 0.5 s", "Se 1 s", "before peak"]
    if level == 0.9:
        head += ["AUC 0.1 s", "AUC 0.25 s", "AUC 0.5 s"]
    out = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    for n in names_of(rows):
        g = lambda f, lv=level, at=None, n=n: fmt(ix.get((n, f, lv, at)), 2)  # noqa: E731
        cells = [g("false_alarm"), g("latency_median"), g("se", at=0.25), g("se", at=0.5), g("se", at=1.0),
                 g("before_peak")]  # fmt: skip
        if level == 0.9:
            cells += [fmt(ix.get((n, "auc", None, t)), 2) for t in (0.1, 0.25, 0.5)]
        out.append(f"| {n} | " + " | ".join(cells) + " |")
    return out


def signals_table(res: dict) -> list[str]:
    ix = index(res["rows"])
    head = ["PBoost features", "AUC 0.1 s", "AUC 0.25 s", "AUC 0.5 s", "median latency (s), Sp 0.9",
            "− PBoost (device)", "false alarms"]  # fmt: skip
    out = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    for n in names_of(res["rows"]):
        if not n.startswith("PBoost"):
            continue
        d = pair(ix, n, "PBoost (device)", "latency_median", 0.9) if n != "PBoost (device)" else None
        out.append(f"| {n} | " + " | ".join([*(fmt(ix.get((n, "auc", None, t))) for t in (0.1, 0.25, 0.5)),
                   fmt(ix.get((n, "latency_median", 0.9, None))), fmt(d, 2, True),
                   fmt(ix.get((n, "false_alarm", 0.9, None)), 3)]) + " |")  # fmt: skip
    return out


def general_table(results: dict, kind: str) -> list[str]:
    out = ["| tested on | recogniser | trained on | median latency (s), Sp 0.9 | − trained on the same | AUC 0.25 s "
           "| false alarms |", "|" + " --- |" * 7]  # fmt: skip
    for key, res in results.items():
        k, test_pop = key.split(" ")
        if k != kind:
            continue
        ix = index(res["rows"])
        for n in names_of(res["rows"]):
            if "[" not in n:
                continue
            base, train_pop = n[:-1].split(" [")
            own = f"{base} [{test_pop}]"
            d = pair(ix, n, own, "latency_median", 0.9) if n != own else None
            out.append(f"| {test_pop} | {base} | {train_pop} | {fmt(ix.get((n, 'latency_median', 0.9, None)))} | "
                       f"{fmt(d, 2, True) if d else '(same)'} | {fmt(ix.get((n, 'auc', None, 0.25)))} | "
                       f"{fmt(ix.get((n, 'false_alarm', 0.9, None)), 3)} |")  # fmt: skip
    return out


def wald_lines(wald: dict) -> list[str]:
    out = ["| task | Sp | Wald's A (β = 0.1) | calibrated Γ (every fold) | false alarms at A | Se by 1 s at A |",
           "|" + " --- |" * 6]  # fmt: skip
    for kind, levels in wald.items():
        for w in levels:
            gam = [g for c in w["cohorts"] for g in c["gamma"] if g is not None and g == g]
            fa = [c["fa_at_A"] for c in w["cohorts"] if c["fa_at_A"] is not None]
            se = [c["se1_at_A"] for c in w["cohorts"] if c["se1_at_A"] is not None]
            out.append(f"| {kind} | {w['level']} | {w['A']:.2f} | {min(gam):.1f} … {max(gam):.1f} | "
                       f"{min(fa):.2f} … {max(fa):.2f} | {min(se):.2f} … {max(se):.2f} |")  # fmt: skip
    return out


def fit_lines(fits: list[dict]) -> list[str]:
    by: dict[str, list[float]] = {}
    for f in fits:
        if f["pop"] == "novice":
            by.setdefault(f["spec"], []).append(f["fit_cpu_s"])
    return [f"`{s}` {min(v):.1f}–{max(v):.1f} s" for s, v in by.items()]


def adaptive_lines(mine: dict, theirs: dict) -> list[str]:
    """Pooled adaptive − fixed figures (docs/adaptive/findings.py's JSON): the new recogniser's run beside the
    committed docs/adaptive/findings.json's recognisers at the same Sp levels and seeds."""
    sps = sorted({p["sp"] for p in mine["pooled"]})
    rows = [p for p in theirs["pooled"] if p["sp"] in sps and p["seeds"] == mine["settings"]["seeds"]] + mine["pooled"]

    def d(f: dict, part: str = "difference", k: float = 1.0, digits: int = 3) -> str:
        x = f[part]
        if x["value"] is None:
            return "—"
        ci = f" [{k * x['lo']:.{digits}f}, {k * x['hi']:.{digits}f}]" if x["lo"] is not None else ""
        return f"{k * x['value']:+.{digits}f}{ci}" if part == "difference" else f"{k * x['value']:.{digits}f}{ci}"

    out = [f"Runs: `{mine['header']}` (the new recogniser) beside `{theirs['header']}` (docs/adaptive/findings.json); "
           f"{mine['settings']['subjects']} study subjects per cohort, seeds {mine['settings']['seeds']}, pooled over "
           "cohorts then subjects.", "",
           "| recogniser | Sp | Δ push mean (N) | Δ accidental penetration (mm) | false yields / trial (adaptive) | "
           "latency (s, adaptive) | cohorts push lowered | cohorts deeper |", "|" + " --- |" * 8]  # fmt: skip
    for p in sorted(rows, key=lambda r: (r["sp"], r["model"])):
        f = p["figures"]
        out.append(f"| {p['model']} | {p['sp']} | {d(f['push_mean'])} | {d(f['accidental_pen'], k=1e3)} | "
                   f"{d(f['false_yields'], 'adaptive', digits=2)} | {d(f['latency'], 'adaptive', digits=2)} | "
                   f"{p['push_lowered_in']}/{p['n_studies']} | {p['deeper_in']}/{p['n_studies']} |")  # fmt: skip
    return out


def render(doc: dict, adaptive: dict | None = None, findings: dict | None = None) -> str:
    r, st = doc["results"], doc["settings"]
    table, summary = goal(r["main"])
    met = [s["name"] for s in summary if s["met"]]
    close = max(summary, key=lambda s: s["excluded"])
    caveat = [f"{s['name']}: {', '.join(f'{h:.3f}' for h in s['fa_hi'] if h is not None)}" for s in summary
              if s["met"] and any(h is not None and h > 0.1 + NOMINAL_SLACK for h in s["fa_hi"])]  # fmt: skip
    verdict = (f"**Goal met by {', '.join(met)}** (on the point values of the realised false alarms; the upper ends "
               f"of their intervals reach past 0.13 — {'; '.join(caveat)} — so the false-alarm part is not assured)."
               if met and caveat else f"**Goal met by {', '.join(met)}.**" if met else
               f"**No recogniser meets the goal.** Closest: {close['name']} ({close['excluded']} of the 4 paired "
               "median-latency differences exclude 0).")  # fmt: skip
    seeds = st["seeds"]
    lines = [
        "# Recognisers worth adapting on: early, causal, against the simple rules (issue 27)",
        "",
        "Rendered by `python docs/recognisers/render.py` from `docs/recognisers/study.json`, which",
        "`python docs/recognisers/study.py` writes (the command, revision and load below). Nothing here is typed",
        "by hand.",
        "",
        f"- Run: `{doc['header']}`; wall {doc['wall_s'] / 60:.0f} min; load at the end "
        f"{', '.join(f'{x:.1f}' for x in doc['load_end'])}.",
        f"- Cohorts: {st['subjects']} subjects each, default protocol; novice seeds {seeds['novice']} (main, "
        f"signals); generalisation on the first {st['generalisation_cohorts']} of novice, expert {seeds['expert']} "
        f"and learning {seeds['learning']}. Fresh seeds: none of them tuned anything.",
        "- Protocol (docs/method.md §8): per cohort and task, half the subjects train (automatic labels), the other",
        "  half calibrate each other (Γ on one group, figures on the other, and the reverse). Figures against the",
        "  recorded intent (truth) unless said. Intervals: two-level cluster bootstrap (cohorts, then subjects), "
        f"B = {st['boot']} (signals and generalisation B = {st['boot_parts']}); in brackets, 95 %.",
        "- Feature sets: `force` = |f| only (the thesis's information); `device` = |f| plus what a real Omni",
        "  measures (FOAW tip velocity along and across the constraint normal, penetration and its rate, the force",
        "  direction against the normal). Every PBoost row names its set.",
        "",
        "## The answer",
        "",
        "Goal: at Sp 90 %, a recogniser whose paired median-latency difference against both force-now and",
        "contact-time excludes 0 on both tasks, with realised false alarms ≤ nominal + 0.03 = 0.13. Cells: a − rule",
        "(s, negative = earlier) with the cohorts whose own interval lies below 0.",
        "",
        verdict,
        "",
        *table,
        "",
    ]
    for kind in KINDS:
        for level in (0.9, 0.95):
            lines += [
                f"## {kind.capitalize()}, truth, Sp {level}",
                "",
                *main_table(r["main"][f"{kind} truth"], level),
                "",
            ]
    for kind in KINDS:
        lines += [f"## {kind.capitalize()}, against the automatic labels, Sp 0.9", "",
                  *main_table(r["main"][f"{kind} labels"], 0.9), ""]  # fmt: skip
    lines += ["## Which signals carry intent (prefix boosting, novice, truth)", "",
              "Each device group dropped from `device`, and each alone added to `force`:", ""]  # fmt: skip
    for kind in KINDS:
        lines += [f"### {kind}", "", *signals_table(r["signals"][kind]), ""]
    lines += ["## Generalisation (fitted on one population, tested on another; truth)", ""]
    for kind in KINDS:
        lines += [f"### {kind}", "", *general_table(r["general"], kind), ""]
    lines += ["## The sequential test: calibrated Γ against Wald's bound", "",
              "Wald's A = log((1 − β)/α) assumes independent samples from the true models; the calibrated Γ is what",
              "held-out subjects need (nats of cumulative log-likelihood ratio).", "", *wald_lines(doc["wald"]), "",
              "## Fit times (CPU s per fit, training half of a cohort; HMM-SPRT reuses the HMM pair of its cohort, so 0)", "", "; ".join(fit_lines(doc["fits"])), ""]  # fmt: skip
    if adaptive is not None and findings is not None:
        lines += ["## Adaptive findings with the new recogniser (docs/adaptive/findings.py, the same seeds)", "",
                  *adaptive_lines(adaptive, findings), ""]  # fmt: skip
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--json", type=Path, default=HERE / "study.json")
    ap.add_argument("--out", type=Path, default=HERE.parent / "recognisers.md")
    a = ap.parse_args()
    ad, fi = a.json.with_name("adaptive.json"), HERE.parent / "adaptive" / "findings.json"
    extra = (json.loads(ad.read_text()), json.loads(fi.read_text())) if ad.exists() else (None, None)
    a.out.write_text(render(json.loads(a.json.read_text()), *extra))
    return 0


if __name__ == "__main__":
    sys.exit(main())

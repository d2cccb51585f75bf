"""The text of docs/results.md's block and the helpers the README's headline shares (bench/render_readme.py):
the tables of the held-out figures of bench/results/headline.json, their intervals and per-cohort values, and
the verdicts recomputed from the rows (models.evaluation.verdicts)."""

from __future__ import annotations

from models.evaluation import verdicts as V

LEVEL = V.LEVEL
AGAINST_TEXT = {
    "truth": "the virtual subjects' recorded intent (ground truth)",
    "labels": "the automatic labels (models.labels)",
}
BASE_TEXT = {"baseline": "force now", "contact time": "contact time so far"}


# ---------------------------------------------------------------- small helpers


def _table(header: list[str], rows: list[list]) -> list[str]:
    out = ["| " + " | ".join(header) + " |", "| " + " | ".join("---" for _ in header) + " |"]
    return out + ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]


def _pct(x: float) -> str:
    return f"{100 * x:g} %"


def _num(x, digits: int = 3) -> str:
    return "—" if x is None else f"{x:.{digits}f}"


def fmt(r: dict | None, digits: int = 3, cap: float | None = None) -> str:
    """'value [lo, hi]'; 'too few' without a value; a latency at the cap reads '≥ cap'."""
    if not r or r.get("value") is None:
        return "too few"
    v, lo, hi = r["value"], r.get("lo"), r.get("hi")
    s = f"≥ {cap:g}" if cap is not None and v >= cap - 1e-9 else f"{v:.{digits}f}"
    if lo is not None and hi is not None and hi > lo:
        s += f" [{lo:.{digits}f}, {hi:.{digits}f}]"
    return s


def per_cohort(r: dict | None, digits: int = 2) -> str:
    """The per-cohort values in cohort order, 'a / b / c'."""
    if not r:
        return "—"
    return " / ".join("—" if x is None else f"{x:.{digits}f}" for x in r["cohorts"])


def evaluation(h: dict, kind: str, against: str | None = None) -> dict:
    return h["results"][kind][against or h["headline_against"]]


def ix(h: dict, kind: str, against: str | None = None) -> dict:
    return V.index(evaluation(h, kind, against)["rows"])


def names(h: dict, kind: str) -> list[str]:
    rows = evaluation(h, kind)["rows"]
    return list(dict.fromkeys(r["who"] for r in rows if "|" not in r["who"] and r["who"] != "contacts"))


def kinds(h: dict) -> list[str]:
    return sorted(h["results"])


def n_cohorts(h: dict) -> int:
    return len(h["cohorts"])


def cap(h: dict) -> float:
    return float(evaluation(h, kinds(h)[0])["settings"]["cap"])


def _holds(k: int, h: dict) -> str:
    return f"{k} of {n_cohorts(h)} cohorts"


def seeds_text(h: dict) -> str:
    seeds = [c["seed"] for c in h["cohorts"]]
    subs = sorted({c["subjects"] for c in h["cohorts"]})
    preset = h["preset"] if isinstance(h["preset"], str) else ", ".join(h["preset"])
    return (
        f"{len(seeds)} cohorts (seeds {', '.join(map(str, seeds))}; "
        f"{'/'.join(map(str, subs))} subjects each, preset {preset})"
    )


def provenance(h: dict) -> str:
    m = h["machine"]
    load = f"load {m['load_start'][0]:.1f} at the start, {m['load_end'][0]:.1f} at the end"
    total = h["timings"].get("total")
    took = f"; {total / 60:.1f} min in all, cohorts included" if total else ""
    return f"`{h['command']}` at git `{h['revision']}` ({h['created'][:10]}; {load} on {m['cpus']} cores{took})"


# ---------------------------------------------------------------- verdicts, recomputed from the rows


def baseline_verdicts(h: dict, kind: str, against: str | None = None) -> list[dict]:
    rows = evaluation(h, kind, against)["rows"]
    return V.baseline_verdicts(rows, names(h, kind))


def nets_decision(h: dict) -> dict:
    """The nets' training mode decided by the paired whole − prefixes restricted mean latency at Sp 90 %
    over tasks and nets, on the headline's evaluation (models.evaluation.verdicts.nets_mode)."""
    return V.nets_mode({k: evaluation(h, k)["rows"] for k in kinds(h)})


def positive_findings(h: dict, kind: str) -> list[list[str]]:
    """Per recogniser and simple rule, every paired difference whose interval lies on the recogniser's side:
    rows [task, recogniser, rule, "figure Δ [lo, hi] (k/C); …"] (rows without one are left out)."""
    x, out = ix(h, kind), []
    figs = [("latency_rmst", LEVEL, None, -1, "restricted mean latency", " s")]
    figs += [("se", LEVEL, t, 1, f"Se at {t:g} s", "") for t in evaluation(h, kind)["settings"]["se_times"]]
    figs += [("before_peak", LEVEL, None, 1, "before own peak", "")]
    figs += [("auc", None, t, 1, f"AUC at {t:g} s", "") for t in evaluation(h, kind)["settings"]["roc_times"]]
    for n in names(h, kind):
        if n in V.BASELINES:
            continue
        for b in V.BASELINES:
            cells = []
            for fig, lv, at, good, text, unit in figs:
                d = V.difference(x, n, b, (fig, lv, at))
                if d is None or V.side(d["lo"], d["hi"]) != good:
                    continue
                cells.append(
                    f"{text} {d['value']:+.3f}{unit} [{d['lo']:+.3f}, {d['hi']:+.3f}] "
                    f"({V.holds_in(d, good)}/{n_cohorts(h)})"
                )
            if cells:
                out.append([kind, n, BASE_TEXT[b], "; ".join(cells)])
    return out


# ---------------------------------------------------------------- docs/results.md


def _intro(h: dict) -> list[str]:
    a = h["headline_against"]
    b = h["bootstrap"]
    return [
        f"**{seeds_text(h)}**, every figure held out: {h['protocol']['split']} (split seed "
        f"{h['protocol']['split_seed']}; recognisers trained on {h['protocol']['training_labels']} labels). "
        f"Scored against **{AGAINST_TEXT[a]}**"
        + (" (the same against the automatic labels at the end)." if a == "truth" else ".")
        + f" Produced by {provenance(h)}.",
        "",
        f"Intervals: 95 % percentile, two-level cluster bootstrap ({b['levels']}), B = {b['B']}, seed "
        f'{b["seed"]}. "per cohort" lists each cohort\'s own value in seed order; a verdict states in how many '
        "cohorts it holds (that cohort's own subject-level interval on the same side). Latencies are capped at "
        f"{cap(h):g} s (the grid's end; its last time is 3.99 s): a median that Kaplan–Meier never brings "
        f"below one half reads ≥ {cap(h):g}.",
        "",
    ]


def _operating_table(h: dict, against: str | None = None) -> list[str]:
    c = cap(h)
    rows = []
    for k in kinds(h):
        x = ix(h, k, against)
        for n in names(h, k):
            rows.append(
                [
                    k,
                    n,
                    fmt(x.get((n, "false_alarm", LEVEL, None))),
                    per_cohort(x.get((n, "false_alarm", LEVEL, None))),
                    fmt(x.get((n, "latency_median", LEVEL, None)), cap=c),
                    fmt(x.get((n, "latency_rmst", LEVEL, None))),
                    per_cohort(x.get((n, "latency_rmst", LEVEL, None))),
                    fmt(x.get((n, "before_peak", LEVEL, None))),
                ]
            )
    head = ["task", "recogniser", "false alarms (nominal 0.10)", "per cohort", "median latency s"]
    head += ["restricted mean latency s", "per cohort", "detected before own peak"]
    return _table(head, rows)


def _se_table(h: dict) -> list[str]:
    rows = []
    for k in kinds(h):
        x = ix(h, k)
        ts = evaluation(h, k)["settings"]["se_times"]
        for n in names(h, k):
            rows.append([k, n] + [fmt(x.get((n, "se", LEVEL, t))) for t in ts])
        rows.append([k, "*ceiling: still in contact*"] + [fmt(x.get(("contacts", "ceiling", None, t))) for t in ts])
    ts = evaluation(h, kinds(h)[0])["settings"]["se_times"]
    return _table(["task", "recogniser"] + [f"Se at {t:g} s" for t in ts], rows)


def _contacts_text(h: dict) -> list[str]:
    parts = []
    for k in kinds(h):
        x = ix(h, k)
        se_max = x.get(("contacts", "se_max", None, None))
        u = x.get(("contacts", "unintentional_in_contact", None, 0.5))
        i1 = x.get(("contacts", "ceiling", None, 1.0))
        parts.append(
            f"{k}: {fmt(se_max)} of the intentional test contacts are still in contact at the first decision "
            f"time (per cohort {per_cohort(se_max)}), the most any online Se can ever reach: Se > 90 % needs "
            f"nearly every one of them flagged; {fmt(i1)} are still in contact at 1 s; {fmt(u)} of the "
            f"unintentional contacts last 0.5 s (per cohort {per_cohort(u)})."
        )
    return [" ".join(parts), ""]


def _auc_table(h: dict, against: str | None = None) -> list[str]:
    rows, ts = [], [t for t in evaluation(h, kinds(h)[0])["settings"]["roc_times"] if t <= 1.0]
    for k in kinds(h):
        x = ix(h, k, against)
        rows += [[k, n] + [fmt(x.get((n, "auc", None, t))) for t in ts] for n in names(h, k)]
    return _table(["task", "recogniser"] + [f"AUC {t:g} s" for t in ts], rows)


def _levels_table(h: dict) -> list[str]:
    rows = []
    levels = evaluation(h, kinds(h)[0])["settings"]["levels"]
    for k in kinds(h):
        x = ix(h, k)
        for n in names(h, k):
            cells = []
            for lv in levels:
                r, d = x.get((n, "false_alarm", lv, None)), x.get((n, "false_alarm_insample", lv, None))
                cells.append(f"{fmt(r)} ({_num(d and d['value'])})")
            rows.append([k, n] + cells)
    return _table(["task", "recogniser"] + [f"Sp {_pct(lv)}: {1 - lv:.3g}" for lv in levels], rows)


def _verdict_cell(v: dict, h: dict) -> str:
    if v["value"] is None:
        return "—"
    word = {"faster": "**faster**", "slower": "slower", "undecided": "undecided"}[v["verdict"]]
    fa = "; more false alarms" if v["more_false_alarms"] else ""
    where = "faster" if v["verdict"] != "slower" else "slower"
    return f"{v['value']:+.3f} [{v['lo']:+.3f}, {v['hi']:+.3f}]: {word} ({where} in {_holds(v['holds_in'], h)}{fa})"


def _baselines_table(h: dict) -> list[str]:
    rows = []
    for k in kinds(h):
        for f in baseline_verdicts(h, k):
            cells = [_verdict_cell(f["against"][b], h) if b in f["against"] else "—" for b in V.BASELINES]
            both = "**yes**" if f["beats_both"] else "no"
            rows.append([k, f["recogniser"], *cells, f"{both} (both in {_holds(f['holds_in'], h)})"])
    head = ["task", "recogniser", "− force now (s)", "− contact time so far (s)", "beats both"]
    return _table(head, rows)


def _nets_text(h: dict) -> list[str]:
    d = nets_decision(h)
    if not d["pairs"]:
        return ["**Nets' default training mode:** not measured in this file (no run with `--mode both`).", ""]
    span = f"whole − prefixes from {d['min']:+.3f} s to {d['max']:+.3f} s" if d["min"] is not None else "no figures"
    head = (
        f"**Nets' default training mode: `{d['mode']}`**"
        if d["mode"] != "undecided"
        else ("**Nets' default training mode: undecided**")
    )
    rule = (
        f" — restricted mean latency at Sp 90 % over {len(d['pairs'])} pairs (task × net): {span}; the interval "
        f"lies above 0 (whole slower) in {d['slower']}, below in {d['faster']}."
    )
    tail = (
        " The default stays `whole` (the thesis)."
        if d["mode"] == "undecided"
        else (f" `{'whole' if d['mode'] == 'prefixes' else 'prefixes'}` stays available (`--mode`, the analysis page).")
    )
    rows = [
        [
            p["kind"],
            p["net"],
            fmt(p),
            f"slower in {p['slower_in']}, faster in {p['faster_in']} of {p['n_cohorts']}",
            fmt(p["auc_025"]) if p["auc_025"] else "—",
        ]
        for p in d["pairs"]
    ]
    table = _table(
        [
            "task",
            "net",
            "whole − prefixes, restricted mean latency s",
            "whole, by cohort",
            "whole − prefixes, AUC 0.25 s",
        ],
        rows,
    )
    return [head + rule + tail, ""] + table + [""]


def _thesis_findings(h: dict) -> list[str]:
    rows = []
    for k in kinds(h):
        x = ix(h, k)
        for n in names(h, k):
            r = x.get((n, "auc_gain", None, None))
            s = V.side(r and r["lo"], r and r["hi"]) if r else 0
            rows.append(
                [
                    k,
                    f"{n}: active AUC grows from 0.1 s to 0.25 s",
                    fmt(r),
                    {1: "holds", -1: "fails", 0: "undecided"}[s],
                    _holds(V.holds_in(r, 1), h),
                ]
            )
        if all(f"{n}" in names(h, k) for n in ("HMM",)) and any(n.startswith("StNN") for n in names(h, k)):
            st = "StNN (whole)" if "StNN (whole)" in names(h, k) else "StNN"
            sp = "SpNN (whole)" if "SpNN (whole)" in names(h, k) else "SpNN"
            a, b = V.compare(x, st, "HMM"), V.compare(x, "HMM", sp)
            ok = a["verdict"] == "faster" and b["verdict"] == "faster"
            bad = "slower" in (a["verdict"], b["verdict"])
            rows.append(
                [
                    k,
                    f"fastest at Sp 90 %: {st}, then HMM, then {sp} (thesis)",
                    f"{st} − HMM {_num(a['value'])} s, HMM − {sp} {_num(b['value'])} s",
                    "holds" if ok else "fails" if bad else "undecided",
                    "—",
                ]
            )
    rows.append(["both", "a higher Sp delays the profile", "—", "by construction (Γ grows with Sp)", "—"])
    return _table(["task", "finding", "figure", "status", "holds in"], rows)


def _tmin_table(h: dict) -> list[str]:
    rows = []
    c = cap(h)
    levels = evaluation(h, kinds(h)[0])["settings"]["levels"]
    for k in kinds(h):
        x = ix(h, k)
        for lv in levels:
            rows.append([k, _pct(lv)] + [_tmin_cell(x.get((n, "tmin", lv, None)), c) for n in names(h, k)])
    return _table(["task", "Sp level"] + names(h, kinds(h)[0]), rows)


def _tmin_cell(r: dict | None, c: float) -> str:
    if not r or r["value"] is None:
        return "too few"
    if all(v is not None and v >= c - 1e-9 for v in r["cohorts"]):
        return "never"
    reached = sum(v is not None and v < c - 1e-9 for v in r["cohorts"])
    return f"{fmt(r)} (reached in {reached})"


def _labeller(h: dict) -> list[str]:
    rows = []
    for k, per in sorted(h.get("labeller", {}).items()):
        for c, a in zip(h["cohorts"], per):
            rows.append([k, c["name"], a["n"], f"{100 * a['accuracy']:.1f} %", f"{a['kappa']:.3f}"])
    return _table(["task", "cohort", "segments", "agreement", "Cohen's κ"], rows)


def _section(title: str, body: list[str]) -> list[str]:
    return [title, "", *body, ""]


def _figure_sections(h: dict) -> list[str]:
    return (
        _section(
            "**Operating points at Sp 90 % and detection latency** (Γ from the calibration subjects; latency by "
            "Kaplan–Meier over the contacts that end undetected):",
            _operating_table(h),
        )
        + _section(
            "**Sensitivity at fixed times at Sp 90 %**, beside the ceiling (share of intentional contacts still in "
            "contact, the most a detection during contact can reach then):",
            _se_table(h),
        )
        + _contacts_text(h)
        + _section(
            "**Active AUC** (threshold-free; among the test contacts still in contact; too few = under 10 of a "
            "class left):",
            _auc_table(h),
        )
        + _section(
            "**Realised false-alarm share at every specificity level** (nominal 1 − Sp in the header), with the "
            "in-sample diagnostic in brackets (Γ chosen on the scored contacts themselves: never above nominal, "
            "by construction):",
            _levels_table(h),
        )
    )


def _verdict_sections(h: dict) -> list[str]:
    pos = [p for k in kinds(h) for p in positive_findings(h, k)]
    holds = (
        _table(["task", "recogniser", "against", "in the recogniser's favour: difference [interval] (cohorts)"], pos)
        if pos
        else ["None: no recogniser's interval excludes a tie with a simple rule."]
    )
    return (
        _section(
            "**Against the two simple rules** (paired difference of the restricted mean latency at Sp 90 %, s; "
            "negative = the recogniser is faster):",
            _baselines_table(h),
        )
        + _section(
            "**What holds** (every paired difference against a simple rule whose interval lies in the "
            "recogniser's favour: shorter restricted mean latency, higher Se at a fixed time, more contacts "
            "detected before their own peak, higher active AUC; the cohorts whose own interval agrees):",
            holds,
        )
        + _nets_text(h)
        + _section("**The thesis's qualitative findings:**", _thesis_findings(h))
        + _section(
            '**t_min at Se > 90 %** (the thesis\'s criterion, trigger convention, held-out Γ): "never" = in no '
            "cohort; otherwise the mean over cohorts with the cohorts that never reach it counted at the cap:",
            _tmin_table(h),
        )
    )


def results_lines(h: dict) -> list[str]:
    """The lines of docs/results.md's block, between its markers."""
    L = [""] + _intro(h) + _figure_sections(h) + _verdict_sections(h)
    if h["headline_against"] == "truth" and all("labels" in h["results"][k] for k in kinds(h)):
        L += _section(
            "**Against the automatic labels** (the same models and operating-point protocol; what a lab with "
            "people, who record no intent, would report):",
            _operating_table(h, "labels") + [""] + _auc_table(h, "labels"),
        )
    if h.get("labeller"):
        L += _section("Automatic labels against the recorded intent (every segment of each cohort):", _labeller(h))
    return L

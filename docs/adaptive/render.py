"""Render docs/adaptive/findings.md and findings.svg (the Pareto view) from the committed findings.json.

    .venv/bin/python docs/adaptive/findings.py > docs/adaptive/findings.json   # the studies (long)
    .venv/bin/python docs/adaptive/render.py            # writes findings.md and findings.svg
    .venv/bin/python docs/adaptive/render.py --check    # exit 1 if either is out of date

Every figure on the page comes from findings.json; nothing is typed by hand.
"""

from __future__ import annotations

import argparse
import io
import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
MM = 1e3
NAMES = {"baseline": "force now (baseline)", "stnn": "StNN", "hmm": "parallel HMMs"}


def _ci(cell: dict, k: float = 1.0, digits: int = 3, sign: bool = True) -> str:
    if cell["value"] is None:
        return "—"
    v = f"{k * cell['value']:+.{digits}f}" if sign else f"{k * cell['value']:.{digits}f}"
    if cell["lo"] is None or cell["hi"] is None:
        return v
    return f"{v} [{k * cell['lo']:.{digits}f}, {k * cell['hi']:.{digits}f}]"


def _intro(d: dict) -> list[str]:
    st = d["settings"]
    seeds, train = st["seeds"], st["train_seeds"]
    return [
        "# Adaptive vs fixed: which recogniser to adapt on, over cohorts",
        "",
        f"```\n{d['header']}\n```",
        "",
        f"Rendered by `python docs/adaptive/render.py` from docs/adaptive/findings.json. {st['subjects']} study "
        f"subjects ({st['preset']}) per cohort, cohort seeds {', '.join(map(str, seeds))} (not those the earlier "
        f"findings were read from); tasks {', '.join(map(str, st['tasks']))} of the default protocol; policy "
        f"{st['policy']}. **Γ comes from other people than the ones scored:** for each seed the recogniser is "
        f"fitted, and Γ taken in the trigger convention, on a training cohort of {st['train_subjects']} people "
        f"of cohort seed + 7919 ({', '.join(map(str, train))}), split by subject into fit and validation halves; "
        f"no study subject contributes to the fit or to Γ. Each study: paired differences adaptive − fixed per "
        f"subject; pooled over the {len(seeds)} cohorts with a two-level bootstrap (cohorts, then subjects; "
        f"B = {st['bootstrap']['B']}, seed {st['bootstrap']['seed']}), 95 % percentile intervals. Δ accidental "
        "penetration: mean peak penetration of the unintentional segments; Δ push: mean force over the rows of "
        "intentional violation; false yields: unintentional segments with a decision, per trial (adaptive "
        "block); latency: mean over the detected intentional segments of the first decision after the "
        "segment's start (adaptive block; undetected segments left out).",
    ]


def _pareto_table(d: dict) -> list[str]:
    out = [
        "",
        "## Pareto view over Sp (pooled over the cohorts)",
        "",
        "![Δ push force against Δ accidental penetration per recogniser and Sp](findings.svg)",
        "",
        "| recogniser | Sp | Δ push mean N | Δ accidental pen mm | false yields / trial | latency s | Δ accidental "
        "pen mm per seed | push lowered (interval < 0) | accidental deeper (interval > 0) |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for p in d["pooled"]:
        f = p["figures"]
        per_seed = [s for s in d["studies"] if (s["model"], s["sp"]) == (p["model"], p["sp"])]
        seeds = ", ".join(
            f"{MM * s['figures']['accidental_pen']['difference']['value']:+.2f}"
            if s["figures"]["accidental_pen"]["difference"]["value"] is not None
            else "—"
            for s in per_seed
        )
        n = len(p["seeds"])
        out.append(
            f"| {NAMES.get(p['model'], p['model'])} | {p['sp']:g} | {_ci(f['push_mean']['difference'])} | "
            f"{_ci(f['accidental_pen']['difference'], MM)} | {_ci(f['false_yields']['adaptive'], sign=False)} | "
            f"{_ci(f['latency']['adaptive'], digits=2, sign=False)} | {seeds} | {p['push_lowered_in']}/{n} | "
            f"{p['deeper_in']}/{n} |"
        )
    return out


def _span(cells: list[dict], k: float = 1.0, digits: int = 3, sign: str = "+") -> str:
    v = [k * c["value"] for c in cells if c["value"] is not None]
    return f"{min(v):{sign}.{digits}f} to {max(v):{sign}.{digits}f}" if v else "—"


def _range(counts: list[int]) -> str:
    return f"{min(counts)}" if min(counts) == max(counts) else f"{min(counts)}–{max(counts)}"


def pareto_front(pooled: list[dict]) -> list[dict]:
    """The pooled (recogniser, Sp) points no other point beats on both Δ push mean (lower) and Δ accidental
    penetration (lower) — on point values; identical points (Sp levels with the same Γ) count once."""
    pts = {}
    for p in pooled:
        f = p["figures"]
        x, y = f["accidental_pen"]["difference"]["value"], f["push_mean"]["difference"]["value"]
        if x is not None and y is not None:
            pts.setdefault((p["model"], x, y), p)
    front = []
    for (_, x, y), p in pts.items():
        if not any(x2 <= x and y2 <= y and (x2, y2) != (x, y) for (_, x2, y2) in pts):
            front.append(p)
    return front


def _findings(d: dict) -> list[str]:
    """Per recogniser: its figures over the Sp levels (pooled), and the Pareto front of the point values."""
    sps = d["settings"]["sps"]
    out = ["", "## What the figures say (rendered from the pooled rows above)", ""]
    for model in d["settings"]["models"]:
        rows = [p for p in d["pooled"] if p["model"] == model]
        fig = [p["figures"] for p in rows]
        push = [f["push_mean"]["difference"] for f in fig]
        pen = [f["accidental_pen"]["difference"] for f in fig]
        below = sum(c["hi"] is not None and c["hi"] < 0 for c in push)
        above = sum(c["lo"] is not None and c["lo"] > 0 for c in pen)
        n = len(rows[0]["seeds"]) if rows else 0
        out.append(
            f"- **{NAMES.get(model, model)}** over Sp {sps[0]:g}–{sps[-1]:g}: Δ push mean {_span(push)} N (interval "
            f"below 0 at {below} of {len(rows)} levels; lowered in {_range([p['push_lowered_in'] for p in rows])} of "
            f"{n} cohorts per level); Δ accidental penetration {_span(pen, MM)} mm (interval above 0 at {above} of "
            f"{len(rows)} levels; deeper in {_range([p['deeper_in'] for p in rows])} of {n} cohorts per level); "
            f"false yields {_span([f['false_yields']['adaptive'] for f in fig], sign='')} per trial; latency "
            f"{_span([f['latency']['adaptive'] for f in fig], digits=2, sign='')} s."
        )
    same = [
        f"{NAMES.get(m, m)} ({k} of {len(d['settings']['seeds'])} seeds)"
        for m in d["settings"]["models"]
        for k in [_same_gamma(d, m, sps[-2], sps[-1])]
        if len(sps) > 1 and k
    ]
    if same:
        n = [v for s in d["studies"] for v in s["validation_unintentional"].values()]
        out.append(
            f"- Sp {sps[-2]:g} and {sps[-1]:g} take the same Γ for {', '.join(same)}: Γ is the ⌈Sp·N⌉-th smallest "
            f"maximum of the N unintentional validation segments of a task kind, and N is {min(n)}–{max(n)} here "
            f"(12 validation subjects of 2 tasks), so every level above 1 − 1/N takes the largest."
        )
    front = ", ".join(f"{NAMES.get(p['model'], p['model'])} at Sp {p['sp']:g}" for p in pareto_front(d["pooled"]))
    out.append(
        f"- Pareto front of the point values (lighter pushes against shallower accidental contacts): {front}. "
        "Every other point is beaten on both figures by one of these; the intervals of neighbouring points "
        "overlap, so the front is a ranking of point values, not a verdict."
    )
    return out


def _same_gamma(d: dict, model: str, a: float, b: float) -> int:
    """Seeds in which Sp a and b gave the recogniser the same Γ on every task kind."""
    g = {(s["sp"], s["seed"]): s["gamma"] for s in d["studies"] if s["model"] == model}
    return sum(g.get((a, seed)) == g.get((b, seed)) for seed in d["settings"]["seeds"] if (a, seed) in g)


def _study_table(d: dict) -> list[str]:
    out = [
        "",
        "## Every study (one cohort each; intervals over its subjects)",
        "",
        "| recogniser | Sp | seed | Γ path / target | Δ push mean N | Δ push peak N | Δ accidental pen mm | "
        "false yields / trial | latency s |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for s in d["studies"]:
        f = s["figures"]
        g = " / ".join(f"{s['gamma'][k]:.3g}" for k in ("path", "target") if k in s["gamma"])
        out.append(
            f"| {s['model']} | {s['sp']:g} | {s['seed']} | {g} | {_ci(f['push_mean']['difference'])} | "
            f"{_ci(f['push_peak']['difference'])} | {_ci(f['accidental_pen']['difference'], MM)} | "
            f"{_ci(f['false_yields']['adaptive'], sign=False)} | {_ci(f['latency']['adaptive'], digits=2, sign=False)} |"
        )
    return out


def render_md(d: dict) -> str:
    return "\n".join(_intro(d) + _pareto_table(d) + _findings(d) + _study_table(d)) + "\n"


def pareto_figure(d: dict):
    """Δ push mean (y) against Δ accidental penetration (x), one line per recogniser through its Sp levels,
    95 % pooled intervals as error bars (a matplotlib Figure)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.0, 4.6))
    for model in d["settings"]["models"]:
        rows = [p for p in d["pooled"] if p["model"] == model]
        pen = [p["figures"]["accidental_pen"]["difference"] for p in rows]
        push = [p["figures"]["push_mean"]["difference"] for p in rows]
        if any(c["value"] is None for c in pen + push):
            continue
        x = [MM * c["value"] for c in pen]
        y = [c["value"] for c in push]
        xerr = [[MM * (c["value"] - c["lo"]) for c in pen], [MM * (c["hi"] - c["value"]) for c in pen]]
        yerr = [[c["value"] - c["lo"] for c in push], [c["hi"] - c["value"] for c in push]]
        bars = ax.errorbar(x, y, xerr=xerr, yerr=yerr, marker="o", capsize=2, label=NAMES.get(model, model))
        labels: dict[tuple[float, float], list[str]] = {}  # levels with the same Γ are one point
        for xi, yi, p in zip(x, y, rows):
            labels.setdefault((xi, yi), []).append(f"{p['sp']:g}")
        for (xi, yi), sps in labels.items():
            ax.annotate(f"Sp {' = '.join(sps)}", (xi, yi), textcoords="offset points", xytext=(4, 4), fontsize=7,
                        color=bars[0].get_color())  # fmt: skip
    ax.axhline(0.0, color="0.6", lw=0.8)
    ax.axvline(0.0, color="0.6", lw=0.8)
    ax.set_xlabel("Δ accidental penetration, adaptive − fixed (mm)   → deeper accidental contacts")
    ax.set_ylabel("Δ intentional push force (N)   ↓ lighter pushes")
    ax.set_title(f"Pooled over cohorts {', '.join(map(str, d['settings']['seeds']))} (95 % intervals)", fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def render_svg(d: dict) -> str:
    """The Pareto figure as SVG text, byte-stable (fixed hash salt, no date)."""
    import matplotlib.pyplot as plt

    plt.rcParams["svg.hashsalt"] = "aclab-adaptive-findings"  # stable ids: the file is checked for staleness
    fig = pareto_figure(d)
    buf = io.StringIO()
    fig.savefig(buf, format="svg", metadata={"Date": None})
    plt.close(fig)
    return buf.getvalue()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="only check that findings.md and findings.svg are current")
    args = ap.parse_args(argv)
    d = json.loads((HERE / "findings.json").read_text())
    want = {HERE / "findings.md": render_md(d), HERE / "findings.svg": render_svg(d)}
    if args.check:
        return 0 if all(p.exists() and p.read_text() == t for p, t in want.items()) else 1
    for p, t in want.items():
        p.write_text(t)
    return 0


if __name__ == "__main__":
    sys.exit(main())

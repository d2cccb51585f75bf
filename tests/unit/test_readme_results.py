"""The result tables (README's headline, docs/results.md, the headline's row of docs/benchmarks.md) are exactly
what bench/render_readme.py renders from the committed bench/results/headline.json, and docs/benchmarks.md's
rows what bench/render_bench_rows.py renders from the committed bench outputs (never copied by hand)."""

from __future__ import annotations

import copy
import json
import re

import pytest

from tests.support import ROOT, load_script


def _renderer():
    return load_script("bench/render_readme.py")


def _head() -> dict:
    return json.loads((ROOT / "bench" / "results" / "headline.json").read_text(encoding="utf-8"))


def _rows(head: dict, kind: str) -> list[dict]:
    return head["results"][kind][head["headline_against"]]["rows"]


def _find(rows, who, figure, level=None, at=None) -> dict:
    return next(r for r in rows if (r["who"], r["figure"], r["level"], r["at"]) == (who, figure, level, at))


def test_committed_headline_is_replicated_held_out_and_traceable():
    """≥ 5 cohorts of 12 subjects with their seeds and preset, a by-subject protocol, B = 1000 two-level
    intervals, a clean git revision, the load; against the truth and the labels; every interval in range."""
    head = _head()
    assert len(head["cohorts"]) >= 5 and all(c["subjects"] == 12 and c["seed"] is not None for c in head["cohorts"])
    assert len({c["seed"] for c in head["cohorts"]}) == len(head["cohorts"]) and head["preset"] == "novice"
    assert re.fullmatch(r"[0-9a-f]{7,40}", head["revision"]), head["revision"]
    assert head["bootstrap"]["B"] >= 1000 and "cohorts, then subjects" in head["bootstrap"]["levels"]
    assert "by subject" in head["protocol"]["split"] and head["headline_against"] == "truth"
    assert len(head["machine"]["load_start"]) == 3 and len(head["machine"]["load_end"]) == 3
    cap = head["results"]["path"]["truth"]["settings"]["cap"]
    for kind, by in head["results"].items():
        assert set(by) == {"truth", "labels"}, kind
        for r in by["truth"]["rows"] + by["labels"]["rows"]:
            top = cap if r["figure"].startswith(("latency", "tmin")) else 1.0
            bottom = -top if "|" in r["who"] or r["figure"] == "auc_gain" else 0.0
            for x in [r["value"], r["lo"], r["hi"], *r["cohorts"], *r["cohorts_lo"], *r["cohorts_hi"]]:
                assert x is None or bottom - 1e-9 <= x <= top + 1e-9, r
            assert len(r["cohorts"]) == len(head["cohorts"])


def test_results_block_equals_the_rendering_and_follows_the_file():
    r, head = _renderer(), _head()
    block = r.render(head)
    doc = (ROOT / "docs" / "results.md").read_text(encoding="utf-8")
    assert doc.count(r.BEGIN) == 1 and doc[doc.index(r.BEGIN) : doc.index(r.END) + len(r.END)] == block
    assert head["command"] in block and head["revision"] in block
    assert all(str(c["seed"]) in block for c in head["cohorts"])
    changed = copy.deepcopy(head)  # change one figure: the block changes with it
    row = _find(_rows(changed, "path"), "baseline", "latency_rmst", 0.9)
    row.update(value=0.123456, lo=0.1, hi=0.2)
    assert "0.123 [0.100, 0.200]" in r.render(changed)


def test_a_verdict_follows_its_interval():
    """Make a recogniser's paired restricted-mean difference against both rules lie below 0 in every cohort:
    the rendered verdict becomes "beats both", in every cohort."""
    r, head = _renderer(), _head()
    changed = copy.deepcopy(head)
    kind = "target"
    name = next(n for n in r.names(changed, kind) if n not in ("baseline", "contact time"))
    n_c = len(head["cohorts"])
    for b in ("baseline", "contact time"):
        for row in _rows(changed, kind):
            if row["figure"] == "latency_rmst" and row["level"] == 0.9 and row["who"] in (f"{name}|{b}", f"{b}|{name}"):
                s = 1 if row["who"].startswith(name) else -1
                row.update(value=-0.5 * s, lo=min(-0.9 * s, -0.1 * s), hi=max(-0.9 * s, -0.1 * s))
                row.update(
                    cohorts=[-0.5 * s] * n_c,
                    cohorts_lo=[min(-0.9 * s, -0.1 * s)] * n_c,
                    cohorts_hi=[max(-0.9 * s, -0.1 * s)] * n_c,
                )
    v = next(f for f in r.baseline_verdicts(changed, kind) if f["recogniser"] == name)
    assert v["beats_both"] and v["holds_in"] == n_c
    assert f"| {kind} | {name} |" in r.render_front(changed) and f"**yes** ({n_c}/{n_c})" in r.render_front(changed)


def test_benchmark_row_of_the_headline_is_rendered_from_it():
    r, head = _renderer(), _head()
    doc = (ROOT / "docs" / "benchmarks.md").read_text(encoding="utf-8")
    bench = r.render_bench(head)
    assert doc[doc.index(r.BENCH_BEGIN) : doc.index(r.BENCH_END) + len(r.BENCH_END)] == bench
    assert f"**{head['timings']['total'] / 60:.1f} min** wall" in bench and head["command"] in bench
    assert f"{head['machine']['load_start'][0]:.1f} → {head['machine']['load_end'][0]:.1f}" in bench


def test_readme_headline_is_rendered_from_the_committed_headline():
    r, head = _renderer(), _head()
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    front = r.render_front(head)
    assert readme.count(r.FRONT_BEGIN) == 1
    assert readme[readme.index(r.FRONT_BEGIN) : readme.index(r.FRONT_END) + len(r.FRONT_END)] == front
    assert head["command"] in front and "recorded intent" in front and "Kaplan–Meier" in front
    changed = copy.deepcopy(head)
    _find(_rows(changed, "path"), "baseline", "latency_median", 0.9).update(value=0.4321, lo=None, hi=None)
    assert "0.432" in r.render_front(changed) and r.render_front(changed) != front
    for path, text in r.renderings(head).items():  # every file the script writes is current
        assert text == path.read_text(encoding="utf-8"), f"{path.name} is stale: run bench/render_readme.py"


def test_no_figure_outside_a_rendered_block():
    """Every sentence of the README and docs/results.md that quotes a result is rendered: outside the
    generated blocks and code, no decimal figure (0.85, 1.2 s, 0.5 mm) and no 'AUC 0.x'."""
    r = _renderer()
    pattern = re.compile(r"(?<![\w.=])(?:0\.\d+|\d+\.\d+ ?(?:s|mm|ms|N)\b)")
    for path, blocks in (("README.md", [(r.FRONT_BEGIN, r.FRONT_END)]), ("docs/results.md", [(r.BEGIN, r.END)])):
        text = (ROOT / path).read_text(encoding="utf-8")
        for begin, end in blocks:
            text = text[: text.index(begin)] + text[text.index(end) + len(end) :]
        text = re.sub(r"```.*?```", "", text, flags=re.S)
        text = re.sub(r"`[^`]*`", "", text)
        found = pattern.findall(text)
        assert not found, f"{path}: figures typed outside a rendered block: {found}"


def test_readme_is_a_short_front_door():
    """The README says what aclab is, the two commands and the headline, and points to docs/ for the rest:
    every document it names exists."""
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert len(readme.splitlines()) <= 250
    for cmd in ("make run", "make test", "make lint", "make test-fast"):
        assert f"{cmd} " in readme or f"{cmd}\n" in readme or f"`{cmd}`" in readme, cmd
    named = set(re.findall(r"`(docs/[\w/.-]+\.md)`", readme))
    assert len(named) >= 10 and all((ROOT / p).is_file() for p in named), named


def test_nets_default_mode_is_the_measured_decision():
    """The code's default training mode of the nets is what the committed measurement decides, and the
    decision follows the figures: whole slower in every pair (interval above 0) → prefixes; below → whole."""
    from models.nets import DEFAULT_MODE, MODES  # the nets' own default (models.net_modes)

    r, head = _renderer(), _head()
    d = r.nets_decision(head)
    assert len(d["pairs"]) == 4, "the committed headline measures whole against prefixes for both nets and tasks"
    assert DEFAULT_MODE == d["default"] and set(MODES) == {"whole", "prefixes"}
    for sign, mode in ((1, "prefixes"), (-1, "whole")):
        made = copy.deepcopy(head)
        for kind in made["results"]:
            for row in _rows(made, kind):
                if (
                    row["figure"] == "latency_rmst"
                    and row["level"] == 0.9
                    and re.fullmatch(r"(StNN|SpNN) \(whole\)\|\1 \(prefixes\)", row["who"])
                ):
                    row.update(value=0.5 * sign, lo=min(0.1 * sign, 0.9 * sign), hi=max(0.1 * sign, 0.9 * sign))
        assert r.nets_decision(made)["mode"] == mode
    text = r.render(head)
    assert (
        f"**Nets' default training mode: `{d['mode']}`**"
        if d["mode"] != "undecided"
        else "**Nets' default training mode: undecided**"
    ) in text


def _bench_rows():
    return load_script("bench/render_bench_rows.py")


def _copy_sources(r, tmp_path) -> None:
    """Every committed bench output the rows render, copied under tmp_path (to be edited there)."""
    for rel in r.SOURCES.values():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text((ROOT / rel).read_text(encoding="utf-8"), encoding="utf-8")


def test_readme_bench_rows_are_rendered_from_the_committed_bench_outputs(tmp_path):
    r = _bench_rows()
    readme = (ROOT / "docs" / "benchmarks.md").read_text(encoding="utf-8")
    block = r.render(r.rows())
    assert readme.count(r.BEGIN) == 1 and readme[readme.index(r.BEGIN) : readme.index(r.END) + len(r.END)] == block
    # the rendering follows the files: a different compiled-step figure changes the row and its verdict …
    _copy_sources(r, tmp_path)
    step = tmp_path / r.SOURCES["servo_step"]
    text = step.read_text(encoding="utf-8")
    x = re.search(r"=\s+([\d.]+)× real time per core \(goal ≥ 500", text).group(1)
    step.write_text(text.replace(f"{x}× real time per core (goal", "612.5× real time per core (goal"), encoding="utf-8")
    fast = r.rows(tmp_path)[0]
    assert "612.5× real time per core" in fast[2] and fast[4] == "yes"
    # … and a file that lost a figure is an error, never a silently empty cell
    step.write_text("nothing here\n", encoding="utf-8")
    with pytest.raises(r.ShapeError, match="servo_step"):
        r.rows(tmp_path)


def test_the_live_adaptive_rows_follow_their_bench_output(tmp_path):
    """A live adaptive step p99 over 200 µs, or an |m − 1| over 1e-3, turns its row's verdict to no."""
    r = _bench_rows()
    _copy_sources(r, tmp_path)
    live = tmp_path / r.SOURCES["adaptive_live"]
    text = live.read_text(encoding="utf-8")
    step, block = r.rows(tmp_path)[-2:]
    assert "servo step inside the live servo process" in step[0] and "real-time block" in block[0]
    lines = text.splitlines()
    i = next(k for k, x in enumerate(lines) if x.strip().startswith("[adaptive modulate]"))
    lines[i] = re.sub(r"p99 [\d.]+ µs", "p99 250 µs", lines[i], count=1)
    lines[i] = re.sub(r"\|m − 1\| = [\d.e+-]+", "|m − 1| = 2.00e-03", lines[i])
    live.write_text("\n".join(lines), encoding="utf-8")
    step, block = r.rows(tmp_path)[-2:]
    assert "modulate p50" in step[2] and "**p99 250 µs**" in step[2] and step[4] == "**no**"
    assert "|m − 1| = 2.00e-03" in block[2] and block[4] == "**no**"
    live.write_text(text.replace("[adaptive yield]", "[yield?]"), encoding="utf-8")
    with pytest.raises(r.ShapeError, match="adaptive yield"):
        r.rows(tmp_path)


def test_the_startup_and_training_rows_follow_their_bench_outputs(tmp_path):
    """Issue 31's rows: the median first answer and the pooled training wall set the verdicts; models that
    differ serial vs pooled fail the training row whatever its time."""
    r = _bench_rows()
    _copy_sources(r, tmp_path)

    def row(prefix: str) -> list[str]:
        return next(x for x in r.rows(tmp_path) if x[0].startswith(prefix))

    start, train = tmp_path / r.SOURCES["startup"], tmp_path / r.SOURCES["training"]
    s_text, t_text = start.read_text(encoding="utf-8"), train.read_text(encoding="utf-8")
    start.write_text(re.sub(r"(median of \d+: first answer )[\d.]+ s", r"\g<1>1.2 s", s_text), encoding="utf-8")
    assert "**1.2 s to the first answer**" in row("server start-up")[2] and row("server start-up")[4] == "yes"
    fast = re.sub(r"(pool of \d+ processes )[\d.]+ s wall", r"\g<1>12.5 s wall", t_text)
    train.write_text(fast, encoding="utf-8")
    assert "**12.5 s wall**" in row("training of the default")[2] and row("training of the default")[4] == "yes"
    train.write_text(re.sub(r"(same fitted models serial and pooled[^:]*: )yes", r"\1NO: hmm", fast), encoding="utf-8")
    assert row("training of the default")[4].startswith("**no**")
    train.write_text(t_text.replace("median of", "middle of"), encoding="utf-8")
    with pytest.raises(r.ShapeError, match="training"):
        r.rows(tmp_path)


def test_the_report_row_follows_its_bench_output(tmp_path):
    """Issue 31's report row: over 15 s, an opening over 2 s or figures that differ from the older code's turn
    its verdict to no."""
    r = _bench_rows()
    _copy_sources(r, tmp_path)
    out = tmp_path / r.SOURCES["report"]
    text = out.read_text(encoding="utf-8")

    def row() -> list[str]:
        return next(x for x in r.rows(tmp_path) if x[0].startswith("the report alone"))

    slow = re.sub(r"^(this tree: report alone )[\d.]+ s wall", r"\g<1>16.5 s wall", text, flags=re.M)
    out.write_text(slow, encoding="utf-8")
    assert "**report 16.5 s wall**" in row()[2] and row()[4].startswith("**no**")
    late = re.sub(r"^(this tree: .*first figure drawn )[\d.]+ s", r"\g<1>2.5 s", text, flags=re.M)
    out.write_text(late, encoding="utf-8")
    assert "**opens in 2.5 s**" in row()[2] and row()[4].startswith("**no**")
    out.write_text(text.replace("SHA-256): yes", "SHA-256): no: study.json"), encoding="utf-8")
    assert row()[2].endswith("**no**") and row()[4].startswith("**no**")
    out.write_text(text.replace("same figures", "figures"), encoding="utf-8")
    with pytest.raises(r.ShapeError, match="report"):
        r.rows(tmp_path)

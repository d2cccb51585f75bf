"""The result tables (README's headline, docs/results.md, the repeats row of docs/benchmarks.md) are exactly what
bench/render_readme.py renders from the committed bench/results/headline.json, and docs/benchmarks.md's rows
what bench/render_bench_rows.py renders from the committed bench outputs (never copied by hand)."""

from __future__ import annotations

import copy
import json
import re

import pytest

from tests.support import ROOT, load_script


def _renderer():
    return load_script("bench/render_readme.py")


def test_readme_tables_equal_the_rendering_of_the_committed_headline():
    r = _renderer()
    head = json.loads((ROOT / "bench" / "results" / "headline.json").read_text(encoding="utf-8"))
    block = r.render(head)
    readme = (ROOT / "docs" / "results.md").read_text(encoding="utf-8")
    assert readme.count(r.BEGIN) == 1 and readme.count(r.END) == 1
    assert readme[readme.index(r.BEGIN) : readme.index(r.END) + len(r.END)] == block
    # the rendering follows the file: change one figure and the block changes
    changed = copy.deepcopy(head)
    kind = sorted(changed["results"])[0]
    row = next(x for x in changed["results"][kind]["random"]["figures"] if x["figure"] == "tmin")
    row["value"] = 0.123456
    assert "0.123" in r.render(changed) and r.render(changed) != block
    # the seeds and the command are in the block, and the repeats actually run (never a hand-typed number)
    assert head["command"] in block and f"Cohort seed {head['seeds']['cohort']['seed']}" in block
    n = min(sec["n_repeats"] for by in head["results"].values() for sec in by.values())
    assert r.n_repeats(head) == n and f"**{n} repeats** per split method" in block


def test_readme_benchmark_row_of_the_repeats_is_rendered_from_the_headline():
    r = _renderer()
    head = json.loads((ROOT / "bench" / "results" / "headline.json").read_text(encoding="utf-8"))
    readme = (ROOT / "docs" / "benchmarks.md").read_text(encoding="utf-8")
    bench = r.render_bench(head)
    assert readme[readme.index(r.BENCH_BEGIN) : readme.index(r.BENCH_END) + len(r.BENCH_END)] == bench
    assert f"**{head['timings']['repeats']:.0f} s** wall" in bench and head["command"] in bench
    assert ", ".join(f"{x:.1f}" for x in head["machine"]["load"]) in bench


def test_readme_headline_is_rendered_from_the_committed_headline():
    r = _renderer()
    head = json.loads((ROOT / "bench" / "results" / "headline.json").read_text(encoding="utf-8"))
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    front = r.render_front(head)
    assert readme.count(r.FRONT_BEGIN) == 1
    assert readme[readme.index(r.FRONT_BEGIN) : readme.index(r.FRONT_END) + len(r.FRONT_END)] == front
    assert head["command"] in front
    changed = copy.deepcopy(head)  # the block follows the file
    kind = sorted(changed["results"])[0]
    method = "subject" if "subject" in changed["results"][kind] else "random"
    row = next(x for x in changed["results"][kind][method]["figures"] if x["figure"] == "latency" and x["at"] == 0.9)
    row.update(value=0.4321, lo=None, hi=None)
    assert "0.432" in r.render_front(changed) and r.render_front(changed) != front
    for path, text in r.renderings(head).items():  # every file the script writes is current
        assert text == path.read_text(encoding="utf-8"), f"{path.name} is stale: run bench/render_readme.py"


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
    """The code's default training mode of the nets is what the committed measurement decides."""
    from models.nets import DEFAULT_MODE, MODES  # the nets' own default (models.net_modes)

    r = _renderer()
    head = json.loads((ROOT / "bench" / "results" / "headline.json").read_text(encoding="utf-8"))
    d = r.nets_decision(head)
    assert d["pairs"] > 0, "the committed headline measures whole against prefixes (--mode both)"
    assert DEFAULT_MODE == d["default"] and set(MODES) == {"whole", "prefixes"}
    # the decision follows the figures: every pair whole slower (interval above 0) → prefixes; below → whole
    for sign, verdict, mode in ((1, "slower", "prefixes"), (-1, "faster", "whole")):
        made = copy.deepcopy(head)
        for by in made["results"].values():
            for sec in by.values():
                for c in sec["comparisons"]:
                    if c["a"].endswith("(whole)") and c["figure"] == "t_min" and c["at"] == 0.9:
                        c.update(
                            value=sign * 0.5,
                            lo=sign * 0.1 if sign > 0 else -0.9,
                            hi=0.9 if sign > 0 else -0.1,
                            verdict=verdict,
                        )
        assert r.nets_decision(made)["mode"] == mode
    if d["mode"] == "undecided":
        assert "**Nets' default training mode: undecided**" in r.render(head)


def _bench_rows():
    return load_script("bench/render_bench_rows.py")


def test_readme_bench_rows_are_rendered_from_the_committed_bench_outputs(tmp_path):
    r = _bench_rows()
    readme = (ROOT / "docs" / "benchmarks.md").read_text(encoding="utf-8")
    block = r.render(r.rows())
    assert readme.count(r.BEGIN) == 1 and readme[readme.index(r.BEGIN) : readme.index(r.END) + len(r.END)] == block
    # the rendering follows the files: a different compiled-step figure changes the row and its verdict …
    for rel in r.SOURCES.values():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text((ROOT / rel).read_text(encoding="utf-8"), encoding="utf-8")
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
    for rel in r.SOURCES.values():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text((ROOT / rel).read_text(encoding="utf-8"), encoding="utf-8")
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
    for rel in r.SOURCES.values():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text((ROOT / rel).read_text(encoding="utf-8"), encoding="utf-8")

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

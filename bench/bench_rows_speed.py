"""docs/benchmarks.md's bench rows of issue 31's start-up, training and report goals (bench/render_bench_rows.py)."""

from __future__ import annotations

import re

from bench.bench_rows_common import ShapeError, _num, _yes

GOAL_STARTUP_S, GOAL_TRAINING_S = 1.5, 30.0
GOAL_REPORT_S, GOAL_OPEN_S = 15.0, 2.0


def _load_span(text: str, src: str) -> str:
    a = _num(r"load average \(1 min\) before ([\d.]+)", text, src)
    b = _num(r"load average \(1 min\) before [\d.]+, after ([\d.]+)", text, src)
    return f"{a:g}–{b:g}"


def _command(text: str, src: str) -> str:
    """The command on the output's header line ("$ python bench/… args   # time, git rev, load")."""
    m = re.match(r"\$ (python \S+(?: [^#\s]+)*)\s+#", text)
    if m is None:
        raise ShapeError(f"{src}: no header line (re-run the bench)")
    return m.group(1)


def _at_load(ok: bool) -> str:
    return _yes(ok) + ("" if ok else " (at this load: re-run on a quiet machine)")


def _startup(text: str, src: str) -> list[str]:
    m = re.search(
        r"median of (\d+): first answer ([\d.]+) s wall .*?server CPU ([\d.]+) s; servo warm at ([\d.]+) s", text
    )
    if m is None:
        raise ShapeError(f"{src}: no 'median of N: first answer' line (re-run the bench)")
    runs, wall, cpu, warm = int(m.group(1)), float(m.group(2)), float(m.group(3)), float(m.group(4))
    heavy = re.search(r"heavy packages loaded: (.+)$", text, re.M)
    imp = _num(r"create_app\(\) in a fresh interpreter: ([\d.]+) s CPU", text, src)
    deferred = _num(r"imported after it in the same interpreter: ([\d.]+) s CPU more", text, src)
    first = re.search(r"every run answered first with servo (\S+), then warm", text)
    if heavy is None or first is None:
        raise ShapeError(f"{src}: no heavy-packages or servo line (re-run the bench)")
    other = re.search(
        r"git (\w+), alternating with these runs: median first answer ([\d.]+) s wall, server CPU ([\d.]+) s", text
    )
    versus = (
        f"; beside it in the same run, git {other.group(1)}: {float(other.group(2)):g} s, server CPU "
        f"{float(other.group(3)):g} s"
        if other
        else ""
    )
    return [
        "server start-up: `aclab serve` on a fresh store until its first `GET /api/health` answer",
        f"`{_command(text, src)}` (output: `{src}`)",
        f"load {_load_span(text, src)}: **{wall:g} s to the first answer** (median of {runs} starts; server CPU "
        f"{cpu:g} s), health said servo {first.group(1)}, then warm at {warm:g} s; importing the server and building "
        f"the app: {imp:g} s CPU, heavy packages loaded: {heavy.group(1)} (those it now loads on first use: "
        f"{deferred:g} s CPU more){versus}",
        f"≤ {GOAL_STARTUP_S:g} s",
        _at_load(wall <= GOAL_STARTUP_S),
    ]


def _training(text: str, src: str) -> list[str]:
    m = re.search(
        r"median of (\d+): training stage serial ([\d.]+) s wall \(CPU ([\d.]+) s\); pool of (\d+) processes "
        r"([\d.]+) s wall \(CPU ([\d.]+) s",
        text,
    )
    if m is None:
        raise ShapeError(f"{src}: no 'median of N: training stage' line (re-run the bench)")
    serial, s_cpu, workers, pooled, p_cpu = (float(m.group(i)) for i in (2, 3, 4, 5, 6))
    hmm = re.findall(r"^hmm \((\w+)\)\s+[\d.]+ s\s+([\d.]+) s", text, re.M)
    same = re.search(r"same fitted models serial and pooled[^:]*: (yes|NO)", text)
    if not hmm or same is None:
        raise ShapeError(f"{src}: no HMM rows or no same-models line (re-run the bench)")
    bound = _num(r"this process's CPU\) = ([\d.]+) s wall", text, src)
    return [
        "training of the default cohort's two datasets (HMM, StNN, SpNN, the two baselines), serially and on a pool "
        "of processes, side by side",
        f"`python bench/bench_training.py --rounds 3` (output: `{src}`)",
        f"load {_load_span(text, src)}: pool of {workers:g}: **{pooled:g} s wall** (CPU {p_cpu:g} s with the pool's "
        f"processes); serial {serial:g} s wall (CPU {s_cpu:g} s) = {serial / pooled:.2f}×; HMM fit CPU "
        + ", ".join(f"{k} {v} s" for k, v in hmm)
        + f"; same fitted models serial and pooled: {'yes' if same.group(1) == 'yes' else '**no**'}; on "
        f"{workers:g} idle cores at least {bound:g} s pooled, {s_cpu:g} s serial (CPU bounds)",
        f"≤ {GOAL_TRAINING_S:g} s wall on 2 cores",
        _at_load(pooled <= GOAL_TRAINING_S and same.group(1) == "yes"),
    ]


_TREE = (
    r"^(this tree|git \w+): report alone ([\d.]+) s wall, ([\d.]+) s CPU \(medians of (\d+)\); index.html ([\d.]+) MB; "
    r"opens: load event ([\d.]+) s, first figure drawn ([\d.]+) s"
)


def _report(text: str, src: str) -> list[str]:
    trees = {m[0]: m[1:] for m in re.findall(_TREE, text, re.M)}
    same = re.search(r"same figures \(every CSV and study.json, SHA-256\): (yes|no.*)$", text, re.M)
    if "this tree" not in trees or len(trees) != 2 or same is None:
        raise ShapeError(f"{src}: no 'this tree: report alone' and 'git REV: …' lines or no same-figures line")
    (wall, cpu, n, mb, _, first), other = trees.pop("this tree"), next(iter(trees.items()))
    cold = re.search(r"this tree in a fresh process, its imports included: ([\d.]+) s wall", text)
    loads = [float(x) for x in re.findall(r"load ([\d.]+) → ([\d.]+)", text) for x in x]
    if cold is None or not loads:
        raise ShapeError(f"{src}: no fresh-process line or no loads (re-run the bench)")
    ow, oc, _, omb, _, ofirst = other[1]
    ok = float(wall) <= GOAL_REPORT_S and float(first) <= GOAL_OPEN_S and same.group(1) == "yes"
    return [
        "the report alone (HTML, PDF, CSV, ZIP; B = 1000) of the default 12-subject cohort's two datasets, and the "
        "HTML report opening in headless Chromium (first figure drawn), beside the code before issue 31 in one run",
        f"`{_command(text, src)}` (output: `{src}`)",
        f"load {min(loads):g}–{max(loads):g}: **report {float(wall):g} s wall** (CPU {float(cpu):g} s, median of {n}; "
        f"{float(cold.group(1)):g} s in a fresh process with its imports), **opens in {float(first):g} s** "
        f"({float(mb):g} MB page); {other[0]}: {float(ow):g} s wall (CPU {float(oc):g} s), opens in "
        f"{float(ofirst):g} s ({float(omb):g} MB); same figures (every CSV and study.json): "
        + ("yes" if same.group(1) == "yes" else "**no**"),
        f"report ≤ {GOAL_REPORT_S:g} s, opens ≤ {GOAL_OPEN_S:g} s, same figures",
        _at_load(ok),
    ]


def _download(text: str, src: str) -> list[str]:
    n = _num(r"trial: ([\d,]+) samples", text.replace(",", ""), src)
    npz = _num(r"over HTTP[^:]*: NPZ ([\d.]+) ms", text, src)
    csv = _num(r"over HTTP[^:]*: NPZ [\d.]+ ms, CSV ([\d.]+) ms", text, src)
    ratio = _num(r"CSV / NPZ over HTTP: ([\d.]+)x", text, src)
    goal = _num(r"goal <= ([\d.]+)x", text, src)
    now = _num(r"in the store's functions: CSV / NPZ ([\d.]+)x now", text, src)
    before = _num(r"CSV / NPZ [\d.]+x now, ([\d.]+)x before", text, src)
    exact = re.search(r"read back bit for bit: (True|False)", text)
    if exact is None:
        raise ShapeError(f"{src}: no 'read back bit for bit' line (re-run the bench)")
    load = _num(r"load average: ([\d.]+)", text.splitlines()[0], src)
    return [
        f"a trial's CSV download against its NPZ ({n:g} samples = a 14 s trial, read from the store each time)",
        f"`{_command(text, src)}` (output: `{src}`)",
        f"load {load:g}: over HTTP **CSV {csv:g} ms, NPZ {npz:g} ms = {ratio:g}×**; in the store's functions "
        f"{now:g}× (numpy.savetxt, before: {before:g}×); the CSV reads back bit for bit: "
        f"{'yes' if exact.group(1) == 'True' else '**no**'}",
        f"CSV ≤ {goal:g}× NPZ",
        _at_load(ratio <= goal and exact.group(1) == "True"),
    ]


def _analyse(text: str, src: str) -> list[str]:
    m = re.search(r"median of (\d+): aclab analyse ([\d.]+) s wall \(goal ≤ ([\d.]+) s", text)
    if m is None:
        raise ShapeError(f"{src}: no 'median of N: aclab analyse' line (re-run the bench)")
    runs, wall, goal = int(m.group(1)), float(m.group(2)), float(m.group(3))
    cpu = [float(x) for x in re.findall(r"s wall, ([\d.]+) s CPU of its process tree", text)]
    written = re.findall(r"report written: (yes|NO), headline.json: (yes|no)", text)
    if not cpu or len(written) != runs:
        raise ShapeError(f"{src}: no per-round lines (re-run the bench)")
    ok = all(r == "yes" and h == "yes" for r, h in written)
    load = _num(r"load average: ([\d.]+)", text.splitlines()[0], src)
    end = _num(r"load ([\d.]+) at the end", text, src)
    return [
        "`aclab analyse` of the default cohort with its defaults (segments, datasets, training, evaluation, the "
        "held-out headline with B = 1000, the report; a fresh store, the cohort simulated first and not timed)",
        f"`{_command(text, src)}` (output: `{src}`)",
        f"load {load:g}–{end:g}: **{wall:g} s wall** (median of {runs}; CPU of the process tree "
        f"{min(cpu):g}–{max(cpu):g} s); report and headline.json written every round: {'yes' if ok else '**no**'}",
        f"≤ {goal:g} s wall",
        _at_load(wall <= goal and ok),
    ]


def _sweep24(text: str, src: str) -> list[str]:
    wall = _num(r"24-point sweep of 6 subjects: ([\d.]+) s wall", text, src)
    cpu = _num(r"s wall \([\d.]+ min\), ([\d.]+) s CPU", text, src)
    goal = _num(r"goal ≤ ([\d.]+) min", text, src)
    pts = re.search(r"(\d+) points, (\d+) failed", text)
    if pts is None:
        raise ShapeError(f"{src}: no 'N points, M failed' line (re-run the bench)")
    load = _num(r"load average: ([\d.]+)", text.splitlines()[0], src)
    end = _num(r"load [\d.]+ → ([\d.]+)", text, src)
    ok = int(pts.group(1)) == 24 and int(pts.group(2)) == 0
    return [
        "a 24-point sweep of 6 subjects end to end (3 tube radii × 2 stiffnesses × 2 presets × 2 seeds of the "
        "default protocol; baseline, contact time, HMM; B = 200; 2 workers)",
        f"`{_command(text, src)}` (output: `{src}`)",
        f"load {load:g}–{end:g}: **{wall / 60:.1f} min wall** ({wall:g} s; CPU of the process tree {cpu:g} s); "
        f"{pts.group(1)} points, {pts.group(2)} failed",
        f"≤ {goal:g} min on 2 cores",
        _at_load(wall <= 60 * goal and ok),
    ]


GOAL_SUITE_MIN = 12.0


def _suite(text: str, src: str) -> list[str]:
    """The whole suite as `make test` runs it (bench/bench_suite.py): pytest's wall, the tree's CPU, the disk."""
    m = re.search(r"^pytest (.+?): exit (\d+); (.+?); log ", text, re.M)
    if m is None or "the whole suite" not in m.group(1):
        raise ShapeError(f"{src}: no 'pytest …: exit N' line of a whole-suite run (re-run the bench)")
    code, summary = int(m.group(2)), m.group(3)
    wall = _num(r"pytest's own wall time ([\d.]+) s", text, src)
    cpu = _num(r"CPU of the pytest process tree: ([\d.]+) s", text, src)
    med = _num(r"load average \(1 min\) during the run.*?median ([\d.]+)", text, src)
    peak = _num(r"temporary folders.*?high-water mark ([\d.]+) MB", text, src)
    slow = re.findall(r"^\s+([\d.]+) s  (tests/\S+?)::(\S+)$", text.split("slowest tests (setup", 1)[-1], re.M)[:3]
    if not slow:
        raise ShapeError(f"{src}: no slowest-tests list (re-run the bench)")
    ok = code == 0 and wall <= 60 * GOAL_SUITE_MIN
    return [
        "the whole suite as `make test` runs it (two pytest-xdist workers, a test file per worker), on a clean "
        "work tree (no __pycache__: numba compiles afresh)",
        f"`{_command(text, src)}` (output: `{src}`)",
        f"median load {med:g}: **{wall / 60:.1f} min of tests** ({wall:g} s; CPU of the process tree {cpu / 60:.1f} "
        f"min), {summary}, exit {code}; the tests' temporary folders at most {peak:g} MB at once; slowest: "
        + ", ".join(f"{t.split('/')[-1]}::{n[:40]}… {float(s):g} s" for s, t, n in slow),
        f"≤ {GOAL_SUITE_MIN:g} min of tests",
        _yes(ok),
    ]

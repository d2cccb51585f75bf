"""docs/benchmarks.md's bench rows of the live service (bench/render_bench_rows.py): HTTP load, latency and input
health, the adaptive benches."""

from __future__ import annotations

import re

from bench.bench_rows_common import GOAL_LAG_MS, ShapeError, _num, _yes


def _load(doc: dict, src: str) -> list[str]:
    rows = doc.get("rows") or []
    if not rows:
        raise ShapeError(f"{src}: no rows")
    parts, lag_ok, clean = [], True, True
    for r in rows:
        bad = sum(v for k, v in r["status"].items() if k.startswith("5")) + r["timeouts"] + r["errors"]
        clean &= bad == 0
        lag_ok &= r["servo_lag_max_ms"] <= GOAL_LAG_MS
        parts.append(
            f"{r['clients']} clients: {r['rps']:g} req/s, p50 {r['p50_ms']:g} ms, p99 {r['p99_ms']:g} ms, servo lag "
            f"max {r['servo_lag_max_ms']:g} ms, idle probes' max {r['machine_late_max_ms']:g} ms (load {r['loadavg_1min'][0]:g}); {bad} × 5xx/timeouts/errors"
        )
    return [
        f"HTTP load with a live trial (health / tasks / subject session, closed loop, {doc['seconds']:g} s per level)",
        f"`python bench/bench_load.py --json {src}`",
        "; ".join(parts),
        "no 5xx, no timeout; servo lag ≤ 10 ms",
        f"5xx/timeouts {_yes(clean)}; lag {_yes(lag_ok)}",
    ]


def _latency(text: str, src: str) -> list[list[str]]:
    """Four rows from one run of bench_latency.py: pipeline latency, input rate, input health, loop timing."""
    load = _num(r"load average ([\d.]+) at start", text, src)
    cmd = f"`python bench/bench_latency.py --jumps 10` (output: `{src}`)"

    def mode(name: str) -> str:
        m = re.search(r"\[" + re.escape(name) + r"\].*?(?=\n  \[|\n  step latency)", text, re.S)
        if m is None:
            raise ShapeError(f"{src}: no [{name}] block")
        return m.group(0)

    pw, ip = mode("playwright"), mode("in-page")
    p95 = {k: _num(r"p95 ([\d.]+) ms", b, src) for k, b in (("pw", pw), ("ip", ip))}
    rate = {k: _num(r"input rate reaching the loop: ([\d.]+) Hz", b, src) for k, b in (("pw", pw), ("ip", ip))}

    def health(name: str) -> tuple[float, float, float, str]:
        m = re.search(r"input health \[" + re.escape(name) + r"\](.*)", text)
        if m is None:
            raise ShapeError(f"{src}: no input health [{name}] line")
        line = m.group(1)
        return (
            _num(r"median ([\d.]+) Hz", line, src),
            _num(r"p5 ([\d.]+) Hz", line, src),
            _num(r"longest gap ([\d.]+) ms", line, src),
            re.search(r"load ([\d.]+ → [\d.]+)", line).group(1),  # type: ignore[union-attr]
        )

    hp, hi = health("playwright-60"), health("in-page")
    dm = _num(r"\|m − 1\| = ([\d.e+-]+) \(goal", text, src)
    lag99 = _num(r"lag p99 ([\d.]+) ms  max", text, src)
    lagmax = _num(r"lag p99 [\d.]+ ms  max ([\d.]+) ms", text, src)
    misses = _num(r"deadline misses (\d+) of", text, src)
    n = _num(r"deadline misses \d+ of (\d+)", text, src)
    bare = re.search(r"same stack, no browser.*", text)
    if bare is None:
        raise ShapeError(f"{src}: no 'same stack, no browser' line")
    b_max = _num(r"max ([\d.]+) ms", bare.group(0), src)
    b_miss = _num(r"misses (\d+)", bare.group(0), src)
    ok_health = hi[1] >= 50 and hi[2] <= 100
    return [
        [
            "mouse → tip → page latency, headless Chromium",
            cmd,
            f"load {load:g}: Playwright mouse p95 {p95['pw']:g} ms; in-page pointer events p95 {p95['ip']:g} ms",
            "p95 ≤ 50 ms",
            _yes(max(p95.values()) <= 50),
        ],
        [
            "input rate reaching the loop (distinct hand positions in the 1 kHz samples)",
            cmd,
            f"in-page events {rate['ip']:g} Hz (Playwright's `mouse.move` is one round trip per frame: {rate['pw']:g} Hz)",
            "≥ 100 Hz (in-page)",
            _yes(rate["ip"] >= 100),
        ],
        [
            "input health: distinct pointer updates reaching the loop and the longest gap (the trials' quality "
            "records)",
            cmd,
            f"machine load {load:g} when the bench started (then its own browser and server load the cores); "
            f"in-page events (load {hi[3]}): median {hi[0]:g} Hz, p5 {hi[1]:g} Hz, longest gap {hi[2]:g} ms; "
            f"Playwright at 60 moves/s (load {hp[3]}): median {hp[0]:g} Hz, p5 {hp[1]:g} Hz, longest gap {hp[2]:g} ms",
            "p5 ≥ 50 Hz, no gap > 100 ms (in-page, idle machine)",
            _yes(ok_health) + ("" if load < 1.5 else f" (load {load:g}: not idle)"),
        ],
        [
            "loop real time during a live browser trial (servo loop in its own process)",
            cmd,
            f"|m − 1| = {dm:g}; lag p99 {lag99:g} ms, max {lagmax:g} ms, {misses:g} misses of {n:g}; the same "
            f"stack without the browser: max {b_max:g} ms, {b_miss:g} misses",
            "|m − 1| < 1e-3; lag never > 10 ms",
            f"m {_yes(dm < 1e-3)}; lag {_yes(lagmax <= GOAL_LAG_MS)} (without the browser: {_yes(b_max <= GOAL_LAG_MS)})",
        ],
    ]


def _adaptive(text: str, src: str) -> list[list[str]]:
    """Two rows from one run of bench_adaptive.py: the adaptive block's speed and the scorer + policy tick."""
    load = _num(r"load average: ([\d.]+)", text.splitlines()[0], src)
    x = _num(r"adaptive block alone: .*?([\d.]+)× real time per CPU second", text, src)
    p99 = _num(r"p99 ([\d.]+) µs", text, src)
    mx = _num(r"p99 [\d.]+ µs, max ([\d.]+) µs", text, src)
    med = _num(r"median ([\d.]+) µs", text, src)
    cmd = f"`python bench/bench_adaptive.py` (output: `{src}`)"
    return [
        [
            "virtual adaptive block (yield, force-baseline recogniser; compiled step: the policy in the kernel, the recogniser in Python between kernel calls)",
            cmd,
            f"load {load:g}: **{x:g}× real time per CPU second**",
            "≥ 40× per core",
            _yes(x >= 40),
        ],
        [
            "online scorer + policy per servo step (AdaptiveAssist.scale + observe over whole adaptive trials in the Python servo loop, as live)",
            cmd,
            f"load {load:g}: median {med:g} µs, **p99 {p99:g} µs**, max {mx:g} µs",
            "p99 ≤ 200 µs",
            _yes(p99 <= 200),
        ],
    ]


def _adaptive_live(text: str, src: str) -> list[list[str]]:
    """Two rows from one run of bench_adaptive_live.py: the servo step inside the child, and m and the lag."""
    load = _num(r"load average: ([\d.]+)", text.splitlines()[0], src)
    pattern = (
        r"step p50 ([\d.]+) µs  p99 ([\d.]+) µs  max ([\d.]+) µs .*?\|m − 1\| = ([\d.e+-]+) .*?"
        r"lag p99 [\d.]+ ms  max ([\d.]+) ms"
    )
    trials = {}
    for name in ("fixed", "adaptive yield", "adaptive modulate"):
        line = next((x for x in text.splitlines() if x.strip().startswith(f"[{name}]")), "")
        m = re.search(pattern, line)
        if m is None:
            raise ShapeError(f"{src}: no [{name}] line with the step, m and lag figures (re-run the bench)")
        trials[name] = dict(zip(("p50", "p99", "max", "m1", "lag"), map(float, m.groups()), strict=True))
    ad = [trials["adaptive yield"], trials["adaptive modulate"]]
    p99, m1, lag = max(t["p99"] for t in ad), max(t["m1"] for t in ad), max(t["lag"] for t in ad)
    cmd = f"`python bench/bench_adaptive_live.py` (output: `{src}`)"
    steps = "; ".join(
        f"{n.split()[-1]} p50 {t['p50']:g} µs, **p99 {t['p99']:g} µs**, max {t['max']:g} µs" for n, t in trials.items()
    )
    return [
        [
            "servo step inside the live servo process with the scorer + policy (scripted hand, no browser)",
            cmd,
            f"load {load:g}: {steps}",
            "p99 ≤ 200 µs",
            _yes(p99 <= 200),
        ],
        [
            "live adaptive trial's real-time block (yield and modulate, the worse of the two)",
            cmd,
            f"load {load:g}: **|m − 1| = {m1:.2e}**, **lag max {lag:g} ms**",
            f"|m − 1| < 1e-3, lag ≤ {GOAL_LAG_MS:g} ms",
            _yes(m1 < 1e-3 and lag <= GOAL_LAG_MS),
        ],
    ]


def _recognisers(text: str, src: str) -> list[list[str]]:
    """Two rows from one run of bench_recognisers.py: training time per recogniser, live per-step cost."""
    load = _num(r"load average: ([\d.]+)", text.splitlines()[0], src)
    fits = re.findall(r"fit (\S+)\s+(path|target)\s+(\d+) segments[^:]*: +([\d.]+) s CPU, +([\d.]+) s wall", text)
    steps = re.findall(r"step (\S+)\s+scorer \+ policy \((\d+) steps\): median ([\d.]+) µs, p99 ([\d.]+) µs", text)
    if not fits or not steps:
        raise ShapeError(f"{src}: no 'fit …' or 'step …' lines (re-run the bench)")
    worst: dict[str, tuple[float, float]] = {}  # the slower kind's (CPU, wall)
    for spec, _kind, _n, cpu, wall in fits:
        if float(cpu) >= worst.get(spec, (-1.0, 0.0))[0]:
            worst[spec] = (float(cpu), float(wall))
    over = [s for s, (c, _w) in worst.items() if c > 60]
    p99 = {spec: float(p) for spec, _n, _med, p in steps}
    new = [s for s in p99 if s.startswith(("pboost", "hmm_sprt"))]
    cmd = f"`python bench/bench_recognisers.py` (output: `{src}`)"
    return [
        [
            "training time per recogniser on the default 12-subject cohort (all segments of a kind, one process)",
            cmd,
            f"load {load:g}, the slower task kind, CPU s (wall s): "
            + ", ".join(f"{s} {c:g} ({w:g})" for s, (c, w) in worst.items()),
            "≤ 60 s each on 2 cores (judged on the fit's CPU time: its wall time on an idle core, one process)",
            _yes(not over) + (f" except {', '.join(over)}" if over else ""),
        ],
        [
            "live scorer + policy per servo step with each recogniser (Python servo loop, yield, Γ at Sp 0.9)",
            cmd,
            f"load {load:g}, p99: " + ", ".join(f"{s} {p:g} µs" for s, p in p99.items()),
            "p99 ≤ 50 µs (the new recognisers)",
            _yes(all(p99[s] <= 50 for s in new)),
        ],
    ]


def _live_page(text: str, src: str) -> list[list[str]]:
    """Two rows from one run of bench_live_page.py: the idle page and the page with a CPU hog, side by side."""
    cmd = f"`python bench/bench_live_page.py` (output: `{src}`)"
    cpus = _num(r"(\d+) CPUs", text.splitlines()[0], src)
    rows = []
    for name in ("idle", "hog"):
        m = re.search(r"\[" + name + r"\] (.*?); ([\d.]+) s, load ([\d.]+) → ([\d.]+)\n(.*?)(?=\n  \[|\Z)", text, re.S)
        if m is None:
            raise ShapeError(f"{src}: no [{name}] phase (re-run the bench)")
        what, body = m.group(1), m.group(5)
        med = _num(r"loop median ([\d.]+) Hz", body, src)
        p5 = _num(r"p5 ([\d.]+) Hz", body, src)
        gap = _num(r"longest gap ([\d.]+) ms", body, src)
        handled = _num(r"([\d.]+) frames/s handled", body, src)
        drawn = _num(r"([\d.]+) frames/s drawn", body, src)
        dropped = _num(r"([\d.]+) stale frames dropped", body, src)
        age95 = _num(r"p95 ([\d.]+) ms, max", body, src)
        age_max = _num(r"p95 [\d.]+ ms, max ([\d.]+) ms", body, src)
        running = "running at the end: yes" in body
        figure = (
            f"load {m.group(3)} → {m.group(4)}: distinct updates at the loop **median {med:g} Hz**, p5 {p5:g} Hz, "
            f"longest gap {gap:g} ms; state {handled:g} frames/s taken, {drawn:g} drawn, {dropped:g} dropped; state age "
            f"p95 {age95:g} ms, max {age_max:g} ms; trial kept: {_yes(running)}"
        )
        label = f"subject page with the viser view, in-page pointer at 250 Hz — {what}"
        goal = "median ≥ 100 Hz (idle machine); the trial kept" if name == "idle" else "— (reported); the trial kept"
        loaded = max(float(m.group(3)), float(m.group(4))) > cpus
        met = (
            _yes(running)
            if name == "hog"
            else (
                f"rate not judged (machine loaded); trial kept: {_yes(running)}"
                if loaded
                else _yes(med >= 100 and running)
            )
        )
        rows.append([label, cmd, figure, goal, met])
    return rows

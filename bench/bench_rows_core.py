"""docs/benchmarks.md rows of the core benches (bench/render_bench_rows.py): the closest-point query and FOAW
against their naive forms, and the sample store (writes, a 60 s read, bytes per trial-minute), each parsed from
its committed output."""

from __future__ import annotations

import re

from bench.bench_rows_common import ShapeError, _num, _yes

GOAL_CLOSEST_X, GOAL_WRITE_X, GOAL_READ_MS = 50.0, 50.0, 50.0


def _load(text: str, src: str) -> float:
    return _num(r"load average: ([\d.]+)", text.splitlines()[0], src)


def _closest(text: str, src: str) -> list[str]:
    rows = {}
    for m in re.finditer(r"^\s*(\d+)\s+[\d.]+\s+([\d.]+)\s+([\d.]+)\s+([\d.]+)\s+(\d+)×\s+(\d+)×", text, re.M):
        rows[int(m.group(1))] = [float(m.group(i)) for i in range(2, 7)]
    if 10_000 not in rows:
        raise ShapeError(f"{src}: no M = 10000 row (re-run the bench)")
    brute, ours, _, x, _ = rows[10_000]
    track = "; ".join(
        f"{'**' if M == 10_000 else ''}{M // 1000}k: {r[3]:g}×{'**' if M == 10_000 else ''}"
        for M, r in sorted(rows.items())
    )
    rand = " / ".join(f"{r[4]:g}×" for _, r in sorted(rows.items()))
    return [
        "closest point vs the thesis's brute force (tip tracking the path), both called from Python as the loop does",
        f"`python bench/bench_closest_point.py` (output: `{src}`)",
        f"load {_load(text, src):g}: M = {track} ({ours:g} µs vs {brute:g} µs at 10k); random points {rand}",
        f"≥ {GOAL_CLOSEST_X:g}× at 10k",
        _yes(x >= GOAL_CLOSEST_X),
    ]


def _foaw(text: str, src: str) -> list[str]:
    ours = _num(r"FOAW aclab \(numba\)\s+([\d.]+)", text, src)
    naive = _num(r"foaw_naive O\(n²\) numpy\s+([\d.]+)", text, src)
    x = _num(r"foaw_naive O\(n²\) numpy\s+[\d.]+\s+(\d+)", text, src)
    fd = _num(r"FiniteDifference\s+([\d.]+)", text, src)
    return [
        "FOAW per sample vs the naive O(n²) check (3 axes), equal velocities",
        f"`python bench/bench_foaw.py` (output: `{src}`)",
        f"load {_load(text, src):g}: ours {ours:g} µs, naive {naive:g} µs: **{x:g}×**; finite difference {fd:g} µs",
        "—",
        "—",
    ]


def _store(text: str, src: str) -> list[list[str]]:
    sps = _num(r"([\d,]+) samples/s = \d+x one 1 kHz trial", text, src)
    x = _num(r"samples/s = (\d+)x one 1 kHz trial", text, src)
    read = _num(r"read one 60 s trial back .*?median ([\d.]+) ms", text, src)
    mb = _num(r"database bytes per trial-minute: ([\d.]+) MB", text, src)
    raw = _num(r"raw float64 would be ([\d.]+) MB", text, src)
    load, cmd = _load(text, src), f"`python bench/bench_store.py` (output: `{src}`)"
    return [
        [
            "sample writes to SQLite, one commit per 250-sample chunk (WAL)",
            cmd,
            f"load {load:g}: {sps:,.0f} samples/s = **{x:g}×** one 1 kHz trial",
            f"≥ {GOAL_WRITE_X:g}×",
            _yes(x >= GOAL_WRITE_X),
        ],
        [
            "read a 60 s trial back",
            cmd,
            f"load {load:g}: median **{read:g} ms**",
            f"≤ {GOAL_READ_MS:g} ms",
            _yes(read <= GOAL_READ_MS),
        ],
        [
            "database bytes per trial-minute (the chosen chunk encoding)",
            cmd,
            f"{mb:g} MB a virtual-subject trial-minute (raw float64 {raw:g} MB)",
            "—",
            "—",
        ],
    ]

"""Server start-up: `aclab serve` on a fresh store until its first `GET /api/health` answer (goal ≤ 1.5 s).

Each run starts `python -m backend.cli serve` (what `aclab serve` runs) as a child process on a fresh
temporary data folder and a free loopback port, polls /api/health every 5 ms and records the wall time from
the start of the child to the first 200 answer, the server process's own CPU time at that moment
(/proc/<pid>/stat: user + system; the servo spare it spawns is a separate process and not counted) and the
machine load; then it keeps polling until health says `servo: "warm"` (the warm spare process is ready for a
trial) and stops the server.  With `--against REV` every run is followed by the same run of that git
revision (exported with `git archive` into a temporary folder and run from there on the same venv), so the
two are measured side by side under the same load.  The median run is the figure.  It also imports
`backend.cli.serve` and builds the app in a fresh interpreter and lists which heavy packages that loaded
(none of them should be: tests/unit/test_startup.py).

    .venv/bin/python bench/bench_startup.py [--runs 7] [--against REV]
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.request
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bench.header import header  # noqa: E402

TICK = os.sysconf("SC_CLK_TCK")
HEAVY = ["torch", "sklearn", "matplotlib", "plotly", "hmmlearn", "pywt", "scipy", "numba", "pinocchio", "viser"]
# what the server imported at start-up before issue 31 and now loads on first use (the side-by-side figure)
DEFERRED = ["scipy.interpolate", "scipy.signal", "scipy.stats", "sklearn.model_selection", "sklearn.metrics", "numba"]
DEFERRED += ["pinocchio", "viser", "pyarrow.parquet"]
PROBE = (
    "import importlib, json, sys, time; c = time.process_time(); import backend.cli.serve;"
    " from backend.app import create_app; create_app(); cpu = time.process_time() - c; n = len(sys.modules);"
    f" heavy = [m for m in {HEAVY!r} if m in sys.modules]; c = time.process_time();"
    f" [importlib.import_module(m) for m in {DEFERRED!r}];"
    " print(json.dumps({'cpu': cpu, 'modules': n, 'heavy': heavy, 'deferred': time.process_time() - c}))"
)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _cpu_s(pid: int) -> float:
    """User + system CPU seconds of process `pid` so far (fields 14 and 15 of /proc/<pid>/stat)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICK


def _health(port: int) -> dict | None:
    try:
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/api/health", timeout=2) as r:
            return json.loads(r.read())
    except (urllib.error.URLError, ConnectionError, TimeoutError):
        return None


def run_once(root: Path, deadline_s: float) -> dict:
    """One start of the tree at `root` on a fresh store: first answer (wall s, server CPU s, servo state
    then), warm (wall s)."""
    with tempfile.TemporaryDirectory(prefix="aclab-startup-") as tmp:
        port = _free_port()
        env = {**os.environ, "ACLAB_DATA_DIR": tmp, "ACLAB_PORT": str(port), "ACLAB_HOST": "127.0.0.1"}
        env["PYTHONPATH"] = str(root)
        env.pop("DATABASE_URL", None)
        load0 = os.getloadavg()[0]
        t0 = time.perf_counter()
        proc = subprocess.Popen(
            [sys.executable, "-m", "backend.cli", "serve"],
            cwd=root,
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        try:
            first = warm = None
            while first is None or warm is None:
                if proc.poll() is not None or time.perf_counter() - t0 > deadline_s:
                    raise RuntimeError(f"aclab serve: no answer within {deadline_s} s (exit code {proc.returncode})")
                h = _health(port)
                now = time.perf_counter() - t0
                if h is not None and first is None:
                    first = {"wall": now, "cpu": _cpu_s(proc.pid), "servo": h["servo"]}
                if h is not None and h["servo"] == "warm":
                    warm = now
                time.sleep(0.005)
        finally:
            proc.terminate()
            proc.wait(10)
    return {**first, "warm": warm, "load0": load0, "load1": os.getloadavg()[0]}


def _summary(label: str, runs: list[dict]) -> dict:
    for k, r in enumerate(runs, 1):
        print(
            f"  {label} run {k}: first answer {r['wall']:.2f} s wall, server CPU {r['cpu']:.2f} s (servo "
            f"{r['servo']}); servo warm at {r['warm']:.2f} s; load (1 min) {r['load0']:.2f} → {r['load1']:.2f}"
        )
    return {key: statistics.median(r[key] for r in runs) for key in ("wall", "cpu", "warm")}


def _export(rev: str, into: Path) -> str:
    """`git archive REV` unpacked into `into`; returns the short revision."""
    short = subprocess.run(["git", "rev-parse", "--short", rev], cwd=ROOT, capture_output=True, text=True, check=True)
    archive = subprocess.run(["git", "archive", rev], cwd=ROOT, capture_output=True, check=True).stdout
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive, check=True)
    return short.stdout.strip()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=7, help="starts, one after another (the median is the figure)")
    ap.add_argument("--against", default=None, help="git revision to start alternately with this tree")
    ap.add_argument("--deadline", type=float, default=120.0, help="give up on a start after this many s")
    args = ap.parse_args()
    print(header())
    probe = json.loads(
        subprocess.run([sys.executable, "-c", PROBE], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    )
    print(
        f"import backend.cli.serve + create_app() in a fresh interpreter: {probe['cpu']:.2f} s CPU, "
        f"{probe['modules']} modules; heavy packages loaded: {', '.join(probe['heavy']) or 'none'}"
    )
    print(
        f"the packages it now loads on first use instead ({', '.join(DEFERRED)}), imported after it in the same "
        f"interpreter: {probe['deferred']:.2f} s CPU more"
    )
    with tempfile.TemporaryDirectory(prefix="aclab-startup-rev-") as other:
        rev = _export(args.against, Path(other)) if args.against else None
        mine, theirs = [], []
        for _ in range(max(1, args.runs)):
            mine.append(run_once(ROOT, args.deadline))
            if rev:
                theirs.append(run_once(Path(other), args.deadline))
    m = _summary("this tree", mine)
    print(
        f"median of {len(mine)}: first answer {m['wall']:.2f} s wall (goal ≤ 1.5 s: "
        f"{'met' if m['wall'] <= 1.5 else 'NOT met'}), server CPU {m['cpu']:.2f} s; servo warm at {m['warm']:.2f} s; "
        f"every run answered first with servo {'/'.join(sorted({r['servo'] for r in mine}))}, then warm"
    )
    if rev:
        o = _summary(f"git {rev}", theirs)
        print(
            f"git {rev}, alternating with these runs: median first answer {o['wall']:.2f} s wall, server CPU "
            f"{o['cpu']:.2f} s → this tree {o['wall'] / m['wall']:.2f}× faster to the first answer, "
            f"{o['cpu'] / m['cpu']:.2f}× less server CPU"
        )
    runs = mine + theirs
    print(
        f"load average (1 min) before {runs[0]['load0']:.2f}, after {runs[-1]['load1']:.2f} on {os.cpu_count()} cores"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())

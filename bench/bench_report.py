"""The report alone and the HTML report's open time, this tree beside an older revision in the same run.

On a store with the default cohort (12 novice subjects, seed 1; simulated and analysed once with
`aclab analyse --no-headline --boot 100`: datasets, models and evaluations), every round builds one report
(backend.analysis.reports.build_report, B = 1000) with this tree and then with
`--against REV` (`git archive` of that revision, run with this tree's .venv), each in a fresh process that has
first imported what `aclab analyse` has imported by its report (the classifiers, plotly, matplotlib's PDF
backend); the report alone is the build_report call, wall and CPU.  One more report per tree in a fresh
process without those imports shows what they add.  Then headless Chromium opens each tree's index.html from the disk
(file://, as the downloaded ZIP opens) and times the load event and the first figure drawn (scrolled to it:
plotly's SVG in #fig-path_example_trial).  The CSV/JSON figures of both reports are compared
(tests/unit/report_digest.py: SHA-256 of every CSV and study.json, the run's names left out).

    .venv/bin/python bench/bench_report.py --against 4414101 [--rounds 3] [--data DIR] [--out FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bench.header import header  # noqa: E402
from bench.scratch import scratch_folder  # noqa: E402

GOAL_REPORT_S = 15.0
GOAL_OPEN_S = 2.0
RUN = """
import json, sys, time
sys.path.insert(0, {tree!r})
from backend.analysis.reports import build_report, create_report_row
from sqlalchemy import select
from sqlalchemy.orm import Session
from backend.db.engine import get_engine
from backend.db.models import Dataset
url = {url!r}
try:
    from backend.db.engine import Store
    store = Store(url)
except ImportError:  # a revision from before the Store handle takes the URL
    store = url
if {warm!r}:  # what `aclab analyse` (and a server that ran a job) imported before the report: the model stack
    import matplotlib.backends.backend_pdf, models.report, models.report.pdf, plotly  # noqa
    try:
        from models.registry import DEFAULT_CLASSIFIERS
    except ImportError:  # a revision that kept it in backend.analysis.training
        from backend.analysis.training import DEFAULT_CLASSIFIERS
    from models.registry import preload
    preload(DEFAULT_CLASSIFIERS)
with Session(get_engine(url)) as s:
    ids = sorted(s.scalars(select(Dataset.id)))[:2]
rid = create_report_row(store, ids, "bench report")
t, c = time.perf_counter(), time.process_time()
out = build_report(
    lambda f, m="": None, store, {data!r}, rid, dataset_ids=ids, title="bench report", out={out!r}, n_boot=1000, boot_seed=0
)
print(json.dumps({{"seconds": time.perf_counter() - t, "cpu": time.process_time() - c, "folder": out["folder"]}}))
"""


def _export(rev: str, into: Path) -> str:
    """`git archive REV` unpacked into `into`; returns the short revision."""
    short = subprocess.run(["git", "rev-parse", "--short", rev], cwd=ROOT, capture_output=True, text=True, check=True)
    archive = subprocess.run(["git", "archive", rev], cwd=ROOT, capture_output=True, check=True).stdout
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive, check=True)
    return short.stdout.strip()


def prepare(data: Path) -> str:
    """The store with the default cohort, its datasets, models and evaluations (made once)."""
    url = f"sqlite:///{data / 'aclab.db'}"
    if (data / "prepared").exists():
        return url
    env = dict(os.environ, ACLAB_DATA_DIR=str(data))
    env.pop("DATABASE_URL", None)
    cli = [sys.executable, "-m", "backend.cli"]
    quiet = {"env": env, "cwd": ROOT, "check": True, "stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    subprocess.run([*cli, "simulate", "--subjects", "12", "--seed", "1", "--workers", "2"], **quiet)
    subprocess.run([*cli, "analyse", "--no-headline", "--boot", "100", "--workers", "2"], **quiet)
    (data / "prepared").write_text("simulate --subjects 12 --seed 1; analyse --no-headline --boot 100\n")
    return url


def report_alone(tree: Path, url: str, data: Path, out: Path, warm: bool = True) -> dict:
    """build_report's wall and CPU seconds in a fresh process (`warm`: the model stack imported first)."""
    code = RUN.format(tree=str(tree), url=url, data=str(data), out=str(out), warm=warm)
    env = dict(os.environ, PYTHONPATH=str(tree))
    res = subprocess.run([sys.executable, "-c", code], cwd=tree, env=env, capture_output=True, text=True)
    if res.returncode:
        raise SystemExit(f"report in {tree} failed:\n{res.stderr[-3000:]}")
    return json.loads(res.stdout.strip().splitlines()[-1])


def open_times(browser, html: Path) -> dict:
    """Load event and first figure drawn (scrolled into view), seconds from the navigation's start."""
    ctx = browser.new_context(viewport={"width": 1280, "height": 900})
    page = ctx.new_page()
    try:
        t0 = time.perf_counter()
        page.goto(html.as_uri(), wait_until="load", timeout=180_000)
        load = time.perf_counter() - t0
        fig = page.locator("#fig-path_example_trial")
        fig.scroll_into_view_if_needed()
        fig.locator(".main-svg").first.wait_for(timeout=180_000)
        first = time.perf_counter() - t0
        nav = page.evaluate("JSON.stringify(performance.getEntriesByType('navigation')[0])")
        return {"load": load, "first_figure": first, "load_event_ms": json.loads(nav)["loadEventEnd"]}
    finally:
        ctx.close()


def _args() -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--against", default=None, help="git revision to run beside this tree (e.g. 98b4513)")
    ap.add_argument("--rounds", type=int, default=3, help="reports per tree, alternating (the median is the figure)")
    ap.add_argument("--data", default=None, help="data folder (default: a new temporary one)")
    ap.add_argument("--keep", action="store_true", help="keep the temporary data folder")
    ap.add_argument("--out", default=None, help="also write the output to this file")
    return ap.parse_args()


def main() -> int:
    from playwright.sync_api import sync_playwright

    from tests.unit.report_digest import digest

    args = _args()
    lines = [header()]
    say = lambda s: (print(s, flush=True), lines.append(s))  # noqa: E731
    data = scratch_folder(args.data, "aclab-bench-report-", keep=args.keep)
    t = time.perf_counter()
    url = prepare(data)
    say(
        "store: the default cohort (12 novice subjects, seed 1), datasets, models and evaluations "
        f"({(data / 'prepared').read_text().strip()}); prepared in {time.perf_counter() - t:.0f} s"
    )
    trees = {"this tree": ROOT}
    with tempfile.TemporaryDirectory(prefix="aclab-against-") as other:
        if args.against:
            rev = _export(args.against, Path(other))
            trees[f"git {rev}"] = Path(other)
        runs: dict[str, list[dict]] = {k: [] for k in trees}
        for r in range(args.rounds):
            for label, tree in trees.items():
                load0 = os.getloadavg()[0]
                res = report_alone(tree, url, data, data / "bench-reports" / f"{label.replace(' ', '_')}-{r}")
                res["load"] = (load0, os.getloadavg()[0])
                runs[label].append(res)
                say(
                    f"  {label} round {r + 1}: report alone {res['seconds']:.2f} s wall, {res['cpu']:.2f} s CPU; "
                    f"load {load0:.2f} → {res['load'][1]:.2f}"
                )
        for label, tree in trees.items():
            load0 = os.getloadavg()[0]
            res = report_alone(tree, url, data, data / "bench-reports" / f"{label.replace(' ', '_')}-cold", False)
            say(
                f"  {label} in a fresh process, its imports included: {res['seconds']:.2f} s wall, "
                f"{res['cpu']:.2f} s CPU; load {load0:.2f} → {os.getloadavg()[0]:.2f}"
            )
        opened: dict[str, list[dict]] = {k: [] for k in trees}
        exe = "/usr/bin/chromium"
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=exe, headless=True)
            try:
                for r in range(args.rounds):
                    for label in trees:
                        html = Path(runs[label][r]["folder"]) / "index.html"
                        o = open_times(browser, html)
                        opened[label].append(o)
                        say(
                            f"  {label} open {r + 1}: load event {o['load']:.2f} s, first figure drawn "
                            f"{o['first_figure']:.2f} s (load {os.getloadavg()[0]:.2f})"
                        )
            finally:
                browser.close()
        digests = {k: digest(Path(v[0]["folder"])) for k, v in runs.items()}
        for label, rs in runs.items():
            folder = Path(rs[0]["folder"])
            size = (folder / "index.html").stat().st_size
            med = statistics.median(x["seconds"] for x in rs)
            cpu = statistics.median(x["cpu"] for x in rs)
            ld = statistics.median(o["load"] for o in opened[label])
            ff = statistics.median(o["first_figure"] for o in opened[label])
            say(
                f"{label}: report alone {med:.2f} s wall, {cpu:.2f} s CPU (medians of {len(rs)}); index.html {size / 1e6:.2f} MB; opens: "
                f"load event {ld:.2f} s, first figure drawn {ff:.2f} s (medians)"
            )
        if len(digests) == 2:
            a, b = digests.values()
            same = a == b
            diff = sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))
            say(f"same figures (every CSV and study.json, SHA-256): {'yes' if same else 'no: ' + ', '.join(diff)}")
        say(
            f"goals: report alone ≤ {GOAL_REPORT_S:g} s; HTML opens (first figure drawn) ≤ {GOAL_OPEN_S:g} s; "
            f"load {', '.join(f'{x:.2f}' for x in os.getloadavg())} at the end"
        )
    if args.out:
        Path(args.out).write_text("\n".join(lines) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""cProfile of the report alone (backend.analysis.reports.build_report, B = 1000, in one process) on the store
bench/bench_report.py prepares (the default 12-subject cohort, seed 1), in a process that has imported what
`aclab analyse` has by its report (the classifiers, plotly, matplotlib's PDF backend): the wall time and the
functions with the most cumulative and own time.  `--against REV` profiles that revision instead (`git archive`, run with this
tree's .venv).

    .venv/bin/python bench/profile_report.py --data DIR [--against REV] [--top 25] [--out FILE]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bench.header import header  # noqa: E402

CHILD = """
import cProfile, io, json, pstats, sys, time
sys.path.insert(0, {tree!r})
from sqlalchemy import select
from sqlalchemy.orm import Session
from backend.analysis.reports import build_report, create_report_row
from backend.db.engine import get_engine
from backend.db.models import Dataset
import matplotlib.backends.backend_pdf, models.report, models.report.pdf, plotly  # noqa  (imports outside the
try:  # profile: what `aclab analyse` imported before its report)
    from models.registry import DEFAULT_CLASSIFIERS
except ImportError:  # a revision that kept it in backend.analysis.training
    from backend.analysis.training import DEFAULT_CLASSIFIERS
from models.registry import preload
preload(DEFAULT_CLASSIFIERS)
url = {url!r}
try:
    from backend.db.engine import Store
    store = Store(url)
except ImportError:  # a revision from before the Store handle takes the URL
    store = url
with Session(get_engine(url)) as s:
    ids = sorted(s.scalars(select(Dataset.id)))[:2]
rid = create_report_row(store, ids, "profile report")
import inspect
kw = {{"workers": 1}} if "workers" in inspect.signature(build_report).parameters else {{}}
prof = cProfile.Profile()
t = time.perf_counter()
prof.enable()
build_report(
    lambda f, m="": None, store, {data!r}, rid, dataset_ids=ids, title="profile report", out={out!r}, n_boot=1000, boot_seed=0, **kw
)
prof.disable()
wall = time.perf_counter() - t
for key in ("cumulative", "tottime"):
    buf = io.StringIO()
    pstats.Stats(prof, stream=buf).strip_dirs().sort_stats(key).print_stats({top})
    body = buf.getvalue()
    print(f"--- sorted by {{key}} (top {top}) ---")
    print(body[body.index("ncalls"):].rstrip())
print(f"WALL {{wall:.2f}}")
"""


def _args() -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", required=True, help="data folder prepared by bench/bench_report.py")
    ap.add_argument("--against", default=None, help="git revision to profile instead of this tree")
    ap.add_argument("--top", type=int, default=25)
    ap.add_argument("--out", default=None, help="also write the output to this file")
    return ap.parse_args()


def main() -> int:
    import tempfile

    from bench.bench_report import _export, prepare

    args = _args()
    data = Path(args.data)
    url = prepare(data)
    with tempfile.TemporaryDirectory(prefix="aclab-profiled-") as other:
        if args.against:
            tree, rev = Path(other), "git " + _export(args.against, Path(other))
        else:
            tree, rev = ROOT, "this tree"
        text = profile(tree, rev, url, data, args.top)
    print(text, end="")
    if args.out:
        Path(args.out).write_text(text, encoding="utf-8")
    return 0


def profile(tree: Path, rev: str, url: str, data: Path, top: int) -> str:
    out = data / "profile-reports" / rev.replace(" ", "_")
    code = CHILD.format(tree=str(tree), url=url, data=str(data), out=str(out), top=top)
    load0 = os.getloadavg()[0]
    env = dict(os.environ, PYTHONPATH=str(tree))
    res = subprocess.run([sys.executable, "-c", code], cwd=tree, env=env, capture_output=True, text=True)
    if res.returncode:
        raise SystemExit(res.stderr[-3000:])
    body = res.stdout.rstrip().splitlines()
    wall = body.pop()
    lines = [
        header(),
        f"profiled: {rev}; "
        f"report alone under cProfile (workers 1, B = 1000, boot seed 0): {wall.split()[1]} s; "
        f"load {load0:.2f} → {os.getloadavg()[0]:.2f}",
        *body,
    ]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(main())

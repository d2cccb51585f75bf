"""headline.json: the replicated, held-out headline (backend/analysis/replication.py) and what produced it.

It records the command, the git revision of the tree that ran it (with "+changes" when the work tree differed
from it — a committed headline must come from a clean tree), every cohort (id, seed, subjects, preset), the
protocol and its seeds, the bootstrap, the machine (cores, load at the start and at the end), the stage
timings, the labeller's agreement with the recorded intent, every figure of models.evaluation.heldout with
its two-level interval and per-cohort values (evaluated against the truth and against the automatic labels),
and the verdicts of models.evaluation.verdicts.  docs/results.md and the README's headline are rendered from
it (bench/render_readme.py).
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
from datetime import UTC, datetime
from pathlib import Path

from device.json_safe import json_safe

HEADLINE_AGAINST = ("truth", "labels")  # the headline's evaluation: the truth when the cohorts recorded it


def git_revision(cwd: Path | None = None) -> str:
    """The short git revision of the code that runs, "+changes" appended when tracked files differ from it.

    Parameters
    ----------
    cwd : pathlib.Path, optional
        A folder inside the work tree (default: this package's).

    Returns
    -------
    str
        E.g. "a4f41ae" or "a4f41ae+changes"; "unknown" outside a git work tree.
    """
    where = cwd or Path(__file__).resolve().parent

    def git(*a: str) -> str:
        return subprocess.run(["git", *a], cwd=where, capture_output=True, text=True, timeout=10).stdout.strip()

    try:
        rev = git("rev-parse", "--short", "HEAD")
        dirty = git("status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return (rev + ("+changes" if dirty else "")) if rev else "unknown"


def headline_against(results: dict) -> str:
    """The evaluation the headline quotes: "truth" when every task kind has it, else "labels"."""
    for a in HEADLINE_AGAINST:
        if results and all(a in by for by in results.values()):
            return a
    return "labels"


def verdicts(results: dict) -> dict:
    """{against: {"baselines": {kind: [...]}, "nets": nets_mode}} of every evaluation in the results."""
    from models.evaluation.verdicts import baseline_verdicts, nets_mode

    out: dict = {}
    for against in HEADLINE_AGAINST:
        kinds = {k: by[against]["rows"] for k, by in results.items() if against in by}
        if not kinds:
            continue
        names = {
            k: list(dict.fromkeys(r["who"] for r in rows if "|" not in r["who"] and r["who"] != "contacts"))
            for k, rows in kinds.items()
        }
        out[against] = {
            "baselines": {k: baseline_verdicts(rows, names[k]) for k, rows in kinds.items()},
            "nets": nets_mode(kinds),
        }
    return out


def build_headline(
    rep: dict, *, command: str, load_start: list[float], timings: dict | None = None, revision: str | None = None
) -> dict:
    """The headline.json dict of a replication (backend.analysis.replication.run_replication).

    Parameters
    ----------
    rep : dict
        run_replication's output.
    command : str
        The command that ran.
    load_start : list of float
        os.getloadavg() when it started.
    timings : dict, optional
        Stage wall times (s) to record beside the replication's own.
    revision : str, optional
        The git revision of the run (default `git_revision()` now).

    Returns
    -------
    dict
    """
    presets = sorted({str(c["preset"]) for c in rep["cohorts"]})
    res = rep["results"]
    first = next(iter(next(iter(res.values())).values()))
    return json_safe(
        {
            "created": datetime.now(UTC).isoformat(timespec="seconds"),
            "command": command,
            "revision": revision or git_revision(),
            "preset": presets[0] if len(presets) == 1 else presets,
            "cohorts": rep["cohorts"],
            "protocol": rep["protocol"],
            "headline_against": headline_against(res),
            "bootstrap": first["settings"]["bootstrap"],
            "machine": {
                "cpus": os.cpu_count(),
                "load_start": [round(x, 2) for x in load_start],
                "load_end": [round(x, 2) for x in os.getloadavg()],
                "python": platform.python_version(),
            },
            "timings": {**(timings or {}), **rep["timings"]},
            "labeller": rep["labeller"],
            "results": res,
            "verdicts": verdicts(res),
            "fits": rep["fits"],
        }
    )


def _flat(x) -> bool:
    """A list of scalars, or a dict whose values are scalars or lists of scalars: one line of JSON."""
    scalar = lambda v: v is None or isinstance(v, (str, int, float, bool))  # noqa: E731
    if isinstance(x, list):
        return all(scalar(v) for v in x)
    return isinstance(x, dict) and all(scalar(v) or (isinstance(v, list) and all(map(scalar, v))) for v in x.values())


def dumps(x, indent: int = 0) -> str:
    """JSON with one line per row and per curve (a figure row or a list of numbers never spans lines)."""
    if _flat(x) or not isinstance(x, (dict, list)):
        return json.dumps(x, ensure_ascii=False, allow_nan=False, separators=(",", ": "))
    pad, inner = " " * indent, " " * (indent + 1)
    if isinstance(x, list):
        return "[\n" + ",\n".join(inner + dumps(v, indent + 1) for v in x) + "\n" + pad + "]"
    items = [f"{inner}{json.dumps(k, ensure_ascii=False)}: {dumps(v, indent + 1)}" for k, v in x.items()]
    return "{\n" + ",\n".join(items) + "\n" + pad + "}"


def write_headline(path: Path, headline: dict) -> Path:
    """Write the headline dict as JSON (no NaN; `dumps`) and return the path."""
    path = Path(path)
    path.write_text(dumps(headline) + "\n", encoding="utf-8")
    return path

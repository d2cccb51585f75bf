"""A small report on a real SQLite store and the digest of its figures (issue 31: the same figures before and
after the report was made faster).  The digest is the SHA-256 of every CSV (figures and tables) and of
study.json, with what names the run rather than its data left out: the creation times, the git commit and the
library versions.  `python -m tests.unit.report_digest OUT.json` writes the digest of
the code checked out (tests/unit/reference/report_digest.json was written so by the code before the change)."""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

SIX = ("S01", "S02", "S03", "S04", "S05", "S06")
CLASSIFIERS = ("stnn", "baseline", "contact_time")  # one net (scored through its features), both rules
N_BOOT = 60
VOLATILE = ("created", "git commit", "versions")  # name the run, not its data


def build(tmp: Path, **report_kw) -> Path:
    """The report folder of a 6-subject synthetic store (2 trials per kind), split by subject, seed 0."""
    from backend.analysis.datasets import build_datasets
    from backend.analysis.reports import build_report, create_report_row
    from backend.analysis.training import train
    from backend.db import Database
    from backend.db.engine import Store
    from tests.api.test_analysis import write_synthetic_store

    url = f"sqlite:///{tmp / 'aclab.db'}"
    Database(url).startup(None)
    write_synthetic_store(url, subjects=SIX, trials_per_kind=2, cohorts=1)
    built = build_datasets(lambda f, m="": None, Store(url), {"source": "virtual"}, "subject", seed=0)
    ids = [d["id"] for d in built["datasets"]]
    for did in ids:
        train(lambda f, m="": None, Store(url), did, list(CLASSIFIERS), params={"stnn": {"epochs": 20}})
    rid = create_report_row(Store(url), ids, "digest")
    out = build_report(
        lambda f, m="": None, Store(url), str(tmp), rid, dataset_ids=ids, title="digest", n_boot=N_BOOT, **report_kw
    )
    return Path(out["folder"])


def _study_without_run_names(text: str) -> str:
    d = json.loads(text)
    for k in VOLATILE:
        d.get("reproducibility", {}).pop(k, None)
    for task in d.get("tasks", []):
        task.get("dataset", {}).pop("created_at", None)  # when the dataset row was written
    return json.dumps(d, sort_keys=True, ensure_ascii=False)


def digest(folder: Path) -> dict[str, str]:
    """{file name: sha256} of every CSV (the reproducibility CSVs without the run-naming rows) and study.json."""
    out = {}
    for p in sorted((folder / "csv").glob("*.csv")):
        if p.name.startswith("reproducibility_versions"):
            continue  # this machine's library versions
        lines = p.read_text(encoding="utf-8").splitlines()
        if p.name.startswith("reproducibility"):
            lines = [ln for ln in lines if not ln.split(",", 1)[0].strip('"').startswith(VOLATILE)]
        out[f"csv/{p.name}"] = hashlib.sha256("\n".join(lines).encode()).hexdigest()
    study = _study_without_run_names((folder / "study.json").read_text(encoding="utf-8"))
    out["study.json"] = hashlib.sha256(study.encode()).hexdigest()
    return out


if __name__ == "__main__":
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        Path(sys.argv[1]).write_text(json.dumps(digest(build(Path(tmp))), indent=1, sort_keys=True) + "\n")

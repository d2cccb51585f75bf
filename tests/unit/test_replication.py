"""Replication over the store's cohorts (backend/analysis/replication.py) on a real SQLite file: the subject
split is disjoint and seeded, a sweep's cohorts are never mixed in, too few subjects are refused by name, and
the analysis page's report job replicates into headline.json (revision, cohorts, per-cohort values)."""

from __future__ import annotations

import json

import pytest
from sqlalchemy import select

from backend.analysis import replication as rp
from backend.analysis.datasets import build_datasets
from backend.analysis.reports import build_report, create_report_row
from backend.analysis.training import train
from backend.analysis_error import AnalysisError
from backend.db import Database
from backend.db.engine import Store
from backend.db.models import Sweep, SweepPoint
from tests.api.test_analysis import write_synthetic_store

SIX = ("S01", "S02", "S03", "S04", "S05", "S06")


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("replication")
    url = f"sqlite:///{tmp / 'aclab.db'}"
    Database(url).startup(None)
    write_synthetic_store(url, subjects=SIX, trials_per_kind=1, cohorts=2)
    return url, tmp


def test_subject_split_is_disjoint_seeded_and_keeps_two_to_calibrate():
    subs = [f"V{i:02d}" for i in range(12)]
    train, held = rp.split_subjects(subs * 3, seed=7)
    assert len(train) == len(held) == 6 and not set(train) & set(held) and set(train) | set(held) == set(subs)
    assert rp.split_subjects(subs, seed=7) == (train, held) and rp.split_subjects(subs, seed=8) != (train, held)
    assert len(rp.split_subjects(subs[:3], seed=0)[1]) == 2  # one trains, two calibrate each other
    with pytest.raises(AnalysisError, match="at least 3 subjects"):
        rp.split_subjects(subs[:2], seed=0)


def test_store_cohorts_leave_a_sweeps_cohorts_out_unless_asked(store):
    url, _ = store
    both = rp.store_cohorts(Store(url))
    assert [c["seed"] for c in both] == [0, 1] and all(set(c["trials"]) == {"path", "target"} for c in both)
    db = Database(url)
    with db.session() as s, s.begin():
        sw = Sweep(name="a sweep", params={}, meta={})
        s.add(sw)
        s.flush()
        s.add(SweepPoint(sweep_id=sw.id, position=0, params={}, status="done", cohort_id=both[1]["cohort_id"]))
    assert [c["cohort_id"] for c in rp.store_cohorts(Store(url))] == [both[0]["cohort_id"]]
    assert [c["cohort_id"] for c in rp.store_cohorts(Store(url), [both[1]["cohort_id"]])] == [both[1]["cohort_id"]]
    with pytest.raises(AnalysisError, match="no cohort 99"):
        rp.store_cohorts(Store(url), [99])
    with db.session() as s, s.begin():
        for p in s.scalars(select(SweepPoint)):
            s.delete(p)


@pytest.mark.slow
def test_the_report_job_replicates_over_the_datasets_cohorts(store):
    url, tmp = store
    built = build_datasets(lambda f, m="": None, Store(url), {"source": "virtual"}, "subject", seed=0)
    ids = [d["id"] for d in built["datasets"]]
    for did in ids:
        train(lambda f, m="": None, Store(url), did, ["baseline", "contact_time"])
    rid = create_report_row(Store(url), ids, "replicated")
    out = build_report(
        lambda f, m="": None, Store(url), str(tmp), rid, dataset_ids=ids, title="replicated", n_boot=100, replicate=True
    )
    head = json.loads((tmp / "reports" / str(rid) / "headline.json").read_text())
    assert [c["seed"] for c in head["cohorts"]] == [0, 1] and head["bootstrap"]["B"] == 100
    assert head["revision"] != "unknown" and "replicate" in head["command"]
    rows = head["results"]["path"][head["headline_against"]]["rows"]
    fa = next(r for r in rows if (r["who"], r["figure"], r["level"]) == ("baseline", "false_alarm", 0.9))
    assert len(fa["cohorts"]) == 2 and all(x is None or 0 <= x <= 1 for x in fa["cohorts"])
    assert out["folder"].endswith(str(rid))


def test_a_store_without_cohorts_gives_the_report_alone_unless_cohorts_were_asked(tmp_path):
    from backend.analysis.chain import _headline

    url = f"sqlite:///{tmp_path / 'empty.db'}"
    Database(url).startup(None)
    rep, why = _headline(lambda f, m="": None, Store(url), ["baseline"], None, {"workers": 1, "n_boot": 0}, {})
    assert rep is None and "no cohort" in why
    with pytest.raises(AnalysisError, match="cohorts: no cohort 3"):
        _headline(lambda f, m="": None, Store(url), ["baseline"], [3], {"workers": 1, "n_boot": 0}, {})

"""`aclab sweep` end to end on a temporary SQLite file (a 2-point grid × 3 virtual subjects × 3 short path
tasks), the report's rows against the stored evaluations, and the grid checks (backend/sweeps.py)."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys

import numpy as np
import pytest
from sqlalchemy import func, select

from backend.analysis.datasets import load_dataset
from backend.analysis.evaluation_store import latest_evaluation, unpack
from backend.analysis.sweep_report import SWEEP_LEVEL
from backend.cli import main
from backend.db.engine import Database, Store
from backend.db.models import FittedModel, Protocol, ProtocolTask, Sweep, SweepPoint, Task, Trial
from backend.sweeps import MAX_POINTS, SweepError, SweepGrid, create_sweep
from models.evaluation import evaluate_trigger, penetration_at_times
from models.evaluation import heldout as ho
from tests.support import ROOT

RADII = (0.0008, 0.0015)  # m


def _store(tmp_path, name="sweep"):
    url = f"sqlite:///{tmp_path / f'{name}.db'}"
    db = Database(url)
    db.startup()
    with db.session() as s, s.begin():
        tasks = s.scalars(select(Task).where(Task.kind == "path").order_by(Task.id)).all()[:3]
        p = Protocol(name="tiny")
        p.items = [ProtocolTask(position=i, task_id=t.id) for i, t in enumerate(tasks)]
        s.add(p)
    return url


def _cli(url, data, *args):
    env = dict(os.environ, DATABASE_URL=url, ACLAB_DATA_DIR=str(data))
    return subprocess.run(
        [sys.executable, "-m", "backend.cli", "sweep", *args],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("sweep")
    url = _store(tmp)
    args = ["--protocol", "tiny", "--tube-radius", ",".join(map(str, RADII)), "--subjects", "3", "--workers", "1"]
    r = _cli(url, tmp / "data", *args, "--classifiers", "baseline,contact_time", "--boot", "100")
    assert r.returncode == 0, r.stderr + r.stdout
    return {"url": url, "data": tmp / "data", "out": r.stdout, "tmp": tmp}


def test_cli_prints_each_point_and_writes_one_row_per_point_and_classifier(swept):
    out = swept["out"]
    assert "sweep 1: 2 points × 3 subjects" in out
    assert "point 1/2 (r 0.8 mm, own K, novice, seed 1): cohort 1, 9 trials, done" in out
    assert "point 2/2 (r 1.5 mm, own K, novice, seed 1): cohort 2, 9 trials, done" in out
    folder = swept["data"] / "sweeps" / "1"
    rows = list(csv.DictReader((folder / "sweep.csv").open()))
    assert [(r["point"], r["classifier"]) for r in rows] == [
        ("1", "baseline"),
        ("1", "contact_time"),
        ("2", "baseline"),
        ("2", "contact_time"),
    ]
    assert [float(r["tube_radius [m]"]) for r in rows[::2]] == list(RADII)
    for r in rows:
        assert r["task_kind"] == "path" and r["status"] == "done" and r["preset"] == "novice"
        lat, lo, hi = float(r["latency [s]"]), float(r["latency_lo [s]"]), float(r["latency_hi [s]"])
        assert 0 < lo <= lat <= hi <= 4.0  # a value with its interval over subjects, in the figure's range
        fa, fa_lo, fa_hi = float(r["false_alarm"]), float(r["false_alarm_lo"]), float(r["false_alarm_hi"])
        assert 0 <= fa_lo <= fa <= fa_hi <= 1
    doc = json.loads((folder / "sweep.json").read_text())
    assert len(doc["rows"]) == 4 and doc["sweep"]["params"]["tube_radius"] == list(RADII)
    assert doc["sweep"]["meta"]["status"] == "done"
    page = (folder / "sweep.html").read_text()
    assert "Against tube radius" in page and "0.8 mm" in page and "1.5 mm" in page and page.count("<svg") == 3


def test_results_are_in_the_store_and_the_radius_reached_the_trials(swept):
    db = Database(swept["url"])
    with db.session() as s:
        sw = s.get(Sweep, 1)
        assert sw.meta["status"] == "done" and sw.meta["files"]["csv"].endswith("sweep.csv")
        points = s.scalars(select(SweepPoint).order_by(SweepPoint.position)).all()
        assert [p.status for p in points] == ["done", "done"]
        for p, r in zip(points, RADII):
            assert p.params["tube_radius"] == r and p.cohort_id is not None
            snaps = s.scalars(select(Trial.task_snapshot).where(Trial.cohort_id == p.cohort_id)).all()
            assert len(snaps) == 9 and {t["spec"]["tube_radius"] for t in snaps} == {r}
            assert set(p.results["kinds"]) == {"path"} and len(p.results["model_ids"]) == 2


def test_figures_are_held_out_operating_points_of_the_stored_evaluation(swept):
    """The point's latency and false-alarm share are models.evaluation.heldout's on the stored scores: Γ from
    one half of the validation subjects, scored on the other half, and the reverse (not the in-sample Γ)."""
    url = swept["url"]
    with Database(url).session() as s:
        point = s.scalars(select(SweepPoint).where(SweepPoint.position == 0)).one()
        mid = next(m for m in point.results["model_ids"] if s.get(FittedModel, m).name == "baseline")
    _, _, val = load_dataset(Store(url), point.results["dataset_ids"][0])
    e, scores, labels, _ = unpack(latest_evaluation(Store(url), mid).data)
    assert len({seg.subject for seg in val}) >= 2
    pool = ho.ScoredPool(["baseline"], [scores], times=e.times, **ho.segment_arrays(val, "labels"))
    res = ho.evaluate_cohorts([ho.cross_calibrated("point", pool)], levels=(SWEEP_LEVEL,), n_boot=0)
    ix = {(r["who"], r["figure"], r["level"]): r["value"] for r in res.rows()}
    got = point.results["kinds"]["path"]["classifiers"]["baseline"]
    assert got["latency"]["value"] == pytest.approx(ix[("baseline", "latency_median", SWEEP_LEVEL)], abs=1e-9)
    assert got["false_alarm"]["value"] == pytest.approx(ix[("baseline", "false_alarm", SWEEP_LEVEL)], abs=1e-9)
    assert 0.0 <= got["latency"]["lo"] <= got["latency"]["hi"] <= 4.0
    # the in-sample share (Γ on the scored segments) is never above nominal; the held-out one may be
    pen = np.vstack([penetration_at_times(seg.penetration, e.times) for seg in val])
    trig = evaluate_trigger("baseline", scores, labels, e.times, np.array([seg.n for seg in val]), pen, (SWEEP_LEVEL,))
    assert trig.false_alarm[0] <= 1 - SWEEP_LEVEL + 1e-12


@pytest.mark.parametrize(
    "grid, field",
    [
        (dict(tube_radius=[]), "tube_radius"),
        (dict(tube_radius=[0.001, 0.5]), "tube_radius.1"),
        (dict(tube_radius=[0.009]), "tube_radius.0"),  # inside the range, but wider than the obstacles
        (dict(stiffness=[0.0]), "stiffness.0"),
        (dict(stiffness=[100.0, 100.0]), "stiffness"),
        (dict(preset=["surgeon"]), "preset.0"),
        (dict(preset=[]), "preset"),
        (dict(seeds=[-1]), "seeds.0"),
        (dict(subjects=1), "subjects"),
        (dict(classifiers=["svm"]), "classifiers"),
        (dict(seeds=list(range(MAX_POINTS + 1))), "points"),
        (dict(protocol="no-such"), "protocol"),
    ],
)
def test_bad_grids_name_the_field_and_store_nothing(tmp_path, grid, field):
    url = _store(tmp_path, "bad")
    with pytest.raises(SweepError) as err:
        create_sweep(url, SweepGrid(**{"protocol": "tiny", **grid}))
    assert err.value.field == field
    with Database(url).session() as s:
        assert s.scalar(select(func.count(Sweep.id))) == 0 and s.scalar(select(func.count(SweepPoint.id))) == 0


def test_cli_refuses_a_bad_grid_naming_the_flag(tmp_path, monkeypatch, capsys):
    """In this process (`aclab` main with the environment of a temporary store): exit code 2, the flag and
    the reason on stderr, nothing stored."""
    url = _store(tmp_path, "cli")
    monkeypatch.setenv("DATABASE_URL", url)
    monkeypatch.setenv("ACLAB_DATA_DIR", str(tmp_path / "data"))
    for args, words in [
        (["--preset", "novice,surgeon"], ["--preset (preset.1)", "surgeon"]),
        (["--tube-radius", "1mm"], ["--tube-radius", "comma-separated numbers"]),
        (["--stiffness", "100", "--seeds", ",".join(map(str, range(MAX_POINTS + 1)))], ["points", "at most 48"]),
    ]:
        assert main(["sweep", "--protocol", "tiny", *args]) == 2
        err = capsys.readouterr().err
        assert all(w in err for w in words), err
    with Database(url).session() as s:
        assert s.scalar(select(func.count(Sweep.id))) == 0


def test_a_sweep_whose_job_fails_keeps_the_error_on_the_sweep_and_the_point(tmp_path):
    """Issue 24: a failed sweep showed `error: null`.  The job dies in its first point (here its progress
    callback raises, as a killed job would stop): the sweep and the running point say why."""
    from backend.sweeps import sweep_job

    url = _store(tmp_path, "fails")
    sid = create_sweep(url, SweepGrid(subjects=2, protocol="tiny", classifiers=["baseline"], n_boot=100))

    def progress(fraction, message=""):
        raise RuntimeError("the job was stopped")

    with pytest.raises(RuntimeError):
        sweep_job(progress, url, sid, str(tmp_path))
    with Database(url).session() as s:
        meta = s.get(Sweep, sid).meta
        point = s.scalars(select(SweepPoint).where(SweepPoint.sweep_id == sid)).one()
    assert meta["status"] == "failed" and meta["error"] == "RuntimeError: the job was stopped"
    assert point.status == "failed" and point.results["error"] == "RuntimeError: the job was stopped"


def test_a_sweep_whose_every_point_failed_is_failed_with_the_first_reason():
    from backend.sweeps import _outcome

    assert _outcome(2, 2, "point 1: too few segments") == {
        "status": "failed",
        "n_failed": 2,
        "error": "2 of 2 point(s) failed; point 1: too few segments",
    }
    assert _outcome(3, 1, "point 2: x")["status"] == "done" and _outcome(3, 0, None)["error"] is None


def _figures(url: str) -> list[tuple]:
    """Each point's parameters and figures (latency and AUC with their intervals, per kind and classifier)."""
    with Database(url).session() as s:
        points = s.scalars(select(SweepPoint).order_by(SweepPoint.position)).all()
        return [(p.params, p.status, json.dumps(p.results["kinds"], sort_keys=True)) for p in points]


@pytest.mark.slow
def test_on_a_dask_scheduler_the_points_run_whole_on_the_workers_with_the_serial_results(swept, tmp_path):
    """`aclab sweep --scheduler`: the two points run at once, each whole (cohort and analysis) in its own
    worker process, and store exactly the figures of the serial run (the module's `swept`)."""
    from tests.unit.test_dask_engine import _cluster

    url = _store(tmp_path)
    args = ["--protocol", "tiny", "--tube-radius", ",".join(map(str, RADII)), "--subjects", "3"]
    with _cluster(tmp_path, 2) as (address, _):
        r = _cli(
            url,
            tmp_path / "data",
            *args,
            "--classifiers",
            "baseline,contact_time",
            "--boot",
            "100",
            "--scheduler",
            address,
        )
    assert r.returncode == 0, r.stderr + r.stdout
    assert _figures(url) == _figures(swept["url"])
    with Database(url).session() as s:
        ran = [p.results["ran_on"]["pid"] for p in s.scalars(select(SweepPoint).order_by(SweepPoint.position))]
        serial = {p.results["ran_on"]["pid"] for p in Database(swept["url"]).session().scalars(select(SweepPoint))}
    assert len(set(ran)) == 2 and not set(ran) & serial  # two worker processes, not the CLI's


def test_the_store_probe_says_why_a_worker_cannot_run_the_points(swept, tmp_path):
    from backend.sweeps import store_probe

    assert store_probe(swept["url"], 1) == "ok"
    assert store_probe(swept["url"], 999) == "its store has no sweep 999 (another store)"
    missing = f"sqlite:///{tmp_path / 'not-here.db'}"
    assert store_probe(missing, 1) == f"no SQLite file {tmp_path / 'not-here.db'} on this worker"
    assert not (tmp_path / "not-here.db").exists()  # the probe created nothing

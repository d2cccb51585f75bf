"""`aclab simulate` and `aclab calibrate --cohort` as a user runs them (subprocess, real SQLite file)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from backend.calibration import ROWS, calibrate
from backend.cli import main
from backend.cohorts import stored_trials
from backend.db.engine import Database
from backend.db.models import Cohort, Protocol, ProtocolTask, Task, Trial
from device.virtual.params import EXPERT
from tests.support import ROOT


def _aclab(data_dir, *args) -> subprocess.CompletedProcess:
    env = dict(os.environ, ACLAB_DATA_DIR=str(data_dir))
    env.pop("DATABASE_URL", None)
    return subprocess.run(
        [sys.executable, "-m", "backend.cli", *args], cwd=ROOT, env=env, capture_output=True, text=True, timeout=600
    )


def _in_process(monkeypatch, capsys, data_dir, *args) -> tuple[int, str]:
    """`aclab` main in this process with a temporary data folder: (exit code, stderr)."""
    monkeypatch.setenv("ACLAB_DATA_DIR", str(data_dir))
    monkeypatch.delenv("DATABASE_URL", raising=False)
    try:
        code = main(list(args))
    except SystemExit as exc:  # argparse's own refusals
        code = exc.code
    return code, capsys.readouterr().err


def test_bad_arguments_name_the_option(tmp_path, monkeypatch, capsys):
    """In this process (a subprocess per refusal cost ~3 s of start-up each); the subprocess path is the
    next test's."""
    code, err = _in_process(monkeypatch, capsys, tmp_path, "simulate", "--subjects", "0")
    assert code == 2 and "--subjects" in err
    code, err = _in_process(
        monkeypatch, capsys, tmp_path, "simulate", "--subjects", "1", "--protocol", "no-such-protocol"
    )
    assert code == 2 and "--protocol" in err and "no-such-protocol" in err
    code, err = _in_process(monkeypatch, capsys, tmp_path, "simulate", "--subjects", "1", "--preset", "surgeon")
    assert code == 2 and "--preset" in err and "novice" in err
    code, err = _in_process(monkeypatch, capsys, tmp_path, "calibrate", "--preset", "surgeon")
    assert code == 2 and "--preset" in err


@pytest.mark.slow
def test_simulate_stores_a_cohort_and_calibrate_reads_it_back(tmp_path):
    url = f"sqlite:///{tmp_path / 'aclab.db'}"
    db = Database(url)
    db.startup()
    with db.session() as s, s.begin():  # a two-task protocol keeps the test short
        path = s.query(Task).filter_by(kind="path").order_by(Task.id).first()
        target = s.query(Task).filter_by(kind="target").order_by(Task.id).offset(4).first()
        p = Protocol(name="tiny")
        p.items = [ProtocolTask(position=0, task_id=path.id), ProtocolTask(position=1, task_id=target.id)]
        s.add(p)
    r = _aclab(
        tmp_path,
        "simulate",
        "--subjects",
        "2",
        "--seed",
        "4",
        "--protocol",
        "tiny",
        "--workers",
        "2",
        "--preset",
        "expert",
    )
    assert r.returncode == 0, r.stderr
    assert "cohort 1: 4 trials of 2 virtual subjects" in r.stdout and "preset expert" in r.stdout
    with db.session() as s:
        trials = s.query(Trial).filter_by(cohort_id=1).order_by(Trial.id).all()
        assert [t.source for t in trials] == ["virtual"] * 4 and all(t.status == "completed" for t in trials)
        assert [t.params["task_index"] for t in trials] == [0, 1, 0, 1]
        assert {t.params["seed"] for t in trials} == {4} and trials[0].params["model"] != trials[2].params["model"]
        assert {t.params["preset"] for t in trials} == {"expert"}
        cohort = s.get(Cohort, 1)  # the store keeps the preset and its population
        assert cohort.params["preset"] == "expert" and cohort.params["population"] == EXPERT.to_dict()
    r = _aclab(tmp_path, "calibrate", "--cohort", "1", "--json")
    assert r.returncode == 0, r.stderr
    printed = json.loads(r.stdout)
    direct = calibrate(stored_trials(url, 1), bootstrap=200)
    assert printed["preset"] == direct["preset"] == "expert" and printed["settings"]["cohort"] == 1
    for kind in ("path", "target"):
        assert printed["kinds"][kind]["n_intentional"] == direct["kinds"][kind]["n_intentional"] > 0
        assert printed["kinds"][kind]["APP_mm"]["value"] == pytest.approx(direct["kinds"][kind]["APP_mm"]["value"])
    text = _aclab(tmp_path, "calibrate", "--cohort", "1").stdout
    assert "APP mm" in text and "preset: expert" in text
    rows = [line for line in text.splitlines() if line.split() and line.split()[-1] in ("PASS", "FAIL", "undecided")]
    assert len(rows) == 2 * len(ROWS) + 1  # every row of both task kinds and the speed, each with its verdict

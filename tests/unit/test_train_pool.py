"""Training (dataset, classifier) pairs on a process pool (backend/analysis/train_pool.py) stores the models
the serial training stores, parameter for parameter (issue 31), on a real SQLite store."""

from __future__ import annotations

import numpy as np
import pytest

from backend.analysis.datasets_store import load_fitted_model, save_dataset
from backend.analysis.progress import no_progress
from backend.analysis.segments_store import save_segments
from backend.analysis.train_pool import fit_pairs, train_job
from backend.analysis_error import AnalysisError
from backend.db import Database
from backend.db.engine import Store
from backend.db.sample_writer import write_trial
from device.contract import N_CHANNELS
from models.datasets import make_dataset
from tests.unit.synthetic_segments import synthetic_segments

CLASSIFIERS = ["hmm", "baseline", "contact_time"]
PARAMS = {"hmm": {"n_states": 4, "n_restarts": 3, "max_buffers": 80}}


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    """Two stored datasets (path, target) of synthetic segments on stub trials."""
    url = f"sqlite:///{tmp_path_factory.mktemp('train-pool') / 'a.db'}"
    Database(url).upgrade()
    dataset_ids = []
    for n, kind in enumerate(("path", "target")):
        segs = synthetic_segments(12, seed=n, kind=kind)
        snapshot = {"kind": kind, "spec": {}}
        trials = {
            t: write_trial(url, np.zeros((10, N_CHANNELS)), task_snapshot=snapshot)
            for t in sorted({s.trial_id for s in segs})
        }
        for s in segs:
            s.trial_id = trials[s.trial_id]
        save_segments(Store(url), segs)
        dataset_ids.append(save_dataset(Store(url), make_dataset(segs, kind, "random", seed=0)))
    return url, dataset_ids


def _state(url: str, model_id: int) -> tuple[dict, dict]:
    model = load_fitted_model(Store(url), model_id)
    return model._get_state(), model.metadata


@pytest.mark.slow
def test_a_pool_stores_the_serial_models(store):
    url, dataset_ids = store
    serial = fit_pairs(no_progress, Store(url), dataset_ids, CLASSIFIERS, params=PARAMS, workers=1)
    pooled = fit_pairs(no_progress, Store(url), dataset_ids, CLASSIFIERS, params=PARAMS, workers=2)
    assert [f[:2] for f in serial] == [f[:2] for f in pooled] == [(d, c) for d in dataset_ids for c in CLASSIFIERS]
    for (_, name, ids_a, _), (_, _, ids_b, _) in zip(serial, pooled):
        assert ids_a != ids_b  # stored twice, as two rows
        (a, meta_a), (b, meta_b) = _state(url, ids_a[0]), _state(url, ids_b[0])
        assert meta_a == meta_b and a.keys() == b.keys() and (a or name != "hmm"), name
        for key in a:
            assert a[key].dtype == b[key].dtype and np.array_equal(a[key], b[key]), (name, key)


def test_the_job_answers_like_train_and_refuses_an_unknown_parameter_before_any_work(store):
    url, (path_id, _) = store
    out = train_job(no_progress, Store(url), path_id, ["baseline", "contact_time"], workers=1)
    assert out["dataset_id"] == path_id and len(out["model_ids"]) == 2
    assert [load_fitted_model(Store(url), i).name for i in out["model_ids"]] == ["baseline", "contact_time"]
    with pytest.raises(AnalysisError) as err:
        fit_pairs(no_progress, Store(url), [path_id], ["hmm"], params={"hmm": {"n_statez": 3}}, workers=2)
    assert err.value.field == "params.hmm.n_statez"

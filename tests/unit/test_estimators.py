"""The classifiers as scikit-learn-style estimators: explicit keyword hyper-parameters (a misspelt one is an
error naming it), get_params/set_params, fitted attributes with a trailing underscore, and models saved by
the code before this interface (tests/unit/legacy_models, written at commit 1d9890b) still load and score
exactly as they did."""

import io
import json
from pathlib import Path

import numpy as np
import pytest

from backend.analysis.training import train
from backend.analysis_error import AnalysisError
from backend.db.engine import Store
from models.base import FORMAT_VERSION
from models.net_modes import DEFAULT_MODE
from models.registry import CLASSIFIERS, create, load
from tests.unit.synthetic_segments import synthetic_segments

LEGACY = Path(__file__).parent / "legacy_models"
SMALL = {
    "baseline": {},
    "hmm": dict(n_states=3, n_restarts=1, n_iter=5, max_buffers=60),
    "stnn": dict(epochs=10),
    "spnn": dict(epochs=10, mode="prefixes"),
}


@pytest.fixture(scope="module")
def segments():
    return synthetic_segments(12, seed=3)


@pytest.mark.parametrize("name", sorted(CLASSIFIERS))
def test_misspelt_parameter_is_a_type_error_naming_it(name):
    with pytest.raises(TypeError, match="n_statez"):
        create(name, n_statez=3)


@pytest.mark.parametrize("name", ["hmm", "stnn", "spnn"])
def test_get_params_round_trip_and_defaults(name):
    clf = create(name, seed=5)
    params = clf.get_params()
    assert set(params) == set(type(clf).param_names()) and params["seed"] == 5
    assert type(clf)(**params).get_params() == params
    assert type(clf).defaults()["seed"] == 0
    assert clf.metadata["params"] == params


def test_set_params_changes_checks_and_rolls_back():
    clf = create("hmm", n_states=4)
    assert clf.set_params(n_states=6, seed=2) is clf
    assert (clf.n_states, clf.seed, clf.metadata["params"]["n_states"]) == (6, 2, 6)
    with pytest.raises(ValueError, match="n_statez"):
        clf.set_params(n_statez=3)
    with pytest.raises(ValueError, match="n_states"):
        clf.set_params(n_states=0, seed=9)
    assert (clf.n_states, clf.seed) == (6, 2)  # a rejected change leaves the old values
    net = create("stnn")
    with pytest.raises(ValueError, match="mode"):
        net.set_params(mode="halves")
    assert net.mode == DEFAULT_MODE and net.n_hidden == 15 and create("spnn").n_hidden == 30


NEW = {  # issue 27's recognisers (no models saved by the old code)
    "pboost": dict(max_iter=10, min_samples_leaf=10),
    "hmm_sprt": dict(hmm=SMALL["hmm"]),
}


@pytest.mark.parametrize("name", sorted(SMALL) + sorted(NEW))
def test_fitted_attributes_end_with_underscore(name, segments):
    clf = create(name, **{**SMALL, **NEW}[name])
    public = {k for k in vars(clf) if not k.startswith("_")}
    assert public == set(clf.param_names()) | {"metadata"}  # __init__ stores only hyper-parameters
    assert not clf.is_fitted
    with pytest.raises(RuntimeError, match="not fitted"):
        clf.score_over_time(segments[0], np.array([0.1]))
    clf.fit(segments)
    learnt = {k for k in vars(clf) if not k.startswith("_")} - public
    assert learnt and all(k.endswith("_") for k in learnt), learnt
    assert clf.is_fitted and clf.n_train_ == len(segments)


@pytest.mark.parametrize("name", sorted(SMALL))
def test_models_saved_by_the_old_code_still_load(name):
    ref = json.loads((LEGACY / "expected_scores.json").read_text())
    clf = load(LEGACY / f"{name}.npz")
    assert clf.name == name and clf.is_fitted and clf.metadata["dataset"] == 7
    for k, v in SMALL[name].items():
        assert getattr(clf, k) == v
    probe = synthetic_segments(2, seed=99)
    times = np.array(ref["times"])
    for seg, expected in zip(probe, ref["scores"][name]):
        np.testing.assert_allclose(clf.score_over_time(seg, times), expected, rtol=1e-12, atol=1e-12)


def test_saved_files_carry_the_format_and_a_newer_one_is_refused(segments):
    clf = create("hmm", **SMALL["hmm"]).fit(segments)
    buf = io.BytesIO()
    clf.save(buf)
    buf.seek(0)
    with np.load(buf) as z:
        header = json.loads(str(z["header"]))
        arrays = {k: z[k] for k in z.files if k != "header"}
    assert header["format"] == FORMAT_VERSION == 1 and header["params"] == clf.get_params()
    header["format"] = FORMAT_VERSION + 1
    newer = io.BytesIO()
    np.savez(newer, header=np.array(json.dumps(header)), **arrays)
    newer.seek(0)
    with pytest.raises(ValueError, match="format"):
        load(newer)  # the registry dispatches on the name, then the format is checked


def test_training_job_names_an_unknown_hyper_parameter():
    with pytest.raises(AnalysisError) as err:  # refused before the database is touched
        train(
            lambda *a: None, Store("sqlite:///nonexistent-never-opened.db"), 1, ["hmm"], params={"hmm": {"n_statez": 3}}
        )
    assert err.value.field == "params.hmm.n_statez" and "n_states" in err.value.reason

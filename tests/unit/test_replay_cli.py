"""`aclab replay` in this process (backend.cli main) against a temporary SQLite store: the refusals (exit 2,
the option named) and a replay whose CSV equals models.replay on the stored rows."""

from __future__ import annotations

import numpy as np
import pytest

from backend.analysis.datasets_store import load_dataset, save_dataset, save_fitted_model
from backend.analysis.segments_store import segment_trial
from backend.cli import main
from backend.db.engine import Database, Store
from backend.db.sample_writer import write_trial
from device.adaptation import ModulatePolicy, YieldPolicy
from device.default_protocol import DEFAULT_PROTOCOL
from device.virtual.cohort import simulate_trial
from device.virtual.params import draw_subjects, population
from models.baseline import ForceBaseline
from models.datasets import Dataset, make_dataset
from models.intent_probability import fit_calibrator
from models.online import trigger_gamma
from models.replay import replay
from tests.unit.synthetic_segments import synthetic_segments


def _model(kind: str | None) -> ForceBaseline:
    model = ForceBaseline().fit(synthetic_segments(3, kind=kind or "path"))
    if kind is not None:
        model.metadata["dataset_kind"] = kind
    return model


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("replay")
    url = f"sqlite:///{tmp / 'aclab.db'}"
    Database(url).startup()
    subject = draw_subjects(1, 5, population("novice"))[0]
    samples, meta = simulate_trial(subject, DEFAULT_PROTOCOL[0], 5, 0, max_trial_s=3.0)
    trial = write_trial(url, samples, task_snapshot={"kind": "path", "spec": meta["task_spec"]})
    ids = {kind: save_fitted_model(Store(url), _model(kind)) for kind in ("path", "target")}
    ids["unknown"] = save_fitted_model(Store(url), _model(None))
    # a model with a stored validation half: two whole trials → segments → dataset → force baseline
    segs = segment_trial(Store(url), trial)
    for j in (1, 2):
        full, fmeta = simulate_trial(subject, DEFAULT_PROTOCOL[j], 5, j)
        segs += segment_trial(
            Store(url), write_trial(url, full, task_snapshot={"kind": "path", "spec": fmeta["task_spec"]})
        )
    ds_id = save_dataset(Store(url), make_dataset(segs, "path", seed=0))
    _, train, validation = load_dataset(Store(url), ds_id)
    clf = ForceBaseline().fit(train)
    clf.set_dataset(ds_id)
    clf.metadata["dataset_kind"] = "path"
    ids["validated"] = save_fitted_model(Store(url), clf, ds_id)
    only_pos = [g.key for g in segs if g.label == 1]  # a validation half without unintentional segments
    one_class = save_dataset(Store(url), Dataset("path", "random", 0, only_pos[:1], only_pos[1:]))
    ids["one_class"] = save_fitted_model(Store(url), _model("path"), one_class)
    return {"url": url, "tmp": tmp, "trial": trial, "models": ids, "samples": samples, "validation": validation}


@pytest.fixture
def aclab(store, monkeypatch, capsys):
    monkeypatch.setenv("DATABASE_URL", store["url"])
    monkeypatch.setenv("ACLAB_DATA_DIR", str(store["tmp"] / "data"))

    def run(*args):
        code = main(["replay", "--trial", str(store["trial"]), *args])
        out = capsys.readouterr()
        return code, out.out, out.err

    return run


def test_refusals_exit_2_and_name_the_option(store, aclab, tmp_path, capsys):
    m = store["models"]
    bad_file = tmp_path / "model.npz"
    bad_file.write_bytes(b"not a model")
    for args, words in [
        (["--model", "999"], ["--model:", "no fitted model 999"]),
        (["--model", str(tmp_path / "missing.npz")], ["--model:", "neither a stored model id nor a model file"]),
        (["--model", str(bad_file)], ["--model:", "cannot read the model file"]),
        (["--model", str(m["target"]), "--gamma", "0.1"], ["--model:", "target segments", "path trial", "task kind"]),
        (["--model", str(m["unknown"]), "--gamma", "0.1"], ["--model:", "task kind is unknown"]),
        (["--model", str(m["path"])], ["--gamma:", "no stored validation set"]),
        (["--model", str(m["path"]), "--policy", "modulate", "--gamma", "0.1"], ["--policy:", "modulate"]),
        (["--model", str(m["path"]), "--sp", "1.5", "--gamma", "0.1"], ["--sp:", "(0, 1]"]),
        (["--model", str(m["path"]), "--gamma", "0.1", "--floor", "0"], ["--floor:", "(0, 1]"]),
        (["--model", str(m["path"]), "--policy", "none", "--ramp", "0.2"], ["--ramp:", "none policy"]),
        (["--model", str(m["path"]), "--gamma", "0.1", "--hard", "a,b"], ["--hard:", "element indices"]),
        (["--model", str(m["path"]), "--gamma", "0.1", "--period", "0"], ["--period:", "≥ 1"]),
        (["--model", str(m["one_class"]), "--sp", "0.9"], ["--model:", "validation set", "unintentional"]),
    ]:
        code, out, err = aclab(*args)
        assert code == 2, (args, err)
        assert all(w in err for w in words), (args, err)
        assert out == ""
    assert main(["replay", "--trial", "4242", "--model", str(m["path"]), "--gamma", "0.1"]) == 2
    assert "--trial: no trial 4242" in capsys.readouterr().err


def test_a_replay_writes_the_channels_of_models_replay(store, aclab, tmp_path):
    samples = store["samples"]
    gamma = 0.05  # N: the force baseline's score is f̄
    ref = replay(samples, _model("path"), YieldPolicy(floor=0.2, ramp=0.05), gamma)
    assert ref["decision"].any() and ref["scale"].min() < 1.0
    out_csv = tmp_path / "channels.csv"
    args = ["--model", str(store["models"]["path"]), "--gamma", str(gamma), "--floor", "0.2", "--ramp", "0.05"]
    code, out, err = aclab(*args, "--csv", str(out_csv))
    assert code == 0, err
    table = np.loadtxt(out_csv, delimiter=",", skiprows=1)
    np.testing.assert_array_equal(table[:, 0], samples[:, 0])
    for j, name in enumerate(("segment", "score", "decision", "scale", "p"), start=1):
        np.testing.assert_array_equal(table[:, j], ref[name], err_msg=name)
    n_seg = len(np.unique(ref["segment"][ref["segment"] >= 0]))
    assert f"{n_seg} segment(s)" in out and "policy yield" in out and "first decision" in out
    # the same model as a file, the trial's own kind: accepted
    path = tmp_path / "baseline.npz"
    _model("path").save(path)
    code, out, err = aclab("--model", str(path), "--gamma", str(gamma), "--policy", "none", "--json")
    assert code == 0, err
    assert '"policy": "none"' in out and '"task_kind": "path"' in out


def test_gamma_and_the_calibration_come_from_the_models_validation_half(store, aclab, tmp_path):
    validation = store["validation"]
    assert {s.label for s in validation} == {-1, 1}
    model = _model("path")
    gamma = trigger_gamma(model, validation, 0.9)
    out_csv = tmp_path / "modulate.csv"
    code, out, err = aclab(
        "--model", str(store["models"]["validated"]), "--sp", "0.9", "--policy", "modulate", "--csv", str(out_csv)
    )
    assert code == 0, err
    assert f"Γ = {gamma:.6g} (Sp 0.9)" in out
    cal = fit_calibrator(model, validation, "isotonic")
    ref = replay(store["samples"], model, ModulatePolicy(), gamma, calibrator=cal)
    table = np.loadtxt(out_csv, delimiter=",", skiprows=1)
    np.testing.assert_array_equal(table[:, 4], ref["scale"])
    np.testing.assert_array_equal(table[:, 5], ref["p"])
    assert ref["scale"].min() < 1.0 and ref["p"].max() > 0.0


def test_a_replayed_trial_is_never_its_own_calibration(tmp_path):
    """Γ comes from the validation half without the replayed trial's subject: a trial of subject A of the
    validation half is replayed at the Γ of the other subjects' contacts (held-out operating point)."""
    from backend.analysis.replay import replay_trial
    from backend.db.models import Subject

    url = f"sqlite:///{tmp_path / 'aclab.db'}"
    db = Database(url)
    db.startup()
    codes = ["A", "B"]
    with db.session() as s, s.begin():
        ids = {}
        for c in codes:
            row = Subject(code=c)
            s.add(row)
            s.flush()
            ids[c] = row.id
    segs, trials = [], {}
    for k, c in enumerate(codes):
        subject = draw_subjects(2, 11, population("novice"))[k]
        for j in (0, 1):
            samples, meta = simulate_trial(subject, DEFAULT_PROTOCOL[j], 11, j, max_trial_s=6.0)
            tid = write_trial(
                url, samples, subject_id=ids[c], task_snapshot={"kind": "path", "spec": meta["task_spec"]}
            )
            trials.setdefault(c, tid)
            segs += segment_trial(Store(url), tid)
    ds_id = save_dataset(Store(url), make_dataset(segs, "path", seed=0))
    _, train, validation = load_dataset(Store(url), ds_id)
    assert {v.subject for v in validation} == {"A", "B"}
    clf = ForceBaseline().fit(train)
    clf.set_dataset(ds_id)
    clf.metadata["dataset_kind"] = "path"
    mid = save_fitted_model(Store(url), clf, ds_id)
    others = [v for v in validation if v.subject != "A"]
    out = replay_trial(Store(url), trials["A"], str(mid), policy="none", sp=0.8)
    assert out["calibration_subjects"] == ["B"]
    assert out["gamma"] == trigger_gamma(clf, others, 0.8) != trigger_gamma(clf, validation, 0.8)


def test_a_device_set_prefix_boosting_model_replays_from_its_file(store, aclab, tmp_path):
    """`aclab replay` with issue 27's recogniser: fitted on stored segments (cut with their device signals), it
    replays the trial's rows, device signals recomputed from each row, as models.replay does."""
    from models.prefix_boost import PrefixBoost

    segs = store["validation"]
    assert all(s.device is not None and s.device.shape == (s.n, 4) for s in segs)  # the store keeps them
    model = PrefixBoost(feature_set="device", max_iter=20, min_samples_leaf=5).fit(segs)
    model.metadata["dataset_kind"] = "path"
    path = tmp_path / "pboost.npz"
    model.save(path)
    gamma = -1e9  # every scored instant flags: decisions and scales to compare
    out_csv = tmp_path / "pboost.csv"
    code, out, err = aclab("--model", str(path), "--gamma", str(gamma), "--floor", "0.2", "--csv", str(out_csv))
    assert code == 0, err
    ref = replay(store["samples"], model, YieldPolicy(floor=0.2), gamma)
    table = np.loadtxt(out_csv, delimiter=",", skiprows=1)
    for j, name in enumerate(("segment", "score", "decision", "scale", "p"), start=1):
        np.testing.assert_array_equal(table[:, j], ref[name], err_msg=name)
    assert np.isfinite(ref["score"]).any() and ref["decision"].any()

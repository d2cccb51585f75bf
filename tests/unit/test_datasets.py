import numpy as np
import pytest

from models.datasets import Dataset, make_dataset, make_datasets, split_by_subject, split_random
from models.segments import Segment


def cohort(n_pos=23, n_neg=57, subjects=6, kind="path", seed=1):
    rng = np.random.default_rng(seed)
    labels = [1] * n_pos + [-1] * n_neg
    rng.shuffle(labels)
    return [
        Segment(
            trial_id=100 + i // 5,
            subject=f"S{i % subjects:02d}",
            task_kind=kind,
            start=i * 10,
            end=i * 10 + 5,
            t_start=0,
            t_end=0,
            force=np.ones(5),
            penetration=np.zeros(5),
            label=lab,
        )
        for i, lab in enumerate(labels)
    ]


def counts(keys, segs):
    lab = {s.key: s.label for s in segs}
    v = [lab[k] for k in keys]
    return v.count(1), v.count(-1)


@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4])
def test_random_split_halves_are_stratified(seed):
    segs = cohort()
    d = split_random(segs, "path", seed=seed)
    tp, tn = counts(d.train, segs)
    vp, vn = counts(d.validation, segs)
    assert abs(tp - vp) <= 1 and abs(tn - vn) <= 1
    assert abs(len(d.train) - len(d.validation)) <= 1
    assert set(d.train).isdisjoint(d.validation)
    assert sorted(d.train + d.validation) == sorted(s.key for s in segs)


def test_seed_reproducibility_and_difference():
    segs = cohort()
    a, b = split_random(segs, "path", seed=5), split_random(segs, "path", seed=5)
    assert a.train == b.train and a.validation == b.validation
    assert split_random(segs, "path", seed=6).train != a.train


def test_subject_split_keeps_subjects_on_one_side():
    segs = cohort()
    d = split_by_subject(segs, "path", seed=3)
    subj = {s.key: s.subject for s in segs}
    tr, va = {subj[k] for k in d.train}, {subj[k] for k in d.validation}
    assert tr and va and tr.isdisjoint(va)
    assert len(tr) == 3 and len(va) == 3
    assert d.method == "subject"


def test_json_round_trip_and_select():
    segs = cohort() + cohort(kind="target", seed=2)
    for s in segs[80:]:
        s.trial_id += 1000
    ds = make_datasets(segs, seed=9)
    assert set(ds) == {"path", "target"}
    d = ds["target"]
    again = Dataset.from_json(d.to_json())
    assert again == d
    train, val = again.select(segs)
    assert all(s.task_kind == "target" for s in train + val)
    assert [s.key for s in train] == d.train
    with pytest.raises(KeyError, match="missing"):
        again.select(segs[:80])


def test_bad_input_names_the_field():
    segs = cohort()
    with pytest.raises(ValueError, match="method"):
        make_dataset(segs, "path", method="alphabetical")
    with pytest.raises(ValueError, match="kind"):
        make_dataset(segs, "circle")
    segs[0].label = 0
    with pytest.raises(ValueError, match="labelled"):
        make_dataset(segs, "path")


def test_store_round_trip_segments_dataset_model(tmp_path):
    """Segments of a stored virtual trial → dataset → fitted model, through the store tables."""
    from backend.analysis.datasets_store import load_dataset, load_fitted_model, save_dataset, save_fitted_model
    from backend.analysis.segments_store import load_segments, segment_trial
    from backend.db import Database
    from backend.db.sample_writer import write_trial
    from device.default_protocol import DEFAULT_PROTOCOL
    from device.virtual.cohort import simulate_trial
    from device.virtual.params import draw_subjects
    from models.baseline import ForceBaseline
    from models.labels import labelled_segments

    db = Database(f"sqlite:///{tmp_path / 'a.db'}")
    db.upgrade()
    spec = DEFAULT_PROTOCOL[0]
    samples, meta = simulate_trial(draw_subjects(1, 0)[0], spec, 0, 0)
    trial_id = write_trial(db, samples, task_snapshot={"kind": meta["task_kind"], "spec": meta["task_spec"]})
    segs = segment_trial(db.store, trial_id)
    direct = labelled_segments(samples, {**meta, "trial_id": trial_id})
    assert [(s.start, s.end, s.label, s.truth) for s in segs] == [(s.start, s.end, s.label, s.truth) for s in direct]
    assert {s.label for s in segs} == {-1, 1} and all(s.id is not None for s in segs)
    again = segment_trial(db.store, trial_id)  # re-segmenting replaces, never duplicates
    assert len(load_segments(db.store, trial_ids=[trial_id])) == len(again)
    stored = load_segments(db.store, ids=[s.id for s in again])
    np.testing.assert_array_equal(stored[0].force, direct[0].force)
    np.testing.assert_array_equal(stored[-1].tip, direct[-1].tip)

    ds = make_dataset(stored, "path", seed=4)
    ds_id = save_dataset(db.store, ds)
    loaded, train, val = load_dataset(db.store, ds_id)
    assert loaded.train == ds.train and [str(s.id) for s in val] == ds.validation
    clf = ForceBaseline().fit(train)
    clf.set_dataset(ds_id, seed=4)
    model = load_fitted_model(db.store, save_fitted_model(db.store, clf, ds_id))
    assert model.metadata["dataset"] == ds_id
    t = np.array([0.05, 0.3])
    np.testing.assert_array_equal(model.score_over_time(val[0], t), clf.score_over_time(val[0], t))
    with pytest.raises(ValueError, match="store ids"):
        save_dataset(db.store, make_dataset(direct, "path", seed=0))


def test_fitted_metadata_identifies_the_training_set():
    from models.baseline import ForceBaseline

    segs = cohort()
    a = ForceBaseline().fit(segs).metadata
    assert a["train_digest"] == ForceBaseline().fit(segs[::-1]).metadata["train_digest"]
    assert a["train_digest"] != ForceBaseline().fit(segs[1:]).metadata["train_digest"]
    assert (a["n_train"], a["n_intentional"], a["n_unintentional"]) == (80, 23, 57)
    assert set(a["versions"]) == {"numpy", "torch", "hmmlearn", "pywt", "sklearn"}

"""End to end: segments → labels → dataset → each classifier; the scores separate the classes better at
1 s than at 100 ms (ROC AUC, sklearn) — on synthetic segments and on a small real virtual cohort."""

import numpy as np
import pytest
from sklearn.metrics import roc_auc_score

from models.datasets import make_dataset
from models.labels import agreement, labelled_segments
from models.registry import create
from tests.unit.synthetic_segments import synthetic_segments

CLASSIFIERS = {
    "baseline": {},
    "hmm": dict(n_states=5, n_restarts=2, n_iter=15, max_buffers=200),
    "stnn": dict(mode="prefixes", seed=0),
    "spnn": dict(mode="prefixes", seed=0),
}
# On the small real cohort the nets run in the thesis's "whole segment" mode: with ~35 training segments
# the prefixes-mode SpNN is at the mercy of its 15 % early-stopping hold-out (on the 12-subject cohort of
# bench/bench_classifiers.py both modes separate better at 1 s).
COHORT_CLASSIFIERS = {**CLASSIFIERS, "stnn": dict(mode="whole", seed=0), "spnn": dict(mode="whole", seed=0)}
TIMES = np.array([0.1, 1.0])


def auc_at_times(clf, validation):
    y = np.array([s.label for s in validation])
    scores = np.array([clf.score_over_time(s, TIMES) for s in validation])
    return [roc_auc_score(y, scores[:, j]) for j in range(len(TIMES))]


@pytest.mark.parametrize("name", list(CLASSIFIERS))
def test_synthetic_segments_separate_better_at_1s(name):
    segs = synthetic_segments(40, seed=5)
    train, val = make_dataset(segs, "path", seed=1).select(segs)
    auc_100ms, auc_1s = auc_at_times(create(name, **CLASSIFIERS[name]).fit(train), val)
    assert auc_1s > auc_100ms and auc_1s > 0.9


# AUC at 1 s each classifier must exceed per preset: `easy` (the first, force-separable model) as before; the
# human-like `novice` default is harder by design (issue 12: long accidental contacts, slow onsets), so its bound
# is lower — the classifiers must still learn and improve with time on it.
AUC_1S_BOUND = {"easy": 0.85, "novice": 0.7}


@pytest.fixture(scope="module", params=sorted(AUC_1S_BOUND))
def cohort_segments(request):
    from device.default_protocol import DEFAULT_PROTOCOL
    from device.virtual.cohort import simulate_cohort

    segs = []
    cohort = simulate_cohort(3, 0, specs=DEFAULT_PROTOCOL[0:3], population=request.param)
    for i, (_, task, samples, meta) in enumerate(cohort):
        segs += labelled_segments(samples, {**meta, "trial_id": i}, task)
    return PresetSegments(segs, request.param)


class PresetSegments(list):
    """The labelled segments of one preset's cohort (a list that knows its preset)."""

    def __init__(self, segs, preset: str):
        super().__init__(segs)
        self.preset = preset


@pytest.mark.slow
def test_virtual_cohort_labels_agree_with_truth(cohort_segments):
    a = agreement(cohort_segments)
    assert a["n"] == len(cohort_segments) and a["kappa"] > 0.7
    assert {s.label for s in cohort_segments} == {-1, 1}


@pytest.mark.slow
@pytest.mark.parametrize("name", list(COHORT_CLASSIFIERS))
def test_virtual_cohort_separates_better_at_1s(name, cohort_segments):
    train, val = make_dataset(cohort_segments, "path", seed=0).select(cohort_segments)
    auc_100ms, auc_1s = auc_at_times(create(name, **COHORT_CLASSIFIERS[name]).fit(train), val)
    if name == "baseline" and auc_100ms == 1.0:
        # the current virtual cohort is already separable by the force at 100 ms (reported upstream)
        assert auc_1s == 1.0
    else:
        assert auc_1s > auc_100ms
    assert auc_1s > AUC_1S_BOUND[cohort_segments.preset]

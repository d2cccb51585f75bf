import numpy as np
import pytest
from hmmlearn.hmm import GaussianHMM

from models.hmm import HMMClassifier, decision_lengths, forward_loglik, select_states_bic
from models.registry import load
from models.segments import Segment
from tests.unit.synthetic_segments import synthetic_segments

FAST = dict(n_states=4, n_restarts=2, n_iter=15, max_buffers=120)


@pytest.fixture(scope="module")
def fitted():
    segs = synthetic_segments(20, seed=1)
    return HMMClassifier(**FAST).fit(segs), segs


def test_fast_forward_equals_hmmlearn_score(fitted):
    clf, segs = fitted
    f = segs[0].force
    for cls in ("int", "unint"):
        model = clf.models_[cls]
        for a, b in [(0, 1), (0, 17), (100, 150), (600, 650), (1200, 1250)]:
            buf = f[a:b]
            ref = model.score(buf.reshape(-1, 1))
            assert clf.loglik(cls, buf) == pytest.approx(ref, rel=1e-10, abs=1e-8)


def test_forward_handles_far_outliers_like_hmmlearn():
    m = GaussianHMM(n_components=2, covariance_type="diag")
    m.n_features = 1
    m.startprob_ = np.array([0.5, 0.5])
    m.transmat_ = np.array([[0.9, 0.1], [0.2, 0.8]])
    m.means_ = np.array([[0.0], [1.0]])
    m.covars_ = np.array([[1e-4], [1e-4]])
    x = np.array([0.0, 30.0, 1.0, 0.5])  # 30 N: log-emissions of about −4.5e6
    ref = m.score(x.reshape(-1, 1))
    got = forward_loglik(x, np.log(m.startprob_), m.transmat_, m.means_[:, 0], np.array([1e-4, 1e-4]))
    assert got == pytest.approx(ref, rel=1e-12)


def test_decision_lengths_hold_between_decisions():
    n = np.array([1, 20, 34, 35, 36, 69, 70, 100, 104, 120])
    np.testing.assert_array_equal(decision_lengths(n, 104, 35), [1, 20, 34, 35, 35, 35, 70, 70, 104, 104])


def test_score_is_signed_difference_of_the_sliding_buffer(fitted):
    clf, segs = fitted
    seg = segs[0]
    times = np.array([0.036, 0.069, 0.49, 0.52, 9.0])
    s = clf.score_over_time(seg, times)
    assert s[0] == s[1]  # held between decisions
    f = seg.force
    assert s[2] == pytest.approx(
        clf.models_["int"].score(f[440:490].reshape(-1, 1)) - clf.models_["unint"].score(f[440:490].reshape(-1, 1)),
        abs=1e-8,
    )
    assert s[3] == s[2]  # 520 ms → last decision at 490 ms
    assert s[4] == pytest.approx(clf.decision_score(f[-50:]))  # beyond the end: whole segment


def test_score_is_causal(fitted):
    clf, segs = fitted
    seg = segs[2]
    times = np.arange(0.035, 0.4, 0.035)
    before = clf.score_over_time(seg, times)
    changed = Segment(**{**seg.__dict__, "force": seg.force.copy()})
    changed.force[401:] = 5.0
    np.testing.assert_array_equal(clf.score_over_time(changed, times), before)


def test_save_load_round_trip(fitted, tmp_path):
    clf, segs = fitted
    clf.save(tmp_path / "hmm.npz")
    again = load(tmp_path / "hmm.npz")
    assert isinstance(again, HMMClassifier)
    times = np.arange(0.01, 2.0, 0.035)
    for seg in segs[:4]:
        np.testing.assert_array_equal(again.score_over_time(seg, times), clf.score_over_time(seg, times))
    buf = segs[1].force[:50].reshape(-1, 1)
    assert again.models_["int"].score(buf) == pytest.approx(clf.models_["int"].score(buf), rel=1e-12)
    assert again.metadata["params"]["n_states"] == 4 and "hmmlearn" in again.metadata["versions"]


def test_fit_is_reproducible_and_needs_both_classes():
    segs = synthetic_segments(8, seed=4)
    quick = {**FAST, "max_buffers": 60, "n_iter": 10}
    a = HMMClassifier(**quick, seed=3).fit(segs)
    b = HMMClassifier(**quick, seed=3).fit(segs)
    for x, y in zip(a.arrays_["int"], b.arrays_["int"]):
        np.testing.assert_array_equal(x, y)
    with pytest.raises(ValueError, match="both classes"):
        HMMClassifier(**quick).fit([s for s in segs if s.label == 1])


def test_bic_picks_the_generating_state_count():
    gen = GaussianHMM(n_components=3, covariance_type="diag", random_state=0)
    gen.n_features = 1
    gen.startprob_ = np.array([1.0, 0.0, 0.0])
    gen.transmat_ = np.array([[0.95, 0.05, 0.0], [0.0, 0.95, 0.05], [0.05, 0.0, 0.95]])
    gen.means_ = np.array([[0.2], [1.0], [2.0]])
    gen.covars_ = np.array([[0.01], [0.01], [0.01]])
    segs = []
    for i in range(12):
        x, _ = gen.sample(300, random_state=i)
        segs.append(Segment(i, "S", "path", 0, 300, 0, 0.3, x[:, 0], np.zeros(300), 1))
    best, bic = select_states_bic(segs, candidates=(1, 3, 6), buffer=300, step=300, n_restarts=2, n_iter=50)
    assert best == 3 and bic[3] == min(bic.values())


def test_classifier_can_pick_its_state_counts_by_bic():
    segs = synthetic_segments(6, seed=7)
    clf = HMMClassifier(n_states="bic", bic_candidates=[2, 3], n_restarts=1, n_iter=5, max_buffers=40).fit(segs)
    for cls in ("int", "unint"):
        bic = clf.metadata["bic"][cls]
        chosen = clf.metadata["n_states_fitted"][cls]
        assert bic[str(chosen)] == min(bic.values()) and len(clf.arrays_[cls][2]) == chosen
    with pytest.raises(ValueError, match="n_states"):
        HMMClassifier(n_states=0)


def test_fit_leaves_logger_levels_alone_and_filters_only_runtime_warnings(monkeypatch):
    import logging
    import warnings

    log = logging.getLogger("hmmlearn.base")
    seen = []
    real_fit = GaussianHMM.fit

    def spy(self, X, lengths=None):  # what hmmlearn's EM sees while it runs
        seen.append((log.getEffectiveLevel(), warnings.filters[0][:3:2]))
        return real_fit(self, X, lengths)

    monkeypatch.setattr(GaussianHMM, "fit", spy)
    log.setLevel(logging.INFO)
    filters = list(warnings.filters)
    try:
        HMMClassifier(**{**FAST, "max_buffers": 60, "n_iter": 10}).fit(synthetic_segments(8, seed=4))
    finally:
        log.setLevel(logging.NOTSET)
    assert seen and all(level == logging.INFO for level, _ in seen)  # never raised to ERROR
    assert all(f == ("ignore", RuntimeWarning) for _, f in seen)  # one category, not every warning
    assert warnings.filters == filters  # restored after the fit

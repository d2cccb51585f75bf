"""The three evaluation conventions (models.evaluation.thesis/active/trigger) on constructed segments with
answers worked by hand, the trigger against a brute-force loop, and the contact-time baseline."""

from __future__ import annotations

import math

import numpy as np
import pytest

from models import evaluation as ev
from models.baseline import ContactTimeBaseline
from tests.unit.synthetic_segments import synthetic_segments

TIMES = ev.default_times()
MS = np.rint(TIMES * 1000).astype(int)


def _constructed():
    """10 unintentional segments of 0.2 s with constant scores 0, 0.1, …, 0.9; 10 intentional of 2 s whose
    score is 0 until τ_k = 0.1·(k+1) s and 2 from then on; penetration 1 mm while in contact."""
    labels = np.r_[-np.ones(10, int), np.ones(10, int)]
    lengths = np.r_[np.full(10, 200), np.full(10, 2000)]
    scores = np.zeros((20, len(TIMES)))
    scores[:10] = (np.arange(10) / 10)[:, None]
    for k in range(10):
        scores[10 + k] = np.where(MS >= 100 * (k + 1), 2.0, 0.0)
    pen = np.where(ev.active_mask(lengths, TIMES), 1e-3, 0.0)
    return scores, labels, lengths, pen


def _col(t):
    return int(np.flatnonzero(np.isclose(TIMES, t))[0])


def test_thesis_convention_by_hand():
    scores, labels, _, _ = _constructed()
    auc = ev.auc_over_time(scores, labels)
    assert auc[_col(1.0)] == 1.0  # every intentional score 2 > every frozen 0…0.9
    # 0.5 s: five intentional at 2 (50 wins), five at 0 tie with the negative at 0 (5 × 0.5) → 52.5 / 100
    assert auc[_col(0.5)] == pytest.approx(0.525, abs=1e-12)


def test_active_convention_by_hand():
    scores, labels, lengths, _ = _constructed()
    a = ev.evaluate_active("x", scores, labels, TIMES, lengths=lengths)
    j1, j01 = _col(1.0), _col(0.1)
    assert a.n_neg[j1] == 0 and a.n_pos[j1] == 10 and math.isnan(a.auc[j1])  # no negatives left: marked
    # 0.1 s: all 20 in contact; only the intentional with τ = 0.1 is at 2 (10 wins), 9 tie with the 0 (4.5)
    assert a.n_neg[j01] == 10 and a.auc[j01] == pytest.approx(14.5 / 100, abs=1e-12)
    assert math.isnan(a.auc[_col(0.21)])  # 0.21 s > 0.2 s: the unintentional contacts have ended
    surv = ev.survival(lengths, labels, TIMES)
    assert surv["unintentional"][_col(0.175)] == 1.0 and surv["unintentional"][_col(0.21)] == 0.0
    assert surv["intentional"][_col(2.0)] == 1.0 and surv["intentional"][-1] == 0.0
    # fewer than MIN_ACTIVE of a class is "too few" even when both classes are present
    a9 = ev.evaluate_active("x", scores[1:], labels[1:], TIMES, lengths=lengths[1:])
    assert math.isnan(a9.auc[j01]) and a9.n_neg[j01] == 9


def test_trigger_convention_by_hand():
    scores, labels, lengths, pen = _constructed()
    tr = ev.evaluate_trigger("x", scores, labels, TIMES, lengths=lengths, penetration=pen)
    # Γ = ⌈Sp·10⌉-th smallest unintentional maximum: 0.7 (80 %), 0.8 (90 %), 0.9 (95, 97.5, 99 %)
    np.testing.assert_allclose(tr.thresholds, [0.7, 0.8, 0.9, 0.9, 0.9], atol=1e-15)
    np.testing.assert_allclose(tr.false_alarm, [0.2, 0.1, 0.0, 0.0, 0.0], atol=1e-15)
    # first grid time at or after τ_k (grid: 35 ms steps + 0.1, 0.25, 0.5, 1, 2 s)
    expected = [0.1, 0.21, 0.315, 0.42, 0.5, 0.63, 0.7, 0.805, 0.91, 1.0]
    for i in range(5):
        np.testing.assert_allclose(np.sort(tr.latency[i]), expected, atol=1e-12)
    np.testing.assert_allclose(tr.latency_median, 0.5)  # 5th of 10 (inverted CDF)
    np.testing.assert_allclose(tr.latency_p90, 0.91)  # 9th of 10
    assert tr.tmin == [1.0] * 5  # Se > 90 % only once all 10 are flagged
    assert tr.penetration == pytest.approx([1e-3] * 5)
    assert tr.sensitivity[0, _col(0.5)] == 0.5
    back = ev.TriggerEvaluation.from_dict(tr.to_dict())
    np.testing.assert_array_equal(back.latency, tr.latency)


def _brute(scores, labels, lengths, times, level):
    n_t = len(times)
    active = [[round(times[j] * 1000) <= lengths[i] for j in range(n_t)] for i in range(len(labels))]
    maxima = []
    for i in range(len(labels)):
        m = -math.inf
        for j in range(n_t):
            if active[i][j]:
                m = max(m, scores[i][j])
        maxima.append(m)
    neg = sorted(m for m, lab in zip(maxima, labels) if lab == -1)
    gamma = neg[max(math.ceil(level * len(neg) - 1e-9), 1) - 1]
    fa = sum(m > gamma for m in neg) / len(neg)
    lat = []
    for i in range(len(labels)):
        if labels[i] != 1:
            continue
        t = math.inf
        for j in range(n_t):
            if active[i][j] and scores[i][j] > gamma:
                t = times[j]
                break
        lat.append(t)
    se = [sum(x <= times[j] for x in lat) / len(lat) for j in range(n_t)]
    tmin = next((times[j] for j in range(n_t) if se[j] > 0.9), None)
    return gamma, fa, lat, se, tmin


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_trigger_equals_brute_force(seed):
    rng = np.random.default_rng(seed)
    n = 60
    labels = np.where(rng.random(n) < 0.5, 1, -1)
    labels[:2] = (1, -1)
    lengths = rng.integers(10, 3000, n)
    scores = rng.normal(size=(n, len(TIMES))) + 0.02 * np.arange(len(TIMES)) * (labels[:, None] == 1)
    tr = ev.evaluate_trigger("x", scores, labels, TIMES, lengths=lengths, penetration=np.zeros_like(scores))
    for i, level in enumerate(ev.SP_LEVELS):
        gamma, fa, lat, se, tmin = _brute(scores.tolist(), labels.tolist(), lengths.tolist(), TIMES.tolist(), level)
        assert abs(tr.thresholds[i] - gamma) <= 1e-12 and abs(tr.false_alarm[i] - fa) <= 1e-12
        np.testing.assert_allclose(tr.latency[i], lat, atol=1e-12)
        np.testing.assert_allclose(tr.sensitivity[i], se, atol=1e-12)
        assert (tr.tmin[i] is None and tmin is None) or abs(tr.tmin[i] - tmin) <= 1e-12


def test_contact_time_baseline_is_chance_while_active_but_not_in_the_thesis_convention():
    segs = synthetic_segments(30, seed=3)
    model = ContactTimeBaseline().fit(segs)
    scores = ev.score_matrix(model, segs, TIMES)
    labels = np.array([s.label for s in segs])
    lengths = np.array([s.n for s in segs])
    a = ev.evaluate_active("contact time", scores, labels, TIMES, lengths=lengths)
    ok = np.isfinite(a.auc)
    assert ok.sum() >= 5
    np.testing.assert_array_equal(a.auc[ok], 0.5)  # every active segment has the same contact time
    # in the thesis convention the ended (short, unintentional) segments freeze low: near-perfect "AUC"
    assert ev.auc_over_time(scores, labels)[_col(1.0)] > 0.95
    assert np.allclose(model.score_over_time(segs[0], np.array([0.1, 0.5])), np.minimum([0.1, 0.5], segs[0].n / 1000))

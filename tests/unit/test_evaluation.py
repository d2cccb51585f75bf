"""models/evaluation.py on constructed scores with known ROC, thresholds and t_min; sklearn agreement."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.metrics import auc, confusion_matrix, roc_auc_score, roc_curve

from models import evaluation as ev


def _random_case(seed, n_pos=37, n_neg=53, n_t=9, ties=False):
    rng = np.random.default_rng(seed)
    labels = np.r_[np.ones(n_pos, int), -np.ones(n_neg, int)]
    scores = rng.normal(size=(n_pos + n_neg, n_t)) + 0.3 * np.arange(n_t) * (labels[:, None] == 1)
    if ties:
        scores = np.round(scores, 1)
    return scores, labels


@pytest.mark.parametrize("ties", [False, True])
def test_roc_and_auc_agree_with_sklearn(ties):
    scores, labels = _random_case(1, ties=ties)
    aucs = ev.auc_over_time(scores, labels)
    for j in range(scores.shape[1]):
        fpr, tpr, th = ev.roc_curve_at(scores[:, j], labels)
        f2, t2, th2 = roc_curve(labels == 1, scores[:, j], drop_intermediate=False)
        np.testing.assert_allclose(fpr, f2, atol=1e-12)
        np.testing.assert_allclose(tpr, t2, atol=1e-12)
        np.testing.assert_array_equal(th[1:], th2[1:])
        assert abs(aucs[j] - auc(f2, t2)) < 1e-12
        assert abs(aucs[j] - roc_auc_score(labels == 1, scores[:, j])) < 1e-12


def test_known_roc_perfect_chance_and_inverted():
    labels = np.array([1, 1, -1, -1])
    perfect = np.array([[2.0, 0.0, 0.0], [3.0, 0.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 2.0]])
    np.testing.assert_allclose(ev.auc_over_time(perfect, labels), [1.0, 0.5, 0.0])
    fpr, tpr, _ = ev.roc_curve_at(perfect[:, 0], labels)
    np.testing.assert_allclose(fpr, [0, 0, 0, 0.5, 1])
    np.testing.assert_allclose(tpr, [0, 0.5, 1, 1, 1])
    fpr, tpr, _ = ev.roc_curve_at(perfect[:, 1], labels)  # all tied: one step to (1, 1)
    np.testing.assert_allclose(fpr, [0, 1])
    np.testing.assert_allclose(tpr, [0, 1])


def test_specificity_first_threshold_is_lowest_and_handles_ties():
    # 10 negatives 1..10, positives 5.5 .. 14.5; rule: intentional iff score > Γ.
    neg = np.arange(1.0, 11.0)
    pos = np.arange(5.5, 15.0, 1.0)
    s = np.r_[pos, neg][:, None]
    labels = np.r_[np.ones(len(pos), int), -np.ones(len(neg), int)]
    levels = (0.8, 0.9, 0.95, 0.975, 0.99)
    th = ev.specificity_thresholds(s, labels, levels)[:, 0]
    # Sp ≥ 0.8 needs 8 negatives ≤ Γ → Γ = 8; ≥ 0.9 → 9; 0.95, 0.975, 0.99 → all 10 → Γ = 10.
    np.testing.assert_array_equal(th, [8, 9, 10, 10, 10])
    se, sp = ev.rates_at(s, labels, th[:, None])
    np.testing.assert_allclose(sp[:, 0], [0.8, 0.9, 1, 1, 1])
    np.testing.assert_allclose(se[:, 0], [7 / 10, 6 / 10, 5 / 10, 5 / 10, 5 / 10])
    # lowest: any smaller threshold (the next lower negative) breaks the level
    _, sp_lower = ev.rates_at(s, labels, (th - 1e-9)[:, None])
    assert np.all(sp_lower[:, 0] < np.array(levels))
    # ties: four negatives share the score 3; Sp ≥ 0.5 needs Γ = 3 (ties count as unintentional)
    s2 = np.array([5.0, 3.0, 1.0, 3.0, 3.0, 3.0, 9.0])[:, None]
    lab2 = np.array([1, 1, -1, -1, -1, -1, -1])
    th2 = ev.specificity_thresholds(s2, lab2, (0.5,))[0, 0]
    assert th2 == 3.0
    se2, sp2 = ev.rates_at(s2, lab2, np.array([[th2]]))
    assert sp2[0, 0] == pytest.approx(0.8) and se2[0, 0] == pytest.approx(0.5)


def test_thresholds_match_brute_force_search():
    scores, labels = _random_case(7, n_t=5, ties=True)
    th = ev.specificity_thresholds(scores, labels)
    for j in range(scores.shape[1]):
        cands = np.unique(scores[:, j])
        for i, level in enumerate(ev.SP_LEVELS):
            sp = np.array([(scores[labels == -1, j] <= c).mean() for c in cands])
            assert th[i, j] == cands[np.flatnonzero(sp >= level)[0]]


def test_tmin_rows_reached_not_reached_and_rising_phase():
    times = np.array([0.1, 0.2, 0.3, 0.4, 0.5])
    se = np.array(
        [
            [0.5, 0.91, 0.95, 0.99, 1.0],  # reached at 0.2 (before ATP 0.35)
            [0.5, 0.8, 0.9, 0.92, 0.95],  # 0.9 is not > 0.9 → reached at 0.4 (after ATP)
            [0.1, 0.3, 0.6, 0.85, 0.85],
        ]
    )  # never: asymptote 0.85 first at 0.4
    pen = np.array([1e-4, 2e-4, 3e-4, 4e-4, 5e-4])
    rows = ev.tmin_rows(times, se, pen, levels=(0.8, 0.9, 0.95), atp=0.35)
    assert (rows[0].reached, rows[0].t, rows[0].penetration, rows[0].before_atp, rows[0].marked) == (
        True,
        0.2,
        2e-4,
        True,
        False,
    )
    assert (rows[1].reached, rows[1].t, rows[1].before_atp, rows[1].marked) == (True, 0.4, False, True)
    assert (rows[2].reached, rows[2].t, rows[2].se, rows[2].marked) == (False, 0.4, 0.85, True)
    assert rows[2].label() == "0.400* (Se = 85.0 %)"


def test_evaluate_scores_constructed_tmin_and_penetration():
    # 20 positives whose score ramps up: positive k exceeds every negative (max 1.0) after t > k·0.01 s
    times = np.round(np.arange(1, 41) * 0.01, 3)
    n_pos, n_neg = 20, 20
    neg = np.tile(np.linspace(0.0, 1.0, n_neg)[:, None], (1, len(times)))
    onset = 0.01 * np.arange(1, n_pos + 1)
    pos = np.where(times[None, :] > onset[:, None], 2.0, -1.0)
    scores = np.vstack([pos, neg])
    labels = np.r_[np.ones(n_pos, int), -np.ones(n_neg, int)]
    pen = np.vstack([np.tile(times * 1e-3, (n_pos, 1)), np.zeros((n_neg, len(times)))])
    e = ev.evaluate_scores("ramp", scores, labels, times, penetration=pen, atp=0.5, roc_times=(0.1, 0.2))
    # Se(t) = #{k : onset_k < t}/20 (all thresholds ≤ 1 < 2) → Se > 0.9 first when 19 onsets < t: t = 0.2
    for row in e.tmin:
        assert row.reached and row.t == pytest.approx(0.2) and row.penetration == pytest.approx(0.2e-3)
        assert row.before_atp and not row.marked
    np.testing.assert_allclose(e.sensitivity[0, :5], [0, 0.05, 0.1, 0.15, 0.2])
    assert set(e.roc) == {0.1, 0.2}
    back = ev.ClassifierEvaluation.from_dict(e.to_dict())
    np.testing.assert_array_equal(back.sensitivity, e.sensitivity)
    assert back.tmin == e.tmin and np.isinf(back.roc[0.1][2][0])


def test_confusion_matches_sklearn():
    scores, labels = _random_case(3, n_t=1)
    cm = ev.confusion_at(scores[:, 0], labels, 0.2)
    ref = confusion_matrix(labels, np.where(scores[:, 0] > 0.2, 1, -1), labels=[-1, 1])
    np.testing.assert_array_equal(cm, ref)


def test_penetration_at_times():
    p1 = np.array([0.0, 1.0, 3.0, 2.0]) * 1e-3
    np.testing.assert_allclose(ev.penetration_at_times(p1, np.array([0.001, 0.003, 0.004, 0.01])), [0, 3e-3, 2e-3, 0])


def test_bad_input_names_the_field():
    with pytest.raises(ValueError, match="labels: both"):
        ev.auc_over_time(np.zeros((3, 2)), np.array([1, 1, 1]))
    with pytest.raises(ValueError, match="scores: contain NaN"):
        ev.auc_over_time(np.array([[np.nan], [1.0]]), np.array([1, -1]))
    with pytest.raises(ValueError, match="penetration"):
        ev.evaluate_scores("x", np.zeros((2, 3)), np.array([1, -1]), np.arange(3.0), penetration=np.zeros((2, 2)))


def test_default_times_include_roc_times():
    t = ev.default_times(2.0)
    assert t[0] == 0.035 and np.all(np.diff(t) > 0) and t[-1] <= 2.0
    assert {0.1, 0.25, 0.5, 1.0, 2.0} <= set(t.tolist())


def test_evaluate_classifier_through_the_interface_with_the_force_baseline():
    """Score = current force (models.baseline): ramps f = a·t (a = 1..10 N/s) against constant 0.3 N touches.
    Γ = 0.3 N at every level; Se(t) > 90 % needs all ramps above 0.3 N → a = 1 at t > 0.3 s → first grid
    time 0.315 s, where the mean penetration is mean(a)·0.315 / K."""
    from models.baseline import ForceBaseline
    from models.segments import Segment

    K, n = 500.0, 2000
    i = np.arange(1, n + 1) / 1000.0
    segs = [Segment(1, "S", "path", 0, n, 0.0, n / 1000, a * i, a * i / K, 1) for a in range(1, 11)]
    segs += [Segment(2, "S", "path", 0, n, 0.0, n / 1000, np.full(n, 0.3), np.full(n, 0.3 / K), -1) for _ in range(12)]
    clf = ForceBaseline().fit(segs)
    e, scores = ev.evaluate_classifier(clf, segs, ev.default_times(1.0), atp=2.0)
    assert e.name == "baseline" and scores.shape == (22, len(e.times))
    np.testing.assert_allclose(e.thresholds, 0.3)
    for row in e.tmin:
        assert row.reached and row.t == pytest.approx(0.315)
        assert row.penetration == pytest.approx(5.5 * 0.315 / K)
    j = int(np.flatnonzero(np.isclose(e.times, 0.105))[0])  # ramps with a > 0.3/0.105 = 2.86: a = 3..10
    assert e.sensitivity[0, j] == pytest.approx(0.8)

"""models.evaluation.heldout_batch: every figure of many bootstrap draws at once equals heldout.cohort_figures
of each draw bit for bit (the per-draw code is the reference), ties, empty classes and too-few draws included."""

from __future__ import annotations

import numpy as np

from models.evaluation import heldout as ho
from models.evaluation.heldout_batch import batch_figures as _batch
from models.registry import create
from tests.unit.test_heldout import _seg


def _cohort(rng, per=12, subjects=("A1", "A2", "A3", "B1", "B2", "B3")):
    """Two groups of three subjects; forces rounded to 0.05 N so that scores tie; lengths vary (some contacts
    end before the later grid times); the last subject has no accidental contacts."""
    segs, k = [], 0
    for subj in subjects:
        for _ in range(per):
            n = int(rng.integers(150, 2500))
            if subj != subjects[-1]:
                segs.append(_seg(round(rng.uniform(0.1, 1.2) / 0.05) * 0.05, n, subj, -1, k, int(rng.integers(0, n))))
            segs.append(_seg(round(rng.uniform(0.6, 2.0) / 0.05) * 0.05, n, subj, 1, k + 1, int(rng.integers(0, n))))
            k += 2
    fit = [s for s in segs if s.subject in subjects[:2]]
    recs = {"force": create("baseline").fit(fit), "t": create("contact_time").fit(fit)}
    pool = ho.score_pool(recs, segs)
    return ho.Cohort("c", pool, [list(subjects[:3]), list(subjects[3:])], [(0, 1), (1, 0)])


def batch_figures(cohort, draws, levels):
    return _batch(cohort, draws, levels, ho._pair_take(tuple(levels)), per_draw=None)


def _draws(rng, cohort, n):
    return [[rng.integers(0, len(g), size=len(g)) for g in cohort.groups] for _ in range(n)]


def test_batch_figures_equal_the_per_draw_figures_bit_for_bit():
    rng = np.random.default_rng(11)
    cohort = _cohort(rng)
    draws = [None, *_draws(rng, cohort, 300)]
    levels = (0.8, 0.9, 0.95)
    got = batch_figures(cohort, draws, levels)
    want = np.vstack([ho.cohort_figures(cohort, cohort.indices(d), levels) for d in draws])
    assert got.shape == want.shape
    np.testing.assert_array_equal(got, want)  # NaN where NaN, every other value the same bits
    assert np.isnan(want).any() and np.isfinite(want).mean() > 0.5  # both kinds of figure were compared


def test_a_draw_without_calibration_negatives_is_nan_in_both():
    rng = np.random.default_rng(3)
    cohort = _cohort(rng, per=8, subjects=("A1", "B1", "B2", "B3"))  # group A is one subject …
    cohort = ho.Cohort("c", cohort.pool, [["A1", "B3"], ["B1", "B2"]], [(0, 1), (1, 0)])  # … B3: no negatives
    draws = [[np.array([1, 1]), np.array([0, 1])], [np.array([0, 1]), np.array([1, 1])], None]
    got = batch_figures(cohort, draws, (0.9,))
    want = np.vstack([ho.cohort_figures(cohort, cohort.indices(d), (0.9,)) for d in draws])
    np.testing.assert_array_equal(got, want)
    assert np.isnan(got[0, 0]) and np.isfinite(got[2, 0])


def test_a_score_matrix_with_nan_goes_through_the_per_draw_figures():
    rng = np.random.default_rng(4)
    c = _cohort(rng, per=6)
    p = c.pool
    scores = [s.copy() for s in p.scores]
    scores[0][3, 10:] = np.nan  # a running maximum with NaN: no binary search may place Γ in it
    pool = ho.ScoredPool(p.names, scores, p.labels, p.lengths, p.peak, p.subjects, p.times)
    cohort = ho.Cohort("nan", pool, c.groups, c.folds)
    draws = [None, *_draws(rng, cohort, 20)]
    calls = []

    def per_draw(d):
        calls.append(d)
        return ho.cohort_figures(cohort, cohort.indices(d), (0.9,))

    got = _batch(cohort, draws, (0.9,), ho._pair_take((0.9,)), per_draw=per_draw)
    assert len(calls) == len(draws)
    np.testing.assert_array_equal(got, np.vstack([per_draw(d) for d in draws]))

"""TEASER as a recogniser (models/teaser.py): decide by t or abstain, causally; a saved model refits to the
same scores; the series it sees are the binned force."""

import io

import numpy as np
import pytest

from models.registry import load
from models.segments import Segment
from models.teaser import Teaser, binned
from tests.unit.synthetic_segments import synthetic_segments

pytestmark = pytest.mark.slow  # WEASEL fits (a few seconds each)


@pytest.fixture(scope="module")
def fitted():
    segs = synthetic_segments(20, seed=7)
    return Teaser(points_ms=(200, 400, 800), max_series=30).fit(segs), segs


def test_binned_force_is_the_mean_per_bin_padded_with_zeros():
    f = np.arange(1.0, 46.0)
    b = binned(f, 20, 4)
    np.testing.assert_allclose(b, [f[:20].mean(), f[20:40].mean(), f[40:].sum() / 20, 0.0])


def test_scores_are_abstain_until_the_decision_then_its_probability(fitted):
    m, segs = fitted
    when, p = m.decisions(segs)
    assert m.metadata["n_series"] == 30 and m.metadata["n_train"] == len(segs)
    assert set(np.round(when[np.isfinite(when)], 3)) <= {0.2, 0.4, 0.8}
    times = np.arange(0.035, 1.0, 0.035)
    for s, w, q in zip(segs[:10], when, p):
        sc = m.score_over_time(s, times)
        np.testing.assert_array_equal(sc, np.where(times >= w - 1e-9, q, 0.5))
    decided = np.isfinite(when)
    acc = np.mean((p[decided] > 0.5) == (np.array([s.label for s in segs])[decided] == 1))
    assert acc > 0.6  # it learnt something of the classes


def test_score_is_causal_and_prime_is_only_a_cache(fitted):
    m, segs = fitted
    seg = segs[0]
    times = np.arange(0.035, 0.4, 0.035)
    before = m.score_over_time(seg, times)
    changed = Segment(**{**seg.__dict__, "force": seg.force.copy()})
    changed.force[400:] = 6.0
    np.testing.assert_array_equal(m.score_over_time(changed, times), before)
    m.prime(segs[:5])
    for s in segs[:5]:
        cached = m.score_over_time(s, times)
        m._cache = {}
        np.testing.assert_array_equal(m.score_over_time(s, times), cached)


def test_save_load_refits_to_the_same_scores(fitted):
    m, segs = fitted
    buf = io.BytesIO()
    m.save(buf)
    buf.seek(0)
    again = load(buf)
    assert isinstance(again, Teaser) and again.points_ms == [200, 400, 800]
    times = np.arange(0.035, 1.0, 0.035)
    for s in segs[:6]:
        np.testing.assert_array_equal(again.score_over_time(s, times), m.score_over_time(s, times))


def test_parameters_are_checked_by_name():
    with pytest.raises(ValueError, match="points_ms"):
        Teaser(points_ms=(210,))
    with pytest.raises(ValueError, match="points_ms"):
        Teaser(points_ms=(100,))  # fewer than 10 bins
    with pytest.raises(ValueError, match="max_series"):
        Teaser(max_series=3)

"""Online recognition (models/online.py): the tracker against the offline cutter, the online score against
score_over_time of the offline segment at each prefix (brute force), and Γ against the trigger convention."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from models.baseline import ContactTimeBaseline, ForceBaseline
from models.hmm import HMMClassifier
from models.nets import StNN
from models.online import OnlineScorer, SegmentTracker, instant_scores, trigger_gamma
from models.segments import GAP_SAMPLES, Segment, segment_force
from tests.unit.synthetic_segments import synthetic_segments


def force_pattern(runs: list[tuple[int, int]], rng: np.random.Generator) -> np.ndarray:
    """Alternating zero/contact runs of the given lengths (contact: a noisy ramp of random slope, > 0)."""
    parts = []
    for zeros, contact in runs:
        ramp = np.linspace(0.01, rng.uniform(0.1, 3.0), contact)
        parts += [np.zeros(zeros), ramp * rng.uniform(0.9, 1.1, contact)]
    return np.concatenate(parts) if parts else np.zeros(0)


runs_strategy = st.lists(
    st.tuples(st.integers(0, 120), st.integers(0, 80)), min_size=0, max_size=12
)  # gaps around the 50-sample rule on both sides


@settings(max_examples=150, deadline=None)
@given(runs=runs_strategy, seed=st.integers(0, 2**31 - 1), gap=st.sampled_from([1, 7, GAP_SAMPLES]))
def test_tracker_cuts_like_the_offline_cutter(runs, seed, gap):
    f = force_pattern(runs, np.random.default_rng(seed))
    tr = SegmentTracker(gap)
    ids = np.array([tr.update(float(v)) for v in f], dtype=int)
    offline = segment_force(f, gap=gap)
    assert tr.segments() == offline
    # the id channel: the segment over [start, end) and the ≤ gap−1 zeros after it (it may still resume)
    expect = np.full(len(f), -1)
    for j, (s, e) in enumerate(offline):
        nxt = offline[j + 1][0] if j + 1 < len(offline) else len(f)
        expect[s : min(e + gap - 1, nxt)] = j
    assert np.array_equal(ids, expect)


def test_tracker_closes_exactly_at_the_50th_zero():
    tr = SegmentTracker()
    ids = [tr.update(v) for v in [1.0] * 5 + [0.0] * 49 + [1.0] + [0.0] * 50 + [1.0]]
    assert ids[:55] == [0] * 55  # 49 zeros: the contact after them joins segment 0
    assert ids[55:104] == [0] * 49 and ids[104] == -1  # the 50th zero closes it
    assert ids[105] == 1 and tr.segments() == [(0, 55), (105, 106)]


def _scores_by_brute_force(model, f, period, rule, gamma):
    """At each sample: score_over_time of the *offline* segment at the last instant scored so far."""
    n, cut = len(f), segment_force(f)
    score, decision = np.full(n, np.nan), np.zeros(n, int)
    for j, (s, e) in enumerate(cut):
        seg = Segment(0, "", "path", s, e, s / 1000, (e - 1) / 1000, f[s:e].copy(), np.zeros(e - s))
        stop = min(e + GAP_SAMPLES - 1, cut[j + 1][0] if j + 1 < len(cut) else n)
        held, peak = math.nan, -math.inf
        for k in range(s, stop):
            m = k - s + 1
            if k < e and m % period == 0 and f[k] > 0:
                held = float(model.score_over_time(seg, np.array([m / 1000]))[0])
                peak = max(peak, held)
            score[k] = held
            level = held if rule == "revert" else peak
            decision[k] = int(level > gamma) if not math.isnan(level) else 0
    return score, decision


def _fitted_models():
    segs = synthetic_segments(8, seed=3)
    hmm = HMMClassifier(n_states=2, n_iter=3, n_iter_restart=2, n_restarts=1, max_buffers=40).fit(segs)
    return {
        "baseline": ForceBaseline().fit(segs),
        "contact_time": ContactTimeBaseline().fit(segs),
        "hmm": hmm,
        "stnn": StNN(epochs=3, n_hidden=3, mode="whole").fit(segs),  # a model whose latch leaves some instants 0
    }


@pytest.fixture(scope="module")
def models():
    return _fitted_models()


@pytest.mark.parametrize(
    "name,period,rule",
    [("baseline", 1, "revert"), ("contact_time", 7, "latch"), ("hmm", 35, "revert"), ("stnn", 35, "latch")],
)
def test_online_score_equals_score_over_time_of_the_offline_segment(models, name, period, rule):
    rng = np.random.default_rng(11)
    f = force_pattern([(30, 120), (20, 90), (80, 200), (49, 40), (50, 10), (60, 0)], rng)
    f[170:175] = 0.0  # a short interior gap: scored instants skip it, the segment does not end
    model = models[name]
    ref_score, _ = _scores_by_brute_force(model, f, period, rule, 0.0)
    gamma = float(np.nanmedian(ref_score))  # so that both decisions occur
    ref_score, ref_decision = _scores_by_brute_force(model, f, period, rule, gamma)
    sc = OnlineScorer(model, gamma, period=period, rule=rule)
    out = [sc.update(float(v), 0.0) for v in f]
    score = np.array([o[1] for o in out])
    decision = np.array([o[2] for o in out])
    assert np.array_equal(np.isnan(score), np.isnan(ref_score))
    ok = ~np.isnan(score)
    assert ok.sum() > 100
    np.testing.assert_allclose(score[ok], ref_score[ok], rtol=0, atol=1e-9)
    assert np.array_equal(decision, ref_decision) and 0 < decision.sum() < ok.sum()


def test_hmm_period_must_be_a_multiple_of_its_step(models):
    with pytest.raises(ValueError, match="period: must be a multiple of the hmm decision step"):
        OnlineScorer(models["hmm"], 0.0, period=20)
    with pytest.raises(ValueError, match="rule"):
        OnlineScorer(models["baseline"], 0.0, rule="sticky")
    with pytest.raises(ValueError, match="gamma"):
        OnlineScorer(models["baseline"], math.nan)


@pytest.mark.parametrize("level", [0.8, 0.9, 0.95])
def test_gamma_bounds_the_online_false_alarms_on_its_segments(models, level):
    """Streaming the validation segments (50 zeros apart) through the scorer at Γ(level): the share of
    unintentional segments ever decided equals the offline trigger count and is ≤ 1 − level."""
    segs = synthetic_segments(20, seed=9)
    model = models["baseline"]
    gamma = trigger_gamma(model, segs, level)
    _, scores, scored = instant_scores(model, segs, 35)
    offline_flag = np.array([(sc[m] > gamma).any() for sc, m in zip(scores, scored)])
    sc = OnlineScorer(model, gamma)
    ever = []
    for seg in segs:
        d = [sc.update(float(v), 0.0)[2] for v in np.concatenate([seg.force, np.zeros(GAP_SAMPLES)])]
        ever.append(max(d) == 1)
    ever = np.array(ever)
    assert np.array_equal(ever, offline_flag)
    neg = np.array([s.label == -1 for s in segs])
    assert ever[neg].mean() <= 1 - level + 1e-12
    lower = np.nextafter(gamma, -np.inf)  # the lowest such Γ: one step lower flags more unintentional ones
    assert np.array([(sc[m] > lower).any() for sc, m in zip(scores, scored)])[neg].mean() > 1 - level

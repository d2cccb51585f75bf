"""The sequential test on the two HMMs (models/hmm_sequential.py): its cumulative ratio equals the difference
of the HMMs' own log-likelihoods of each prefix (models.hmm forward_loglik, itself held to hmmlearn), CUSUM
equals Page's recursion, the score is causal, saves and loads, streams live, and Wald's bounds are Wald's."""

import io
import math

import numpy as np
import pytest

from models.hmm import forward_loglik
from models.hmm_sequential import SequentialHMM, cumulative_loglik, wald_bounds
from models.online import OnlineScorer, instant_scores
from models.registry import load
from models.segments import Segment
from tests.unit.synthetic_segments import synthetic_segments

SMALL = dict(n_states=3, n_restarts=1, n_iter=8, max_buffers=80)


@pytest.fixture(scope="module")
def data():
    return synthetic_segments(10, seed=2)


@pytest.fixture(scope="module")
def fitted(data):
    return {st: SequentialHMM(statistic=st, hmm=SMALL).fit(data) for st in ("sprt", "cusum")}


def test_the_cumulative_ratio_is_the_difference_of_prefix_log_likelihoods(fitted, data):
    m, seg = fitted["sprt"], data[3]
    a = m.hmm_.arrays_
    cum = cumulative_loglik(np.ascontiguousarray(seg.force), *a["int"])
    for n in (1, 2, 35, 50, 400, seg.n):
        assert cum[n - 1] == pytest.approx(forward_loglik(seg.force[:n].copy(), *a["int"]), rel=1e-12, abs=1e-9)
        want = m.hmm_.loglik("int", seg.force[:n]) - m.hmm_.loglik("unint", seg.force[:n])
        assert m.score_over_time(seg, np.array([n / 1000]))[0] == pytest.approx(want, rel=1e-9, abs=1e-9)


def test_cusum_is_pages_recursion_on_the_increments(fitted, data):
    seg = data[4]
    llr = fitted["sprt"].llr(seg.force)
    lam = np.diff(np.r_[0.0, llr])
    w, want = 0.0, []
    for x in lam:
        w = max(0.0, w + x)
        want.append(w)
    n = np.arange(1, seg.n + 1)
    np.testing.assert_allclose(fitted["cusum"].score_over_time(seg, n / 1000), want, rtol=1e-12, atol=1e-9)
    assert min(want) >= 0.0


def test_the_ratio_leans_to_the_true_class(fitted, data):
    end = {lab: [fitted["sprt"].score_over_time(s, np.array([s.n / 1000]))[0] for s in data if s.label == lab]
           for lab in (1, -1)}  # fmt: skip
    assert np.median(end[1]) > 0 > np.median(end[-1])


@pytest.mark.parametrize("st", ["sprt", "cusum"])
def test_score_is_causal(fitted, data, st):
    seg = data[0]
    times = np.arange(0.035, 0.4, 0.035)
    before = fitted[st].score_over_time(seg, times)
    changed = Segment(**{**seg.__dict__, "force": seg.force.copy()})
    changed.force[401:] = 5.0
    np.testing.assert_array_equal(fitted[st].score_over_time(changed, times), before)


@pytest.mark.parametrize("st", ["sprt", "cusum"])
def test_save_load_and_the_live_stream(fitted, data, st):
    buf = io.BytesIO()
    fitted[st].save(buf)
    buf.seek(0)
    again = load(buf)
    assert isinstance(again, SequentialHMM) and again.statistic == st and again.hmm["n_states"] == 3
    seg = data[1]
    times = np.arange(0.001, seg.n / 1000, 0.035)
    np.testing.assert_array_equal(again.score_over_time(seg, times), fitted[st].score_over_time(seg, times))
    scorer = OnlineScorer(again, gamma=0.0)
    got = [scorer.update(float(f), float(p))[1] for f, p in zip(seg.force, seg.penetration)]
    t, want, scored = instant_scores(again, [seg])
    k = (np.round(t * 1000).astype(int) - 1)[scored[0]]
    np.testing.assert_array_equal(np.array(got)[k], want[0][scored[0]])


def test_from_hmm_is_the_same_test_without_a_second_fit(fitted, data):
    seq = SequentialHMM.from_hmm(fitted["sprt"].hmm_, "cusum")
    times = np.arange(0.001, 1.0, 0.035)
    np.testing.assert_array_equal(seq.score_over_time(data[5], times), fitted["cusum"].score_over_time(data[5], times))
    assert seq.n_train_ == len(data) and seq.metadata["statistic"] == "cusum"


def test_wald_bounds_and_parameter_checks():
    a, b = wald_bounds(0.1, 0.2)
    assert a == pytest.approx(math.log(0.8 / 0.1)) and b == pytest.approx(math.log(0.2 / 0.9))
    with pytest.raises(ValueError, match="alpha"):
        wald_bounds(0.0, 0.1)
    with pytest.raises(ValueError, match="statistic"):
        SequentialHMM(statistic="glr")
    with pytest.raises(TypeError, match="n_statez"):
        SequentialHMM(hmm={"n_statez": 3})
    with pytest.raises(ValueError, match="n_states"):
        SequentialHMM(hmm={"n_states": 0})

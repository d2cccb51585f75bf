"""Cluster bootstrap over subjects (models.evaluation.bootstrap) and the verdicts built on it
(models.evaluation.compare)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import norm

from models import evaluation as ev
from models.evaluation.bootstrap import EvaluationSet, bootstrap_set, cluster_bootstrap
from models.evaluation.compare import baseline_flags, findings, paired_comparisons

N_SUBJ, PER, DELTA, SV, SE_ = 20, 10, 1.0, 0.6, 1.0


def _subject_problem(rng):
    """Intentional scores = δ + v_s (how clearly subject s shows intent) + noise; unintentional = noise;
    10 + 10 segments per subject, so the intentional segments of one subject are correlated."""
    subj = np.repeat(np.arange(N_SUBJ), 2 * PER)
    labels = np.tile(np.r_[np.ones(PER, int), -np.ones(PER, int)], N_SUBJ)
    pos = labels == 1
    s = (DELTA + rng.normal(0, SV, N_SUBJ)[subj]) * pos + rng.normal(0, SE_, len(subj))
    return s, labels, subj


def _true_auc():
    """P(S⁺ > S⁻): every (intentional, unintentional) pair differs by N(δ, σv² + 2σe²)."""
    return norm.cdf(DELTA / np.sqrt(SV**2 + 2 * SE_**2))


@pytest.mark.slow
def test_cluster_bootstrap_covers_the_known_auc_and_is_wider_than_a_segment_bootstrap():
    truth, cover, widths = _true_auc(), 0, []
    n_rep = 200
    for rep in range(n_rep):
        rng = np.random.default_rng(1000 + rep)
        s, labels, subj = _subject_problem(rng)
        stat = lambda idx, s=s, labels=labels: ev.auc_over_time(s[idx], labels[idx])  # noqa: E731
        _, lo, hi = cluster_bootstrap(stat, subj, n_resamples=300, seed=rep)
        cover += bool(lo[0] <= truth <= hi[0])
        if rep < 10:
            _, slo, shi = cluster_bootstrap(stat, np.arange(len(s)), n_resamples=300, seed=rep)
            widths.append((hi[0] - lo[0], shi[0] - slo[0]))
    assert 0.90 <= cover / n_rep <= 0.99, cover / n_rep
    w = np.array(widths)
    assert (w[:, 0] > w[:, 1]).sum() >= 8 and w[:, 0].mean() > 1.2 * w[:, 1].mean(), w


def _two_classifier_set(seed=0, gap_ms=300):
    """'fast' flags every intentional segment at 0.1 s, 'slow' at 0.1 + gap; neither flags a negative."""
    rng = np.random.default_rng(seed)
    times = ev.default_times()
    n_subj, per = 8, 6
    subj = np.repeat(np.arange(n_subj), 2 * per)
    labels = np.tile(np.r_[np.ones(per, int), -np.ones(per, int)], n_subj)
    lengths = np.where(labels == 1, 3000, rng.integers(300, 900, len(labels)))
    ms = np.rint(times * 1000)
    fast = np.where((labels[:, None] == 1) & (ms[None] >= 100), 1.0, 0.0) + 0.01 * rng.random((len(labels), len(times)))
    slow = np.where((labels[:, None] == 1) & (ms[None] >= 100 + gap_ms), 1.0, 0.0) + 0.01 * rng.random(fast.shape)
    pen = np.zeros_like(fast)
    return EvaluationSet(["fast", "slow"], [fast, slow], labels, lengths, pen, subj, times)


def test_paired_verdicts_and_findings():
    es = _two_classifier_set()
    rows = bootstrap_set(es, n_resamples=200, seed=1)
    comp = paired_comparisons(rows, es.names, es.levels, es.roc_times)
    t = [c for c in comp if c["figure"] == "t_min"]
    assert {c["verdict"] for c in t} == {"faster"}
    assert all(c["hi"] < 0 for c in t)
    # identical classifiers: never decided
    same = EvaluationSet(
        ["a", "b"], [es.scores[0], es.scores[0].copy()], es.labels, es.lengths, es.penetration, es.subjects, es.times
    )
    rows2 = bootstrap_set(same, n_resamples=200, seed=1)
    assert {c["verdict"] for c in paired_comparisons(rows2, same.names, same.levels, same.roc_times)} == {"undecided"}
    f = findings(rows, es.names)
    assert [x["status"] for x in f if "higher Sp" in x["finding"]] == ["by construction"] * 2


def test_baseline_flags():
    es = _two_classifier_set()
    es2 = EvaluationSet(
        ["HMM", "baseline", "contact time"],
        [es.scores[1], es.scores[0], es.scores[0]],
        es.labels,
        es.lengths,
        es.penetration,
        es.subjects,
        es.times,
    )
    rows = bootstrap_set(es2, n_resamples=200, seed=2)
    (flag,) = baseline_flags(rows, es2.names)
    assert flag["flagged"] and flag["against"] == {"baseline": "slower", "contact time": "slower"}
    es3 = EvaluationSet(
        ["HMM", "baseline", "contact time"],
        [es.scores[0], es.scores[1], es.scores[1]],
        es.labels,
        es.lengths,
        es.penetration,
        es.subjects,
        es.times,
    )
    (flag,) = baseline_flags(bootstrap_set(es3, n_resamples=200, seed=2), es3.names)
    assert not flag["flagged"]


def test_one_subject_gives_the_figures_without_intervals_or_verdicts():
    """A dataset of one subject (the analysis page allows it): resampling one cluster says nothing about
    the spread over subjects, so every interval is empty and no paired comparison is decided."""
    es = _two_classifier_set()
    one = EvaluationSet(
        es.names, es.scores, es.labels, es.lengths, es.penetration, np.zeros_like(es.subjects), es.times
    )
    rows = bootstrap_set(one, n_resamples=200, seed=1)
    both = bootstrap_set(es, n_resamples=200, seed=1)
    assert [r["value"] for r in rows] == [r["value"] for r in both]  # the point figures do not depend on clusters
    assert all(r["lo"] is None and r["hi"] is None for r in rows)
    comp = paired_comparisons(rows, one.names, one.levels, one.roc_times)
    assert comp and {c["verdict"] for c in comp} == {"undecided"}

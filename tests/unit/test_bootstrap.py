"""The one-level cluster bootstrap over subjects (models.evaluation.bootstrap): it covers a known AUC and is
wider than a segment bootstrap when the segments of one subject are correlated.  The two-level bootstrap of
the held-out evaluation: tests/unit/test_heldout.py."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import norm

from models import evaluation as ev
from models.evaluation.bootstrap import cluster_bootstrap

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

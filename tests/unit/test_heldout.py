"""Held-out operating points (models.evaluation.heldout), Kaplan–Meier latency (latency.py) and the two-level
cluster bootstrap (cluster2.py), against independent references: scipy.stats.ecdf, the Mann–Whitney AUC of
roc.py, order statistics computed here, and the coverage of a known mean."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from models.evaluation import heldout as ho
from models.evaluation.cluster2 import two_level_bootstrap
from models.evaluation.latency import km_median, km_rmst, km_survival
from models.evaluation.roc import auc_over_time
from models.evaluation.thesis import default_times
from models.evaluation.trigger import evaluate_trigger
from models.registry import create
from models.segments import Segment

TIMES = default_times()


def _seg(force: float, n: int, subject: str, label: int, k: int, peak_at: int | None = None) -> Segment:
    pen = np.full(n, 1e-4)
    if peak_at is not None:
        pen[peak_at] = 1e-3
    f = np.full(n, float(force))
    return Segment(k, subject, "path", 0, n, 0.0, n / 1000, f, pen, label=label, truth=label)


def _shifted_cohort(rng, cal_neg=(0.1, 1.0), test_neg=(0.5, 1.4), per=40):
    """Calibration subjects' accidental contacts are soft, the test subjects' harder (a subject shift)."""
    segs, k = [], 0
    for subj, (lo, hi) in [("C1", cal_neg), ("C2", cal_neg), ("T1", test_neg), ("T2", test_neg)]:
        for _ in range(per):
            segs.append(_seg(rng.uniform(lo, hi), 600, subj, -1, k))
            segs.append(_seg(2.0, 600, subj, 1, k + 1))
            k += 2
    return [s for s in segs if s.subject[0] == "C"], [s for s in segs if s.subject[0] == "T"]


def _row(result, who, figure, level=None, at=None):
    return next(r for r in result.rows() if (r["who"], r["figure"], r["level"], r["at"]) == (who, figure, level, at))


def test_km_survival_median_and_restricted_mean_equal_scipy_ecdf():
    rng = np.random.default_rng(3)
    for _rep in range(20):
        n = int(rng.integers(5, 80))
        lat = np.where(rng.random((3, n)) < 0.6, rng.choice(TIMES, size=(3, n)), np.inf)
        observed = rng.integers(20, 4500, n) / 1000
        observed = np.minimum(observed, TIMES[-1])
        lat = np.where(lat <= observed[None], lat, np.inf)  # a contact is flagged only while in contact
        surv = km_survival(lat, observed, TIMES)
        med, rmst = km_median(surv, TIMES, 4.0), km_rmst(surv, TIMES, 4.0)
        for i in range(3):
            ev = np.isfinite(lat[i])
            if not ev.any():
                assert np.all(surv[i] == 1.0) and med[i] == 4.0 and rmst[i] == pytest.approx(4.0)
                continue
            sf = stats.ecdf(stats.CensoredData(uncensored=lat[i][ev], right=observed[~ev])).sf
            np.testing.assert_allclose(surv[i], sf.evaluate(TIMES), atol=1e-12)
            below = np.flatnonzero(sf.evaluate(TIMES) <= 0.5)
            assert med[i] == (TIMES[below[0]] if below.size else 4.0)
            fine = np.arange(0, 4.0, 1e-4) + 5e-5  # midpoints: the integral of the step function
            assert rmst[i] == pytest.approx(sf.evaluate(fine).sum() * 1e-4, abs=2e-4)


def test_pairwise_active_auc_equals_the_mann_whitney_auc():
    rng = np.random.default_rng(0)
    n = 120
    labels = np.where(rng.random(n) < 0.5, 1, -1)
    scores = np.round(rng.normal(labels[:, None] * 0.3, 1.0, (n, len(TIMES))), 1)  # ties on purpose
    lengths = rng.integers(50, 3000, n)
    pool = ho.ScoredPool(["x"], [scores], labels, lengths, np.zeros(n), np.array(["s"] * n), TIMES)
    got = ho._active_aucs(pool, 0, np.arange(n))
    for i, j in enumerate(pool.roc_cols):
        m = pool.active[:, j]
        if (labels[m] == 1).sum() >= 10 and (labels[m] == -1).sum() >= 10:
            assert got[i] == pytest.approx(auc_over_time(scores[m, j], labels[m])[0], abs=1e-12)
        else:
            assert np.isnan(got[i])


def test_realised_false_alarm_differs_from_nominal_where_in_sample_hides_it():
    """Γ chosen on soft-contact subjects lets through far more than 10 % of the harder test subjects'
    accidental contacts; Γ chosen on the test contacts themselves shows ≤ 10 % whatever the shift."""
    rng = np.random.default_rng(1)
    cal, test = _shifted_cohort(rng)
    model = create("baseline").fit(cal)  # force now: its score is the constant force of these contacts
    res = ho.evaluate_heldout({"force": model}, cal, test, n_boot=200, seed=0)
    cal_neg = np.sort([s.force[0] for s in cal if s.label == -1])
    gamma = cal_neg[int(np.ceil(0.9 * len(cal_neg))) - 1]  # the ⌈Sp·N⁻⌉-th smallest event maximum
    expected = np.mean([s.force[0] > gamma for s in test if s.label == -1])
    fa = _row(res, "force", "false_alarm", 0.9)
    assert fa["value"] == pytest.approx(expected, abs=1e-6) and expected > 0.4
    assert fa["lo"] > 0.1, "the interval of the realised share excludes the nominal 0.10"
    assert _row(res, "force", "false_alarm_insample", 0.9)["value"] <= 0.1
    # the in-sample trigger evaluation of the old protocol shows the nominal share: it hides the shift
    sc = np.vstack([model.score_over_time(s, TIMES) for s in test])
    old = evaluate_trigger(
        "force",
        sc,
        np.array([s.label for s in test]),
        TIMES,
        lengths=np.array([s.n for s in test]),
        penetration=np.zeros_like(sc),
    )
    assert old.false_alarm[1] <= 0.1
    # without a shift, the realised share is near the nominal one
    cal2, test2 = _shifted_cohort(np.random.default_rng(2), test_neg=(0.1, 1.0))
    res2 = ho.evaluate_heldout({"force": create("baseline").fit(cal2)}, cal2, test2, n_boot=0)
    assert _row(res2, "force", "false_alarm", 0.9)["value"] < 0.25


def test_latency_figures_follow_an_independent_computation():
    """contact time so far (score = t): Γ is an order statistic of the calibration contacts' last grid
    times; an intentional contact is flagged at the first grid time past Γ if it lasts that long, else it
    ends undetected (censored); before-peak compares that time with each contact's own peak."""
    rng = np.random.default_rng(4)
    segs, k = [], 0
    for subj in ("A1", "A2", "B1", "B2"):
        for _ in range(25):
            segs.append(_seg(1.0, int(rng.integers(60, 900)), subj, -1, k))
            n = int(rng.integers(60, 2500))
            segs.append(_seg(1.0, n, subj, 1, k + 1, peak_at=int(rng.integers(0, n))))
            k += 2
    cal, test = [s for s in segs if s.subject[0] == "A"], [s for s in segs if s.subject[0] == "B"]
    model = create("contact_time").fit(cal)
    res = ho.evaluate_heldout({"t": model}, cal, test, n_boot=0)
    ms = np.rint(TIMES * 1000)
    last = np.array([TIMES[ms <= s.n].max() for s in cal if s.label == -1])
    gamma = np.sort(last)[int(np.ceil(0.9 * len(last))) - 1]
    pos = [s for s in test if s.label == 1]
    lat = np.array(
        [TIMES[(ms <= s.n) & (TIMES > gamma)].min() if ((ms <= s.n) & (TIMES > gamma)).any() else np.inf for s in pos]
    )
    obs = np.array([min(s.n / 1000, TIMES[-1]) for s in pos])
    ev = np.isfinite(lat)
    sf = stats.ecdf(stats.CensoredData(uncensored=lat[ev], right=obs[~ev])).sf
    below = np.flatnonzero(sf.evaluate(TIMES) <= 0.5)
    assert _row(res, "t", "latency_median", 0.9)["value"] == pytest.approx(TIMES[below[0]] if below.size else 4.0)
    assert _row(res, "t", "se", 0.9, 0.5)["value"] == pytest.approx(np.mean(lat <= 0.5), abs=1e-6)
    peak = np.array([np.argmax(s.penetration) / 1000 for s in pos])
    assert _row(res, "t", "before_peak", 0.9)["value"] == pytest.approx(np.mean(lat <= peak), abs=1e-6)
    ceiling = np.mean([s.n >= 1000 for s in pos])
    assert _row(res, "contacts", "ceiling", None, 1.0)["value"] == pytest.approx(ceiling, abs=1e-6)
    assert _row(res, "t", "se", 0.9, 2.0)["value"] <= 1.0 and _row(res, "t", "latency_rmst", 0.9)["value"] <= 4.0


def test_calibration_and_test_subjects_must_differ():
    rng = np.random.default_rng(1)
    cal, test = _shifted_cohort(rng)
    with pytest.raises(ValueError, match="also in the calibration set"):
        ho.evaluate_heldout({"force": create("baseline").fit(cal)}, cal, test + cal[:2], n_boot=0)


def _cohort(name, rng, shift=0.0):
    cal, test = _shifted_cohort(rng, cal_neg=(0.1, 1.0), test_neg=(0.1 + shift, 1.0 + shift), per=15)
    recs = {"force": create("baseline").fit(cal), "t": create("contact_time").fit(cal)}
    pool = ho.score_pool(recs, cal + test)
    return ho.Cohort(name, pool, [["C1", "C2"], ["T1", "T2"]], [(0, 1), (1, 0)])


def test_two_level_result_is_the_mean_of_the_cohorts_and_repeats_bit_for_bit():
    a, b = _cohort("a", np.random.default_rng(5)), _cohort("b", np.random.default_rng(6), shift=0.4)
    both = ho.evaluate_cohorts([a, b], n_boot=60, seed=3)
    alone = ho.evaluate_cohorts([b], n_boot=0)
    np.testing.assert_array_equal(both.boot.cohort_point[1], alone.boot.point)
    np.testing.assert_allclose(both.boot.point, both.boot.cohort_point.mean(axis=0))
    again = ho.evaluate_cohorts([a, b], n_boot=60, seed=3)
    for x, y in (
        (both.boot.lo, again.boot.lo),
        (both.boot.hi, again.boot.hi),
        (both.boot.cohort_lo, again.boot.cohort_lo),
    ):
        np.testing.assert_array_equal(x, y)
    for r in both.rows():  # every interval inside its figure's range
        latency = r["figure"].startswith(("latency", "tmin"))
        top = 4.0 if latency else 1.0
        bottom = -top if "|" in r["who"] or r["figure"] == "auc_gain" else 0.0
        for x in (r["value"], r["lo"], r["hi"]):
            assert x is None or bottom - 1e-9 <= x <= top + 1e-9, r
        if r["lo"] is not None:
            assert r["lo"] <= r["hi"], r


@pytest.mark.slow
def test_two_level_bootstrap_covers_a_known_mean():
    """Cohort means μ + a_c, subject means + b_s, segments + e: the 95 % interval of the grand mean (stat =
    the cohort's mean over its subjects' means) covers μ in about 95 % of replications."""
    cover, n_rep, C, S = 0, 120, 12, 6
    for rep in range(n_rep):
        rng = np.random.default_rng(100 + rep)
        subj = rng.normal(0, 1.0, (C, 1)) + rng.normal(0, 0.7, (C, S))
        stat = lambda c, d, subj=subj: np.array([subj[c][np.arange(S) if d is None else d[0]].mean()])  # noqa: E731
        res = two_level_bootstrap([[S]] * C, stat, n_boot=300, seed=rep)
        cover += bool(res.lo[0] <= 0.0 <= res.hi[0])
    assert 0.85 <= cover / n_rep <= 0.99, cover / n_rep

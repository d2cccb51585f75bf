"""Held-out operating points: Γ from calibration subjects, every figure on other (test) subjects.

The protocol (docs/method.md §8 "Held-out operating points"): a recogniser is fitted on training subjects;
its operating point Γ for a specificity level Sp is chosen on *calibration* subjects in the trigger
convention (trigger.py `event_threshold`: at most 1 − Sp of their unintentional contacts ever cross Γ);
the figures are measured on *test* subjects no fit and no Γ has seen.  The realised false-alarm share on the
test subjects is a figure like any other (nominal 1 − Sp beside it); Γ chosen on the scored segments makes
it equal the nominal by construction and is kept only as the labelled diagnostic `false_alarm_insample`.

One cohort holds its held-out segments (scored once by every recogniser), its subject *groups* and its
*folds* (calibration group, test group).  `evaluate_heldout` is one fold: given calibration and given test
segments.  `cross_calibrated` splits held-out subjects into two groups and swaps the roles, so every
held-out subject is tested once, at a Γ from the other group.

Figures of each recogniser, per Sp level (Γ from the fold's calibration group; pooled over the folds' test
segments):

    false_alarm           share of unintentional test contacts ever flagged (realised 1 − Sp)
    false_alarm_insample  the same with Γ chosen on the test contacts themselves (diagnostic, ≤ 1 − Sp)
    latency_median        Kaplan–Meier median detection latency (latency.py), s in [0, cap]
    latency_rmst          restricted mean latency to the cap, s in [0, cap]
    se @ t                share of intentional test contacts flagged by t (SE_TIMES)
    before_peak           share of intentional test contacts flagged at or before their own penetration peak
    tmin                  first grid t with se(t) > 90 % (the thesis's criterion; the cap when never)

and, threshold-free, `auc @ t`: the active-convention AUC at the ROC times (NaN when fewer than
MIN_ACTIVE of a class are still in contact), and `auc_gain` = auc @ 0.25 s − auc @ 0.1 s.  Of the contacts:
`ceiling @ t` (share of intentional test contacts still in contact at t, the most a detection *during*
contact can reach at t), `se_max` (share in contact at the first grid time: the most any online Se can ever
reach) and `unintentional_in_contact @ t`.  Paired differences a − b of
every pair at the PAIR_LEVELS.  Intervals: the two-level cluster bootstrap of cluster2.py (cohorts, then
subjects within each group); per-cohort values and intervals beside the overall ones.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache
from itertools import combinations

import numpy as np

from models.evaluation.active import MIN_ACTIVE
from models.evaluation.cluster2 import Cluster2Result, two_level_bootstrap
from models.evaluation.heldout_batch import batch_figures
from models.evaluation.heldout_data import (  # noqa: F401  (the protocol's data, re-exported here)
    AGAINST,
    SE_TIMES,
    Cohort,
    ScoredPool,
    cross_calibrated,
    score_pool,
    segment_arrays,
)
from models.evaluation.latency import km_median, km_rmst, km_survival
from models.evaluation.roc import SP_LEVELS
from models.evaluation.thesis import ROC_TIMES
from models.evaluation.thesis_result import SE_TARGET
from models.evaluation.trigger import event_threshold, first_index

PAIR_LEVELS: tuple[float, ...] = (0.9,)
LEVEL_FIGURES = ("false_alarm", "false_alarm_insample", "latency_median", "latency_rmst", "se", "before_peak", "tmin")
PAIR_FIGURES = ("false_alarm", "latency_median", "latency_rmst", "se", "before_peak")


def figure_keys(names: Sequence[str], levels: Sequence[float]) -> list[tuple]:
    """Return what each entry of a figure vector is: (who, figure, level, at), in `cohort_figures` order.

    Parameters
    ----------
    names : sequence of str
        Recogniser names.
    levels : sequence of float
        Specificity levels.

    Returns
    -------
    list of tuple
    """
    per = _per_keys(levels)
    out = [(n, f, lv, at) for n in names for f, lv, at in per]
    out += [("contacts", "ceiling", None, t) for t in SE_TIMES] + [("contacts", "se_max", None, None)]
    out += [("contacts", "unintentional_in_contact", None, t) for t in SE_TIMES]
    for a, b in combinations(names, 2):
        out += [(f"{a}|{b}", f, lv, at) for f, lv, at in _pair_keys(levels)]
    return out


def _per_keys(levels) -> list[tuple]:
    out: list[tuple] = []
    for lv in levels:
        for f in LEVEL_FIGURES:
            out += [(f, lv, t) for t in SE_TIMES] if f == "se" else [(f, lv, None)]
    return out + [("auc", None, t) for t in ROC_TIMES] + [("auc_gain", None, None)]


def _pair_keys(levels) -> list[tuple]:
    return [k for k in _per_keys(levels) if (k[1] in PAIR_LEVELS and k[0] in PAIR_FIGURES) or k[0] == "auc"]


@lru_cache(maxsize=16)
def _pair_take(levels: tuple) -> np.ndarray:
    """Positions of the paired figures in a per-recogniser vector."""
    pair = set(_pair_keys(levels))
    return np.array([i for i, kk in enumerate(_per_keys(levels)) if kk in pair], int)


def _trigger_fold(pool: ScoredPool, k: int, cal: np.ndarray, test: np.ndarray, levels) -> dict:
    """One recogniser on one fold: Γ per level from `cal`, outcomes of the `test` contacts."""
    r, lab = pool._r[k], pool.labels
    cneg = r[cal][lab[cal] == -1, -1]
    tneg = r[test][lab[test] == -1, -1]
    tpos = test[lab[test] == 1]
    if cneg.size == 0:
        gam = np.full(len(levels), np.nan)
    else:
        gam = np.array([event_threshold(cneg, lv) for lv in levels])
    fa_in = np.array([(tneg > event_threshold(tneg, lv)).sum() if tneg.size else 0 for lv in levels])
    flagged = r[tpos][None, :, :] > gam[:, None, None]  # (L, N⁺, n_t); NaN Γ flags nothing
    first = np.stack([first_index(f) for f in flagged]) if tpos.size else np.zeros((len(levels), 0), int)
    lat = np.where(first >= 0, pool.times[np.clip(first, 0, None)], np.inf)
    return {
        "fa": (tneg[None, :] > gam[:, None]).sum(axis=1),
        "fa_in": fa_in,
        "n_neg": tneg.size,
        "valid": bool(cneg.size),
        "latency": lat,
        "flagged": flagged,
        "pos": tpos,
    }


def _recogniser_figures(pool: ScoredPool, k: int, parts: list[tuple], levels) -> np.ndarray:
    """The per-recogniser figure vector (`_per_keys` order) pooled over the folds' test segments."""
    fold = [_trigger_fold(pool, k, c, t, levels) for c, t in parts]
    n_neg = sum(f["n_neg"] for f in fold)
    pos = np.concatenate([f["pos"] for f in fold])
    test = np.concatenate([t for _, t in parts])
    aucs = _active_aucs(pool, k, test)
    n_level = len(LEVEL_FIGURES) - 1 + len(SE_TIMES)
    if not (all(f["valid"] for f in fold) and n_neg > 0 and pos.size > 0):
        return np.r_[np.full(len(levels) * n_level, np.nan), aucs, _gain(aucs)]
    fa = sum(f["fa"] for f in fold) / n_neg
    fa_in = sum(f["fa_in"] for f in fold) / n_neg
    lat = np.concatenate([f["latency"] for f in fold], axis=1)  # (L, N⁺)
    se = np.concatenate([f["flagged"] for f in fold], axis=1).mean(axis=1)  # (L, n_t)
    surv = km_survival(lat, pool.observed[pos], pool.times)
    med, rmst = km_median(surv, pool.times, pool.cap), km_rmst(surv, pool.times, pool.cap)
    before = (lat <= pool.peak[pos][None, :]).mean(axis=1)
    reached = se > SE_TARGET
    tmin = np.where(reached.any(axis=1), pool.times[reached.argmax(axis=1)], pool.cap)
    cols = [fa, fa_in, med, rmst, *se[:, pool.se_cols].T, before, tmin]  # LEVEL_FIGURES order, se expanded
    return np.r_[np.stack(cols, axis=1).ravel(), aucs, _gain(aucs)]


def _gain(aucs: np.ndarray) -> float:
    """auc_gain: AUC at 0.25 s − AUC at 0.1 s (the thesis's "AUC grows with time"; later times have too few
    unintentional contacts left)."""
    return float(aucs[ROC_TIMES.index(0.25)] - aucs[ROC_TIMES.index(0.1)])


def _active_aucs(pool: ScoredPool, k: int, idx: np.ndarray) -> np.ndarray:
    """Active-convention AUC at the ROC times over the segments `idx` (NaN: too few still in contact).

    The Mann–Whitney statistic P(S⁺ > S⁻) + ½ P(S⁺ = S⁻), counted with one sort of the negatives and two
    binary searches per positive (quicker than ranking both for every draw); equal to roc.auc_over_time
    (tests/unit/test_heldout.py).
    """
    s, lab, act = pool.scores[k][idx], pool.labels[idx], pool.active[idx]
    out = np.full(len(pool.roc_cols), np.nan)
    for i, j in enumerate(pool.roc_cols):
        p, n = s[act[:, j] & (lab == 1), j], s[act[:, j] & (lab == -1), j]
        if p.size >= MIN_ACTIVE and n.size >= MIN_ACTIVE:
            ns = np.sort(n)
            below, upto = np.searchsorted(ns, p, "left"), np.searchsorted(ns, p, "right")
            out[i] = (below.sum() + 0.5 * (upto - below).sum()) / (p.size * n.size)
    return out


def cohort_figures(cohort: Cohort, groups: list[np.ndarray], levels: Sequence[float] = SP_LEVELS) -> np.ndarray:
    """Return every figure (`figure_keys` order) of one cohort, given the segment indices of each group.

    Parameters
    ----------
    cohort : Cohort
        The cohort.
    groups : list of numpy.ndarray
        Segment indices of each group (duplicates allowed: a bootstrap draw).
    levels : sequence of float, optional
        Specificity levels; default SP_LEVELS.

    Returns
    -------
    numpy.ndarray
        One value per key.
    """
    pool = cohort.pool
    parts = [(groups[c], groups[t]) for c, t in cohort.folds]
    per = [_recogniser_figures(pool, k, parts, levels) for k in range(len(pool.names))]
    test = np.concatenate([t for _, t in parts])
    tpos = test[pool.labels[test] == 1]
    ceiling = pool.active[tpos][:, pool.se_cols].mean(axis=0) if tpos.size else np.full(len(SE_TIMES), np.nan)
    se_max = pool.active[tpos][:, 0].mean() if tpos.size else np.nan
    tneg = test[pool.labels[test] == -1]
    neg_left = pool.active[tneg][:, pool.se_cols].mean(axis=0) if tneg.size else np.full(len(SE_TIMES), np.nan)
    take = _pair_take(tuple(levels))
    pairs = [per[a][take] - per[b][take] for a, b in combinations(range(len(per)), 2)]
    return np.concatenate(per + [ceiling, [se_max], neg_left] + pairs)


def cohort_curves(cohort: Cohort, levels: Sequence[float] = SP_LEVELS) -> dict:
    """Return the curves of one cohort on its grid (all held-out subjects, no resampling).

    Parameters
    ----------
    cohort : Cohort
        The cohort.
    levels : sequence of float, optional
        Specificity levels.

    Returns
    -------
    dict
        "ceiling" (n_t,): share of intentional test contacts still in contact at t; per recogniser name,
        "se" (L, n_t): share flagged by t; "se_in_contact" (L, n_t): share flagged by t and still in contact
        (≤ ceiling).
    """
    pool, groups = cohort.pool, cohort.indices()
    parts = [(groups[c], groups[t]) for c, t in cohort.folds]
    test = np.concatenate([t for _, t in parts])
    tpos = test[pool.labels[test] == 1]
    out: dict = {"ceiling": pool.active[tpos].mean(axis=0), "se": {}, "se_in_contact": {}}
    for k, name in enumerate(pool.names):
        fold = [_trigger_fold(pool, k, c, t, levels) for c, t in parts]
        flagged = np.concatenate([f["flagged"] for f in fold], axis=1)
        act = np.concatenate([pool.active[f["pos"]] for f in fold])
        out["se"][name] = flagged.mean(axis=1)
        out["se_in_contact"][name] = (flagged & act[None]).mean(axis=1)
    return out


def mean_curves(curves: Sequence[dict], times: np.ndarray) -> dict:
    """The cohorts' curves averaged over cohorts (rounded to 1e-4), with each cohort's ceiling.

    Parameters
    ----------
    curves : sequence of dict
        `cohort_curves` of each cohort.
    times : numpy.ndarray
        The grid (s).

    Returns
    -------
    dict
        times, ceiling, ceiling_per_cohort, se {name: L × n_t}, se_in_contact {name: L × n_t}.
    """
    r = lambda a: np.round(np.asarray(a, float), 4).tolist()  # noqa: E731
    names = list(curves[0]["se"])
    return {
        "times": np.asarray(times, float).tolist(),
        "ceiling": r(np.mean([c["ceiling"] for c in curves], axis=0)),
        "ceiling_per_cohort": [r(c["ceiling"]) for c in curves],
        "se": {n: r(np.mean([c["se"][n] for c in curves], axis=0)) for n in names},
        "se_in_contact": {n: r(np.mean([c["se_in_contact"][n] for c in curves], axis=0)) for n in names},
    }


@dataclass
class HeldoutResult:
    """Every figure of a held-out evaluation, with its interval and per-cohort values.

    Attributes
    ----------
    keys : list of tuple
        (who, figure, level, at) of each figure.
    boot : Cluster2Result
        Point values, intervals, per-cohort values and intervals (cluster2.py).
    cohorts : list of str
        Cohort names.
    settings : dict
        Levels, times, cap, B, seed, sizes.
    curves : dict
        `mean_curves` over the cohorts.
    """

    keys: list[tuple]
    boot: Cluster2Result
    cohorts: list[str]
    settings: dict
    curves: dict

    def rows(self) -> list[dict]:
        """Return JSON-ready rows {who, figure, level, at, value, lo, hi, cohorts, cohorts_lo, cohorts_hi}."""
        f = lambda x: None if not np.isfinite(x) else round(float(x), 6)  # noqa: E731
        b = self.boot
        return [
            {
                "who": w,
                "figure": fig,
                "level": lv,
                "at": at,
                "value": f(b.point[i]),
                "lo": f(b.lo[i]),
                "hi": f(b.hi[i]),
                "cohorts": [f(x) for x in b.cohort_point[:, i]],
                "cohorts_lo": [f(x) for x in b.cohort_lo[:, i]],
                "cohorts_hi": [f(x) for x in b.cohort_hi[:, i]],
            }
            for i, (w, fig, lv, at) in enumerate(self.keys)
        ]

    def to_dict(self) -> dict:
        """Return the settings, cohort names, rows and curves as one JSON-ready dict (not device.json_fields:
        the rows are derived from `boot` and `keys`, rounded; there is no reader)."""
        return {"settings": self.settings, "cohorts": self.cohorts, "rows": self.rows(), "curves": self.curves}


def evaluate_cohorts(
    cohorts: Sequence[Cohort], levels: Sequence[float] = SP_LEVELS, n_boot: int = 1000, seed: int = 0
) -> HeldoutResult:
    """Evaluate held-out figures over cohorts with two-level cluster-bootstrap intervals (cluster2.py).

    Parameters
    ----------
    cohorts : sequence of Cohort
        The replicates (the same recognisers, by name, in each).
    levels : sequence of float, optional
        Specificity levels; default SP_LEVELS.
    n_boot : int, optional
        Bootstrap resamples (0: point values only); default 1000.
    seed : int, optional
        Seed of the resampling; default 0.

    Returns
    -------
    HeldoutResult

    Raises
    ------
    ValueError
        Without cohorts, or when cohorts differ in their recognisers or grids.
    """
    if not cohorts:
        raise ValueError("cohorts: at least one cohort is needed")
    names, times = cohorts[0].pool.names, cohorts[0].pool.times
    for c in cohorts:
        if c.pool.names != names or not np.array_equal(c.pool.times, times):
            raise ValueError(f"cohorts: {c.name} has other recognisers or another grid than {cohorts[0].name}")
    levels = tuple(levels)
    boot = two_level_bootstrap(
        [[len(g) for g in c.groups] for c in cohorts],
        lambda i, draws: cohort_figures(cohorts[i], cohorts[i].indices(draws), levels),
        n_boot,
        seed,
        batch=lambda i, draws: batch_figures(
            cohorts[i],
            draws,
            levels,
            _pair_take(levels),
            per_draw=lambda d: cohort_figures(cohorts[i], cohorts[i].indices(d), levels),
        ),
    )
    settings = {
        "levels": list(levels),
        "se_times": list(SE_TIMES),
        "roc_times": list(ROC_TIMES),
        "pair_levels": list(PAIR_LEVELS),
        "cap": float(cohorts[0].pool.cap),
        "min_active": MIN_ACTIVE,
        "bootstrap": {"B": int(n_boot), "seed": int(seed), "levels": "cohorts, then subjects within each group"},
        "sizes": [_sizes(c) for c in cohorts],
    }
    curves = mean_curves([cohort_curves(c, levels) for c in cohorts], times)
    return HeldoutResult(figure_keys(names, levels), boot, [c.name for c in cohorts], settings, curves)


def _sizes(c: Cohort) -> dict:
    lab = c.pool.labels
    return {
        "cohort": c.name,
        "groups": [len(g) for g in c.groups],
        "intentional": int((lab == 1).sum()),
        "unintentional": int((lab == -1).sum()),
    }


def evaluate_heldout(
    recognisers: Mapping[str, object],
    calibration: Sequence,
    test: Sequence,
    *,
    against: str = "labels",
    times: np.ndarray | None = None,
    levels: Sequence[float] = SP_LEVELS,
    n_boot: int = 1000,
    seed: int = 0,
    name: str = "cohort",
) -> HeldoutResult:
    """Γ from `calibration`, every figure on `test`, with intervals over test and calibration subjects.

    The one entry point for a new recogniser: fit it on training subjects, then pass it (beside the
    baselines) with calibration and test segments of other subjects.

    Parameters
    ----------
    recognisers : mapping of str to Classifier
        Display name → fitted recogniser.
    calibration, test : sequence of Segment
        Segments of disjoint sets of subjects; each needs both classes.
    against : str, optional
        Score against "labels" (automatic, default) or "truth" (recorded intent of virtual subjects).
    times : numpy.ndarray, optional
        Grid (s); default `default_times()`.
    levels : sequence of float, optional
        Specificity levels; default SP_LEVELS.
    n_boot : int, optional
        Bootstrap resamples (subjects of each set resampled apart); default 1000.
    seed : int, optional
        Bootstrap seed; default 0.
    name : str, optional
        Name of the (single) cohort.

    Returns
    -------
    HeldoutResult

    Raises
    ------
    ValueError
        When a subject is in both sets, or as `segment_arrays`.
    """
    shared = {s.subject for s in calibration} & {s.subject for s in test}
    if shared:
        raise ValueError(f"test: subjects {sorted(map(str, shared))} are also in the calibration set")
    pool = score_pool(recognisers, list(calibration) + list(test), against, times)
    groups = [sorted({str(s.subject) for s in calibration}), sorted({str(s.subject) for s in test})]
    return evaluate_cohorts([Cohort(name, pool, groups, [(0, 1)])], levels, n_boot, seed)

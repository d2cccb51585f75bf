"""`heldout.cohort_figures` for many bootstrap draws at once, equal to it bit for bit.

A draw resamples subjects with replacement, so it is a *weight* per segment: how often its subject was
drawn in its group.  Every held-out figure is a ratio of integer counts (shares, Kaplan–Meier's at-risk and
event counts, Mann–Whitney pair counts) or an order statistic (Γ, the ⌈Sp·N⁻⌉-th smallest maximum), so it can
be computed from the weights of all draws together with numpy arrays in place of one small call per draw.
Counts of integers are exact in float64 (below 2⁵³) and every division, product and cumulative product is
the same IEEE operation on the same operands as in heldout.py, hence the same bits (tests/unit/
test_heldout_batch.py holds it so on random draws).  The running maxima of a trigger score are
non-decreasing, so a contact's first crossing of Γ is a binary search in its row.

Hand-written: no library evaluates these figures over weighted resamples.  A score matrix holding NaN (which
a binary search would misplace) goes through heldout.cohort_figures draw by draw.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from itertools import combinations

import numpy as np

from models.evaluation.active import MIN_ACTIVE
from models.evaluation.heldout_data import Cohort
from models.evaluation.latency import km_median, km_rmst
from models.evaluation.thesis import ROC_TIMES
from models.evaluation.thesis_result import SE_TARGET

CHUNK = 250  # draws per batch (bounds the (draws, levels, contacts) arrays)


def draw_weights(cohort: Cohort, draws: Sequence[Sequence[np.ndarray] | None]) -> list[np.ndarray]:
    """Per group, the (n_draws, n_segments) weight of every segment: the count of its subject in the draw."""
    n_seg, out = len(cohort.pool.labels), []
    for g, mem in enumerate(cohort.members):
        counts = np.array(
            [np.ones(len(mem)) if d is None else np.bincount(d[g], minlength=len(mem)) for d in draws], float
        ).reshape(len(draws), len(mem))
        w = np.zeros((len(draws), n_seg))
        for s, seg in enumerate(mem):
            w[:, seg] = counts[:, s, None]
        out.append(w)
    return out


def _order_stat(values: np.ndarray, w: np.ndarray, level: float) -> np.ndarray:
    """trigger.event_threshold of each draw's multiset (`values` weighted by the rows of `w`): the
    ⌈level·N⌉-th smallest; NaN where a draw holds none."""
    order = np.argsort(values, kind="stable")
    sv, cw = values[order], np.cumsum(w[:, order], axis=1)
    n = cw[:, -1] if cw.shape[1] else np.zeros(len(w))
    k = np.maximum(np.ceil(level * n - 1e-9), 1) - 1  # 0-based rank, as event_threshold's max(k, 1) − 1
    pos = (cw <= k[:, None]).sum(axis=1)
    return np.where(n > 0, sv[np.minimum(pos, len(sv) - 1)] if len(sv) else np.nan, np.nan)


def _first_cross(r: np.ndarray, gam: np.ndarray) -> np.ndarray:
    """(n_draws, L, n) first column with r[i] > Γ (n_t: never); r's rows are non-decreasing."""
    out = np.empty((*gam.shape, len(r)), np.int64)
    for i, row in enumerate(r):
        out[..., i] = np.searchsorted(row, gam, "right")
    return out


def _hist(idx: np.ndarray, w: np.ndarray, bins: int) -> np.ndarray:
    """(n_draws, L, bins) weighted counts of `idx` (n_draws, L, n) with weights `w` (n_draws, n)."""
    nb, L, _ = idx.shape
    flat = (np.arange(nb * L)[:, None] * bins + idx.reshape(nb * L, -1)).ravel()
    wts = np.broadcast_to(w[:, None, :], idx.shape).reshape(-1)
    return np.bincount(flat, weights=wts, minlength=nb * L * bins).reshape(nb, L, bins)


class _Recogniser:
    """One recogniser's figures (heldout._recogniser_figures) for a batch of draws."""

    def __init__(self, cohort: Cohort, k: int, levels: tuple):
        self.pool, self.k, self.levels = cohort.pool, k, levels
        self.r = self.pool._r[k]

    def fold(self, w_cal: np.ndarray, w_test: np.ndarray, acc: dict) -> None:
        """Add one fold's counts (heldout._trigger_fold) into `acc`."""
        pool, lab, L = self.pool, self.pool.labels, len(self.levels)
        neg, pos = np.flatnonzero(lab == -1), np.flatnonzero(lab == 1)
        nmax = self.r[neg, -1]
        cal_w, test_w = w_cal[:, neg], w_test[:, neg]
        gam = np.stack([_order_stat(nmax, cal_w, lv) for lv in self.levels], axis=1)  # (B, L)
        acc["valid"] &= cal_w.sum(axis=1) > 0
        acc["n_neg"] += test_w.sum(axis=1)
        acc["fa"] += np.stack([(test_w * (nmax[None, :] > gam[:, [j]])).sum(axis=1) for j in range(L)], 1)
        for j, lv in enumerate(self.levels):
            g_in = _order_stat(nmax, test_w, lv)
            acc["fa_in"][:, j] += (test_w * (nmax[None, :] > g_in[:, None])).sum(axis=1)
        wp = w_test[:, pos]
        keep = np.flatnonzero(wp.any(axis=0))
        pos, wp = pos[keep], wp[:, keep]
        n_t = len(pool.times)
        first = _first_cross(self.r[pos], gam)  # (B, L, n⁺); n_t = never
        acc["n_pos"] += wp.sum(axis=1)
        acc["flag"] += _hist(first, wp, n_t + 1)
        lat = np.where(first < n_t, pool.times[np.minimum(first, n_t - 1)], np.inf)
        obs = np.where(np.isfinite(lat), lat, pool.observed[pos][None, None, :])
        acc["risk"] += _hist(np.searchsorted(pool.times - 1e-9, obs, "right"), wp, n_t + 1)
        col = np.searchsorted(pool.times, np.where(np.isfinite(lat), lat, np.inf) - 1e-9)
        acc["events"] += _hist(col, wp, n_t + 1)
        acc["before"] += (wp[:, None, :] * (lat <= pool.peak[pos][None, None, :])).sum(axis=2)

    def figures(self, w_folds: list[tuple[np.ndarray, np.ndarray]], w_auc: np.ndarray) -> np.ndarray:
        """(B, F_k): the per-recogniser vector of heldout._recogniser_figures for every draw."""
        pool, B, L, n_t = self.pool, len(w_auc), len(self.levels), len(self.pool.times)
        z = lambda *s: np.zeros((B, *s))  # noqa: E731
        acc = {"valid": np.ones(B, bool), "n_neg": z(), "fa": z(L), "fa_in": z(L), "n_pos": z()}
        acc.update(flag=z(L, n_t + 1), risk=z(L, n_t + 1), events=z(L, n_t + 1), before=z(L))
        for w_cal, w_test in w_folds:
            self.fold(w_cal, w_test, acc)
        aucs = self.aucs(w_auc)
        gain = aucs[:, ROC_TIMES.index(0.25)] - aucs[:, ROC_TIMES.index(0.1)]
        n_neg, n_pos = acc["n_neg"][:, None], acc["n_pos"][:, None]
        with np.errstate(invalid="ignore", divide="ignore"):
            fa, fa_in = acc["fa"] / n_neg, acc["fa_in"] / n_neg
            se = np.cumsum(acc["flag"][..., :n_t], axis=2) / n_pos[:, :, None]  # (B, L, n_t)
            # at risk at τ_t: the contacts whose last at-risk column index is ≥ t (risk: histogram of
            # "columns at risk", a contact with a columns at risk is at risk at τ_0 … τ_{a−1})
            at_risk = n_pos[:, :, None] - np.cumsum(acc["risk"], axis=2)[..., :n_t]
            step = np.where(at_risk > 0, 1.0 - acc["events"][..., :n_t] / np.maximum(at_risk, 1), 1.0)
            surv = np.cumprod(step, axis=2).reshape(B * L, n_t)
            before = acc["before"] / n_pos
        med = km_median(surv, pool.times, pool.cap).reshape(B, L)
        rmst = km_rmst(surv, pool.times, pool.cap).reshape(B, L)
        reached = se > SE_TARGET
        tmin = np.where(reached.any(axis=2), pool.times[reached.argmax(axis=2)], pool.cap)
        cols = [fa, fa_in, med, rmst, *np.moveaxis(se[:, :, pool.se_cols], 2, 0), before, tmin]
        per_level = np.stack(cols, axis=2).reshape(B, -1)
        ok = acc["valid"] & (acc["n_neg"] > 0) & (acc["n_pos"] > 0)
        per_level[~ok] = np.nan
        return np.concatenate([per_level, aucs, gain[:, None]], axis=1)

    def aucs(self, w: np.ndarray) -> np.ndarray:
        """(B, n_roc) heldout._active_aucs: Mann–Whitney pair counts from the weights (NaN: too few), with one
        sort of the negatives and cumulative weights below each positive."""
        pool, lab = self.pool, self.pool.labels
        s, out = pool.scores[self.k], np.full((len(w), len(pool.roc_cols)), np.nan)
        seen = w.any(axis=0)
        for i, j in enumerate(pool.roc_cols):
            p = np.flatnonzero(pool.active[:, j] & (lab == 1) & seen)
            n = np.flatnonzero(pool.active[:, j] & (lab == -1) & seen)
            order = np.argsort(s[n, j], kind="stable")
            wp, ns = w[:, p], s[n, j][order]
            cum = np.concatenate([np.zeros((len(w), 1)), np.cumsum(w[:, n[order]], axis=1)], axis=1)
            np_, nn = wp.sum(axis=1), cum[:, -1]
            left, right = np.searchsorted(ns, s[p, j], "left"), np.searchsorted(ns, s[p, j], "right")
            below = (wp * cum[:, left]).sum(axis=1)  # Σ w⁺ · (weight of the negatives below)
            ties = (wp * (cum[:, right] - cum[:, left])).sum(axis=1)
            with np.errstate(invalid="ignore", divide="ignore"):
                v = (below + 0.5 * ties) / (np_ * nn)
            out[:, i] = np.where((np_ >= MIN_ACTIVE) & (nn >= MIN_ACTIVE), v, np.nan)
        return out


def batch_figures(
    cohort: Cohort, draws: Sequence, levels: Sequence[float], take: np.ndarray, *, per_draw: Callable
) -> np.ndarray:
    """(n_draws, F): heldout.cohort_figures(cohort, cohort.indices(d), levels) of every draw `d` (per group
    the drawn subject positions; None = every subject once), computed together.  `take`: the paired figures'
    positions in a recogniser's vector (heldout._pair_take); `per_draw(d)`: one draw's figures (heldout.py's
    own, for a score matrix with NaN)."""
    levels = tuple(levels)
    if any(np.isnan(s).any() for s in cohort.pool.scores):
        return np.vstack([per_draw(d) for d in draws])
    out = [_chunk(cohort, draws[lo : lo + CHUNK], levels, take) for lo in range(0, len(draws), CHUNK)]
    return np.vstack(out) if out else np.zeros((0, 0))


def _chunk(cohort: Cohort, draws: Sequence, levels: tuple, take: np.ndarray) -> np.ndarray:
    pool, lab = cohort.pool, cohort.pool.labels
    w = draw_weights(cohort, draws)
    w_folds = [(w[c], w[t]) for c, t in cohort.folds]
    w_test = w_folds[0][1].copy()  # the test groups of every fold (counts: exact in any order)
    for _, wt in w_folds[1:]:
        w_test += wt
    per = [_Recogniser(cohort, k, levels).figures(w_folds, w_test) for k in range(len(pool.names))]
    wp, wn = w_test * (lab == 1), w_test * (lab == -1)
    n_p, n_n = wp.sum(axis=1)[:, None], wn.sum(axis=1)[:, None]
    act = pool.active.astype(float)
    with np.errstate(invalid="ignore", divide="ignore"):
        ceiling = (wp @ act[:, pool.se_cols]) / n_p
        se_max = (wp @ act[:, 0]) / n_p[:, 0]
        neg_left = (wn @ act[:, pool.se_cols]) / n_n
    ceiling[n_p[:, 0] == 0], neg_left[n_n[:, 0] == 0] = np.nan, np.nan
    se_max[n_p[:, 0] == 0] = np.nan
    pairs = [per[a][:, take] - per[b][:, take] for a, b in combinations(range(len(per)), 2)]
    return np.concatenate(per + [ceiling, se_max[:, None], neg_left] + pairs, axis=1)

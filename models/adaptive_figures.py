"""The figures of the adaptive-vs-fixed experiment (models/adaptive_study.py; docs/method.md §9).

Per trial, from its rows and the recogniser's channels (a segment is one `segment` id of the channels, the
online SegmentTracker's; its truth is the majority of the recorded `intent` over its rows):

    push        rows with intent = +1 and penetration > 0 (intentional violation): their f̄ = |(fx, fy)|, N
    time        the trial's duration n·T, s (an incomplete trial counts at its cap; `incomplete` counts them)
    accidental  each unintentional segment's peak penetration, m
    false yield an unintentional segment with a decision (in the fixed block the decision does not act)
    latency     first decision of an intentional segment, s after its first row (undetected: left out)

Per subject and block, pooled over the block's trials: push_mean = mean f̄ over all push rows, push_peak =
mean over trials of the trial's largest push f̄, time = sum of durations, accidental_pen = mean peak
penetration of the unintentional segments, false_yields = their decided count / trials, latency = mean.
The comparison is paired per subject (adaptive − fixed); 95 % percentile intervals of a bootstrap over
subjects (models.evaluation.bootstrap `cluster_bootstrap`, one cluster per subject).  Several studies (one
cohort each, other seeds) pool with `pooled_compare`: the same figures over all their subjects, with a
two-level bootstrap — cohorts, then subjects (models.evaluation.two_level).
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from device.contract import COL, T
from device.json_safe import json_safe
from models.evaluation.bootstrap import cluster_bootstrap
from models.evaluation.two_level import two_level_bootstrap

FIGURES = ("push_mean", "push_peak", "time", "accidental_pen", "false_yields", "latency")
UNITS = {"push_mean": "N", "push_peak": "N", "time": "s", "accidental_pen": "m", "false_yields": "1/trial",
         "latency": "s"}  # fmt: skip
# Accidental contacts may get at most this much deeper under the adaptive constraint (upper bound of the
# paired interval of accidental_pen): a fifth of the default tube radius (1 mm) and of the order of the
# subjects' 0.1–0.3 mm lateral wander — a contact that deep is still well within the tube's wall margin.
ACCIDENTAL_MARGIN = 0.2e-3  # m


def segment_truths(channels: dict, samples: np.ndarray) -> list[tuple[np.ndarray, int]]:
    """The online segments of a trial with their truth.

    Parameters
    ----------
    channels : dict
        The recogniser's channels (models.replay `AdaptiveAssist.channels`), `segment` needed.
    samples : numpy.ndarray
        Shape (N, N_CHANNELS), the trial's rows.

    Returns
    -------
    list of (numpy.ndarray, int)
        Row indices of each segment and its truth: the sign of the summed intent signs (±1, 0 on a tie).
    """
    seg = np.asarray(channels["segment"])
    intent = samples[:, COL["intent"]]
    out = []
    for sid in np.unique(seg[seg >= 0]):
        idx = np.flatnonzero(seg == sid)
        out.append((idx, int(np.sign(np.sum(np.sign(intent[idx]))))))
    return out


def trial_figures(samples: np.ndarray, channels: dict) -> dict:
    """The per-trial quantities of the module docstring.

    Parameters
    ----------
    samples : numpy.ndarray
        Shape (N, N_CHANNELS), the trial's rows.
    channels : dict
        The recogniser's channels of the trial.

    Returns
    -------
    dict
        push_f (array of f̄ on the push rows, N), push_peak (N, NaN without push rows), time (s),
        accidental (list of peak penetrations, m), false_yields (count), latency (list, s).
    """
    s = np.asarray(samples, dtype=float)
    f = np.hypot(s[:, COL["fx"]], s[:, COL["fy"]])
    pen = s[:, COL["penetration"]]
    push = (s[:, COL["intent"]] == 1) & (pen > 0)
    t = s[:, COL["t_sim"]]
    dec = np.asarray(channels["decision"])
    acc, fy, lat = [], 0, []
    for idx, truth in segment_truths(channels, s):
        decided = idx[dec[idx] == 1]
        if truth == -1:
            acc.append(float(pen[idx].max()))
            fy += int(decided.size > 0)
        elif truth == 1 and decided.size:
            lat.append(float(t[decided[0]] - t[idx[0]]))
    return {
        "push_f": f[push],
        "push_peak": float(f[push].max()) if push.any() else math.nan,
        "time": len(s) * T,
        "accidental": acc,
        "false_yields": fy,
        "latency": lat,
    }


def _mean(x) -> float:
    x = np.asarray(x, dtype=float)
    x = x[~np.isnan(x)]
    return float(x.mean()) if x.size else math.nan


def block_figures(per_trial: list[dict]) -> dict:
    """Pool the trial quantities of one subject's block into the FIGURES (see the module docstring).

    Parameters
    ----------
    per_trial : list of dict
        `trial_figures` of the block's trials (at least one).

    Returns
    -------
    dict
        One float per name of FIGURES (NaN when the block has nothing to measure).
    """
    return {
        "push_mean": _mean(np.concatenate([p["push_f"] for p in per_trial])),
        "push_peak": _mean([p["push_peak"] for p in per_trial]),
        "time": float(sum(p["time"] for p in per_trial)),
        "accidental_pen": _mean([a for p in per_trial for a in p["accidental"]]),
        "false_yields": sum(p["false_yields"] for p in per_trial) / len(per_trial),
        "latency": _mean([x for p in per_trial for x in p["latency"]]),
    }


def subject_figures(study) -> dict[str, np.ndarray]:
    """The block figures of every subject of a study.

    Parameters
    ----------
    study : AdaptiveStudy
        As from models.adaptive_study `run_adaptive_study`.

    Returns
    -------
    dict of str to numpy.ndarray
        {"fixed", "adaptive"}: shape (n_subjects, len(FIGURES)), columns in the order of FIGURES.
    """
    n = study.settings["subjects"]
    out = {}
    for block in ("fixed", "adaptive"):
        rows = []
        for i in range(n):
            trials = [
                trial_figures(tr.samples, tr.channels) for tr in study.trials if tr.subject == i and tr.block == block
            ]
            rows.append([block_figures(trials)[k] for k in FIGURES])
        out[block] = np.asarray(rows, dtype=float)
    return out


def compare(study, n_boot: int = 1000, boot_seed: int = 0) -> dict:
    """The adaptive-vs-fixed comparison of an AdaptiveStudy, JSON-ready.

    Parameters
    ----------
    study : AdaptiveStudy
        As from models.adaptive_study `run_adaptive_study`.
    n_boot : int, optional
        Bootstrap resamples over subjects; default 1000.
    boot_seed : int, optional
        Seed of the bootstrap; default 0.

    Returns
    -------
    dict
        settings, orders, per_subject {block: {figure: [values]}}, figures {figure: {unit, fixed, adaptive,
        difference}} with each {value, lo, hi}, incomplete {block: count}, margin (m) and the verdicts
        push_lowered (the interval of push_mean's difference below 0) and accidental_within_margin.
    """
    per = subject_figures(study)
    fx, ad = per["fixed"], per["adaptive"]
    stacked = np.concatenate([fx, ad, ad - fx], axis=1)

    def stat(idx: np.ndarray) -> np.ndarray:
        with np.errstate(all="ignore"):
            return np.nanmean(stacked[idx], axis=0)

    point, lo, hi = cluster_bootstrap(stat, np.arange(len(stacked)), n_boot, boot_seed)
    figs = _cells(point, lo, hi)
    push_hi = figs["push_mean"]["difference"]["hi"]
    pen_hi = figs["accidental_pen"]["difference"]["hi"]
    incomplete = {
        b: sum(not tr.meta["completed"] for tr in study.trials if tr.block == b) for b in ("fixed", "adaptive")
    }
    return {
        "settings": study.settings,
        "orders": list(study.orders),
        "per_subject": {b: {name: [json_safe(v) for v in per[b][:, k]] for k, name in enumerate(FIGURES)} for b in per},
        "figures": figs,
        "incomplete": incomplete,
        "bootstrap": {"B": int(n_boot), "seed": int(boot_seed), "confidence": 0.95},
        "margin": ACCIDENTAL_MARGIN,
        "push_lowered": push_hi is not None and push_hi < 0.0,
        "accidental_within_margin": pen_hi is not None and pen_hi <= ACCIDENTAL_MARGIN,
    }


def _cells(point: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> dict[str, dict]:
    """{figure: {unit, fixed, adaptive, difference: {value, lo, hi}}} from stacked (fixed, adaptive, Δ) vectors."""
    m = len(FIGURES)
    figs: dict[str, dict] = {}
    for k, name in enumerate(FIGURES):
        cell = {}
        for b, part in enumerate(("fixed", "adaptive", "difference")):
            j = b * m + k
            cell[part] = {"value": json_safe(point[j]), "lo": json_safe(lo[j]), "hi": json_safe(hi[j])}
        figs[name] = {"unit": UNITS[name], **cell}
    return figs


def pooled_compare(per_study: list[dict[str, np.ndarray]], n_boot: int = 1000, boot_seed: int = 0) -> dict:
    """The paired figures of several studies (cohorts) together.

    Parameters
    ----------
    per_study : list of dict
        `subject_figures` of each study ({"fixed", "adaptive"}: (n_subjects, len(FIGURES))).
    n_boot : int, optional
        Two-level resamples (cohorts, then subjects); default 1000.
    boot_seed : int, optional
        Seed; default 0.

    Returns
    -------
    dict
        figures {figure: {unit, fixed, adaptive, difference: {value, lo, hi}}} — each value the mean over all
        the studies' subjects (NaN figures left out, as in `compare`) — and the bootstrap's settings.
    """
    if not per_study:
        raise ValueError("per_study: at least one study")
    stacked = np.concatenate([np.concatenate([p["fixed"], p["adaptive"], p["adaptive"] - p["fixed"]], axis=1)
                              for p in per_study])  # fmt: skip
    cohort = np.concatenate([np.full(len(p["fixed"]), c) for c, p in enumerate(per_study)])
    subject = np.concatenate([np.arange(len(p["fixed"])) for p in per_study])

    def stat(idx: np.ndarray) -> np.ndarray:
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # a figure no drawn subject has: NaN
            return np.nanmean(stacked[idx], axis=0)

    point, lo, hi = two_level_bootstrap(stat, cohort, subject, n_boot, seed=boot_seed)
    return {
        "figures": _cells(point, lo, hi),
        "bootstrap": {"B": int(n_boot), "seed": int(boot_seed), "confidence": 0.95, "over": "cohorts, then subjects"},
        "n_studies": len(per_study),
        "n_subjects": int(len(stacked)),
    }

"""Repeats: split + training + evaluation with R seeds, and the mean with a 95 % interval over repeats.

One repeat (`run_repeat`) splits one task kind's segments (random stratified or by subject with split seed r,
or leave-one-subject-out fold r), fits every classifier with initialisation seed r, scores the validation
half and evaluates it in the three conventions.  It returns the figure vector of
models.evaluation.bootstrap.EvaluationSet (every figure of every classifier and every paired difference) and
the curves.  `aggregate` gives, for every figure and every curve point, the mean over repeats and the 95 %
t-interval of that mean (scipy.stats.t), with the number of repeats it rests on.

A classifier spec is a registry name with an optional net mode, "stnn" or "stnn:prefixes"; its display name
is the thesis's spelling with the mode in brackets when one is given.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from models.evaluation.active import active_mask, evaluate_active
from models.evaluation.bootstrap import EvaluationSet, bootstrap_set
from models.evaluation.roc import auc_over_time
from models.evaluation.thesis import default_times, penetration_at_times, score_matrix
from models.evaluation.trigger import evaluate_trigger
from models.net_modes import DEFAULT_MODE

METHODS = ("random", "subject", "loso")
NETS = ("stnn", "spnn")


def spec_name(spec: str) -> str:
    """Return the display name of a classifier spec: thesis spelling, mode in brackets.

    Parameters
    ----------
    spec : str
        Registry name with an optional net mode, e.g. "stnn" or "stnn:prefixes".

    Returns
    -------
    str
        E.g. "StNN (prefixes)".
    """
    from models.thesis import display_name

    name, _, mode = spec.partition(":")
    return display_name(name) + (f" ({mode})" if mode else "")


def make_classifier(spec: str, seed: int, default_mode: str = DEFAULT_MODE):
    """Create an unfitted classifier from a spec (models.registry).

    Parameters
    ----------
    spec : str
        Registry name with an optional net mode, "name[:mode]".
    seed : int
        Initialisation seed (not passed to the two baselines).
    default_mode : str, optional
        Net mode when the spec gives none (StNN/SpNN only).

    Returns
    -------
    Classifier
        The new classifier.
    """
    from models.registry import create

    name, _, mode = spec.partition(":")
    params: dict[str, object] = {} if name in ("baseline", "contact_time") else {"seed": int(seed)}
    if name in NETS:
        params["mode"] = mode or default_mode
    return create(name, **params)


def split(segments: Sequence, kind: str, method: str, seed: int) -> tuple[list, list]:
    """Split segments into training and validation.

    models.datasets for "random"/"subject"; fold `seed` of leave-one-subject-out (sorted subject codes)
    for "loso".

    Parameters
    ----------
    segments : sequence of Segment
        Labelled segments.
    kind : str
        "path" or "target".
    method : str
        "random", "subject" or "loso".
    seed : int
        Split seed, or the fold index for "loso".

    Returns
    -------
    tuple of (list, list)
        (training, validation) segments.

    Raises
    ------
    ValueError
        For a loso fold out of range (or as models.datasets.make_dataset).
    """
    from models.datasets import make_dataset

    if method == "loso":
        subjects = sorted({s.subject for s in segments})
        if not 0 <= seed < len(subjects):
            raise ValueError(f"seed: leave-one-subject-out has folds 0..{len(subjects) - 1}, got {seed}")
        held = subjects[seed]
        return [s for s in segments if s.subject != held], [s for s in segments if s.subject == held]
    ds = make_dataset(segments, kind, method, seed)
    return ds.select(segments)


def evaluation_set(
    names: list[str], scores: list[np.ndarray], validation: Sequence, times: np.ndarray
) -> EvaluationSet:
    """Build the EvaluationSet of scored validation segments.

    Parameters
    ----------
    names : list of str
        Classifier display names.
    scores : list of numpy.ndarray
        One (n, n_t) score matrix per classifier.
    validation : sequence of Segment
        The validation segments (label, n, penetration, subject).
    times : numpy.ndarray
        Shape (n_t,), times after segment start (s).

    Returns
    -------
    EvaluationSet
    """
    labels = np.array([s.label for s in validation])
    lengths = np.array([s.n for s in validation])
    pen = np.vstack([penetration_at_times(s.penetration, times) for s in validation])
    return EvaluationSet(names, scores, labels, lengths, pen, np.array([s.subject for s in validation]), times)


def curves(es: EvaluationSet) -> dict:
    """Return the curves of every classifier on es.times.

    Parameters
    ----------
    es : EvaluationSet
        The scored validation set.

    Returns
    -------
    dict
        {name: {"auc_thesis", "auc_active", "se_trigger" (per level), "latency_p90" (s),
        "penetration" (m)}}.
    """
    out = {}
    for n, s in zip(es.names, es.scores):
        tr = evaluate_trigger(n, s, es.labels, es.times, es.lengths, es.penetration, es.levels)
        out[n] = {
            "auc_thesis": auc_over_time(s, es.labels).tolist(),
            "auc_active": evaluate_active(n, s, es.labels, es.times, es.lengths).auc.tolist(),
            "se_trigger": tr.sensitivity.tolist(),
            "latency_p90": np.minimum(tr.latency_p90, es.censor_t).tolist(),
            "penetration": [np.nan if p is None else p for p in tr.penetration],
        }
    return out


def run_repeat(
    segments: Sequence,
    kind: str,
    method: str,
    seed: int,
    specs: Sequence[str],
    default_mode: str = DEFAULT_MODE,
    times: np.ndarray | None = None,
    n_boot: int = 0,
    boot_seed: int = 0,
) -> dict:
    """Run one repeat for one task kind: split, fit every classifier, score and evaluate.

    Parameters
    ----------
    segments : sequence of Segment
        Labelled segments (other kinds are ignored).
    kind : str
        "path" or "target".
    method : str
        "random", "subject" or "loso".
    seed : int
        Split seed (fold for loso) and initialisation seed.
    specs : sequence of str
        Classifier specs, "name[:mode]".
    default_mode : str, optional
        Net mode for specs without one.
    times : numpy.ndarray, optional
        Evaluation times (s); default `default_times()`.
    n_boot : int, optional
        > 0 adds the cluster bootstrap of this split with that many resamples; default 0.
    boot_seed : int, optional
        Bootstrap seed; default 0.

    Returns
    -------
    dict
        kind, method, seed, names, keys, point (figure vector), curves, times, counts (and bootstrap);
        or {"kind", "method", "seed", "skipped"} when a class is missing on one side.
    """
    times = default_times() if times is None else np.asarray(times, float)
    segs = [s for s in segments if s.task_kind == kind]
    train, validation = split(segs, kind, method, seed)
    labels = np.array([s.label for s in validation])
    if len(set(labels.tolist())) < 2 or len({s.label for s in train}) < 2:
        return {"kind": kind, "method": method, "seed": seed, "skipped": "a class is missing on one side"}
    names, scores = [], []
    for spec in specs:
        model = make_classifier(spec, seed, default_mode).fit(train)
        names.append(spec_name(spec))
        scores.append(score_matrix(model, validation, times))
    es = evaluation_set(names, scores, validation, times)
    idx = np.arange(len(validation))
    out = {
        "kind": kind,
        "method": method,
        "seed": seed,
        "init_seed": seed,
        "names": names,
        "keys": [list(k) for k in es.keys()],
        "point": es.figures(idx).tolist(),
        "curves": curves(es),
        "times": times.tolist(),
        "n_train": len(train),
        "n_validation": len(validation),
        "n_pos": int((labels == 1).sum()),
        "n_neg": int((labels == -1).sum()),
        "survival_active": active_mask(es.lengths, times).mean(axis=0).tolist(),
    }
    if n_boot:
        out["bootstrap"] = {"B": int(n_boot), "seed": int(boot_seed), "rows": bootstrap_set(es, n_boot, boot_seed)}
    return out


def mean_interval(
    values: np.ndarray, confidence: float = 0.95
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Return the mean and its t-interval per column, over the finite repeats.

    Parameters
    ----------
    values : numpy.ndarray
        Shape (repeats, figures).
    confidence : float, optional
        Confidence level; default 0.95.

    Returns
    -------
    mean, lo, hi, n : numpy.ndarray
        Per column; lo = hi = mean with one repeat, NaN with none; n = finite repeats.
    """
    from scipy import stats  # lazy: not at server start-up

    v = np.asarray(values, float)
    ok = np.isfinite(v)
    n = ok.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(n > 0, np.nansum(np.where(ok, v, 0), axis=0) / np.maximum(n, 1), np.nan)
        sd = np.sqrt(np.nansum(np.where(ok, (v - mean) ** 2, 0), axis=0) / np.maximum(n - 1, 1))
        half = np.where(
            n > 1, stats.t.ppf(0.5 + confidence / 2, np.maximum(n - 1, 1)) * sd / np.sqrt(np.maximum(n, 1)), 0.0
        )
    return mean, mean - half, mean + half, n


def aggregate(results: list[dict]) -> dict:
    """Return the mean and 95 % interval over the repeats of one (kind, method).

    Parameters
    ----------
    results : list of dict
        `run_repeat` outputs (skipped repeats are listed, not averaged).

    Returns
    -------
    dict
        n_repeats, seeds, rows (the shape models.evaluation.compare reads, with n), curves
        {classifier: {curve: {"mean", "lo", "hi"}}}, names, times, skipped.
    """
    done = [r for r in results if "point" in r]
    if not done:
        return {"n_repeats": 0, "rows": [], "curves": {}}
    keys = [tuple(k) for k in done[0]["keys"]]
    mean, lo, hi, n = mean_interval(np.array([r["point"] for r in done]))
    f = lambda x: None if not np.isfinite(x) else float(x)  # noqa: E731
    rows = [
        {"who": w, "figure": fig, "at": at, "value": f(m), "lo": f(a), "hi": f(b), "n": int(k)}
        for (w, fig, at), m, a, b, k in zip(keys, mean, lo, hi, n)
    ]
    cur: dict[str, dict] = {}
    for name in done[0]["curves"]:
        cur[name] = {}
        for c in done[0]["curves"][name]:
            m, a, b, _ = mean_interval(np.array([np.asarray(r["curves"][name][c], float).ravel() for r in done]))
            shape = np.asarray(done[0]["curves"][name][c]).shape
            cur[name][c] = {k: np.round(v.reshape(shape), 6).tolist() for k, v in (("mean", m), ("lo", a), ("hi", b))}
    return {
        "n_repeats": len(done),
        "seeds": [r["seed"] for r in done],
        "rows": rows,
        "curves": cur,
        "names": done[0]["names"],
        "times": done[0]["times"],
        "skipped": [r["seed"] for r in results if "point" not in r],
    }

"""A fitted scikit-learn HistGradientBoostingClassifier (binary, numeric features) as plain arrays, and its
raw score (log-odds) from them with numba.

Why not `decision_function`: one call costs ~50–100 µs of Python and validation overhead, the live servo
step's whole budget, and a fitted estimator can only be stored by pickling it, which models/base.py
refuses.  The arrays are the nodes of `est._predictors` (scikit-learn's own TreePredictor records:
feature_idx, num_threshold, missing_go_to_left, left, right, is_leaf, value), all trees' nodes laid end to
end with the children re-based; `raw_score` walks them the way scikit-learn's `_predict_one_from_raw_data`
does (x ≤ threshold → left, NaN → the missing side) and adds the leaves to the baseline in the same
order, so it equals `decision_function` to the last bit (tests/unit/test_prefix_boost.py).  `_predictors`
is a private attribute of scikit-learn 1.9.1 (pinned); the test fails loudly should it change.
"""

from __future__ import annotations

import numpy as np
from numba import njit

TREE_ARRAYS = ("feature", "threshold", "left", "right", "leaf", "missing_left", "value", "roots", "baseline")


def flatten(est) -> dict[str, np.ndarray]:
    """Return the trees of a fitted binary HistGradientBoostingClassifier as arrays (TREE_ARRAYS).

    Parameters
    ----------
    est : sklearn.ensemble.HistGradientBoostingClassifier
        Fitted on numeric features, two classes.

    Returns
    -------
    dict of str to numpy.ndarray

    Raises
    ------
    ValueError
        For a multi-class model or categorical splits (not used here).
    """
    if est.n_trees_per_iteration_ != 1:
        raise ValueError("est: only a binary classifier (one tree per iteration) is supported")
    nodes = [pred[0].nodes for pred in est._predictors]
    if any(n["is_categorical"].any() for n in nodes):
        raise ValueError("est: categorical splits are not supported")
    sizes = np.array([len(n) for n in nodes], dtype=np.int64)
    roots = np.r_[0, np.cumsum(sizes)[:-1]].astype(np.int64)
    cat = np.concatenate(nodes) if nodes else np.zeros(0, dtype=np.dtype([]))
    offset = np.repeat(roots, sizes)
    return {
        "feature": np.asarray(cat["feature_idx"], np.int64) if nodes else np.zeros(0, np.int64),
        "threshold": np.asarray(cat["num_threshold"], np.float64) if nodes else np.zeros(0),
        "left": (np.asarray(cat["left"], np.int64) + offset) if nodes else np.zeros(0, np.int64),
        "right": (np.asarray(cat["right"], np.int64) + offset) if nodes else np.zeros(0, np.int64),
        "leaf": np.asarray(cat["is_leaf"], np.int8) if nodes else np.zeros(0, np.int8),
        "missing_left": np.asarray(cat["missing_go_to_left"], np.int8) if nodes else np.zeros(0, np.int8),
        "value": np.asarray(cat["value"], np.float64) if nodes else np.zeros(0),
        "roots": roots,
        "baseline": np.asarray(est._baseline_prediction, np.float64).reshape(-1)[:1],
    }


@njit(cache=True)
def _one(x, feature, threshold, left, right, leaf, missing_left, value, roots, baseline):
    acc = baseline[0]
    for r in range(roots.shape[0]):
        i = roots[r]
        while not leaf[i]:
            v = x[feature[i]]
            if np.isnan(v):
                i = left[i] if missing_left[i] else right[i]
            elif v <= threshold[i]:
                i = left[i]
            else:
                i = right[i]
        acc += value[i]
    return acc


@njit(cache=True)
def _many(X, feature, threshold, left, right, leaf, missing_left, value, roots, baseline):
    out = np.empty(X.shape[0])
    for k in range(X.shape[0]):
        out[k] = _one(X[k], feature, threshold, left, right, leaf, missing_left, value, roots, baseline)
    return out


def raw_score(trees: dict[str, np.ndarray], X: np.ndarray) -> np.ndarray:
    """Return the log-odds of class 1 for each row of X (= `decision_function` of the flattened model).

    Parameters
    ----------
    trees : dict of str to numpy.ndarray
        From `flatten`.
    X : numpy.ndarray
        Shape (n, n_features) or (n_features,), float64.

    Returns
    -------
    numpy.ndarray
        Shape (n,).
    """
    X2 = np.ascontiguousarray(np.atleast_2d(X), dtype=np.float64)
    return _many(X2, *(trees[k] for k in TREE_ARRAYS))


def raw_score_one(trees_tuple: tuple, x: np.ndarray) -> float:
    """The log-odds of one feature vector; `trees_tuple` = tuple(trees[k] for k in TREE_ARRAYS) (the live path)."""
    return float(_one(x, *trees_tuple))

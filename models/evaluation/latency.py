"""Detection latency as a time-to-event figure: Kaplan–Meier over the contacts that end undetected.

An intentional contact is either flagged at a grid time (an event, its latency) or ends — or outlives the
grid — without being flagged (right-censored at the last time it was in contact and could have been
flagged).  The Kaplan–Meier estimate Ŝ(t) of "not yet detected at t" uses every contact: a short contact
that ended undetected counts as at risk until it ended, not as "never" (which would censor a whole figure
into one value).  The figures, all within [0, cap]:

    median   the first time with Ŝ(t) ≤ ½ (the cap when Ŝ stays above ½ up to the cap)
    rmst     the restricted mean latency ∫₀^cap Ŝ(t) dt, the area under Ŝ up to the cap

Detections happen on the evaluation grid, so Ŝ is a step function on the grid's times; `km_survival`
computes it for every Sp level of a bootstrap draw at once and is held equal to scipy.stats.ecdf (the
field's product-limit estimator on scipy.stats.CensoredData) in the tests.
"""

from __future__ import annotations

import numpy as np


def km_survival(latency: np.ndarray, observed: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Return the Kaplan–Meier survival Ŝ at every grid time, for several detection rules at once.

    Events happen only at grid times (a contact is flagged at a grid time), so the product-limit estimate
    Ŝ(τ_j) = Π_{i ≤ j} (1 − d_i / n_i) is evaluated on the grid: d_i contacts flagged at τ_i, n_i contacts
    still at risk then (flagged at or after τ_i, or observed undetected until at least τ_i — a contact
    censored at τ_i is at risk at τ_i, as in scipy.stats.ecdf).  Hand-written because the bootstrap needs it
    for every Sp level of every draw at once; equal to scipy.stats.ecdf (tests/unit/test_heldout.py).

    Parameters
    ----------
    latency : numpy.ndarray
        Shape (L, n) or (n,): detection time (s) of each contact under each of L rules, inf = never.
        Finite values must be grid times.
    observed : numpy.ndarray
        Shape (n,): the time (s) up to which a contact could be flagged (its end, within the grid).
    times : numpy.ndarray
        Shape (n_t,), increasing grid times (s).

    Returns
    -------
    numpy.ndarray
        Shape (L, n_t) (or (n_t,)): Ŝ just after each grid time; NaN without contacts.
    """
    lat = np.atleast_2d(np.asarray(latency, float))
    times = np.asarray(times, float)
    L, n = lat.shape
    if n == 0:
        out = np.full((L, len(times)), np.nan)
        return out if np.ndim(latency) == 2 else out[0]
    ev = np.isfinite(lat)
    obs = np.where(ev, lat, np.asarray(observed, float)[None, :])  # (L, n)
    at_risk = (obs[:, :, None] >= times[None, None, :] - 1e-9).sum(axis=1)  # (L, n_t)
    col = np.searchsorted(times, np.where(ev, lat, np.inf) - 1e-9)  # event column (n_t = none)
    d = np.zeros((L, len(times) + 1))
    for i in range(L):
        d[i] = np.bincount(col[i], minlength=len(times) + 1)
    d = d[:, : len(times)]
    with np.errstate(invalid="ignore", divide="ignore"):
        step = np.where(at_risk > 0, 1.0 - d / np.maximum(at_risk, 1), 1.0)
    surv = np.cumprod(step, axis=1)
    return surv if np.ndim(latency) == 2 else surv[0]


def km_median(surv: np.ndarray, times: np.ndarray, cap: float) -> np.ndarray:
    """Return the Kaplan–Meier median: the first grid time with Ŝ ≤ ½, else `cap` (NaN stays NaN).

    Parameters
    ----------
    surv : numpy.ndarray
        Shape (L, n_t), from `km_survival`.
    times : numpy.ndarray
        Shape (n_t,), grid times (s).
    cap : float
        Upper end of the figure's range (s).

    Returns
    -------
    numpy.ndarray
        Shape (L,), median latency in [0, cap].
    """
    surv = np.atleast_2d(surv)
    hit = surv <= 0.5 + 1e-12
    med = np.where(hit.any(axis=1), np.asarray(times, float)[hit.argmax(axis=1)], cap)
    return np.where(np.isnan(surv[:, 0]), np.nan, med)


def km_rmst(surv: np.ndarray, times: np.ndarray, cap: float) -> np.ndarray:
    """Return the restricted mean latency ∫₀^cap Ŝ(t) dt (Ŝ = 1 before the first grid time, a step after).

    Parameters
    ----------
    surv : numpy.ndarray
        Shape (L, n_t), from `km_survival`.
    times : numpy.ndarray
        Shape (n_t,), grid times (s), the last one ≤ cap.
    cap : float
        Upper limit of the integral (s).

    Returns
    -------
    numpy.ndarray
        Shape (L,), in [0, cap].
    """
    surv = np.atleast_2d(surv)
    t = np.asarray(times, float)
    widths = np.diff(np.r_[t, cap])
    return t[0] + (surv * widths[None, :]).sum(axis=1)

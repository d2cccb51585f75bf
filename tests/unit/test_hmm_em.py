"""The HMM's EM (models/hmm_em.py): the cheap posterior normalisation is scipy's bit for bit, a fit gives
stock hmmlearn's parameters exactly, and a fit whose restarts run in a process pool gives the serial fit's
parameters exactly (issue 31: parallel training keeps the fitted models identical for a given seed)."""

from __future__ import annotations

import multiprocessing as mp
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest
from hmmlearn.hmm import GaussianHMM
from scipy.special import logsumexp

import models.hmm_em as hmm_em
from models.hmm import HMMClassifier
from tests.unit.synthetic_segments import synthetic_segments

SMALL = dict(n_states=4, n_restarts=3, max_buffers=80)


def _same(a: HMMClassifier, b: HMMClassifier) -> None:
    for cls in ("int", "unint"):
        for x, y in zip(a.arrays_[cls], b.arrays_[cls], strict=True):
            assert x.dtype == y.dtype and np.array_equal(x, y), cls  # bit for bit, not approximately
    assert a.metadata == b.metadata


def _arrays(rng: np.random.Generator, n: int):
    """Random (rows, states) arrays like an HMM's log posteriors, with the cases scipy treats apart."""
    for k in range(n):
        a = rng.normal(size=(int(rng.integers(1, 60)), int(rng.integers(2, 12)))) * rng.choice([1.0, 30.0, 700.0])
        a[rng.random(a.shape) < 0.15] = -np.inf  # emptied states
        if k % 7 == 0:
            a[0] = -np.inf  # a row with no mass
        if k % 5 == 0:
            a[:, 1] = a[:, 0]  # ties with the row maximum
        if k % 11 == 0:
            a[-1, -1] = np.nan
        if k % 13 == 0:
            a[0, 0] = np.inf
        yield a


def test_logsumexp_rows_is_scipys_bit_for_bit():
    rng = np.random.default_rng(31)
    for a in _arrays(rng, 600):
        want = logsumexp(a, axis=1, keepdims=True)
        got = hmm_em.logsumexp_rows(a)
        assert got.shape == want.shape and np.array_equal(got, want, equal_nan=True), a


def test_a_fit_gives_stock_hmmlearns_parameters(monkeypatch):
    segs = synthetic_segments(10, seed=5)
    fast = hmm_em._GaussianHMM
    ours = HMMClassifier(**SMALL, seed=2).fit(segs)
    monkeypatch.setattr(hmm_em, "_GaussianHMM", GaussianHMM)  # hmmlearn's own posterior normalisation
    stock = HMMClassifier(**SMALL, seed=2).fit(segs)
    assert type(stock.models_["int"]) is GaussianHMM and type(ours.models_["int"]) is fast
    _same(ours, stock)


@pytest.fixture(scope="module")
def pool():
    with ProcessPoolExecutor(2, mp_context=mp.get_context("spawn")) as ex:
        yield ex


@pytest.mark.slow  # a spawned pool of 2
def test_restarts_in_a_process_pool_give_the_serial_fit(pool):
    segs = synthetic_segments(12, seed=8)
    serial = HMMClassifier(**SMALL, seed=4).fit(segs)
    parallel = HMMClassifier(**SMALL, seed=4).fit(segs, executor=pool)
    _same(serial, parallel)
    other = HMMClassifier(**SMALL, seed=5).fit(segs, executor=pool)  # the comparison can fail: a seed matters
    assert not np.array_equal(other.arrays_["int"][2], serial.arrays_["int"][2])


@pytest.mark.slow  # a spawned pool of 2
def test_state_counts_by_bic_in_a_process_pool_give_the_serial_choice(pool):
    segs = synthetic_segments(6, seed=7)
    params = dict(n_states="bic", bic_candidates=[2, 3], n_restarts=2, max_buffers=40)
    serial = HMMClassifier(**params).fit(segs)
    parallel = HMMClassifier(**params).fit(segs, executor=pool)
    _same(serial, parallel)


@pytest.mark.slow  # a spawned pool of 2
def test_a_degenerate_class_fails_the_same_way_with_a_pool(pool):
    flat = synthetic_segments(4, seed=1)
    for s in flat:
        s.force = np.full_like(s.force, np.nan)  # every EM restart degenerates
    with pytest.raises((RuntimeError, ValueError)) as serial:
        HMMClassifier(**SMALL).fit(flat)
    with pytest.raises(type(serial.value), match=str(serial.value)[:20]):
        HMMClassifier(**SMALL).fit(flat, executor=pool)

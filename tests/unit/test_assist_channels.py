"""The assist's channel storage (models/replay.py AdaptiveAssist): rows fill chunks of CHUNK_SAMPLES; with
keep=False an endless stream holds one chunk whatever its length (memory traced), and the chunks handed to
the sink are, end to end, exactly the channels a keeping assist and the offline replay give."""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

from device.adaptation import YieldPolicy
from device.contract import CHUNK_SAMPLES, COL, N_CHANNELS
from models.baseline import ForceBaseline
from models.online import OnlineScorer
from models.replay import CHANNELS, AdaptiveAssist, replay
from tests.unit.synthetic_segments import synthetic_segments

MODEL = ForceBaseline().fit(synthetic_segments(3))
GAMMA = 0.5


def pushes(n: int) -> np.ndarray:
    """Rows of a stream pushing 1.2 N into the constraint for 120 ms, then 0 for 130 ms, again and again."""
    rows = np.zeros((n, N_CHANNELS))
    k = np.arange(n)
    contact = (k % 250) < 120
    rows[:, COL["t_sim"]] = k * 1e-3
    rows[:, COL["fx"]] = np.where(contact, 1.2, 0.0)
    rows[:, COL["penetration"]] = np.where(contact, 1e-3, -1e-3)
    rows[:, COL["element"]] = -1
    return rows


def feed(assist: AdaptiveAssist, rows: np.ndarray, every: int = 0, seen: list | None = None) -> None:
    for k, row in enumerate(rows.tolist()):
        assist.scale(row[COL["t_sim"]], -1, row[COL["penetration"]])
        assist.observe(row)
        if every and k % every == 0 and seen is not None:
            seen.append(assist.held())


def bounded(sink=None) -> AdaptiveAssist:
    return AdaptiveAssist(OnlineScorer(MODEL, GAMMA, keep=False), YieldPolicy(), scaled=False, sink=sink, keep=False)


def test_sink_chunks_of_a_bounded_assist_are_the_replays_channels():
    rows = pushes(3 * CHUNK_SAMPLES + 17)
    chunks = []
    assist = bounded(chunks.append)
    seen = []
    feed(assist, rows, every=10, seen=seen)
    assert max(seen) <= CHUNK_SAMPLES and len(chunks) == 3 and assist.held() == 17
    assist.flush()
    assert assist.held() == 0 and [len(c["score"]) for c in chunks] == [CHUNK_SAMPLES] * 3 + [17]
    offline = replay(rows, MODEL, YieldPolicy(), GAMMA)
    assert offline["decision"].any() and offline["scale"].min() < 1.0  # the stream really yields
    for name in CHANNELS:
        got = np.concatenate([c[name] for c in chunks])
        assert got.dtype == offline[name].dtype, name
        assert np.array_equal(got, offline[name], equal_nan=True), name


@pytest.mark.parametrize("chunk", [1, 7, CHUNK_SAMPLES])
def test_a_keeping_assist_gives_the_same_channels_whatever_its_chunk(chunk):
    rows = pushes(860)  # ends inside a push, its score finite
    sunk = []
    assist = AdaptiveAssist(
        OnlineScorer(MODEL, GAMMA), YieldPolicy(), scaled=False, sink=sunk.append, chunk_samples=chunk
    )
    feed(assist, rows)
    live = assist.channels()
    assert assist.held() == 860 and assist.latest() == tuple(
        float(live[k][-1]) for k in ("score", "decision", "scale", "p")
    )
    assist.flush()
    offline = replay(rows, MODEL, YieldPolicy(), GAMMA)
    for name in CHANNELS:
        assert np.array_equal(live[name], offline[name], equal_nan=True), name
        assert np.array_equal(np.concatenate([c[name] for c in sunk]), live[name], equal_nan=True), name
    assert assist.scorer.tracker.segments() == [(0, 120), (250, 370), (500, 620), (750, 860)]


def test_an_endless_stream_holds_one_chunk_of_memory():
    """60 000 rows through a bounded assist: the memory it holds after 20 000 rows does not grow by the next
    40 000 (a list per channel, or kept chunks, would grow by ≥ 40 000 × 5 × 8 B = 1.6 MB)."""
    rows = pushes(60_000)
    n = [0]
    assist = bounded(lambda c: n.__setitem__(0, n[0] + len(c["score"])))
    feed(assist, rows[:2000])  # warm: first allocations of the scorer, the policy and numpy
    tracemalloc.start()
    try:
        feed(assist, rows[2000:20_000])
        before = tracemalloc.get_traced_memory()[0]
        feed(assist, rows[20_000:])
        grown = tracemalloc.get_traced_memory()[0] - before
    finally:
        tracemalloc.stop()
    assert n[0] + assist.held() == 60_000 and assist.held() < CHUNK_SAMPLES
    assert assist.scorer.tracker.n_closed == 240 and assist.scorer.tracker.closed == []
    assert grown < 64_000, grown


def test_a_chunk_below_one_sample_is_refused():
    with pytest.raises(ValueError, match="chunk_samples"):
        AdaptiveAssist(OnlineScorer(MODEL, GAMMA), YieldPolicy(), chunk_samples=0)

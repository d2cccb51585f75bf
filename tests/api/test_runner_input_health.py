"""Input health (backend/runner/input_health.py) without a server: hold through gaps, bounded speed,
the quality record and its flags, against hand-computed expectations."""

import math

import numpy as np
import pytest

from backend.runner.input_health import JUMP_M, GuardedHand, flags_of, percentile


class Feed:
    """An inner hand whose sample and sequence number the test sets."""

    def __init__(self, x=0.0, y=-0.03):
        self.x, self.y, self.seq = x, y, 0

    def send(self, x, y):
        self.x, self.y, self.seq = x, y, self.seq + 1

    def hand(self, t, state):
        return self.x, self.y, 0


def run(guard, feed, t0, t1, every=None, path=None, dt=1e-3):
    """Step the guard from t0 to t1 (s); every `every` s the feed sends path(t)."""
    out = []
    n0, n1 = round(t0 / dt), round(t1 / dt)
    for k in range(n0, n1):
        t = k * dt
        if every and k % round(every / dt) == 0:
            feed.send(*path(t))
        out.append((t, *guard.hand(t, None)[:2]))
    return np.array(out)


def test_steady_100_hz_input_passes_through_unchanged_and_is_not_flagged():
    feed = Feed()
    g = GuardedHand(feed, gap_s=0.1, v_max=0.5, start=(0.0, -0.03))
    path = lambda t: (0.01 * math.sin(t), -0.03)  # 10 mm/s at most  # noqa: E731
    a = run(g, feed, 0.0, 3.0, every=0.01, path=path)
    sent = np.array([path((k // 10) * 10 * 1e-3)[0] for k in range(len(a))])  # the latest sample sent
    assert np.allclose(a[:, 1], sent, atol=1e-12)  # zero-order hold of the feed
    rec = g.record(3.0, {"samples": 3000, "misses": 0, "lag_max": 0.002, "lag_p99": 0.001})
    assert rec["input"]["rate_median_hz"] == 100 and rec["input"]["rate_p5_hz"] == 100
    assert rec["input"]["longest_gap_s"] == pytest.approx(0.01, abs=1e-9)
    assert rec["input"]["holds"] == rec["input"]["jumps"] == 0 and rec["flags"] == []
    assert rec["loop"]["lag_max"] == 0.002


def test_a_5_s_gap_then_an_80_mm_jump_holds_then_moves_at_the_bounded_speed():
    feed = Feed()
    v_max, dt = 0.5, 1e-3
    g = GuardedHand(feed, gap_s=0.1, v_max=v_max, start=(-0.04, -0.03))
    run(g, feed, 0.0, 1.0, every=0.01, path=lambda t: (-0.04, -0.03))
    # the pointer goes silent for 5 s, meanwhile the stale inner sample changes (a late frame): held
    b = run(g, feed, 1.0, 6.0)
    feed.x = 0.0
    b2 = run(g, feed, 6.0, 6.0 + 0.2)
    assert np.all(b[:, 1] == -0.04) and np.all(b2[:, 1] == -0.04)  # held: no update for > 0.1 s
    c = run(g, feed, 6.2, 7.0, every=0.01, path=lambda t: (0.04, -0.03))  # resumes 80 mm away
    steps = np.abs(np.diff(np.concatenate([[-0.04], c[:, 1]])))
    assert steps.max() <= v_max * dt + 1e-12  # never faster than v_max
    arrive = c[np.argmax(c[:, 1] >= 0.04 - 1e-12), 0]
    assert arrive - 6.2 == pytest.approx(0.08 / v_max, abs=2e-3)  # 160 ms for 80 mm at 0.5 m/s
    rec = g.record(7.0)
    holds = [e for e in rec["events"] if e["kind"] == "hold"]
    jumps = [e for e in rec["events"] if e["kind"] == "rate_limit"]
    assert len(holds) == 1 and holds[0]["t"] == pytest.approx(0.99 + 0.1, abs=2e-3)
    assert holds[0]["duration"] == pytest.approx(6.2 - 1.09, abs=2e-3)  # last update 0.99 s, gap 0.1 s
    assert len(jumps) == 1 and jumps[0]["distance"] == pytest.approx(0.08, abs=1e-3)
    assert rec["input"]["longest_gap_s"] == pytest.approx(6.2 - 0.99, abs=2e-3)
    assert set(rec["flags"]) >= {"input_gap", "jump"}
    # the seconds of silence count as 0 updates/s: the p5 rate flags the trial too
    assert rec["input"]["rate_p5_hz"] == 0 and "low_rate" in rec["flags"]
    assert rec["input"]["rate_median_hz"] == pytest.approx(percentile([100, 0, 0, 0, 0, 0, 80], 50))


def test_small_fast_moves_are_limited_but_not_counted_as_jumps():
    feed = Feed()
    g = GuardedHand(feed, gap_s=0.1, v_max=0.5, start=(0.0, -0.03))
    run(g, feed, 0.0, 1.0, every=0.01, path=lambda t: (0.0, -0.03))
    run(g, feed, 1.0, 1.2, every=0.01, path=lambda t: (0.5 * JUMP_M, -0.03))  # a 2.5 mm step
    rec = g.record(1.2)
    assert rec["input"]["jumps"] == 0 and "jump" not in rec["flags"]


def test_percentile_matches_numpy_and_flags_follow_the_rules():
    rng = np.random.default_rng(3)
    for n in (1, 2, 7, 50):
        v = list(rng.integers(0, 200, n).astype(float))
        for q in (5, 50, 95):
            assert percentile(v, q) == pytest.approx(np.percentile(v, q))
    base = {"input": {"holds": 0, "jumps": 0, "rate_p5_hz": 60.0}, "loop": {"lag_max": 0.003}, "reconnects": 0}
    assert flags_of(base) == []
    assert flags_of({**base, "loop": {"lag_max": 0.06}}) == ["loop_lag"]
    assert flags_of({**base, "reconnects": 1}) == ["reconnect"]
    assert flags_of({**base, "input": {"holds": 0, "jumps": 0, "rate_p5_hz": 12.0}}) == ["low_rate"]
    with pytest.raises(ValueError, match="gap_s"):
        GuardedHand(Feed(), gap_s=0.0)

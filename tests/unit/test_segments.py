import numpy as np
import pytest

from models.segments import (
    Segment,
    channel_index,
    channel_names,
    force_modulus,
    majority_intent,
    penetration_peaks,
    segment_force,
    segments_from_trial,
)


def bursts(*spec):
    """spec: alternating (zeros, ones) run lengths, starting with zeros."""
    out = []
    for i, n in enumerate(spec):
        out += [0.0 if i % 2 == 0 else 1.0] * n
    return np.array(out)


def test_gap_of_49_zeros_merges_runs():
    f = bursts(100, 30, 49, 20, 100)
    assert segment_force(f) == [(100, 199)]


def test_gap_of_51_zeros_splits_runs():
    f = bursts(100, 30, 51, 20, 100)
    assert segment_force(f) == [(100, 130), (181, 201)]


def test_gap_of_exactly_50_zeros_splits_runs():
    # a segment starts after ≥ 50 ms of zeros
    assert segment_force(bursts(10, 5, 50, 5, 10)) == [(10, 15), (65, 70)]


def test_runs_touching_the_trial_edges_and_empty_signal():
    assert segment_force(np.array([1.0, 1.0, 0.0, 0.0, 1.0]), gap=3) == [(0, 5)]
    assert segment_force(np.array([1.0, 0.0, 0.0, 0.0, 1.0]), gap=3) == [(0, 1), (4, 5)]
    assert segment_force(np.zeros(100)) == []
    with pytest.raises(ValueError, match="gap"):
        segment_force(np.ones(3), gap=0)


def make_trial(n=1000):
    idx = channel_index()
    s = np.zeros((n, len(channel_names())))
    s[:, idx["t_sim"]] = np.arange(n) / 1000.0
    return s, idx


def test_segments_from_trial_uses_constraint_force_only():
    s, idx = make_trial()
    # constraint force: 3-4-5 triangle → f̄ = 5 on [200, 300)
    s[200:300, idx["fx"]] = 3.0
    s[200:300, idx["fy"]] = -4.0
    s[200:300, idx["fz"]] = 7.0  # z is not part of f̄ (Eq. 2.71)
    s[200:300, idx["penetration"]] = np.linspace(0, 1e-3, 100)
    s[200:300, idx["intent"]] = 1
    s[200:300, idx["x"]] = 0.01
    # boundary spring on [500, 700): never a segment
    s[500:700, idx["fbx"]] = 2.0
    segs = segments_from_trial(s, {"trial_id": 7, "task_kind": "path", "subject": "S01"})
    assert len(segs) == 1
    seg = segs[0]
    assert (seg.start, seg.end, seg.trial_id, seg.subject, seg.task_kind) == (200, 300, 7, "S01", "path")
    assert seg.t_start == pytest.approx(0.2) and seg.t_end == pytest.approx(0.299)
    np.testing.assert_allclose(seg.force, 5.0)
    assert seg.penetration[-1] == pytest.approx(1e-3)
    assert seg.tip.shape == (100, 2) and np.all(seg.tip[:, 0] == 0.01)
    assert seg.truth == 1 and seg.key == "7:200"
    np.testing.assert_allclose(force_modulus(s)[250], 5.0)


def test_segments_from_trial_rejects_bad_input():
    s, _ = make_trial(10)
    with pytest.raises(ValueError, match="samples"):
        segments_from_trial(s[:, :5], {"task_kind": "path"})
    with pytest.raises(ValueError, match="task_kind"):
        segments_from_trial(s, {"task_kind": "circle"})


def test_majority_intent():
    assert majority_intent(np.array([1, 1, -1])) == 1
    assert majority_intent(np.array([-1, -1, 0, 1])) == -1
    assert majority_intent(np.zeros(5)) is None


def seg_with(pen, label):
    n = len(pen)
    return Segment(1, "S", "path", 0, n, 0.0, n / 1000, np.ones(n), np.asarray(pen, float), label, None)


def test_penetration_peaks_over_intentional_segments_only():
    a = np.zeros(1000)
    a[300] = 2e-3  # peak 2 mm at 0.300 s
    b = np.zeros(2000)
    b[1100] = 1e-3  # peak 1 mm at 1.100 s
    c = np.zeros(500)
    c[10] = 9e-3  # unintentional: ignored
    app, atp = penetration_peaks([seg_with(a, 1), seg_with(b, 1), seg_with(c, -1)])
    assert app == pytest.approx(1.5e-3)
    assert atp == pytest.approx(0.7)
    assert np.isnan(penetration_peaks([seg_with(c, -1)])[0])

"""The running features of a contact (models/prefix_features.py) against a direct numpy computation on each
prefix, the live stream against the offline pass, and the device signals against their definition."""

import math

import numpy as np
import pytest

from device.contract import COL, N_CHANNELS
from models.device_signals import DEVICE_SIGNALS, signals_of_rows
from models.prefix_features import ALL_FEATURES, BINS_PER_OCTAVE, F0, PrefixStream, features_at, share_bin
from models.segments import Segment


def _segment(n: int, seed: int) -> Segment:
    rng = np.random.default_rng(seed)
    t = np.arange(n) / 1000.0
    force = np.abs(1.5 * np.sin(3 * t) + 0.05 * rng.standard_normal(n))
    force[n // 3 : n // 3 + 30] = 0.0  # a short gap, as merged segments have
    pen = 0.003 * np.sin(2 * t) + 1e-4 * rng.standard_normal(n)
    dev = rng.normal(size=(n, 4))
    return Segment(1, "S00", "path", 0, n, 0.0, (n - 1) / 1000, force, pen, label=1, device=dev)


def _reference(seg: Segment, n: int) -> dict:
    """Every feature of the prefix of length n, straight from its definition."""
    f, p, d = seg.force[:n], seg.penetration[:n], seg.device[:n]
    T = 1e-3
    slope = (f[-1] - f[-51]) / 0.05 if n > 50 else ((f[-1] - f[0]) / ((n - 1) * T) if n > 1 else 0.0)
    rate = (p[-1] - p[-11]) / 0.01 if n > 10 else ((p[-1] - p[0]) / ((n - 1) * T) if n > 1 else 0.0)
    bins = np.array([math.floor(BINS_PER_OCTAVE * math.log2(x / F0)) if x > 0 else -(10**6) for x in f])
    bins = np.where(bins > -(10**6), np.clip(bins, 0, 20 * BINS_PER_OCTAVE - 1), bins)
    share = np.mean((bins >= 0) & (bins > bins.max() - BINS_PER_OCTAVE))
    return {
        "f_now": f[-1],
        "f_mean": f.mean(),
        "f_max": f.max(),
        "f_sd": f.std(),
        "f_slope50": slope,
        "f_last100": f[-100:].mean(),
        "t": n / 1000,
        "log_t": math.log(n / 1000),
        "f_share_half": share,
        "pen_now": p[-1],
        "pen_max": p.max(),
        "pen_rate10": rate,
        "speed_now": d[-1, 0],
        "v_normal_now": d[-1, 1],
        "v_normal_last100": d[-100:, 1].mean(),
        "v_tangential_now": d[-1, 2],
        "v_tangential_mean": d[:, 2].mean(),
        "force_cos_now": d[-1, 3],
        "force_cos_mean": d[:, 3].mean(),
    }


def test_features_equal_their_definition_on_every_prefix_kind():
    seg = _segment(1500, 0)
    lengths = np.array([1, 2, 10, 11, 12, 50, 51, 52, 99, 100, 101, 128, 129, 500, 530, 1500])
    got = features_at(seg, lengths[::-1], device=True)[::-1]  # any order
    for row, n in zip(got, lengths):
        ref = _reference(seg, int(n))
        np.testing.assert_allclose(row, [ref[k] for k in ALL_FEATURES], rtol=1e-9, atol=1e-12, err_msg=f"n={n}")


def test_share_above_half_is_the_log_grid_reading_of_the_exact_share():
    """Within one bin (2^(1/32) ≈ 2.2 %) of the threshold the grid may differ from f > max/2, nowhere else."""
    rng = np.random.default_rng(3)
    f = rng.uniform(0.01, 3.0, 4000)
    seg = Segment(1, "S", "path", 0, len(f), 0, 1, f, np.zeros_like(f), device=np.zeros((len(f), 4)))
    share = features_at(seg, np.array([len(f)]), device=False)[0, ALL_FEATURES.index("f_share_half")]
    m = f.max()
    lo, hi = np.mean(f > m / 2 * 2 ** (1 / 32)), np.mean(f > m / 2 / 2 ** (1 / 32))
    assert lo <= share <= hi and hi - lo < 0.03
    assert share_bin(F0) == 0 and share_bin(2 * F0) == BINS_PER_OCTAVE and share_bin(0.0) == -1


def test_the_live_stream_equals_the_offline_pass_bit_for_bit():
    seg = _segment(900, 1)
    rows = np.zeros((seg.n, N_CHANNELS))
    rng = np.random.default_rng(5)
    for c in ("vx", "vy", "fx", "fy", "x", "y", "xeq_x", "xeq_y"):
        rows[:, COL[c]] = rng.normal(size=seg.n) * 0.01
    rows[:, COL["penetration"]] = seg.penetration
    seg.device = signals_of_rows(rows)  # the cutter's signals of these rows
    stream = PrefixStream(device=True)
    lengths = np.arange(1, seg.n + 1, 7)
    want = features_at(seg, lengths, device=True)
    got = []
    for k, row in enumerate(rows.tolist()):
        stream.push(seg.force[k], seg.penetration[k], row)
        if (k + 1) % 7 == 1:
            got.append(stream.features().copy())
    np.testing.assert_array_equal(np.array(got), want)
    stream.reset()
    with pytest.raises(ValueError, match="no sample"):
        stream.features()
    with pytest.raises(ValueError, match="row"):
        stream.push(1.0, 0.001)


def test_device_signals_follow_their_definition():
    rows = np.zeros((4, N_CHANNELS))
    # guidance-like: tip 3 mm out along +y from its closest point, moving 0.1 m/s out and 0.2 m/s along x
    for k, vals in enumerate(
        [
            dict(vx=0.2, vy=0.1, x=0.0, y=0.003, xeq_x=0.0, xeq_y=0.0, penetration=0.001, fx=-0.5, fy=-1.0),
            dict(vx=0.2, vy=0.1, x=0.0, y=0.003, xeq_x=0.0, xeq_y=0.0, penetration=-0.001, fx=0.0, fy=0.0),
            dict(vx=3.0, vy=4.0, x=0.002, y=0.0, xeq_x=0.0, xeq_y=0.0, penetration=0.002, fx=-2.0, fy=0.0),
            dict(vx=np.nan, vy=0.0, x=0.0, y=0.0, xeq_x=0.0, xeq_y=0.0, penetration=0.0, fx=0.0, fy=0.0),
        ]
    ):
        for c, v in vals.items():
            rows[k, COL[c]] = v
    s = signals_of_rows(rows)
    assert DEVICE_SIGNALS == ("speed", "v_normal", "v_tangential", "force_cos")
    np.testing.assert_allclose(s[0], [math.hypot(0.2, 0.1), 0.1, 0.2, 1.0 / math.hypot(0.5, 1.0)], rtol=1e-12)
    np.testing.assert_allclose(s[1], [math.hypot(0.2, 0.1), 0.0, 0.0, 0.0])  # not in the constraint: no normal
    np.testing.assert_allclose(s[2], [5.0, 3.0, 4.0, 1.0], rtol=1e-12)
    np.testing.assert_array_equal(s[3], [0.0, 0.0, 0.0, 0.0])  # a NaN velocity gives no signal


def test_device_features_refuse_a_segment_without_signals():
    seg = _segment(200, 2)
    seg.device = None
    features_at(seg, np.array([100]), device=False)  # the force set needs none
    with pytest.raises(ValueError, match="device signals"):
        features_at(seg, np.array([100]), device=True)
    with pytest.raises(ValueError, match="lengths"):
        features_at(seg, np.array([0]), device=False)

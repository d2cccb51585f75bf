"""Prefix boosting (models/prefix_boost.py): its arrays score exactly as scikit-learn's own model, causally;
it saves and loads; its live stream inside the OnlineScorer gives the offline scores at the instants."""

import io

import numpy as np
import pytest

from models.base import BaseClassifier
from models.online import OnlineScorer, instant_scores
from models.prefix_boost import PrefixBoost
from models.prefix_features import ALL_FEATURES, FORCE_FEATURES, features_at
from models.registry import create, load
from models.segments import Segment
from tests.unit.synthetic_segments import synthetic_segments


def _with_device(segs):
    rng = np.random.default_rng(11)
    for s in segs:  # the device signals follow the force, plus noise: informative, not identical
        s.device = np.column_stack([s.force * 0.05 + 0.01 * rng.random(s.n), np.gradient(s.penetration) * 1e3,
                                    0.02 * rng.random(s.n), np.clip(1 - 0.1 * rng.random(s.n), 0, 1)])  # fmt: skip
    return segs


@pytest.fixture(scope="module")
def data():
    return _with_device(synthetic_segments(20, seed=5))


@pytest.fixture(scope="module")
def fitted(data):
    return {fs: PrefixBoost(feature_set=fs, max_iter=40, min_samples_leaf=20).fit(data) for fs in ("force", "device")}


def test_the_arrays_score_as_scikit_learn_does_bit_for_bit(fitted, data):
    for fs, m in fitted.items():
        X = np.concatenate([features_at(s, m.training_lengths(s.n), fs == "device") for s in data[:6]])
        want = m.estimator_.decision_function(X[:, m.columns_])
        got = np.concatenate([m.score_over_time(s, m.training_lengths(s.n) / 1000) for s in data[:6]])
        np.testing.assert_array_equal(got, want)
    assert fitted["force"].features == list(FORCE_FEATURES)
    assert len(fitted["device"].features) == len(ALL_FEATURES)
    assert fitted["force"].metadata["feature_set"] == "force" and fitted["force"].metadata["n_rows"] > 0


def test_it_separates_the_classes_it_was_trained_on(fitted, data):
    s_at = {lab: [fitted["force"].score_over_time(s, np.array([0.5]))[0] for s in data if s.label == lab]
            for lab in (1, -1)}  # fmt: skip
    assert np.mean(s_at[1]) > np.mean(s_at[-1])


@pytest.mark.parametrize("fs", ["force", "device"])
def test_score_is_causal(fitted, data, fs):
    m, seg = fitted[fs], data[0]
    times = np.arange(0.035, 0.4, 0.035)
    before = m.score_over_time(seg, times)
    changed = Segment(**{**seg.__dict__, "force": seg.force.copy(), "device": seg.device.copy()})
    changed.force[400:] = 9.0
    changed.penetration = seg.penetration.copy()
    changed.penetration[400:] = 0.02
    changed.device[400:] = 7.0
    np.testing.assert_array_equal(m.score_over_time(changed, times), before)
    later = np.arange(0.42, 1.9, 0.035)  # the change does reach the scores after it
    assert not np.array_equal(m.score_over_time(changed, later), m.score_over_time(seg, later))


@pytest.mark.parametrize("fs", ["force", "device"])
def test_save_load_round_trip_scores_the_same(fitted, data, fs):
    buf = io.BytesIO()
    fitted[fs].save(buf)
    buf.seek(0)
    again = load(buf)
    assert isinstance(again, PrefixBoost) and again.feature_set == fs
    times = np.arange(0.001, 2.0, 0.035)
    for s in data[:5]:
        np.testing.assert_array_equal(again.score_over_time(s, times), fitted[fs].score_over_time(s, times))


def test_parameters_are_checked_by_name():
    with pytest.raises(ValueError, match="feature_set"):
        PrefixBoost(feature_set="hand")
    with pytest.raises(ValueError, match="exclude"):
        PrefixBoost(feature_set="force", exclude=["pen_now"])  # a device feature is not in the force set
    with pytest.raises(ValueError, match="max_iter"):
        PrefixBoost(max_iter=0)
    m = create("pboost", feature_set="device", exclude=["pen_now", "pen_max"])
    assert "pen_now" not in m.features and "pen_rate10" in m.features and isinstance(m, BaseClassifier)


def test_an_excluded_feature_is_never_used(data):
    m = PrefixBoost(feature_set="device", exclude=["f_now", "f_max"], max_iter=20, min_samples_leaf=20).fit(data)
    used = set(m.trees_["feature"][m.trees_["leaf"] == 0].tolist())
    assert used and not used & {ALL_FEATURES.index("f_now"), ALL_FEATURES.index("f_max")}


@pytest.mark.parametrize("fs", ["force", "device"])
def test_the_online_stream_gives_the_offline_scores_at_the_instants(fitted, data, fs):
    """A contact fed row by row through the OnlineScorer scores, at each instant, what score_over_time
    gives its prefix: the stream (O(1) per sample) and the offline pass are the same computation."""
    from device.contract import COL, N_CHANNELS

    m = fitted[fs]
    seg = data[2]
    rows = np.zeros((seg.n + 60, N_CHANNELS))
    rows[: seg.n, COL["fx"]] = seg.force
    rows[: seg.n, COL["penetration"]] = seg.penetration
    scorer = OnlineScorer(m, gamma=0.0)
    if fs == "device":  # the stream recomputes the device signals from the rows: give rows whose signals are seg's
        from models.device_signals import signals_of_rows

        rng = np.random.default_rng(2)
        for c in ("vx", "vy", "fy", "x", "y"):
            rows[: seg.n, COL[c]] = rng.normal(size=seg.n) * 0.01
        seg = Segment(**{**seg.__dict__, "device": signals_of_rows(rows[: seg.n])})
    got = []
    for row in rows.tolist():
        fbar = float(np.hypot(row[COL["fx"]], row[COL["fy"]]))
        _, score, _ = scorer.update(fbar, row[COL["penetration"]], row)
        got.append(score)
    seg = Segment(**{**seg.__dict__, "force": np.hypot(rows[: seg.n, COL["fx"]], rows[: seg.n, COL["fy"]])})
    times, want, scored = instant_scores(m, [seg])
    k = (np.round(times * 1000).astype(int) - 1)[scored[0]]
    np.testing.assert_array_equal(np.array(got)[k], want[0][scored[0]])

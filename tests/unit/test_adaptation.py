"""Adaptation policies (device/adaptation.py) and the intent calibration (models/intent_probability.py):
yield against its closed-form ramp, hard elements never scaled (hypothesis), modulate = 1 − p."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sklearn.isotonic import IsotonicRegression

from device.adaptation import ModulatePolicy, NoAdaptation, YieldPolicy, make_policy
from device.contract import COL, N_CHANNELS
from models.baseline import ForceBaseline
from models.intent_probability import IntentCalibrator, fit_calibrator
from models.online import OnlineScorer, instant_scores
from models.replay import AdaptiveAssist, replay
from tests.unit.synthetic_segments import synthetic_segments


def constructed_trial(f: np.ndarray, element: int = 2) -> np.ndarray:
    """Rows of a fixed-constraint trial whose constraint force along x is `f` (penetration f/300 N/m)."""
    rows = np.zeros((len(f), N_CHANNELS))
    rows[:, COL["t_sim"]] = np.arange(len(f)) / 1000.0
    rows[:, COL["fx"]] = f
    rows[:, COL["penetration"]] = np.where(f > 0, f / 300.0, -1e-3)
    rows[:, COL["element"]] = element
    return rows


def test_yield_follows_the_ramp_after_the_decision_and_is_restored_when_the_segment_ends():
    """A step of 1 N for 400 samples with Γ = 0.5 N (force baseline, period 35): the first instant, sample
    34, decides; from sample 35 the scale is 1 − 0.9·min(1, (k − 34)·1 ms / 100 ms); after the contact the
    tip is back inside (penetration < 0): scale 1 at once, and the segment closes 50 zeros later."""
    f = np.concatenate([np.zeros(20), np.ones(400), np.zeros(80), np.ones(50)])
    model = ForceBaseline().fit(synthetic_segments(3))
    ch = replay(constructed_trial(f), model, YieldPolicy(floor=0.1, ramp=0.1), gamma=0.5)
    k = np.arange(len(f))
    d = 20 + 34  # row of the first decision instant (prefix of 35 samples)
    assert ch["decision"][d] == 1 and not ch["decision"][:d].any()
    expect = np.ones(len(f))
    on = (k > d) & (k < 420)
    expect[on] = 1.0 - 0.9 * np.minimum(1.0, (k[on] - d) * 1e-3 / 0.1)
    d2 = 500 + 34  # the second contact decides at its own first instant
    expect[k > d2] = 1.0 - 0.9 * np.minimum(1.0, (k[k > d2] - d2) * 1e-3 / 0.1)
    np.testing.assert_allclose(ch["scale"], expect, atol=1e-12)
    assert ch["scale"][d + 100] == pytest.approx(0.1, abs=1e-12) and ch["scale"][419] == 0.1
    assert np.all(ch["scale"][420:500] == 1.0)  # back inside: restored at once
    assert np.all(ch["segment"][20:469] == 0) and np.all(ch["segment"][469:500] == -1)
    assert np.all(ch["decision"][469:500] == 0) and np.all(np.isnan(ch["score"][469:500]))
    # the next contact is a new segment: no decision before its own first instant, full stiffness meanwhile
    assert np.all(ch["segment"][500:] == 1) and np.all(ch["scale"][500 : d2 + 1] == 1.0)
    assert ch["decision"][d2] == 1 and not ch["decision"][500:d2].any()


def test_yield_reverted_with_the_tip_outside_ramps_back_up_at_the_restore_rate():
    pol = YieldPolicy(floor=0.2, ramp=0.05, restore=0.2)
    down = [pol.scale(0, 1e-3, 1, 0.0) for _ in range(60)]
    assert down[-1] == 0.2 and down[0] == pytest.approx(1 - 0.8 * 1e-3 / 0.05)
    up = [pol.scale(0, 1e-3, 0, 0.0) for _ in range(250)]
    np.testing.assert_allclose(up[:199], 0.2 + 0.8 * np.arange(1, 200) * 1e-3 / 0.2, atol=1e-12)
    assert up[-1] == 1.0


@settings(max_examples=200, deadline=None)
@given(
    steps=st.lists(
        st.tuples(
            st.integers(-1, 4),  # element
            st.floats(-1e-2, 1e-2) | st.just(math.nan),  # penetration
            st.integers(0, 1),  # decision
            st.floats(0.0, 1.0) | st.just(math.nan),  # p
        ),
        min_size=1,
        max_size=300,
    ),
    hard=st.sets(st.integers(-1, 4), min_size=1, max_size=3),
    policy=st.sampled_from(["none", "yield", "modulate"]),
)
def test_a_hard_element_is_never_scaled(steps, hard, policy):
    pol = make_policy(policy, hard=hard)
    scales = [pol.scale(e, pen, d, p) for e, pen, d, p in steps]
    for (e, *_), s in zip(steps, scales):
        assert (s == 1.0) if e in hard else (0.1 <= s <= 1.0)


def test_modulate_is_one_minus_the_calibrated_probability_and_monotone_in_the_score():
    segs = synthetic_segments(15, seed=5)
    model = ForceBaseline().fit(segs)
    for method in ("isotonic", "platt"):
        cal = fit_calibrator(model, segs, method)
        pol = ModulatePolicy(floor=0.05)
        xs = np.linspace(-1.0, 6.0, 400)
        p = np.array([cal(x) for x in xs])
        s = np.array([pol.scale(0, 1e-3, 0, q) for q in p])
        assert np.all(np.diff(p) >= 0) and np.all(np.diff(s) <= 0) and p[-1] > p[0]
        np.testing.assert_allclose(s, np.clip(1.0 - p, 0.05, 1.0), atol=0)
        assert IntentCalibrator.from_dict(cal.to_dict())(2.0) == cal(2.0)
    # isotonic p is scikit-learn's own prediction
    _, scores, scored = instant_scores(model, segs)
    labels = np.repeat(np.array([g.label for g in segs])[:, None], scores.shape[1], axis=1)
    ref = IsotonicRegression(increasing=True, out_of_bounds="clip", y_min=0, y_max=1)
    ref.fit(scores[scored], labels[scored] == 1)
    cal = fit_calibrator(model, segs, "isotonic")
    np.testing.assert_allclose([cal(x) for x in xs], ref.predict(xs), atol=1e-12)


def test_modulate_in_a_replay_scales_by_one_minus_p_of_the_previous_row():
    segs = synthetic_segments(15, seed=5)
    model = ForceBaseline().fit(segs)
    cal = fit_calibrator(model, segs, "platt")
    f = np.concatenate([np.zeros(10), np.linspace(0.1, 3.0, 300), np.zeros(60)])
    ch = replay(constructed_trial(f), model, ModulatePolicy(floor=0.1), gamma=1.0, calibrator=cal)
    np.testing.assert_allclose(ch["scale"][1:], np.clip(1.0 - ch["p"][:-1], 0.1, 1.0), atol=0)
    assert ch["scale"][0] == 1.0 and ch["scale"].min() < 0.5
    np.testing.assert_array_equal(ch["p"], [cal(x) for x in ch["score"]])


def test_bad_parameters_name_the_field():
    for kwargs, field in [({"floor": 0.0}, "floor"), ({"ramp": -1}, "ramp"), ({"restore": math.inf}, "restore")]:
        with pytest.raises(ValueError, match=field):
            YieldPolicy(**kwargs)
    with pytest.raises(ValueError, match="policy: must be one of none, yield, modulate"):
        make_policy("soften")
    with pytest.raises(ValueError, match="policy: modulate takes floor, hard"):
        make_policy("modulate", ramp=0.1)
    with pytest.raises(ValueError, match="hard"):
        NoAdaptation(hard=[1.5])
    model = ForceBaseline().fit(synthetic_segments(3))
    with pytest.raises(ValueError, match="calibrator"):
        AdaptiveAssist(OnlineScorer(model, 0.5), ModulatePolicy())
    with pytest.raises(ValueError, match="calibration: must be one of"):
        IntentCalibrator("beta")

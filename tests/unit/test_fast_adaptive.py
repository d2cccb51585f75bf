"""Adaptive trials on the compiled step (device/fast/assisted.py, device/fast/policy.py) against the Python
loop with the same assist (device/loop.py, the oracle): the same rows and the same recogniser channels for
path and target trials under "yield" and "modulate" (equal bit for bit; asserted to 1e-9), a hard element
never scaled; the compiled policy equals device/adaptation.py's on random inputs; the scorer's
`steady_rows` never promises a row that changes its state (brute force over random streams)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from device.adaptation import ModulatePolicy, NoAdaptation, YieldPolicy, compiles
from device.default_protocol import DEFAULT_PROTOCOL
from device.fast.policy import hard_mask, policy_scale, policy_settings
from device.recorder import COL
from device.tasks import spec_kind
from device.virtual.cohort import simulate_trial
from device.virtual.params import draw_subjects, population
from models.baseline import ForceBaseline
from models.intent_probability import IntentCalibrator
from models.online import OnlineScorer
from models.replay import CHANNELS, AdaptiveAssist
from tests.same_samples import assert_same_samples
from tests.unit.synthetic_segments import synthetic_segments

MODEL = ForceBaseline().fit(synthetic_segments(3))  # score = the force at the instant, N
GAMMA = 0.3  # N: the pushes of the novice subjects exceed it (decisions happen)
HARD = 1


def _calibrator() -> IntentCalibrator:
    cal = IntentCalibrator("platt")
    cal.params = {"mu": 1.0, "sd": 0.5, "a": 2.0, "b": 0.0}  # p rises with the force: 0.12 at 0 N, 0.5 at 1 N
    return cal


def _adaptive(engine: str, policy: str, j: int):
    spec = DEFAULT_PROTOCOL[j]
    pol = YieldPolicy(hard=[HARD]) if policy == "yield" else ModulatePolicy(hard=[HARD])
    assist = AdaptiveAssist(OnlineScorer(MODEL, GAMMA, task_kind=spec_kind(spec)), pol, _calibrator())
    subject = draw_subjects(2, 3, population("novice"))[0]
    samples, meta = simulate_trial(subject, spec, 3, j, engine=engine, assist=assist)
    meta["policy_state"] = getattr(pol, "s", None)  # yield's scale after the trial
    return samples, assist.channels(), meta


@pytest.mark.parametrize("policy", ["yield", "modulate"])
@pytest.mark.parametrize("j", [0, 10])  # a path task with obstacles, a target task
def test_a_compiled_adaptive_trial_equals_the_python_loops(policy, j):
    fast, ch_f, meta_f = _adaptive("fast", policy, j)
    ref, ch_r, meta_r = _adaptive("reference", policy, j)
    assert meta_f["engine"] == "compiled" and meta_r["engine"] == "python"
    assert_same_samples(fast, ref)
    for name in CHANNELS:
        a, b = ch_f[name], ch_r[name]
        assert a.shape == b.shape == (len(fast),) and np.array_equal(np.isnan(a), np.isnan(b)), name
        ok = ~np.isnan(a)
        assert np.max(np.abs(a[ok] - b[ok])) <= 1e-9, name
    assert np.array_equal(ch_f["segment"], ch_r["segment"]) and np.array_equal(ch_f["decision"], ch_r["decision"])
    assert meta_f["policy_state"] == meta_r["policy_state"]  # the Python policy left as the Python loop leaves it
    scale, el, pen = ch_f["scale"], fast[:, COL["element"]], fast[:, COL["penetration"]]
    assert scale.min() < 0.95 and np.any(ch_f["decision"] == 1)  # the policy really acted
    # the hard element is never scaled, where the policy would have scaled a soft one
    before = {"yield": ch_f["decision"] == 1, "modulate": ch_f["p"] > 0}[policy]
    would = np.concatenate([[False], before[:-1]]) & (pen > 0) & (el == HARD)
    assert would.sum() > 10 and np.all(scale[el == HARD] == 1.0)
    assert np.any((scale < 1.0) & (el != HARD))


def test_only_the_known_policies_compile():
    scorer = OnlineScorer(MODEL, GAMMA)

    class Sub(YieldPolicy):
        pass

    assert compiles(AdaptiveAssist(scorer, YieldPolicy())) and compiles(AdaptiveAssist(scorer, NoAdaptation()))
    assert not compiles(AdaptiveAssist(scorer, Sub())) and not compiles(None)
    assert policy_settings(Sub()) is None
    subject = draw_subjects(1, 3, population("novice"))[0]
    for assist, engine in (
        (AdaptiveAssist(scorer, Sub()), "python"),
        (AdaptiveAssist(scorer, YieldPolicy()), "compiled"),
    ):
        _, meta = simulate_trial(subject, DEFAULT_PROTOCOL[0], 3, 0, max_trial_s=0.2, assist=assist)
        assert meta["engine"] == engine
    assert hard_mask([3, -1, -5]).tolist() == [1, 0, 0, 0, 1] and hard_mask([]).tolist() == [0]


steps = st.lists(
    st.tuples(
        st.integers(-1, 4),  # element
        st.sampled_from([-1e-3, 0.0, 2e-4, 1e-3, math.nan]),  # penetration
        st.integers(0, 1),  # decision
        st.sampled_from([0.0, 0.05, 0.5, 0.93, 1.0, math.nan]),  # p
    ),
    min_size=1,
    max_size=300,
)


@settings(max_examples=150, deadline=None)
@given(
    steps,
    st.sampled_from(["none", "yield", "modulate"]),
    st.floats(0.05, 1.0),
    st.floats(0.002, 0.3),
    st.floats(0.002, 0.3),
    st.sets(st.integers(-2, 5), max_size=3),
)
@example([(0, 1e-3, 1, 0.5)] * 150 + [(0, 1e-3, 0, 0.0)] * 150, "yield", 0.1, 0.1, 0.05, {3})  # ramp + revert
@example([(2, 1e-3, 1, 0.5)] * 20 + [(1, 1e-3, 1, 0.5)] * 20, "yield", 0.1, 0.01, 0.1, {1})  # onto a hard one
def test_the_compiled_policy_equals_the_python_policy(seq, name, floor, ramp, restore, hard):
    pol = {
        "none": lambda: NoAdaptation(hard=hard),
        "yield": lambda: YieldPolicy(floor=floor, ramp=ramp, restore=restore, hard=hard),
        "modulate": lambda: ModulatePolicy(floor=floor, hard=hard),
    }[name]()
    kind, fl, down, up, s, mask = policy_settings(pol)
    for element, pen, decision, p in seq:
        want = pol.scale(element, pen, decision, p)
        s = policy_scale(kind, fl, down, up, s, mask, element, pen, float(decision), p)
        assert s == want  # bit for bit
        if element in hard:
            assert s == 1.0


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.tuples(st.booleans(), st.integers(1, 60)), min_size=1, max_size=30),
    st.sampled_from([1, 5, 35]),
    st.sampled_from([1, 7, 50]),
)
def test_steady_rows_never_promise_a_changing_row(runs, period, gap):
    """Brute force: before row i the scorer promises n rows; the state (segment, score, decision) after rows
    i … i+n−2 equals the state before row i (n = 0: after every row before the first in contact)."""
    f = np.concatenate([np.full(n, 1.0) if on else np.zeros(n) for on, n in runs])
    scorer = OnlineScorer(MODEL, GAMMA, period, gap=gap)
    promised, states = [], [(-1, math.nan, 0)]
    for v in f.tolist():
        promised.append(scorer.steady_rows())
        states.append(scorer.update(v, 1e-3 if v > 0 else -1e-3))
    same = lambda a, b: a[0] == b[0] and a[2] == b[2] and (a[1] == b[1] or math.isnan(a[1]) and math.isnan(b[1]))  # noqa: E731
    for i, n in enumerate(promised):
        last = i + n - 1 if n else next((c for c in range(i, len(f)) if f[c] > 0), len(f))
        assert all(same(states[i], states[r + 1]) for r in range(i, min(last, len(f)))), (i, n)
        if n:
            assert states[i][0] >= 0  # promised counts only inside a segment

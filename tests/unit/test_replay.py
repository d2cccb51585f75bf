"""The servo loop's assist hook (device/loop.py) and the replay (models/replay.py): a live adaptive trial of a
virtual subject equals its replay; no assist (or one that never scales) leaves the samples bit for bit."""

from __future__ import annotations

import math

import numpy as np
import pytest

from device.adaptation import ModulatePolicy, NoAdaptation, YieldPolicy
from device.constraints import RegionalConstraint
from device.contract import COL
from device.default_protocol import DEFAULT_PROTOCOL
from device.geometry import Wall
from device.loop import BOUNDARY_STIFFNESS, ServoLoop
from device.loop_runners import run_fast
from device.omni import SimulatedOmni
from device.recorder import Recorder
from device.virtual.cohort import simulate_trial
from device.virtual.params import draw_subjects, population
from device.workspace import DEFAULT_WORKSPACE as W
from models.baseline import ForceBaseline
from models.intent_probability import fit_calibrator
from models.nets import StNN
from models.online import OnlineScorer
from models.replay import AdaptiveAssist, replay, summary
from models.segments import segments_from_trial
from tests.unit.synthetic_segments import synthetic_segments

NOT_T_CPU = [i for i in range(len(COL)) if i != COL["t_cpu"]]  # wall-clock time differs between runs


class SweepHand:
    """Hand into a wall at x = 85 mm and out to the workspace's x_max (clamped there), deterministic in t."""

    def hand(self, t, state):
        return 0.05 + 0.05 * math.sin(2 * math.pi * 0.8 * t), -0.02, 1


class ConstantAssist:
    def __init__(self, s):
        self.s, self.rows = s, []

    def scale(self, t, element, penetration):
        return self.s

    def observe(self, sample):
        self.rows.append(sample)


def wall_run(n=2500, **kw):
    wall = RegionalConstraint([Wall(0.085, 0.0, 1.0, 0.0)], 800.0, 1.5)
    wall.active = 0
    loop = ServoLoop(SimulatedOmni(), wall, Recorder(), SweepHand(), W, **kw)
    loop.device.place_tip(W.x_max + 0.01, -0.02, 0.0)  # beyond the box and in the wall: both springs act
    run_fast(loop, n)
    return loop.recorder.to_array(), wall


def test_no_assist_or_a_unit_scale_leaves_the_samples_bit_for_bit():
    plain, _ = wall_run()
    assert (plain[:, COL["fx"]] != 0).sum() > 500 and (plain[:, COL["fbx"]] != 0).sum() >= 3
    model = ForceBaseline().fit(synthetic_segments(3))
    for kw in ({"assist": None}, {"assist": AdaptiveAssist(OnlineScorer(model, 0.01), NoAdaptation())}):
        again, _ = wall_run(**kw)
        assert np.array_equal(again[:, NOT_T_CPU], plain[:, NOT_T_CPU])


def test_the_assist_scales_the_constraint_law_only_never_the_boundary_spring():
    rows, wall = wall_run(assist=ConstantAssist(0.25))
    hook = ConstantAssist(0.25)
    rows2, _ = wall_run(assist=hook)
    assert np.array_equal(np.array(hook.rows)[:, NOT_T_CPU], rows2[:, NOT_T_CPU])  # observe gets the row
    c = COL
    law = np.array([wall.force(r[c["x"]], r[c["y"]], r[c["vx"]], r[c["vy"]]).fx for r in rows])
    assert (law != 0).sum() > 500
    np.testing.assert_array_equal(rows[:, c["fx"]], 0.25 * law)
    x = rows[:, c["x"]]
    fb = np.where(
        x > W.x_max, BOUNDARY_STIFFNESS * (W.x_max - x), np.where(x < W.x_min, BOUNDARY_STIFFNESS * (W.x_min - x), 0.0)
    )
    assert (fb != 0).sum() >= 3 and ((fb != 0) & (law != 0)).any()
    np.testing.assert_array_equal(rows[:, c["fbx"]], fb)


def test_a_zero_scale_is_the_loop_without_the_constraint_boundary_spring_and_saturation_unchanged():
    """s = 0 removes the constraint force and nothing else: the run equals one with the wall switched off
    (every channel but the wall's own penetration, element and x_eq), boundary spring and torques included."""
    scaled, _ = wall_run(assist=ConstantAssist(0.0))
    wall = RegionalConstraint([Wall(0.085, 0.0, 1.0, 0.0)], 800.0, 1.5)  # active = −1: no force
    loop = ServoLoop(SimulatedOmni(), wall, Recorder(), SweepHand(), W)
    loop.device.place_tip(W.x_max + 0.01, -0.02, 0.0)
    run_fast(loop, 2500)
    free = loop.recorder.to_array()
    same = [i for i in NOT_T_CPU if i not in (COL["penetration"], COL["element"], COL["xeq_x"], COL["xeq_y"])]
    assert np.array_equal(scaled[:, same], free[:, same])
    assert (scaled[:, COL["penetration"]] > 0).sum() > 100 and (free[:, COL["fbx"]] != 0).sum() >= 3
    assert scaled[:, COL["saturated"]].any()


SUBJECT = draw_subjects(1, 3, population("novice"))[0]


@pytest.fixture(scope="module")
def fixed_trial():
    return simulate_trial(SUBJECT, DEFAULT_PROTOCOL[0], 3, 0, engine="reference", max_trial_s=4.0)


@pytest.mark.parametrize("policy", ["none", "yield", "modulate"])
def test_a_live_adaptive_trial_equals_its_replay(fixed_trial, policy):
    samples, meta = fixed_trial
    train = synthetic_segments(6, seed=1)
    model = StNN(epochs=5, n_hidden=3).fit(train) if policy == "yield" else ForceBaseline().fit(train)
    calibrator = None
    if policy == "modulate":  # p calibrated on the fixed run's own segments, labelled by their recorded intent
        segs = segments_from_trial(samples, meta)
        for seg in segs:
            seg.label = seg.truth
        assert {seg.label for seg in segs} == {-1, 1}
        calibrator = fit_calibrator(model, segs, "isotonic")
    pol = {"none": NoAdaptation, "yield": YieldPolicy, "modulate": ModulatePolicy}[policy]
    gamma = float(np.nanmedian(replay(samples, model, NoAdaptation(), 0.0)["score"]))  # a Γ the trial crosses
    assist = AdaptiveAssist(OnlineScorer(model, gamma), pol(), calibrator)
    live_samples, _ = simulate_trial(SUBJECT, DEFAULT_PROTOCOL[0], 3, 0, max_trial_s=4.0, assist=assist)
    live = assist.channels()
    assert live["decision"].any() and len(live["scale"]) == len(live_samples)
    changed = not np.array_equal(live_samples[:, NOT_T_CPU], samples[: len(live_samples)][:, NOT_T_CPU])
    if policy == "none":
        assert not changed and np.all(live["scale"] == 1.0)
    else:  # the constraint yielded and the subject met a different force
        assert live["scale"].min() < 1.0 and changed
    again = replay(live_samples, model, pol(), gamma, calibrator=calibrator, scaled=True)
    for name, values in live.items():
        assert np.array_equal(np.isnan(values), np.isnan(again[name])), name
        np.testing.assert_allclose(again[name], values, rtol=0, atol=1e-9, err_msg=name)
        assert np.array_equal(again[name], values, equal_nan=True), name  # the same code: in fact bit for bit
    s = summary(again, live_samples[:, COL["t_sim"]])
    assert s["n_decided"] >= 1 and s["min_scale"] == again["scale"].min()
    first = [g["first_decision"] for g in s["segments"] if g["decided"]]
    assert all(f >= 0.034 - 1e-9 for f in first)  # never before the first 35 ms instant

"""Human mechanisms of the virtual subjects, one at a time on the default tasks (each switched on in an `easy`
subject and compared with the same subject without it), the intent channel against the geometry with every
mechanism on, and the presets (seeded, distinct, `easy` = the first model bit for bit)."""

from __future__ import annotations

import hashlib
from dataclasses import replace

import numpy as np
import pytest

from device.default_protocol import DEFAULT_PATH_TASKS, DEFAULT_PROTOCOL, DEFAULT_TARGET_TASKS
from device.recorder import COL
from device.tasks import build_path_task, build_target_task
from device.virtual.cohort import simulate_trial
from device.virtual.params import EASY, EXPERT, NOVICE, PRESETS, draw_subjects, population
from models.segments import segments_from_trial

TARGET = DEFAULT_TARGET_TASKS[0]  # 3 targets, helpful walls 4 mm beyond, not-helpful 0.8 mm before
PATH = DEFAULT_PATH_TASKS[2]  # 4 bends, tube r 0.8 mm, 4 obstacles
OFF = dict(overshoot=1.0e-3, wall_caution=0.0, probe_prob=0.0, abort_prob=0.0, pause_prob=0.0, lean_prob=0.0)


def _base(**kw):
    return replace(draw_subjects(1, 3, EASY)[0], **kw)


def _target(**kw):
    a, m = simulate_trial(_base(**kw), TARGET, 3, 10)
    assert m["completed"]
    return a, segments_from_trial(a, m), build_target_task(TARGET)


def _element(seg) -> int:
    e = seg.element[seg.element >= 0]
    return int(np.bincount(e.astype(int)).argmax()) if len(e) else -1


def _hash(a: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(np.delete(a, COL["t_cpu"], axis=1)).tobytes()).hexdigest()[:16]


def test_leaning_on_a_helpful_wall_gives_a_long_unintentional_contact():
    hits = dict(overshoot=7e-3, momentum=0.5, lean_time=1.0)
    _, plain, task = _target(lean_prob=0.0, **hits)
    _, leaning, _ = _target(lean_prob=1.0, **hits)
    at_helpful = lambda segs: [s for s in segs if _element(s) >= 0 and task.helpful[_element(s)]]  # noqa: E731
    assert at_helpful(plain) and max(s.duration for s in at_helpful(plain)) < 0.5  # momentum hits: brief
    long = [s for s in at_helpful(leaning) if s.duration >= 0.5]
    assert len(long) >= int(task.helpful.sum()) and all(s.truth == -1 for s in at_helpful(leaning))
    # a lean is lighter than the hit that preceded it: the force late in the contact is below its peak
    assert all(s.force[-300:].mean() < 0.7 * s.force.max() for s in long)


def test_drift_while_holding_runs_into_the_helpful_wall_and_is_corrected():
    _, still, task = _target(**OFF)
    _, drift, _ = _target(**dict(OFF, hold_drift_prob=1.0, hold_drift_speed=2e-3))
    helpful = lambda segs: [s for s in segs if _element(s) >= 0 and task.helpful[_element(s)]]  # noqa: E731
    assert helpful(still) == []  # small overshoots never touch
    hits = helpful(drift)
    assert len(hits) >= int(task.helpful.sum()) and all(s.truth == -1 for s in hits)
    assert all(0.1 < s.duration < 3.0 for s in hits)  # felt, then corrected


def test_a_probing_touch_comes_before_the_intentional_push():
    for probe, first_short in ((0.0, False), (1.0, True)):
        _, segs, task = _target(**dict(OFF, probe_prob=probe))
        for k in np.flatnonzero(~task.helpful):
            at_k = [s for s in segs if _element(s) == k and s.duration > 0.06]  # not the tremor's flickers
            assert at_k and at_k[-1].truth == 1 and max(s.duration for s in at_k) >= 3.0  # push + 3 s hold
            assert (at_k[0].duration < 1.0) == first_short, (probe, [s.duration for s in at_k])
            assert all(s.truth == 1 for s in at_k)  # the subject is after the target throughout


def test_an_aborted_push_changes_intent_inside_its_segment_then_retries():
    a, segs, task = _target(**dict(OFF, abort_prob=1.0))
    for k in np.flatnonzero(~task.helpful):
        at_k = [s for s in segs if _element(s) == k]
        changed = [
            s
            for s in at_k
            if (s.intent == 1).any()
            and (s.intent == -1).any()
            and np.flatnonzero(s.intent == 1)[0] < np.flatnonzero(s.intent == -1)[0]
        ]
        assert changed, k  # pushing (+1), then giving up (−1)
        after = [s for s in at_k if s.start > changed[0].start]
        assert any(s.truth == 1 and s.duration >= 3.0 for s in after)  # the retry reaches and holds the target


def test_pauses_and_slow_build_up_delay_the_push():
    def t_peak(**kw):
        _, segs, task = _target(**dict(OFF, **kw))
        return np.mean([int(np.argmax(s.penetration)) for s in segs if s.truth == 1 and s.duration >= 3.0])

    assert t_peak(push_build=2.0, pause_prob=1.0, pause_time=0.8) > t_peak() + 300  # ≥ 0.3 s later on average


def _path(**kw):
    a, m = simulate_trial(_base(**kw), PATH, 3, 1)
    assert m["completed"]
    return a, segments_from_trial(a, m), build_path_task(PATH)


def _near_obstacle(a, task) -> np.ndarray:
    tip = a[:, [COL["x"], COL["y"]]]
    return np.min(
        np.hypot(tip[:, None, 0] - task.obstacles[None, :, 0], tip[:, None, 1] - task.obstacles[None, :, 1]), axis=1
    )


def test_corner_cutting_slides_along_the_tube_wall():
    still = dict(drift_sigma=1e-6)  # no wander: only the bends matter
    _, plain, _ = _path(corner_preview=0.0, **still)
    _, cut, _ = _path(corner_preview=2.0, **still)  # a fast, anticipating subject
    un = lambda segs: [s.duration for s in segs if s.truth == -1]  # noqa: E731
    assert sum(un(plain)) < 0.3  # on the path, the tube is never touched
    assert sum(un(cut)) > 1.0 and max(un(cut)) >= 0.5  # cutting the bends: long slides


def test_overshoot_after_a_detour_exits_the_far_side_unintentionally():
    def after_detour(**kw):
        a, _, task = _path(**kw)
        d = _near_obstacle(a, task)
        p = _base().detour_width
        zone = (d > task.obstacle_radius + 4e-3) & (d < (2 * p + 1) * task.obstacle_radius)
        hit = zone & (a[:, COL["penetration"]] > 0)
        return int(hit.sum()), a[hit, COL["intent"]]

    n0, _ = after_detour(detour_overshoot=0.0)
    n1, intent = after_detour(detour_overshoot=0.6)
    assert n1 > n0 + 300 and (intent == -1).mean() > 0.9


def test_intent_agrees_with_the_geometry_with_every_mechanism_on():
    on = dict(
        event_spread=0.5,
        lean_prob=1.0,
        lean_time=1.0,
        momentum=0.7,
        overshoot=5e-3,
        hold_drift_prob=0.5,
        hold_drift_speed=1.5e-3,
        probe_prob=0.5,
        pause_prob=0.5,
        pause_time=0.5,
        abort_prob=0.5,
        push_build=1.5,
        corner_preview=2.5,
        detour_overshoot=0.3,
    )
    a, _, task = _target(**on)
    el = a[:, COL["element"]].astype(int)
    intent = a[:, COL["intent"]]
    not_helpful = np.zeros(len(a), bool)
    not_helpful[el >= 0] = ~task.helpful[el[el >= 0]]
    assert set(np.unique(intent)) <= {-1.0, 1.0} and np.all(not_helpful[intent == 1])
    assert np.all(intent[(el >= 0) & task.helpful[np.maximum(el, 0)] & (a[:, COL["penetration"]] > 0)] == -1)
    a, _, task = _path(**on)
    d = _near_obstacle(a, task)
    assert d[a[:, COL["intent"]] == 1].max() < (_base().detour_width + 1.0) * task.obstacle_radius


def test_presets_are_seeded_distinct_and_easy_is_the_first_model():
    assert population("novice") is NOVICE and set(PRESETS) == {"novice", "expert", "easy", "learning"}
    with pytest.raises(ValueError, match="preset"):
        population("surgeon")
    # the earlier fields of every subject are the same under every preset; the mechanisms differ
    e, n, x = (draw_subjects(3, 9, p)[2] for p in (EASY, NOVICE, EXPERT))
    assert e.speed == n.speed and e.correction_tau != n.correction_tau  # same stream, other distributions
    assert e.lean_prob == 0.0 < x.lean_prob + n.lean_prob and e.reflex_time == 0.2 and e.event_spread == 0.0
    spec = DEFAULT_PROTOCOL[12]
    runs = {p: simulate_trial(draw_subjects(1, 4, PRESETS[p])[0], spec, 4, 12)[0] for p in ("novice", "expert")}
    again = simulate_trial(draw_subjects(1, 4, NOVICE)[0], spec, 4, 12)[0]
    assert _hash(again) == _hash(runs["novice"]) != _hash(runs["expert"])
    # `easy` reproduces the samples of the subject model before the presets (population version 1),
    # recorded from that code: subject 1 of cohort seed 5, default task 3
    a, _ = simulate_trial(draw_subjects(2, 5, EASY)[0], DEFAULT_PROTOCOL[2], 5, 2)
    assert _hash(a) == "98d6e582249fbe11"

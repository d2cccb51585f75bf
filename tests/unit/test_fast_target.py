"""The target-reaching virtual subject on the compiled step (device/virtual/target_compiled.py) against the
reference Python loop: whole trials of every preset equal (bit for bit; asserted to 1e-9), stops at
arbitrary extra samples change nothing, and the compiled plan equals the subject's own minimum-jerk queue."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from device.contract import T
from device.default_protocol import DEFAULT_TARGET_TASKS
from device.recorder import COL
from device.virtual import target_compiled as reactive
from device.virtual.cohort import simulate_trial
from device.virtual.min_jerk_plan import MinJerkPlan
from device.virtual.params import draw_subjects, population
from device.virtual.target_compiled import fill_plan
from tests.same_samples import assert_same_samples


def _intent_flips(samples: np.ndarray) -> int:
    """Contacts whose intent changes sign while in contact (an aborted push)."""
    f = np.hypot(samples[:, COL["fx"]], samples[:, COL["fy"]]) > 0
    it = samples[:, COL["intent"]]
    return int(np.sum(f[1:] & f[:-1] & (it[1:] != it[:-1])))


CASES = [("easy", 0, 0), ("easy", 1, 5), ("novice", 0, 1), ("novice", 1, 5), ("novice", 2, 8), ("expert", 0, 3)]


@pytest.mark.parametrize(("preset", "who", "j"), CASES)
def test_target_trial_with_the_virtual_subject_equals_the_reference(preset, who, j):
    subject = draw_subjects(3, 16, population=population(preset))[who]
    spec = DEFAULT_TARGET_TASKS[j]
    fast, meta_f = simulate_trial(subject, spec, 16, 10 + j, engine="fast")
    ref, meta_r = simulate_trial(subject, spec, 16, 10 + j, engine="reference")
    assert meta_f["engine"] == "compiled" and meta_r["engine"] == "python"
    assert meta_f["completed"] == meta_r["completed"] is True
    assert_same_samples(fast, ref)
    assert np.any(fast[:, COL["penetration"]] > 0) and np.any(fast[:, COL["intent"]] == 1)


def test_the_human_mechanisms_run_on_the_compiled_step():
    """Over a novice cohort's target trials the compiled step shows what the mechanisms make (contacts of
    both kinds, an aborted push whose intent flips inside a contact) and equals the reference there."""
    subjects = draw_subjects(4, 7, population=population("novice"))
    flips = 0
    for s in subjects:
        for j in (2, 5):
            fast, _ = simulate_trial(s, DEFAULT_TARGET_TASKS[j], 7, j, engine="fast")
            n = _intent_flips(fast)
            if n:
                ref, _ = simulate_trial(s, DEFAULT_TARGET_TASKS[j], 7, j, engine="reference")
                assert_same_samples(fast, ref)
            flips += n
    assert flips > 0


def test_extra_stops_change_nothing(monkeypatch):
    """The kernel stops for the subject at a superset of its own events; stopping far more often (a horizon
    of 7 samples: the subject's `_plan` called every 7th sample as well) gives the same samples."""
    subject = draw_subjects(2, 16, population=population("novice"))[1]
    spec = DEFAULT_TARGET_TASKS[4]
    base, _ = simulate_trial(subject, spec, 16, 14, engine="fast")
    monkeypatch.setattr(reactive, "HORIZON", 7)
    often, _ = simulate_trial(subject, spec, 16, 14, engine="fast")
    assert_same_samples(often, base)


class _Plan(MinJerkPlan):
    def __init__(self, pos):
        self._moves, self._pos = [], pos


@settings(max_examples=40, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.floats(0.0, 0.3),  # gap before the move (s)
            st.floats(0.05, 0.6),  # duration (s)
            st.floats(-0.05, 0.05),
            st.floats(-0.05, 0.05),
        ),
        min_size=0,
        max_size=5,
    ),
    st.booleans(),
)
def test_fill_plan_equals_the_subjects_own_queue(moves, holding):
    """fill_plan against MinJerkPlan._current evaluated sample by sample (the reference's own code)."""
    ref = _Plan((0.01, -0.02))
    t = 0.05
    for gap, dur, x, y in moves:
        t += gap
        ref._move_to(t, x, y, dur)
        t += dur * 0.5  # overlapping starts: the next move starts before this one ends
    arr = np.array(ref._moves, dtype=float).reshape(-1, 6)
    n = 1500
    rng = np.random.default_rng(len(moves))
    jx, jy = rng.normal(0, 1e-4, n), rng.normal(0, 1e-4, n)
    px, py = np.full(n, np.nan), np.full(n, np.nan)
    fill_plan(arr, *ref._pos, 10, n, T, holding, jx, jy, jx[10], jy[10], px, py)
    assert np.all(np.isnan(px[:10]))
    for k in range(10, n):
        x, y = ref._current(k * T)
        if holding:
            x, y = x + (jx[k] - jx[10]), y + (jy[k] - jy[10])
        assert px[k] == x and py[k] == y

"""Practice and fatigue over a session (device/virtual/practice.py, preset `learning`): the closed form of
`at_trial`, the preset against novice, and what a practised or tired person does in a trial."""

from __future__ import annotations

from dataclasses import fields, replace

import numpy as np
import pytest
from scipy.signal import butter, sosfiltfilt

from backend.cohorts import SerialExecutor
from device.default_protocol import DEFAULT_PATH_TASKS, DEFAULT_TARGET_TASKS
from device.recorder import COL
from device.virtual.cohort import simulate_cohort, simulate_trial
from device.virtual.params import LEARNING, NOVICE, PRESETS, draw_subjects
from device.virtual.practice import FATIGUED, PRACTISED, at_trial
from tests.same_samples import assert_same_samples


def _novice(i: int = 0):
    return draw_subjects(3, 5, NOVICE)[i]


def test_at_trial_is_the_power_law_of_practice_and_linear_fatigue():
    base = replace(_novice(), practice=0.2, fatigue=0.01)
    assert at_trial(base, 0) is base
    late = at_trial(base, 19)
    k = 20.0**-0.2  # 0.549: times and slips after 19 trials of practice
    for name in PRACTISED:
        assert getattr(late, name) == pytest.approx(getattr(base, name) * k, rel=1e-12)
    for name in FATIGUED:
        assert getattr(late, name) == pytest.approx(getattr(base, name) * 1.19, rel=1e-12)
    assert late.speed == pytest.approx(base.speed / k, rel=1e-12)
    untouched = {f.name for f in fields(base)} - set(PRACTISED) - set(FATIGUED) - {"speed"}
    assert all(getattr(late, n) == getattr(base, n) for n in untouched)
    assert all(0.0 <= at_trial(replace(base, lean_prob=1.0), j).lean_prob <= 1.0 for j in range(40))
    plain = _novice()
    assert at_trial(plain, 19) is plain  # no practice, no fatigue: the same person in every trial
    with pytest.raises(ValueError, match="trial"):
        at_trial(base, -1)


def test_learning_preset_is_the_novice_person_who_practises_and_tires():
    novice, learning = draw_subjects(4, 9, NOVICE), draw_subjects(4, 9, LEARNING)
    for n, lrn in zip(novice, learning):
        assert replace(lrn, practice=0.0, fatigue=0.0) == n  # the same draws before the two new fields
        assert 0.05 <= lrn.practice <= 0.2 and 0.0 <= lrn.fatigue <= 0.02
    assert all(
        p.practice == p.fatigue == 0.0
        for name in ("novice", "expert", "easy")
        for p in draw_subjects(4, 9, PRESETS[name])
    )
    # seeded: the same trial twice is the same samples; the novice person's trial 7 is another
    runs = [simulate_trial(p, DEFAULT_TARGET_TASKS[3], 9, 7)[0] for p in (learning[1], learning[1], novice[1])]
    stable = [np.delete(a, COL["t_cpu"], 1) for a in runs]
    assert np.array_equal(stable[0], stable[1]) and not np.array_equal(stable[0], stable[2])


def test_a_practised_person_is_quicker_and_a_tired_one_shakier_on_the_same_draws():
    """Trial 19 of one person with and without practice / fatigue: the trial's random streams are the same,
    only the person differs."""
    sos = butter(4, [7.0, 14.0], btype="band", fs=1000, output="sos")

    def tremor(a):  # RMS of the 7–14 Hz band of the tip in the plane
        return float(np.sqrt(np.mean(sosfiltfilt(sos, a[:, COL["x"]]) ** 2 + sosfiltfilt(sos, a[:, COL["y"]]) ** 2)))

    for spec in (DEFAULT_TARGET_TASKS[1], DEFAULT_PATH_TASKS[0]):
        base = _novice(1)
        a, m = simulate_trial(base, spec, 5, 19)
        b, mb = simulate_trial(replace(base, practice=0.2), spec, 5, 19)
        c, mc = simulate_trial(replace(base, fatigue=0.05), spec, 5, 19)  # tremor × 1.95 at trial 19
        assert m["completed"] and mb["completed"] and mc["completed"]
        assert mb["duration"] < 0.85 * m["duration"]  # times ÷ 1.82 and speed × 1.82 (minus what does not scale)
        assert 1.6 < tremor(c) / tremor(a) < 2.2
        assert "params_at_trial" not in m and mb["params"] == replace(base, practice=0.2).to_dict()
        assert mb["params_at_trial"] == at_trial(replace(base, practice=0.2), 19).to_dict()
    # trial 0 is the drawn person: a learning subject's first trial is the novice's, sample for sample
    first = [simulate_trial(draw_subjects(1, 5, p)[0], DEFAULT_TARGET_TASKS[0], 5, 0)[0] for p in (NOVICE, LEARNING)]
    assert np.array_equal(np.delete(first[0], COL["t_cpu"], 1), np.delete(first[1], COL["t_cpu"], 1))


def test_a_learning_cohort_gets_quicker_over_a_session_of_one_task():
    """Ten repeats of one target task by the same three people, as `learning` and as `novice` (the same draws
    and trial streams): the first trials take as long, the last three are ≥ 8 % quicker for every subject."""
    spec = DEFAULT_TARGET_TASKS[4]
    durations: dict[str, np.ndarray] = {}
    for preset in ("novice", "learning"):
        d = np.zeros((3, 10))
        for subj, _task, _samples, meta in simulate_cohort(3, 2, [spec] * 10, SerialExecutor(), population=preset):
            d[subj.index, meta["task_index"]] = meta["duration"]
            assert meta["preset"] == preset
            assert ("params_at_trial" in meta) == (preset == "learning" and meta["task_index"] > 0)
        durations[preset] = d
    ratio = durations["learning"] / durations["novice"]
    assert np.all(ratio[:, 0] == 1.0) and np.all(ratio[:, -3:].mean(axis=1) < 0.92)


@pytest.mark.parametrize("spec", [DEFAULT_PATH_TASKS[3], DEFAULT_TARGET_TASKS[2]], ids=["path", "target"])
def test_the_compiled_step_runs_the_practised_person_like_the_reference_loop(spec):
    person = replace(draw_subjects(1, 6, LEARNING)[0], practice=0.2, fatigue=0.02)
    fast, mf = simulate_trial(person, spec, 6, 15)
    ref, mr = simulate_trial(person, spec, 6, 15, engine="reference")
    assert mf["engine"] == "compiled" and mr["engine"] == "python" and mf["params_at_trial"] == mr["params_at_trial"]
    assert_same_samples(fast, ref)

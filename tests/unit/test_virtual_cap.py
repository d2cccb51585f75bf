"""The maximum trial length (ACLAB_MAX_TRIAL_S) caps virtual trials too: a trial stops at the cap, ends
incomplete with the reason, and a cap above a trial's natural length changes nothing (bit for bit)."""

from __future__ import annotations

import numpy as np
import pytest

from device.contract import FS
from device.default_protocol import DEFAULT_PATH_TASKS, DEFAULT_TARGET_TASKS
from device.recorder import COL
from device.virtual.cohort import simulate_trial
from device.virtual.params import draw_subjects

SUBJECT = draw_subjects(1, 5)[0]
SIM = [i for name, i in COL.items() if name != "t_cpu"]  # t_cpu is the wall clock, never reproducible


@pytest.mark.parametrize("spec", [DEFAULT_PATH_TASKS[0], DEFAULT_TARGET_TASKS[0]], ids=["path", "target"])
def test_a_virtual_trial_stops_at_the_cap_and_says_why(spec):
    full, meta = simulate_trial(SUBJECT, spec, 7, 0)
    assert meta["completed"] and "end_reason" not in meta and meta["duration"] > 2.0
    cut, cmeta = simulate_trial(SUBJECT, spec, 7, 0, max_trial_s=1.5)
    assert len(cut) == int(1.5 * FS) and not cmeta["completed"]
    assert cmeta["end_reason"] == "max trial length (1.5 s)"
    np.testing.assert_array_equal(cut[:, SIM], full[: len(cut), SIM])  # the same trial, cut short
    same, smeta = simulate_trial(SUBJECT, spec, 7, 0, max_trial_s=600.0)
    np.testing.assert_array_equal(same[:, SIM], full[:, SIM])  # a cap it never reaches: no change
    assert "end_reason" not in smeta


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan")])
def test_a_bad_cap_is_refused_naming_it(bad):
    with pytest.raises(ValueError, match="max_trial_s: must be > 0"):
        simulate_trial(SUBJECT, DEFAULT_PATH_TASKS[0], 7, 0, max_trial_s=bad)

from types import SimpleNamespace

import numpy as np
import pytest

from models.labels import (
    LabelSettings,
    TaskGeometry,
    active_target,
    agreement,
    label_path,
    label_segments,
    label_target,
)
from models.segments import Segment

R_O = 5e-3
PATH = TaskGeometry("path", obstacles=np.array([[0.0, 0.0], [0.05, 0.0]]), obstacle_radius=R_O)


def pass_by(closest, n=200):
    """Tip moving along x at height `closest` above obstacle 0: closest approach = `closest`."""
    x = np.linspace(-0.02, 0.02, n)
    return np.column_stack([x, np.full(n, closest)])


def test_path_intentional_iff_within_radius_plus_margin():
    assert label_path(pass_by(R_O + 3.5e-3), PATH) == 1  # default margin 4 mm
    assert label_path(pass_by(R_O + 4.5e-3), PATH) == -1
    assert label_path(pass_by(R_O + 4.5e-3), PATH, LabelSettings(margin=5e-3)) == 1
    assert label_path(pass_by(R_O - 3e-3), PATH) == 1  # cutting into the circle: still a detour
    # near the second obstacle only
    tip = pass_by(R_O + 1e-3) + [0.05, 0.0]
    assert label_path(tip, PATH) == 1


def test_settings_validate():
    with pytest.raises(ValueError, match="margin"):
        LabelSettings(margin=-1.0)
    with pytest.raises(ValueError, match="reach_fraction"):
        LabelSettings(reach_fraction=0.0)


def wall(px, py, nx, ny):
    return SimpleNamespace(px=px, py=py, nx=nx, ny=ny)


# centre (0, 0); target 0 at (+50 mm, 0) behind a not-helpful wall at x = 45 mm (forbidden x > 45 mm);
# target 1 at (0, +50 mm) with a helpful wall 3 mm beyond it (forbidden y > 53 mm).
TARGET_TASK = SimpleNamespace(
    kind="target",
    targets=np.array([[0.05, 0.0], [0.0, 0.05]]),
    walls=[wall(0.045, 0.0, 1.0, 0.0), wall(0.0, 0.053, 0.0, 1.0)],
    helpful=np.array([False, True]),
)
TARGET = TaskGeometry.from_task(TARGET_TASK)


def reach(to_x, n=300):
    x = np.linspace(0.044, to_x, n)
    return np.column_stack([x, np.zeros(n)])


def test_target_pushing_through_a_not_helpful_wall_is_intentional():
    elem0 = np.zeros(300)
    assert TARGET.kind == "target"
    assert label_target(reach(0.050), elem0, TARGET) == 1  # reaches the target (depth 5 mm)
    assert label_target(reach(0.0465), elem0, TARGET) == 1  # 1.5 mm ≥ 0.1 · 5 mm: going toward it
    assert label_target(reach(0.0453), elem0, TARGET) == -1  # graze, 0.3 mm < 0.5 mm
    assert label_target(reach(0.0465), elem0, TARGET, LabelSettings(reach_fraction=0.5)) == -1
    assert label_target(reach(0.0453), elem0, TARGET, LabelSettings(reach_fraction=0.05)) == 1


def test_target_helpful_wall_or_no_active_target_is_unintentional():
    tip = np.column_stack([np.zeros(100), np.linspace(0.05, 0.055, 100)])  # overshoot into helpful wall
    assert label_target(tip, np.ones(100), TARGET) == -1
    assert label_target(reach(0.050), np.full(300, -1.0), TARGET) == -1
    assert active_target(np.array([-1, 1, 1, 0, -1, -1])) == 1


def test_label_segments_sets_labels_in_place():
    def seg(kind, tip, element=None):
        n = len(tip)
        return Segment(1, "S", kind, 0, n, 0, n / 1e3, np.ones(n), np.zeros(n), tip=tip, element=element)

    path_segs = [seg("path", pass_by(R_O)), seg("path", pass_by(0.02))]
    assert [s.label for s in label_segments(path_segs, PATH)] == [1, -1]
    tseg = seg("target", reach(0.05), np.zeros(300))
    label_segments([tseg], TARGET)
    assert tseg.label == 1


def test_agreement_matches_cohen_kappa_formula():
    truth = [1, 1, 1, 1, -1, -1, -1, -1, -1, -1]
    label = [1, 1, 1, -1, -1, -1, -1, -1, 1, 1]
    segs = [Segment(1, "S", "path", 0, 1, 0, 0, np.ones(1), np.zeros(1), lab, t) for t, lab in zip(truth, label)]
    segs.append(Segment(2, "M", "path", 0, 1, 0, 0, np.ones(1), np.zeros(1), 1, None))  # no truth: skipped
    a = agreement(segs)
    assert a["n"] == 10
    assert a["confusion"] == [[4, 2], [1, 3]]  # rows truth (−1, +1), columns label
    po = 0.7
    pe = (6 / 10) * (5 / 10) + (4 / 10) * (5 / 10)  # truth −1: 6, label −1: 5
    assert a["accuracy"] == pytest.approx(po)
    assert a["kappa"] == pytest.approx((po - pe) / (1 - pe))
    assert agreement(segs[-1:])["n"] == 0

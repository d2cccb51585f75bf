"""Virtual subjects: reproducibility, motor-noise building blocks, intent ground truth against the geometry."""

from __future__ import annotations

import hashlib
import os
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

import numpy as np
import pytest
from scipy import signal

from device.default_protocol import DEFAULT_PATH_TASKS, DEFAULT_TARGET_TASKS
from device.recorder import COL
from device.tasks import build_path_task, build_target_task
from device.virtual.cohort import simulate_cohort, simulate_trial, task_for
from device.virtual.motion import min_jerk, min_jerk_array, ou_noise, tremor
from device.virtual.params import draw_subjects
from device.workspace import DEFAULT_WORKSPACE


def _hash(a: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest()


def _stable(a: np.ndarray) -> np.ndarray:
    return np.delete(a, COL["t_cpu"], axis=1)  # the CPU clock is the only non-simulated channel


@pytest.fixture(scope="module")
def subject():
    return draw_subjects(1, 7)[0]


@pytest.fixture(scope="module")
def path_trial(subject):
    return simulate_trial(subject, DEFAULT_PATH_TASKS[0], 7, 0)


@pytest.fixture(scope="module")
def target_trial(subject):
    return simulate_trial(subject, DEFAULT_TARGET_TASKS[0], 7, 10)


def test_population_is_reproducible_and_per_subject_streams_are_independent():
    a, b = draw_subjects(5, 3), draw_subjects(5, 3)
    assert a == b
    assert draw_subjects(2, 3) == a[:2]  # subject i does not depend on the cohort size
    assert draw_subjects(5, 4)[0] != a[0]
    assert len({s.speed for s in a}) == 5  # five different people
    with pytest.raises(ValueError, match="subjects"):
        draw_subjects(0, 1)


def test_same_seed_same_samples_different_seed_differs(subject, path_trial):
    again, _ = simulate_trial(subject, DEFAULT_PATH_TASKS[0], 7, 0)
    assert _hash(_stable(again)) == _hash(_stable(path_trial[0]))
    other, _ = simulate_trial(subject, DEFAULT_PATH_TASKS[0], 8, 0)
    assert _hash(_stable(other)) != _hash(_stable(path_trial[0]))


def test_min_jerk_closed_form():
    tau = np.linspace(0, 1, 1001)
    s = min_jerk_array(tau)
    assert s[0] == 0 and s[-1] == 1 and abs(min_jerk(0.5) - 0.5) < 1e-15
    v = np.gradient(s, tau)
    assert abs(v[0]) < 1e-4 and abs(v[-1]) < 1e-4 and abs(v.max() - 1.875) < 1e-4  # peak speed 15/8
    assert np.allclose(s + s[::-1], 1.0)  # symmetric profile


def test_ou_noise_stationary_std_and_correlation_time():
    rng = np.random.default_rng(0)
    x = ou_noise(rng, 400_000, 0.5e-3, 0.2, dims=1)[:, 0]
    assert abs(x.std() / 0.5e-3 - 1) < 0.1
    lag = 200  # autocorrelation at τ is e^-1
    r = np.corrcoef(x[:-lag], x[lag:])[0, 1]
    assert abs(r - np.exp(-1)) < 0.06


def test_tremor_rms_and_band():
    rng = np.random.default_rng(1)
    x = tremor(rng, 20_000, 30e-6, 10.0, dims=2)
    assert np.allclose(np.sqrt((x**2).mean(axis=0)), 30e-6, rtol=0.05)
    f, p = signal.welch(x[:, 0], fs=1000.0, nperseg=4096)
    assert 8.0 <= f[np.argmax(p)] <= 12.0
    for _ in range(2):  # the cached band-pass design is scipy's own, every time
        sos = signal.butter(2, [8.5, 11.5], btype="bandpass", fs=1000.0, output="sos")
        ref = signal.sosfiltfilt(sos, np.random.default_rng(2).standard_normal((5000 + 4000, 2)), axis=0)[2000:7000]
        got = tremor(np.random.default_rng(2), 5000, 30e-6, 10.0)
        np.testing.assert_array_equal(got, ref * (30e-6 / np.sqrt(np.mean(ref * ref))))


def test_a_cohort_builds_each_task_once_and_hands_out_pristine_copies():
    spec = DEFAULT_PATH_TASKS[0]
    fresh = build_path_task(spec)
    a, b = task_for(spec, DEFAULT_WORKSPACE), task_for(spec, DEFAULT_WORKSPACE)
    assert a is not b and a.path is not b.path
    np.testing.assert_array_equal(a.path._geo, fresh.path._geo)
    a.path.closest(0.01, 0.02)  # a trial's queries move its own warm-start hint …
    assert not np.array_equal(a.path._geo, fresh.path._geo)
    np.testing.assert_array_equal(task_for(spec, DEFAULT_WORKSPACE).path._geo, fresh.path._geo)  # … not the next's
    t = task_for(DEFAULT_TARGET_TASKS[0], DEFAULT_WORKSPACE)
    ref = build_target_task(DEFAULT_TARGET_TASKS[0])
    for name in ("targets", "wall_points", "normals", "helpful"):
        np.testing.assert_array_equal(getattr(t, name), getattr(ref, name))


def test_path_intent_agrees_with_geometry(path_trial):
    a, meta = path_trial
    task = build_path_task(DEFAULT_PATH_TASKS[0])
    assert meta["completed"] and meta["source"] == "virtual"
    tip = a[:, [COL["x"], COL["y"]]]
    d = np.min(
        np.hypot(tip[:, None, 0] - task.obstacles[None, :, 0], tip[:, None, 1] - task.obstacles[None, :, 1]), axis=1
    )
    intent = a[:, COL["intent"]]
    p = meta["params"]
    # intentional samples only near an obstacle (within the detour's reach along the path)
    assert d[intent == 1].max() < (p["detour_width"] + 1.0) * task.obstacle_radius
    # every obstacle is detoured: the tip passes it outside the tube with intent +1 and a guidance force
    pen = a[:, COL["penetration"]]
    for k in range(len(task.obstacles)):
        near = np.hypot(tip[:, 0] - task.obstacles[k, 0], tip[:, 1] - task.obstacles[k, 1]) < task.obstacle_radius * 2
        assert (intent[near] == 1).any() and (pen[near & (intent == 1)] > 0).any()
    f = np.hypot(a[:, COL["fx"]], a[:, COL["fy"]])
    assert f[intent == 1].mean() > 3 * f[intent == -1].mean()  # detours push, accidental exits are weak


def test_target_intent_pushes_only_at_not_helpful_walls(target_trial):
    a, meta = target_trial
    task = build_target_task(DEFAULT_TARGET_TASKS[0])
    assert meta["completed"]
    el = a[:, COL["element"]].astype(int)
    pen = a[:, COL["penetration"]]
    intent = a[:, COL["intent"]]
    active = el >= 0
    not_helpful = np.zeros(len(a), bool)
    not_helpful[active] = ~task.helpful[el[active]]
    assert (intent[intent == 1] == 1).all() and np.all(not_helpful[intent == 1])  # +1 only for not-helpful
    for k in range(len(task.targets)):
        inside = (el == k) & (pen > 0)
        if not task.helpful[k]:
            assert inside.any() and pen[inside].max() > 0.5e-3  # pushed through the wall
            assert pen[inside].max() < task.spec.d_not_helpful + 0.5e-3  # … and stopped on the target
            assert (intent[inside] == 1).mean() > 0.5
        else:
            assert (intent[inside] == -1).all()  # contacts are unintentional
            if inside.any():
                assert pen[inside].max() < 1.5e-3  # light touches


def test_cohort_order_and_executor_independence():
    specs = [DEFAULT_PATH_TASKS[5], DEFAULT_TARGET_TASKS[4]]
    with ThreadPoolExecutor(max_workers=2) as ex:
        out = [(s.code, m["task_index"], _hash(_stable(a))) for s, _, a, m in simulate_cohort(2, 11, specs, ex)]
    assert [(c, j) for c, j, _ in out] == [("V01", 0), ("V01", 1), ("V02", 0), ("V02", 1)]
    subj = draw_subjects(2, 11)[1]
    a, _ = simulate_trial(subj, specs[1], 11, 1)
    assert out[3][2] == _hash(_stable(a))


def _fingerprint(samples: np.ndarray, meta: dict) -> tuple[int, str, int]:
    """A `finish` for simulate_cohort: module-level (picklable), run where the trial ran."""
    return len(samples), _hash(_stable(samples)), os.getpid()


def test_finish_runs_in_the_worker_and_replaces_the_samples():
    """simulate_cohort(finish=f) yields f(samples, meta) computed in the worker process (so raw samples
    need not cross to the parent), equal to f applied to the same trial here."""
    specs = [DEFAULT_PATH_TASKS[5], DEFAULT_TARGET_TASKS[4]]
    with ProcessPoolExecutor(max_workers=1) as ex:
        out = [(s.index, m["task_index"], f) for s, _, f, m in simulate_cohort(1, 11, specs, ex, finish=_fingerprint)]
    subj = draw_subjects(1, 11)[0]
    for _, j, (n, h, pid) in out:
        a, meta = simulate_trial(subj, specs[j], 11, j)
        assert (n, h) == _fingerprint(a, meta)[:2]
        assert pid != os.getpid()  # computed in the worker

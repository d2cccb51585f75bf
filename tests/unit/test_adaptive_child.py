"""The servo child's recogniser (backend/runner/adaptive_child.py `make_assist`) from the plain job the parent
sends — the model's saved bytes, Γ, the calibrator's dict — drives a mouse trial's loop (device_link `build`)
exactly as the offline replay of its recorded rows does (scaled=True), here with the modulate policy."""

from __future__ import annotations

import io

import numpy as np

from backend.db.adaptive_store import read_channels, write_channels
from backend.db.engine import Database
from backend.db.sample_writer import write_trial
from backend.runner import device_link
from backend.runner.adaptive_child import make_assist
from device.adaptation import ModulatePolicy
from device.default_protocol import DEFAULT_PROTOCOL
from device.loop_runners import run_fast
from device.loop_state import FixedHand
from device.tasks import build_task
from device.workspace import DEFAULT_WORKSPACE
from models import registry
from models.baseline import ForceBaseline
from models.intent_probability import IntentCalibrator, fit_calibrator
from models.online import trigger_gamma
from models.replay import CHANNELS, replay
from tests.unit.synthetic_segments import synthetic_segments


def _job():
    model = ForceBaseline().fit(synthetic_segments(3))
    validation = synthetic_segments(5)
    buf = io.BytesIO()
    model.save(buf)
    return {
        "model": buf.getvalue(),
        "kind": "path",
        "gamma": trigger_gamma(model, validation, 0.9),
        "calibrator": fit_calibrator(model, validation, "isotonic").to_dict(),
        "policy": "modulate",
        "policy_params": {"floor": 0.2},
        "rule": "revert",
        "period": 35,
    }


def test_the_childs_assist_equals_the_replay_of_the_recorded_rows_and_survives_the_store(tmp_path):
    job = _job()
    task = build_task(DEFAULT_PROTOCOL[0], DEFAULT_WORKSPACE)
    sx, sy = device_link.start_point(task)
    assist = make_assist(job)
    loop, _, recorder = device_link.build(task, DEFAULT_WORKSPACE, FixedHand(sx, sy + 0.008), None, assist=assist)
    run_fast(loop, 1500)
    samples = np.asarray(recorder.to_array(), dtype=float)
    live = assist.channels()
    model = registry.load(io.BytesIO(job["model"]))
    cal = IntentCalibrator.from_dict(job["calibrator"])
    offline = replay(samples, model, ModulatePolicy(floor=0.2), job["gamma"], calibrator=cal, scaled=True)
    assert len(samples) == 1500 and (live["segment"] >= 0).any()
    assert live["scale"].min() < 0.99  # modulate really scaled the constraint: the rows carry s·f₀
    for name in CHANNELS:
        np.testing.assert_allclose(live[name], offline[name], rtol=0, atol=1e-9, err_msg=name)
    assert assist.latest() == (live["score"][-1], live["decision"][-1], live["scale"][-1], live["p"][-1])
    # the stored form is bit for bit what the loop computed
    url = f"sqlite:///{tmp_path / 'aclab.db'}"
    Database(url).startup()
    trial = write_trial(url, samples, task_snapshot={"kind": "path", "spec": {}})
    write_channels(url, trial, live, {"gamma": job["gamma"]})
    stored, meta = read_channels(url, trial)
    assert meta == {"gamma": job["gamma"]} and set(stored) == set(CHANNELS)
    for name in CHANNELS:
        np.testing.assert_array_equal(stored[name], live[name])
        assert stored[name].dtype == live[name].dtype
    assert read_channels(url, trial + 1) is None


def test_a_streaming_recogniser_in_the_child_scores_the_live_rows_as_its_replay():
    """Prefix boosting on the device set in the servo child: its stream takes each live row (the device signals)
    and its channels equal the replay of the recorded rows."""
    from models.prefix_boost import PrefixBoost
    from tests.unit.test_prefix_boost import _with_device

    model = PrefixBoost(feature_set="device", max_iter=30, min_samples_leaf=20).fit(_with_device(synthetic_segments(8)))
    buf = io.BytesIO()
    model.save(buf)
    job = {"model": buf.getvalue(), "kind": "path", "gamma": -1e9, "calibrator": None, "policy": "yield",
           "policy_params": {"floor": 0.2}, "rule": "revert", "period": 35}  # fmt: skip  # Γ: every instant flags
    task = build_task(DEFAULT_PROTOCOL[0], DEFAULT_WORKSPACE)
    sx, sy = device_link.start_point(task)
    assist = make_assist(job)
    assert assist.scorer._stream is not None and assist.n_observed == 0
    loop, _, recorder = device_link.build(task, DEFAULT_WORKSPACE, FixedHand(sx, sy + 0.008), None, assist=assist)
    run_fast(loop, 1500)
    samples = np.asarray(recorder.to_array(), dtype=float)
    live = assist.channels()
    from device.adaptation import YieldPolicy

    offline = replay(
        samples, registry.load(io.BytesIO(job["model"])), YieldPolicy(floor=0.2), job["gamma"], scaled=True
    )
    assert np.isfinite(live["score"]).any() and live["scale"].min() < 0.99
    for name in CHANNELS:
        np.testing.assert_allclose(live[name], offline[name], rtol=0, atol=1e-9, err_msg=name, equal_nan=True)

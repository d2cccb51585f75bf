"""Issue 17 §4 inside the live servo process: a real `aclab serve`, a force-baseline model trained and stored as
the live-recognition tests do (tests/api/adaptive_fixtures.py), attached to a path item with policy yield,
then modulate, and the same trial without a model (fixed) beside them; each trial is driven by a scripted
subject hand over the pointer websocket (no browser on the cores): along the tube for 0.5 s, then 4 mm out of
it for 1 s, again and again.

Figures per trial, as the servo process measured them (device/loop_runners.py RealTimeRunner, published at
the trial's end in the session's last_trial figures):
  * the servo step's duration inside the child (perf_counter around loop.step, the assist's scorer and
    policy included): p50 / p99 / max µs — goal p99 ≤ 200 µs with the scorer and the policy;
  * the real-time block |m − 1| (goal < 1e-3) and the lag p99 / max (goal ≤ 10 ms), deadline misses;
  * for the adaptive trials: segments, decided segments, the lowest scale, and the largest difference
    between the stored channels and the offline replay of the stored rows (models/replay.py, scaled=True).

    .venv/bin/python bench/bench_adaptive_live.py [--seconds 8]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from backend.analysis.replay import resolve_model  # noqa: E402
from backend.db.engine import Store  # noqa: E402
from backend.db.samples import read_samples  # noqa: E402
from bench.header import header  # noqa: E402
from device.adaptation import make_policy  # noqa: E402
from models.intent_probability import IntentCalibrator  # noqa: E402
from models.replay import CHANNELS, replay  # noqa: E402
from tests.api.adaptive_fixtures import adaptive_models, run_live_trial  # noqa: E402
from tests.support import live_server, operator_client  # noqa: E402

POLICIES = {"yield": {"floor": 0.2, "ramp": 0.05}, "modulate": {"floor": 0.2}}


def weaving_hand(t: float) -> tuple[float, float]:
    """Along the tube (y = −30 mm, r = 2 mm) for 0.5 s, then 6 mm off its axis for 1 s, every 1.5 s."""
    x = -0.018 + 0.004 * ((t / 6.0) % 1.0)
    return (x, -0.030) if t % 1.5 < 0.5 else (x, -0.024)


def replay_gap(url: str, trial_id: int, setting: dict, channels: dict) -> float:
    """max |stored − replay| over every channel of an adaptive trial."""
    model, _, _ = resolve_model(Store(url), str(setting["model_id"]))
    cal = IntentCalibrator.from_dict(setting["calibrator"]) if setting.get("calibrator") else None
    policy = make_policy(setting["policy"], **setting["policy_params"])
    offline = replay(
        read_samples(url, trial_id), model, policy, float(setting["gamma"]), setting["period"], setting["rule"],
        cal, scaled=True, task_kind="path",
    )  # fmt: skip
    got = {k: np.array([np.nan if v is None else v for v in channels[k]], dtype=float) for k in CHANNELS}
    return max(float(np.nanmax(np.abs(got[k] - offline[k]), initial=0.0)) for k in CHANNELS)


def line(name: str, fig: dict, extra: str = "") -> str:
    us = {k: 1e6 * fig[f"step_{k}"] for k in ("p50", "p99", "max")}
    return (
        f"  [{name}] {int(fig['samples'])} samples: servo step p50 {us['p50']:.0f} µs  p99 {us['p99']:.0f} µs  "
        f"max {us['max']:.0f} µs (goal p99 ≤ 200 µs)  |m − 1| = {abs(fig['m'] - 1):.2e} (goal < 1e-3)  "
        f"lag p99 {1e3 * fig['lag_p99']:.3f} ms  max {1e3 * fig['lag_max']:.3f} ms (goal ≤ 10 ms)  "
        f"misses {int(fig['misses'])}  SCHED_FIFO: {bool(fig['rt_scheduled'])}{extra}"
    )


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=8.0, help="duration of each scripted trial")
    a = ap.parse_args()
    print(header())
    print(f"bench_adaptive_live — a live path trial per setting, scripted hand at 100 Hz, {a.seconds:.0f} s each")
    with tempfile.TemporaryDirectory() as tmp, live_server(Path(tmp)) as server, operator_client(server.base_url) as op:
        url = server.database_url
        models = adaptive_models(url)
        tid, _, fig = run_live_trial(server, op, None, weaving_hand, a.seconds)
        print(line("fixed", fig))
        for policy, params in POLICIES.items():
            body = {"model_id": models["path"], "sp": 0.9, "policy": policy, "policy_params": params}
            tid, setting, fig = run_live_trial(server, op, body, weaving_hand, a.seconds)
            ch = op.get(f"/api/trials/{tid}/adaptive").json()["channels"]
            seg, dec, scale = (np.asarray(ch[k], dtype=float) for k in ("segment", "decision", "scale"))
            decided = len({int(s) for s, d in zip(seg, dec) if s >= 0 and d == 1})
            extra = (
                f"\n      model {models['path']} (force baseline), Γ = {float(setting['gamma']):.4g}: "
                f"{len(set(seg[seg >= 0].astype(int)))} segments, {decided} decided intentional, lowest scale "
                f"{scale.min():.3f}; max |stored − replay| over the channels {replay_gap(url, tid, setting, ch):.1e}"
                f" (must be ≤ 1e-9)"
            )
            print(line(f"adaptive {policy}", fig, extra))
    print(
        f"  machine: {os.cpu_count()} cores, load average at the end {', '.join(f'{x:.2f}' for x in os.getloadavg())}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Synthetic but recording-like 1 kHz trial rows (for bench_store.py and tests/unit/test_store.py):
smooth joint/tip/hand trajectories with encoder quantisation and FOAW-like velocity noise, force bursts
that are exactly zero between contacts, integer codes for element/intent/phase, a CPU clock with jitter."""

from __future__ import annotations

import numpy as np

from backend.db.samples import CHANNEL_NAMES


def synthetic_trial(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 1e-3
    a = np.zeros((n, len(CHANNEL_NAMES)))
    col = {name: i for i, name in enumerate(CHANNEL_NAMES)}
    a[:, col["t_sim"]] = t
    a[:, col["t_cpu"]] = 1234.5 + t + np.cumsum(rng.normal(0, 2e-6, n))
    enc = 2 * np.pi / 15000  # encoder quantum (rad)
    for k in range(3):
        q = 0.3 * np.sin(2 * np.pi * (0.2 + 0.05 * k) * t + k)
        a[:, col[f"q{k}"]] = np.round(q / enc) * enc
    x = 0.06 * np.sin(2 * np.pi * 0.1 * t)
    y = -0.035 + 0.02 * np.sin(2 * np.pi * 0.23 * t)
    a[:, col["x"]], a[:, col["y"]], a[:, col["z"]] = x, y, 1e-5 * rng.normal(size=n)
    grad = (lambda v: np.gradient(v, 1e-3)) if n > 1 else (lambda v: np.zeros(n))
    a[:, col["vx"]] = grad(x) + rng.normal(0, 1e-3, n)
    a[:, col["vy"]] = grad(y) + rng.normal(0, 1e-3, n)
    a[:, col["vz"]] = rng.normal(0, 1e-4, n)
    a[:, col["hx"]], a[:, col["hy"]], a[:, col["hz"]] = x + 1e-3, y - 1e-3, 0.0
    contact = np.sin(2 * np.pi * 0.5 * t) > 0.6
    pen = np.where(contact, 1e-3 * (np.sin(2 * np.pi * 0.5 * t) - 0.6), 0.0)
    a[:, col["fx"]] = 500 * pen * 0.8
    a[:, col["fy"]] = -500 * pen * 0.6
    a[:, col["penetration"]] = pen
    a[:, col["fbx"]] = 0.0
    for k in range(3):
        tau = 0.01 * np.sin(2 * np.pi * 0.3 * t + k) + 1e-4 * rng.normal(size=n)
        a[:, col[f"tau_cmd{k}"]] = tau
        a[:, col[f"tau{k}"]] = np.clip(tau, -0.35, 0.35)
    a[:, col["element"]] = np.where(contact, 2, -1)
    a[:, col["xeq_x"]], a[:, col["xeq_y"]] = np.where(contact, x - pen, x), y
    a[:, col["intent"]] = np.where(contact, 1, 0)
    a[:, col["phase"]] = 2 + (t > (n - 1) * 1e-3 / 2)
    return a


def fill_store(url: str, target_mb: float, seed: int = 0, trial_s: float = 60.0) -> int:
    """Add virtual trials to the (started) store at `url` until its file holds ≥ `target_mb` MB of samples:
    one synthetic trial is encoded once and stored again and again (a backup or restore test needs the bytes,
    not distinct recordings); returns the number of trials added."""
    from sqlalchemy import select

    from backend.db import Database
    from backend.db.models import Task
    from backend.db.sample_writer import encode_samples, write_trials

    db = Database(url)
    with db.session() as s:
        task = s.scalar(select(Task.id).where(Task.kind == "path").order_by(Task.id))
    enc = encode_samples(synthetic_trial(int(trial_s * 1000), seed=seed))
    per = sum(len(blob) for _n, _t, blob in enc.chunks) / 1e6
    n = int(np.ceil(target_mb / per))
    for start in range(0, n, 10):  # ten trials per transaction
        batch = [
            dict(samples=enc, task_id=task, source="virtual", params={"seed": seed, "copy": k})
            for k in range(start, min(n, start + 10))
        ]
        write_trials(url, batch)
    return n

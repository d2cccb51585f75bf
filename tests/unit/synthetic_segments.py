"""Synthetic force segments for classifier tests (used until/alongside real virtual cohorts).

Both classes start with the same ramp-slope distribution (so early force looks alike); intentional
segments keep rising for ~1 s to a peak and fall back, unintentional ones stop after 0.1–0.4 s.
"""

from __future__ import annotations

import numpy as np

from models.segments import Segment


def synthetic_segment(
    label: int, rng: np.random.Generator, trial_id: int = 1, start: int = 0, subject: str = "S00", kind: str = "path"
) -> Segment:
    slope = rng.uniform(1.0, 3.0)  # N/s, same for both classes
    t_peak = rng.uniform(0.8, 1.4) if label == 1 else rng.uniform(0.1, 0.4)
    t_fall = rng.uniform(0.4, 0.9) if label == 1 else rng.uniform(0.05, 0.2)
    n = int(round((t_peak + t_fall) * 1000))
    t = np.arange(n) / 1000.0
    env = np.where(t < t_peak, slope * t, slope * t_peak * (1 - (t - t_peak) / t_fall))
    noise = 0.02 * rng.standard_normal(n) + 0.01 * np.sin(2 * np.pi * rng.uniform(8, 12) * t)
    force = np.abs(env + noise) + 1e-3
    return Segment(
        trial_id=trial_id,
        subject=subject,
        task_kind=kind,
        start=start,
        end=start + n,
        t_start=start / 1000,
        t_end=(start + n - 1) / 1000,
        force=force,
        penetration=force / 300.0,
        label=label,
        truth=label,
    )


def synthetic_segments(n_per_class: int = 30, seed: int = 0, n_subjects: int = 4, kind: str = "path"):
    rng = np.random.default_rng(seed)
    segs = []
    for i in range(2 * n_per_class):
        label = 1 if i % 2 == 0 else -1
        segs.append(
            synthetic_segment(
                label, rng, trial_id=i // 4, start=10_000 * (i % 4), subject=f"S{i % n_subjects:02d}", kind=kind
            )
        )
    return segs

"""Saved with the code path before the estimator refactor (commit 1d9890b); kept to test that old models still load."""

import json
from pathlib import Path

import numpy as np

from models.registry import create
from tests.unit.synthetic_segments import synthetic_segments

out = Path("tests/unit/legacy_models")
segs = synthetic_segments(12, seed=3)
probe = synthetic_segments(2, seed=99)
times = np.array([0.01, 0.05, 0.1, 0.3, 0.6, 1.0, 2.0])
expected = {}
for name, params in [
    ("baseline", {}),
    ("hmm", dict(n_states=3, n_restarts=1, n_iter=5, max_buffers=60)),
    ("stnn", dict(epochs=10)),
    ("spnn", dict(epochs=10, mode="prefixes")),
]:
    clf = create(name, **params).fit(segs)
    clf.set_dataset(7, 3)
    clf.save(out / f"{name}.npz")
    expected[name] = [clf.score_over_time(s, times).tolist() for s in probe]
(out / "expected_scores.json").write_text(
    json.dumps(
        {
            "generated_at_commit": "1d9890b",
            "train": "synthetic_segments(12, seed=3)",
            "probe": "synthetic_segments(2, seed=99)",
            "times": times.tolist(),
            "scores": expected,
        },
        indent=1,
    )
    + "\n"
)

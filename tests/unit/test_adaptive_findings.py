"""docs/adaptive/findings.json and the page rendered from it: the settings the findings claim (≥ 5 cohorts
not used before, Γ from other people), the pooled rows reproduced from the committed per-subject figures,
the Pareto front on constructed points, and the rendered page up to date."""

from __future__ import annotations

import json

import numpy as np
import pytest

from models.adaptive_figures import FIGURES, pooled_compare
from models.adaptive_study import TRAIN_SEED_OFFSET
from tests.support import ROOT, load_script

FINDINGS = ROOT / "docs" / "adaptive" / "findings.json"


@pytest.fixture(scope="module")
def findings() -> dict:
    return json.loads(FINDINGS.read_text())


def test_the_findings_are_over_five_fresh_cohorts_with_gamma_from_other_people(findings):
    st = findings["settings"]
    assert len(st["seeds"]) >= 5 and not set(st["seeds"]) & {1, 2, 3}  # not the seeds of the earlier findings
    assert st["train_seeds"] == [s + TRAIN_SEED_OFFSET for s in st["seeds"]]
    assert not set(st["train_seeds"]) & set(st["seeds"]) and st["subjects"] == 12
    assert "+changes" not in findings["header"]
    assert len(findings["studies"]) == len(st["models"]) * len(st["sps"]) * len(st["seeds"])


def _array(rows: list) -> np.ndarray:
    return np.array([[np.nan if x is None else x for x in r] for r in rows], dtype=float)


def test_every_pooled_row_follows_from_the_committed_per_subject_figures(findings):
    B = findings["settings"]["bootstrap"]["B"]
    for p in findings["pooled"]:
        rows = [s for s in findings["studies"] if (s["model"], s["sp"]) == (p["model"], p["sp"])]
        assert [r["seed"] for r in rows] == p["seeds"] == findings["settings"]["seeds"]
        per = [{b: _array(r["per_subject"][b]) for b in ("fixed", "adaptive")} for r in rows]
        again = pooled_compare(per, n_boot=B, boot_seed=0)
        for name in FIGURES:
            for part in ("fixed", "adaptive", "difference"):
                got, want = again["figures"][name][part], p["figures"][name][part]
                for k in ("value", "lo", "hi"):
                    assert got[k] == pytest.approx(want[k], rel=1e-9, abs=1e-15), (p["model"], p["sp"], name, part)
        assert p["push_lowered_in"] == sum(r["push_lowered"] for r in rows)
        lo = [r["figures"]["accidental_pen"]["difference"]["lo"] for r in rows]
        assert p["deeper_in"] == sum(v is not None and v > 0 for v in lo)


def _point(model, sp, pen, push):
    cell = {"value": None}
    return {
        "model": model,
        "sp": sp,
        "figures": {
            "accidental_pen": {"difference": {**cell, "value": pen}},
            "push_mean": {"difference": {**cell, "value": push}},
        },
    }


def test_the_pareto_front_keeps_the_points_no_other_beats_on_both_figures():
    render = load_script("docs/adaptive/render.py")
    pts = [
        _point("a", 0.8, 0.30, -0.20),  # lightest push: on the front
        _point("a", 0.9, 0.35, -0.10),  # beaten by a 0.8 on both
        _point("b", 0.8, 0.10, -0.12),  # on the front
        _point("b", 0.9, 0.00, -0.01),  # shallowest: on the front
        _point("b", 0.99, 0.00, -0.01),  # the same point again (same Γ): counted once
        _point("c", 0.8, 0.12, -0.12),  # beaten by b 0.8 (equal push, deeper)
    ]
    front = [(p["model"], p["sp"]) for p in render.pareto_front(pts)]
    assert front == [("a", 0.8), ("b", 0.8), ("b", 0.9)]


def test_the_findings_page_and_figure_are_rendered_from_the_committed_json():
    render = load_script("docs/adaptive/render.py")
    assert render.main(["--check"]) == 0, "docs/adaptive/findings.md or .svg is stale: run docs/adaptive/render.py"

"""docs/recognisers.md is the rendering of the committed docs/recognisers/study.json (no figure typed), and the
goal's verdict follows the intervals: met only when every paired median-latency difference lies below 0 and
the realised false alarms stay within nominal + 0.03."""

from __future__ import annotations

import importlib.util
import json

from tests.support import ROOT


def _render():
    spec = importlib.util.spec_from_file_location("recognisers_render", ROOT / "docs" / "recognisers" / "render.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)  # type: ignore[union-attr]
    return mod


def test_the_page_is_the_rendering_of_the_committed_study():
    doc = json.loads((ROOT / "docs" / "recognisers" / "study.json").read_text())
    ad = ROOT / "docs" / "recognisers" / "adaptive.json"
    fi = ROOT / "docs" / "adaptive" / "findings.json"
    extra = (json.loads(ad.read_text()), json.loads(fi.read_text())) if ad.exists() else (None, None)
    assert (ROOT / "docs" / "recognisers.md").read_text() == _render().render(doc, *extra)
    assert len(doc["settings"]["seeds"]["novice"]) >= 5 and doc["settings"]["subjects"] == 12
    assert "git " in doc["header"] and "+changes" not in doc["header"]


def _row(who, fig, level, value, lo, hi, n=5):
    return {"who": who, "figure": fig, "level": level, "at": None, "value": value, "lo": lo, "hi": hi,
            "cohorts": [value] * n, "cohorts_lo": [lo] * n, "cohorts_hi": [hi] * n}  # fmt: skip


def _main(d_lo, d_hi, fa):
    rows = []
    for who in ("baseline", "contact time", "X"):
        rows.append(_row(who, "false_alarm", 0.9, fa if who == "X" else 0.1, 0.05, 0.15))
    for b in ("baseline", "contact time"):
        rows.append(_row(f"X|{b}", "latency_median", 0.9, (d_lo + d_hi) / 2, d_lo, d_hi))
    return {f"{k} truth": {"rows": rows} for k in ("path", "target")}


def test_the_goal_needs_every_interval_below_zero_and_few_false_alarms():
    r = _render()
    _, s = r.goal(_main(-0.5, -0.1, 0.12))
    assert s == [{"name": "X", "met": True, "excluded": 4, "fa_hi": [0.15, 0.15]}]
    _, s = r.goal(_main(-0.5, 0.01, 0.12))  # an interval touching 0: not met
    assert s[0]["met"] is False and s[0]["excluded"] == 0
    _, s = r.goal(_main(-0.5, -0.1, 0.14))  # faster, but too many false alarms
    assert s[0]["met"] is False and s[0]["excluded"] == 4

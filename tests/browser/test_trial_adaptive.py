"""The trial page of a live adaptive trial (frontend/static/trial.js `adaptive`): the recogniser's score
against Γ, the decisions and the assistance scale over time, from GET /api/trials/{id}/adaptive, in Debian's
Chromium; a plain (fixed) mouse trial shows no such panel.  Both trials are run live against the real server
with the scripted subject hand of the API tests.  Screenshot in test-artifacts/."""

from __future__ import annotations

import numpy as np
import pytest

from tests.api.adaptive_fixtures import adaptive_models, run_live_trial
from tests.support import chromium_page, operator_login, screenshot

pytestmark = [pytest.mark.browser, pytest.mark.slow]


def push(t: float) -> tuple[float, float]:
    """Along the tube for 0.5 s, then 6 mm off its axis (4 mm out) until the end."""
    return (-0.015, -0.030) if t < 0.5 else (-0.015, -0.024)


def test_the_trial_page_shows_the_recognisers_channels_of_an_adaptive_trial_only(server, op):
    models = adaptive_models(server.database_url)
    body = {"model_id": models["path"], "sp": 0.9, "policy": "yield", "policy_params": {"floor": 0.2, "ramp": 0.05}}
    adaptive_id, setting, _ = run_live_trial(server, op, body, push, 2.5)
    plain_id, _, _ = run_live_trial(server, op, None, push, 1.5)
    ch = op.get(f"/api/trials/{adaptive_id}/adaptive").json()["channels"]
    segs = {s for s in ch["segment"] if s >= 0}
    decided = {s for s, d in zip(ch["segment"], ch["decision"]) if s >= 0 and d == 1}
    assert segs and decided and min(ch["scale"]) < 0.5  # the push is decided intentional and the wall yields
    with chromium_page((1400, 1000)) as page:
        operator_login(page, server.base_url)
        page.goto(f"{server.base_url}/ui/trial?id={adaptive_id}")
        page.wait_for_selector("#adaptive:not([hidden])", timeout=20000)
        info = page.inner_text("#adaptive-info")
        assert f"model #{models['path']} (baseline)" in info and "policy yield" in info, info
        assert f"Γ {float(setting['gamma']):#.4g}:" in info, info  # JavaScript's toPrecision(4)
        assert f"contact segments {len(segs)}, decided intentional {len(decided)}," in info, info
        assert f"lowest scale {min(ch['scale']):.3f}" in info, info
        # the score and Γ on one chart; the decision and the scale on the other (no p under yield)
        assert (
            page.locator("#plot-score path.score").count() == 1 and page.locator("#plot-score path.gamma").count() == 1
        )
        assert page.locator("#plot-assist path.decision").count() == 1
        assert page.locator("#plot-assist path.scale").count() == 1 and page.locator("#plot-assist path.p").count() == 0
        # the score line has a gap before the push's first decision instant (NaN → null → "M" restarts)
        d = page.get_attribute("#plot-score path.score", "d")
        assert d.startswith("M") and "L" in d
        # Γ's dashed line is flat: one y for every point
        ys = {float(pt.split(",")[1]) for pt in page.get_attribute("#plot-score path.gamma", "d")[1:].split("L")}
        assert len(ys) == 1
        # the scale line reaches below the decision line's top (it yielded to the floor)
        scale_y = [float(pt.split(",")[1]) for pt in page.get_attribute("#plot-assist path.scale", "d")[1:].split("L")]
        assert np.ptp(scale_y) > 10  # px: s fell from 1 towards the floor
        screenshot(page, "trial-adaptive")
        page.goto(f"{server.base_url}/ui/trial?id={plain_id}")
        page.wait_for_function("document.getElementById('trace-info').textContent.includes('points shown')")
        assert page.locator("#adaptive").is_hidden() and page.inner_text("#adaptive-info") == ""

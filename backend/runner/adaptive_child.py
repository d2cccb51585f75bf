"""Live recognition, servo-process side: the builder of an adaptive mouse trial (docs/contracts.md
"Adaptive protocol items").

`build_adaptive_trial` is device_link `build_trial` with `assist=AdaptiveAssist(...)` (models/replay.py: the
same OnlineScorer and policy code as the offline replay), built from the plain job that the parent prepared
(backend/runner/adaptive_link.py `job_of`: the model's stored bytes, Γ, the calibrator's dict).  The models
package (torch, scikit-learn) is imported when the child resolves this builder — at the job's arrival, before
the loop starts — so plain trials and the warm pool never pay for it.  Every publication carries the
recogniser's latest score, Γ, decision, scale and p (servo_layout ADAPTIVE_FIELDS); when the trial ends the
per-sample channels go to the store (backend/db/adaptive_store.py) before the trial row is ended.
"""

from __future__ import annotations

import io

from backend.db.adaptive_store import write_channels
from backend.db.engine import get_engine
from backend.runner import device_link
from device.adaptation import make_policy
from models import registry
from models.intent_probability import IntentCalibrator
from models.online import OnlineScorer
from models.replay import AdaptiveAssist

BUILDER = "backend.runner.adaptive_child:build_adaptive_trial"


def make_assist(job: dict) -> AdaptiveAssist:
    """AdaptiveAssist (scaled=True) from the parent's plain job (adaptive_link `job_of`)."""
    model = registry.load(io.BytesIO(job["model"]))
    scorer = OnlineScorer(model, float(job["gamma"]), int(job["period"]), job["rule"], job["kind"])
    scorer.warm_up()  # the model's compiled kernels load now, not at the first contact of the loop
    policy = make_policy(job["policy"], **job["policy_params"])
    cal = IntentCalibrator.from_dict(job["calibrator"]) if job.get("calibrator") else None
    return AdaptiveAssist(scorer, policy, cal, scaled=True)


def build_adaptive_trial(shared, d: dict, hand):
    """Servo-process builder of an adaptive trial: `d` as device_link `build_trial`'s plus "adaptive"."""
    assist = make_assist(d["adaptive"])
    setup = device_link.build_trial(shared, d, hand, assist=assist)
    gamma = assist.scorer.gamma
    base_finish = setup.finish

    def live() -> tuple[float, ...]:
        return (*assist.latest(), gamma)  # in ADAPTIVE_FIELDS order

    def finish(status: str, fig: dict) -> dict:
        try:  # the channels first, so an ended trial row has them; the samples are flushed even if they fail
            write_channels(get_engine(d["database"]), int(d["trial_id"]), assist.channels(), {"gamma": gamma})
        finally:
            out = base_finish(status, fig) if base_finish is not None else {}
        return out

    setup.live, setup.finish = live, finish
    return setup

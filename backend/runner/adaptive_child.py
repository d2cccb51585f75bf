"""Live recognition, servo-process side: the builder of an adaptive mouse trial (docs/contracts.md
"Adaptive protocol items").

`build_adaptive_trial` (Builder.ADAPTIVE) is device_link `build_trial` with `assist=AdaptiveAssist(...)` (models/replay.py: the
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
from backend.runner.servo_job import TrialJob
from device.adaptation import make_policy
from models import registry
from models.base import Classifier
from models.intent_probability import IntentCalibrator
from models.online import OnlineScorer
from models.replay import AdaptiveAssist


def make_assist(job: dict) -> AdaptiveAssist:
    """AdaptiveAssist (scaled=True) from the parent's plain job (adaptive_link `job_of`)."""
    model = registry.load(io.BytesIO(job["model"]))
    assert isinstance(model, Classifier)  # every registered class implements it (models/base.py)
    scorer = OnlineScorer(model, float(job["gamma"]), int(job["period"]), job["rule"], job["kind"])
    scorer.warm_up()  # the model's compiled kernels load now, not at the first contact of the loop
    policy = make_policy(job["policy"], **job["policy_params"])
    cal = IntentCalibrator.from_dict(job["calibrator"]) if job.get("calibrator") else None
    return AdaptiveAssist(scorer, policy, cal, scaled=True)


def build_adaptive_trial(shared, job: TrialJob, hand):
    """Servo-process builder of an adaptive trial: the job as device_link `build_trial`'s, `adaptive` set."""
    if job.adaptive is None:
        raise ValueError("adaptive: an adaptive trial's job carries its recogniser")
    assist = make_assist(job.adaptive)
    setup = device_link.build_trial(shared, job, hand, assist=assist)
    gamma = assist.scorer.gamma
    base_finish = setup.finish

    def live() -> tuple[float, ...]:
        return (*assist.latest(), gamma)  # in ADAPTIVE_FIELDS order

    def finish(status: str, fig: dict) -> dict:
        try:  # the channels first, so an ended trial row has them; the samples are flushed even if they fail
            write_channels(get_engine(job.database), job.trial_id, assist.channels(), {"gamma": gamma})
        finally:
            out = base_finish(status, fig) if base_finish is not None else {}
        return out

    setup.live, setup.finish = live, finish
    return setup

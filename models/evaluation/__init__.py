"""Evaluation over time in three conventions (thesis §2.4, Eq. 2.84–2.85; Tables 3.1–3.8), with intervals.

- thesis  (models.evaluation.thesis)  — the ROC at each t over all segments, an ended segment keeping its
  final score; kept so that the tables stand beside the thesis's.
- active  (models.evaluation.active)  — the ROC at each t over the segments still in contact at t, with the
  count of each class still in contact ("too few" below MIN_ACTIVE); survival curves.
- trigger (models.evaluation.trigger) — online: a segment is flagged at the first t its score exceeds Γ,
  Γ chosen so that at most 1 − Sp of the unintentional segments are ever flagged (the default headline).

models.evaluation.heldout scores the trigger at held-out operating points (Γ from calibration subjects, the
figures on other, test subjects) with Kaplan–Meier latency (latency.py) and intervals from a two-level cluster
bootstrap over cohorts and subjects (cluster2.py); models.evaluation.verdicts the paired verdicts against the
simple rules and the nets' training mode; models.evaluation.bootstrap a one-level cluster bootstrap over
subjects; models.evaluation.specs the recogniser specs ("stnn:prefixes").
"""

from models.evaluation.active import MIN_ACTIVE, ActiveEvaluation, active_auc, active_mask, evaluate_active, survival  # noqa: F401,E501
from models.evaluation.roc import (  # noqa: F401
    SP_LEVELS,
    _check,
    auc_over_time,
    confusion_at,
    rates_at,
    roc_curve_at,
    specificity_thresholds,
)
from models.evaluation.thesis import *  # noqa: F401,F403
from models.evaluation.thesis import (  # noqa: F401
    GRID_STEP,
    ROC_TIMES,
    confusion_entries,
    default_times,
    evaluate_classifier,
    evaluate_scores,
    penetration_at_times,
    score_matrix,
)
from models.evaluation.thesis_result import SE_TARGET, ClassifierEvaluation, TminRow, tmin_rows  # noqa: F401
from models.evaluation.trigger import TriggerEvaluation, evaluate_trigger, event_threshold, running_max  # noqa: F401

CONVENTIONS = {
    "thesis": "ROC at each time over all segments, an ended segment keeping its final score (as in the thesis; "
    "late specificity is then decided by contacts that have already ended).",
    "active": "ROC at each time over the segments still in contact then, with the count of each class still in "
    f"contact (fewer than {MIN_ACTIVE} of a class: too few, no figure).",
    "trigger": "online: a segment is flagged at the first time its score exceeds Γ during contact, with Γ set on "
    "calibration subjects so that at most 1 − Sp of their unintentional segments are ever flagged, and the "
    "figures measured on other (test) subjects: the realised false-alarm share beside the nominal 1 − Sp, "
    "Se(t) the share of intentional segments flagged by t, the detection latency by Kaplan–Meier (the headline "
    "convention).",
}

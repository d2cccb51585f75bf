"""Live recognition of a protocol item, parent side (docs/contracts.md "Adaptive protocol items").

`check_setting` validates an operator's setting when it is attached (before any session starts): the model
must exist and be trained on the item's task kind, Sp and the policy parameters must be valid; Γ and the
"modulate" calibrator are computed here once, with backend/analysis/replay.py `recogniser` (the same code as
`aclab replay`), and stored in the setting as plain values.  `job_of` turns the stored setting into the
servo child's part of the job at trial start: the model's stored bytes, Γ, the calibrator's dict — so the
child only unpickles and builds (backend/runner/adaptive_child.py), never fits anything.
"""

from __future__ import annotations

import math

from sqlalchemy.orm import Session

from backend.analysis.replay import recogniser
from backend.analysis_error import AnalysisError
from backend.db.engine import Store, get_engine
from backend.db.models import Dataset, FittedModel
from models.online import OnlineScorer

# setting keys as the operator gives them (schemas AdaptiveIn) → AnalysisError fields of `recogniser`
_FIELD = {"model": "model_id", "gamma": "model_id"} | {k: k for k in ("policy", "sp", "period", "rule", "calibration")}


def _json_float(v: float) -> float | str:
    """Γ as JSON every store accepts: a number, or "inf"/"-inf" (PostgreSQL's JSON has no Infinity)."""
    return v if math.isfinite(v) else str(v)


def check_setting(database, setting: dict, kind: str) -> dict:
    """The stored form of an operator's setting for an item of task `kind`, with its Γ and calibrator.

    Raises AnalysisError naming the setting's field (model_id, sp, policy, policy_params.<name>).
    """
    try:
        parts = recogniser(
            Store.of(database),
            str(int(setting["model_id"])),
            kind,
            setting["policy"],
            sp=float(setting["sp"]),
            gamma=None,
            period=int(setting["period"]),
            calibration=setting["calibration"],
            policy_params=dict(setting.get("policy_params") or {}),
        )
        OnlineScorer(parts["model"], parts["gamma"], int(setting["period"]), setting["rule"], kind)  # as the child will
    except ValueError as exc:  # AnalysisError (field, reason), or the scorer's "field: reason"
        name, reason = (exc.field, exc.reason) if isinstance(exc, AnalysisError) else str(exc).partition(": ")[::2]
        raise AnalysisError(_FIELD.get(name, f"policy_params.{name}"), reason) from None
    cal = parts["calibrator"]
    return {
        **setting,
        "classifier": parts["model"].name,
        "dataset_id": parts["dataset_id"],
        "gamma": _json_float(parts["gamma"]),
        "calibrator": cal.to_dict() if cal is not None else None,
    }


def job_of(database, setting: dict, kind: str) -> dict:
    """The servo child's adaptive job for a stored setting: {model (bytes), gamma, calibrator, policy, …}.

    Raises AnalysisError("model_id", …) when the model is gone or no longer of the item's task kind.
    """
    mid = int(setting["model_id"])
    with Session(get_engine(database)) as s:
        row = s.get(FittedModel, mid)
        if row is None or row.data is None:
            raise AnalysisError("model_id", f"no fitted model {mid} in the store (it was attached, then deleted)")
        ds = s.get(Dataset, row.dataset_id) if row.dataset_id is not None else None
        model_kind = (row.meta or {}).get("dataset_kind") or (ds.kind if ds is not None else None)
        blob = bytes(row.data)
    if model_kind != kind:
        raise AnalysisError("model_id", f"model {mid} was trained on {model_kind} segments, not {kind} ones")
    return {
        "model": blob,
        "kind": kind,
        "gamma": float(setting["gamma"]),
        "calibrator": setting.get("calibrator"),
        "policy": setting["policy"],
        "policy_params": dict(setting.get("policy_params") or {}),
        "rule": setting["rule"],
        "period": int(setting["period"]),
    }


def trial_params(setting: dict) -> dict:
    """What a live adaptive trial records in its params["adaptive"]: the setting (with Γ) and scaled=True
    (its rows carry the scaled force s·f₀: replay them with models.replay `replay(..., scaled=True)`)."""
    return {**setting, "scaled": True}

"""Replay a stored trial through a fitted model and an adaptation policy (models/replay.py): what the
adaptive constraint would have done (`aclab replay`; docs/method.md "Online recognition").

The model is a stored one (`fitted_models` id) or a model file (`BaseClassifier.save`).  It must have been
trained on segments of the trial's task kind (`dataset_kind` in its metadata).  Γ comes from the model's
validation half (its dataset) at the requested specificity, on the online decision instants
(models.online `trigger_gamma`); the "modulate" calibration from the same segments.  The operating point is
held out: the replayed trial's own subject is left out of those segments (docs/method.md §8, "Held-out
operating points"), so a trial of a validation subject is never replayed at a Γ chosen on its own contacts.  A model file carries
no validation set here: it needs an explicit Γ, and cannot be used with "modulate".  Every refusal is an
AnalysisError naming the field.
"""

from __future__ import annotations

import io
from pathlib import Path

from backend.analysis.datasets import load_dataset
from backend.analysis_error import AnalysisError
from backend.db.engine import Store
from backend.db.models import Dataset, FittedModel
from backend.db.samples import CHANNEL_NAMES, read_samples, trial_metadata
from device.adaptation import make_policy
from device.contract import COL
from models import registry
from models.base import BaseClassifier
from models.intent_probability import fit_calibrator
from models.online import DECISION_PERIOD, trigger_gamma
from models.replay import replay, summary


def resolve_model(store: Store, ref: str) -> tuple[BaseClassifier, str | None, int | None]:
    """(model, task kind it was trained on or None, dataset id or None) of a stored model id or a file path."""
    ref = str(ref).strip()
    if ref.isdigit():
        with store.session() as s:
            row = s.get(FittedModel, int(ref))
            if row is None or row.data is None:
                raise AnalysisError("model", f"no fitted model {ref} in the store")
            blob, meta, dataset_id = row.data, dict(row.meta or {}), row.dataset_id
            ds = s.get(Dataset, dataset_id) if dataset_id is not None else None
            kind = meta.get("dataset_kind") or (ds.kind if ds is not None else None)
        return registry.load(io.BytesIO(blob)), kind, dataset_id
    path = Path(ref)
    if not path.is_file():
        raise AnalysisError("model", f"{ref!r} is neither a stored model id nor a model file")
    try:
        model = registry.load(path)
    except (OSError, ValueError, KeyError) as exc:
        raise AnalysisError("model", f"cannot read the model file {ref!r}: {exc}") from None
    return model, model.metadata.get("dataset_kind"), None


# fields of models/device errors that are not options of their own: the validation set is the model's
_OPTION_OF = {"levels": "sp", "segments": "model", "labels": "model", "scores": "model"}


def _field_error(exc: ValueError) -> AnalysisError:
    """A ValueError "field: reason" of models/device as an AnalysisError naming the option it concerns."""
    field, _, reason = str(exc).partition(": ")
    if not reason:
        return AnalysisError("policy", str(exc))
    option = _OPTION_OF.get(field, field)
    return AnalysisError(option, reason if option == field else f"its validation set: {field}: {reason}")


def recogniser(
    store: Store,
    model_ref: str,
    kind: str,
    policy: str = "yield",
    *,
    sp: float = 0.95,
    gamma: float | None = None,
    period: int = DECISION_PERIOD,
    calibration: str = "isotonic",
    policy_params: dict | None = None,
    exclude_subject: str | None = None,
) -> dict:
    """The parts of a recogniser for trials of task `kind`: {model, policy, gamma, calibrator, dataset_id,
    calibration_subjects}.

    Γ (unless given) comes from the model's validation half at specificity `sp` (models.online
    `trigger_gamma`), the calibrator ("modulate" only, else None) from the same segments, leaving out the
    segments of `exclude_subject` (the subject whose trial is replayed).  Raises
    AnalysisError (field, reason) for an unknown or unreadable model, a model of another or unknown task kind
    (model), an Sp outside (0, 1] (sp), a model without a validation set and no Γ (gamma), "modulate" without
    one (policy), bad policy parameters (their name).
    """
    model, model_kind, dataset_id = resolve_model(store, model_ref)
    if model_kind is None:
        raise AnalysisError("model", f"model {model_ref}: its task kind is unknown (no dataset_kind in its metadata)")
    if model_kind != kind:
        raise AnalysisError(
            "model", f"model {model_ref} was trained on {model_kind} segments; this is a {kind} trial (task kind)"
        )
    if not 0.0 < sp <= 1.0:
        raise AnalysisError("sp", f"specificity must be in (0, 1], got {sp}")
    try:
        pol = make_policy(policy, **(policy_params or {}))
    except ValueError as exc:
        raise _field_error(exc) from None
    validation = None
    if gamma is None or policy == "modulate":
        if dataset_id is None:
            need = "gamma" if gamma is None else "policy"
            why = "give Γ" if gamma is None else "modulate calibrates p on it"
            raise AnalysisError(need, f"model {model_ref} has no stored validation set ({why})")
        _, _, validation = load_dataset(store, dataset_id)
        if exclude_subject:
            validation = [v for v in validation if v.subject != exclude_subject]
    try:
        if gamma is None:
            assert validation is not None  # loaded above whenever Γ is not given
            gamma = trigger_gamma(model, validation, sp, period)
        calibrator = None
        if policy == "modulate":
            assert validation is not None  # loaded above for "modulate"
            calibrator = fit_calibrator(model, validation, calibration, period)
    except ValueError as exc:
        raise _field_error(exc) from None
    return {
        "model": model,
        "policy": pol,
        "gamma": float(gamma),
        "calibrator": calibrator,
        "dataset_id": dataset_id,
        "calibration_subjects": sorted({v.subject for v in validation}) if validation is not None else None,
    }


def replay_trial(
    store: Store,
    trial_id: int,
    model_ref: str,
    policy: str = "yield",
    *,
    sp: float = 0.95,
    gamma: float | None = None,
    period: int = DECISION_PERIOD,
    rule: str = "revert",
    calibration: str = "isotonic",
    policy_params: dict | None = None,
) -> dict:
    """Replay one stored trial; returns the settings used, the channels and their summary.

    Raises AnalysisError (field, reason) for: an unknown trial (trial), an unknown or unreadable model, a
    model of another or unknown task kind (model), an Sp outside (0, 1] (sp), a model without a validation
    set and no Γ (gamma), "modulate" without one (policy), bad policy parameters (their name).
    """
    try:
        meta = trial_metadata(store, int(trial_id))
    except KeyError:
        raise AnalysisError("trial", f"no trial {trial_id} in the store") from None
    kind = meta["task_kind"]
    if [name for name, _ in meta["channels"]] != CHANNEL_NAMES:
        raise AnalysisError("trial", f"trial {trial_id} was recorded with another channel layout")
    parts = recogniser(
        store,
        model_ref,
        kind,
        policy,
        sp=sp,
        gamma=gamma,
        period=period,
        calibration=calibration,
        policy_params=policy_params,
        exclude_subject=meta.get("subject_code"),
    )
    model, pol, gamma, dataset_id = parts["model"], parts["policy"], parts["gamma"], parts["dataset_id"]
    try:
        samples = read_samples(store, int(trial_id))
        channels = replay(
            samples,
            model,
            pol,
            gamma,
            period=period,
            rule=rule,
            calibrator=parts["calibrator"],
            scaled=False,
            task_kind=kind,
        )
    except ValueError as exc:
        raise _field_error(exc) from None
    t = samples[:, COL["t_sim"]]
    return {
        "trial_id": int(trial_id),
        "task_kind": kind,
        "model": {"ref": str(model_ref), "classifier": model.name, "dataset_id": dataset_id},
        "calibration_subjects": parts["calibration_subjects"],
        "policy": pol.name,
        "policy_params": dict(policy_params or {}),
        "sp": float(sp),
        "gamma": float(gamma),
        "period": int(period),
        "rule": rule,
        "t": t,
        "channels": channels,
        "summary": summary(channels, t),
    }

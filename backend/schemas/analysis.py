"""Schemas of the analysis side: datasets, fitted models, evaluations, reports and their jobs."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field

from backend.schemas.common import JobOut, Out


class OptionsOut(Out):
    subjects: list[str]
    sources: list[str]
    trials: dict[str | None, int]
    classifiers: list[str]
    modes: list[str]
    default_mode: str
    cohorts: list[dict[str, Any]] = Field(
        [], description="cohorts with completed trials: id, name, preset, protocol_id, sweep (id or null), trials"
    )
    protocols: list[dict[str, Any]] = Field([], description="protocols: id, name")


class JobStarted(Out):
    job_id: str
    job: JobOut


class ReportStarted(JobStarted):
    report_id: int


class DatasetOut(Out):
    id: int
    name: str | None
    kind: str | None
    method: str | None = None
    seed: int | None = None
    sizes: dict[str, Any] = {}
    filters: dict[str, Any] = {}
    n_trials: int = 0
    labeller: Any = None
    include_flagged: bool = False  # the operator's choice: trials flagged by input quality included
    flagged_excluded: list[int] = []  # flagged trials the filter matched but the dataset left out
    sweep: dict[str, Any] | None = None  # a sweep's dataset: {"id": sweep id, "point": point number}
    created_at: str | None = None


class DatasetDetail(DatasetOut):
    n_models: int


class ModelOut(Out):
    id: int
    name: str | None
    dataset_id: int | None
    mode: Any = None
    seed: Any = None
    params: dict[str, Any] = {}
    n_train: int | None = None
    dataset_kind: Any = None
    versions: dict[str, Any] = {}
    created_at: str | None = None


class ModelDetail(ModelOut):
    metadata: dict[str, Any]


class EvaluationOut(Out):
    """The stored evaluation summary: ids and time, plus the summary keys of models/evaluation."""

    model_config = ConfigDict(extra="allow", protected_namespaces=())
    id: int
    model_id: int | None
    dataset_id: int | None
    created_at: str | None = None


class ConfusionOut(Out):
    t: float
    threshold: float
    matrix: list[list[int]]
    se: float
    sp: float
    rule: str


class ReportOut(Out):
    id: int
    title: str | None
    status: str | None = None
    error: str | None = None
    dataset_ids: list[int] = []
    headline: Any = None
    created_at: str | None = None
    html: str
    zip: str
    pdf: str


# ---------------------------------------------------------------- dataset preview
class KindCounts(BaseModel):
    trials: int
    segments: int
    intentional: int
    unintentional: int
    subjects: int


class FieldProblem(BaseModel):
    """One reason a selection cannot train, in FastAPI's 422 item shape."""

    loc: list[str | int]
    msg: str
    type: str


class DatasetPreviewOut(BaseModel):
    kinds: dict[str, KindCounts] = Field(description="per task kind the request selects")
    min_per_class: int = Field(description="segments of each class a task kind needs")
    problems: list[FieldProblem]
    can_train: bool
    flagged_left_out: int = Field(0, description="flagged trials the selection matched but leaves out")
    origins: dict[str, Any] = Field(
        {}, description="where the selected trials come from: cohorts and protocols, each [{id, name, trials}]"
    )

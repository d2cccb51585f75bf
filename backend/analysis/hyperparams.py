"""Bounded hyper-parameter overrides of POST /api/training, one model per classifier (issue 14: a request
must not be able to make a job allocate gigabytes or run for days).  The bounds are the OpenAPI schema;
anything unset keeps the classifier's default (models/*.py `defaults()`)."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field

MAX_HMM_STATES = 30
MAX_RESTARTS = 20
MAX_HIDDEN = 200
MAX_EPOCHS = 2000
MAX_PREFIXES = 40


States = Annotated[int, Field(ge=1, le=MAX_HMM_STATES)]
PrefixMs = Annotated[int, Field(ge=1, le=10_000)]


class _Params(BaseModel):
    model_config = ConfigDict(extra="forbid")


class HmmParams(_Params):
    n_states: States | Literal["bic"] | None = Field(None, description=f'states per HMM (1…{MAX_HMM_STATES}) or "bic"')
    buffer: int | None = Field(None, ge=2, le=2000, description="samples per observation buffer")
    step: int | None = Field(None, ge=1, le=2000, description="samples between buffers")
    min_covar: float | None = Field(None, gt=0, le=1.0)
    n_iter: int | None = Field(None, ge=1, le=500, description="EM iterations")
    n_iter_restart: int | None = Field(None, ge=1, le=200)
    tol: float | None = Field(None, gt=0, le=10.0)
    n_restarts: int | None = Field(None, ge=1, le=MAX_RESTARTS)
    seed: int | None = Field(None, ge=0, le=2**31 - 1)
    max_buffers: int | None = Field(None, ge=1, le=20000)
    bic_candidates: list[States] | None = Field(
        None, min_length=1, max_length=10, description=f"state counts to compare by BIC (each 1…{MAX_HMM_STATES})"
    )


class NetParams(_Params):
    n_hidden: int | None = Field(None, ge=1, le=MAX_HIDDEN, description=f"hidden units (1…{MAX_HIDDEN})")
    mode: Literal["whole", "prefixes"] | None = None
    prefix_ms: list[PrefixMs] | None = Field(None, min_length=1, max_length=MAX_PREFIXES)
    holdout: float | None = Field(None, ge=0.0, le=0.5)
    seed: int | None = Field(None, ge=0, le=2**31 - 1)
    epochs: int | None = Field(None, ge=1, le=MAX_EPOCHS, description=f"training epochs (1…{MAX_EPOCHS})")
    max_fail: int | None = Field(None, ge=1, le=100)
    mu: float | None = Field(None, gt=0, le=1e10)


class BaselineParams(_Params):
    pass


class TrainingParams(_Params):
    hmm: HmmParams | None = None
    stnn: NetParams | None = None
    spnn: NetParams | None = None
    baseline: BaselineParams | None = None

    def overrides(self) -> dict[str, dict]:
        """{classifier: {name: value}} of the values set (what backend.analysis.training.train expects)."""
        out = {}
        for name in ("hmm", "stnn", "spnn", "baseline"):
            p = getattr(self, name)
            if p is not None:
                out[name] = p.model_dump(exclude_none=True)
        return out

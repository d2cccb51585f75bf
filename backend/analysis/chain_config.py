"""The settings of one run of the analysis chain (backend/analysis/chain.py), each default declared once:
`aclab analyse` (backend/cli/parsers.py, backend/cli/analyse.py), the API's training and report bodies
(backend/api/analysis.py, backend/api/reports.py) and bench/bench_chain.py read their defaults here and
build a `ChainConfig`."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

from models.net_modes import DEFAULT_MODE
from models.registry import DEFAULT_CLASSIFIERS

SPLIT_METHODS = ("random", "subject")  # stratified random halves, or by subject (models.datasets)


def _frozen_tuple(values: Sequence | None) -> tuple | None:
    return None if values is None else tuple(values)


@dataclass(frozen=True)
class ChainConfig:
    """segments → datasets → training → evaluation → report (→ headline): what each stage is asked for.

    `filters`: backend.analysis.selection.TrialFilter's fields; `params`: {classifier: {hyper-parameter:
    value}} overrides; `out`: the report's folder (default <data dir>/reports/<id>); `workers`: processes of
    the training pool and the headline; `headline`: also the held-out protocol over `cohort_ids` (default
    every virtual cohort) for `headline_specs` (default `classifiers`); `n_boot`/`boot_seed`: the cluster
    bootstrap of every interval; `command`: what headline.json records as the command that made it."""

    seed: int = 0
    mode: str = DEFAULT_MODE
    method: str = "random"
    classifiers: tuple[str, ...] = tuple(DEFAULT_CLASSIFIERS)
    filters: Mapping = field(default_factory=dict)
    title: str = "aclab study"
    params: Mapping | None = None
    out: str | None = None
    workers: int = 1
    headline: bool = False
    cohort_ids: tuple[int, ...] | None = None
    n_boot: int = 1000
    boot_seed: int = 0
    headline_specs: tuple[str, ...] | None = None
    command: str = ""

    def __post_init__(self) -> None:  # sequences become tuples, mappings private copies: nothing shared mutates it
        object.__setattr__(self, "classifiers", tuple(self.classifiers))
        object.__setattr__(self, "filters", dict(self.filters or {}))
        object.__setattr__(self, "params", None if self.params is None else dict(self.params))
        object.__setattr__(self, "cohort_ids", _frozen_tuple(self.cohort_ids))
        object.__setattr__(self, "headline_specs", _frozen_tuple(self.headline_specs))


DEFAULTS = ChainConfig()  # the defaults, read by the CLI's parser and the API's bodies

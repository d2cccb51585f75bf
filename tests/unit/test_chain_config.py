"""ChainConfig (backend/analysis/chain_config.py): one home of the chain's defaults — the CLI's parser (kept
free of heavy imports, so it repeats them as literals) and the API's bodies must agree with it."""

from __future__ import annotations

import dataclasses

import pytest

from backend.analysis.chain_config import DEFAULTS, ChainConfig
from backend.cli import build_parser


def test_the_cli_defaults_are_the_chain_defaults():
    a = build_parser().parse_args(["analyse"])
    assert a.seed == DEFAULTS.seed
    assert a.mode == DEFAULTS.mode
    assert a.method == DEFAULTS.method
    assert tuple(a.classifiers.split(",")) == DEFAULTS.classifiers
    assert a.title == DEFAULTS.title
    assert a.out == DEFAULTS.out
    assert a.boot == DEFAULTS.n_boot
    assert a.boot_seed == DEFAULTS.boot_seed
    assert a.workers == DEFAULTS.workers


def test_the_api_bodies_default_to_the_chain_defaults():
    from backend.api.analysis import TrainingIn
    from backend.api.reports import ReportIn

    t = TrainingIn(dataset_id=1)
    assert (tuple(t.classifiers), t.mode, t.seed) == (DEFAULTS.classifiers, DEFAULTS.mode, DEFAULTS.seed)
    r = ReportIn(dataset_ids=[1])
    assert (r.title, r.boot) == (DEFAULTS.title, DEFAULTS.n_boot)


def test_a_config_is_frozen_and_owns_its_values():
    filters = {"source": "virtual"}
    cohorts = [3, 4]
    c = ChainConfig(filters=filters, cohort_ids=cohorts, classifiers=["hmm"])
    filters["source"] = "mouse"
    cohorts.append(5)
    assert c.filters == {"source": "virtual"} and c.cohort_ids == (3, 4) and c.classifiers == ("hmm",)
    with pytest.raises(dataclasses.FrozenInstanceError):
        c.seed = 1  # type: ignore[misc]
    assert dataclasses.replace(c, seed=1).seed == 1 and c.seed == 0

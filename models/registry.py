"""Classifier registry: name → class, so a fourth classifier is one `register` call away.

`create(name, **params)` builds an unfitted classifier; `load(path)` reads a saved one whatever its kind.
The built-in classes are registered by "module:Class" and imported on first `get`, so importing the
registry (the web service and every `aclab` command do) does not load torch before a net is asked for.
"""

from __future__ import annotations

import importlib
from collections.abc import Sequence

from models.base import BaseClassifier, read_saved

CLASSIFIERS: dict[str, type[BaseClassifier] | str] = {
    "baseline": "models.baseline:ForceBaseline",
    "contact_time": "models.baseline:ContactTimeBaseline",
    "hmm": "models.hmm:HMMClassifier",
    "stnn": "models.nets:StNN",
    "spnn": "models.nets:SpNN",
    "pboost": "models.prefix_boost:PrefixBoost",
    "hmm_sprt": "models.hmm_sequential:SequentialHMM",
    "teaser": "models.teaser:Teaser",
}

# the thesis' five (trained by default: `aclab analyse`, POST /api/models/train, the sweeps' choices)
DEFAULT_CLASSIFIERS: tuple[str, ...] = ("hmm", "stnn", "spnn", "baseline", "contact_time")

# how the pages name each classifier (GET /api/contract `classifiers`; the sweeps page's boxes)
LABELS: dict[str, str] = {
    "baseline": "force now",
    "contact_time": "contact time",
    "hmm": "HMM",
    "stnn": "StNN",
    "spnn": "SpNN",
    "pboost": "prefix boosting (force)",
    "hmm_sprt": "HMM-SPRT",
    "teaser": "TEASER",
}


def label(name: str) -> str:
    """The classifier's name in the pages (its registry name for one registered without a label)."""
    return LABELS.get(name, name)


def register(cls: type[BaseClassifier]) -> type[BaseClassifier]:
    """Add a classifier class under its `name` (usable as a decorator)."""
    if not getattr(cls, "name", None) or cls.name == "base":
        raise ValueError("cls.name: a registered classifier needs its own name")
    CLASSIFIERS[cls.name] = cls
    return cls


def names() -> list[str]:
    return list(CLASSIFIERS)


def get(name: str) -> type[BaseClassifier]:
    try:
        entry = CLASSIFIERS[name]
    except KeyError:
        raise ValueError(f"classifier: unknown {name!r}; known: {', '.join(CLASSIFIERS)}") from None
    if isinstance(entry, str):  # a built-in not imported yet
        module, _, attr = entry.partition(":")
        entry = register(getattr(importlib.import_module(module), attr))
    return entry


def preload(names: Sequence[str]) -> None:
    """Import these classifiers' classes (a pool process's first task: its imports, before its first fit)."""
    for name in names:
        get(name)


def create(name: str, **params) -> BaseClassifier:
    return get(name)(**params)


def load(path) -> BaseClassifier:
    """A saved classifier of any registered class (a path or binary file object)."""
    header, arrays = read_saved(path)
    return get(header["name"]).from_saved(header, arrays)

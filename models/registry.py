"""Classifier registry: name → class, so a fourth classifier is one `register` call away.

`create(name, **params)` builds an unfitted classifier; `load(path)` reads a saved one whatever its kind.
"""

from __future__ import annotations

from models.base import BaseClassifier, read_saved
from models.baseline import ContactTimeBaseline, ForceBaseline
from models.hmm import HMMClassifier
from models.nets import SpNN, StNN

CLASSIFIERS: dict[str, type[BaseClassifier]] = {}


def register(cls: type[BaseClassifier]) -> type[BaseClassifier]:
    """Add a classifier class under its `name` (usable as a decorator)."""
    if not getattr(cls, "name", None) or cls.name == "base":
        raise ValueError("cls.name: a registered classifier needs its own name")
    CLASSIFIERS[cls.name] = cls
    return cls


for _cls in (ForceBaseline, ContactTimeBaseline, HMMClassifier, StNN, SpNN):
    register(_cls)


def names() -> list[str]:
    return list(CLASSIFIERS)


def get(name: str) -> type[BaseClassifier]:
    try:
        return CLASSIFIERS[name]
    except KeyError:
        raise ValueError(f"classifier: unknown {name!r}; known: {', '.join(CLASSIFIERS)}") from None


def create(name: str, **params) -> BaseClassifier:
    return get(name)(**params)


def load(path) -> BaseClassifier:
    """A saved classifier of any registered class (a path or binary file object)."""
    header, arrays = read_saved(path)
    return get(header["name"]).from_saved(header, arrays)

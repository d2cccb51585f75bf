"""Datasets and fitted models in the store: a `models.datasets.Dataset` becomes a `datasets` row (its
JSON in `meta`) plus one `dataset_segments` row per segment (part "train" | "validation"); a fitted
classifier becomes a `fitted_models` row (`data` = the .npz bytes of `save`, `meta` = its metadata).
The segments must be stored first (backend.analysis.segments_store): dataset keys are segment ids.
"""

from __future__ import annotations

import io

from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.analysis.segments_store import load_segments
from backend.db.engine import Store
from backend.db.models import Dataset as DatasetRow
from backend.db.models import DatasetSegment, FittedModel
from models import registry
from models.base import BaseClassifier
from models.datasets import Dataset
from models.segments import Segment

PARTS = ("train", "validation")


def unique_name(s: Session, name: str) -> str:
    """`name`, or the first free "name #k" (k = 2, 3, …): dataset names are unique in the store, whoever
    builds them (the API, `aclab analyse`, a sweep)."""
    name = name[:190]
    taken = set(s.scalars(select(DatasetRow.name).where(DatasetRow.name.startswith(name, autoescape=True))))
    out, k = name, 2
    while out in taken:
        out, k = f"{name} #{k}", k + 1
    return out


def save_dataset(store: Store, dataset: Dataset, name: str = "") -> int:
    keys = dataset.train + dataset.validation
    if not all(str(k).isdigit() for k in keys):
        raise ValueError("dataset: segment keys must be store ids (save the segments first)")
    with store.session() as s, s.begin():
        row = DatasetRow(
            name=unique_name(s, name or dataset.name or f"{dataset.kind} {dataset.method} seed {dataset.seed}"),
            kind=dataset.kind,
            meta={"dataset": dataset.to_dict()},
        )
        s.add(row)
        s.flush()
        s.add_all(
            [
                DatasetSegment(dataset_id=row.id, segment_id=int(k), part=part)
                for part, ks in zip(PARTS, (dataset.train, dataset.validation))
                for k in ks
            ]
        )
        dataset.id = row.id
        return row.id


def load_dataset(store: Store, dataset_id: int) -> tuple[Dataset, list[Segment], list[Segment]]:
    """(Dataset, training segments, validation segments) in the stored order."""
    with store.session() as s:
        row = s.get(DatasetRow, int(dataset_id))
        if row is None or "dataset" not in (row.meta or {}):
            raise KeyError(f"dataset_id: no stored dataset {dataset_id}")
        ds = Dataset.from_dict(row.meta["dataset"])
    ds.id = int(dataset_id)
    train = load_segments(store, ids=[int(k) for k in ds.train])
    validation = load_segments(store, ids=[int(k) for k in ds.validation])
    return ds, train, validation


def save_fitted_model(store: Store, clf: BaseClassifier, dataset_id: int | None = None, name: str = "") -> int:
    buf = io.BytesIO()
    clf.save(buf)
    blob = buf.getvalue()
    with store.session() as s, s.begin():
        row = FittedModel(dataset_id=dataset_id, name=name or clf.name, kind=clf.name, meta=clf.metadata, data=blob)
        s.add(row)
        s.flush()
        return row.id


def load_fitted_model(store: Store, model_id: int) -> BaseClassifier:
    with store.session() as s:
        row = s.get(FittedModel, int(model_id))
        if row is None or row.data is None:
            raise KeyError(f"model_id: no stored model {model_id}")
        blob = row.data
    return registry.load(io.BytesIO(blob))

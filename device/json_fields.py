"""One typed JSON serialiser for dataclasses whose JSON only mirrors their fields (issue 28 §2).

`as_json(obj)` writes a dataclass as {field name: value} in field order: nested dataclasses as dicts, numpy
arrays and tuples as lists, numpy scalars as Python numbers, everything else as it is.  `from_json(cls, d)`
reads it back from the field annotations: arrays (JSON null → NaN), tuples, nested dataclasses, `X | None`,
lists; a missing key takes the field's default.  Plain values are not coerced, so a class's own validation
(`__post_init__`) still names the bad field.

Arrays keep non-finite values as they are (Python's json writes NaN) unless the field says otherwise:
`field(metadata=NULL_NONFINITE)` writes NaN/±inf as null, as `device.json_safe.json_safe` does.

A class whose JSON is not a mirror (renames, derived values, versioned formats) keeps its own
`to_dict`/`from_dict`; `as_json`/`from_json` call those for such a class nested in a mirrored one.

pydantic's TypeAdapter would also do this, but not for numpy arrays without a custom type per field, and it
coerces plain values (a bad workspace bound would fail in pydantic, not in Workspace.validate with its
field name); written by hand on `dataclasses.fields` (≈ 60 lines).
"""

from __future__ import annotations

import dataclasses
import types
import typing
from functools import cache
from typing import Any, Self

import numpy as np

from device.json_safe import json_safe

NULL_NONFINITE = {"json": "null_nonfinite"}


def as_json(obj: Any) -> Any:
    """JSON-ready copy of `obj` (see the module docstring)."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        own = None if isinstance(obj, JsonFields) else getattr(obj, "to_dict", None)
        if callable(own):
            return own()
        return {f.name: _field_json(getattr(obj, f.name), f) for f in dataclasses.fields(obj)}
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, (list, tuple)):
        return [as_json(v) for v in obj]
    if isinstance(obj, dict):
        return {k: as_json(v) for k, v in obj.items()}
    return obj


def _field_json(value: Any, f: dataclasses.Field) -> Any:
    if f.metadata.get("json") == "null_nonfinite" and isinstance(value, np.ndarray):
        return json_safe(np.asarray(value, float))
    return as_json(value)


@cache
def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def from_json(cls: type, d: dict, *, ignore_unknown: bool = False) -> Any:
    """Rebuild a `cls` instance from `as_json` output; unknown keys are a TypeError unless `ignore_unknown`."""
    hints = _hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = set(d) - names
    if unknown and not ignore_unknown:
        raise TypeError(f"{cls.__name__}: unknown field(s) {sorted(unknown)}")
    return cls(**{k: _read(hints[k], v) for k, v in d.items() if k in names})


def _nan_for_null(v: Any) -> Any:
    if isinstance(v, list):
        return [_nan_for_null(x) for x in v]
    return np.nan if v is None else v


def _read(tp: Any, v: Any) -> Any:
    """`v` (JSON) as annotation `tp` describes it."""
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        if v is None:
            return None
        inner = [a for a in args if a is not type(None)]
        return _read(inner[0], v) if len(inner) == 1 else v
    if tp is np.ndarray:
        return np.array(_nan_for_null(v))
    if isinstance(tp, type) and dataclasses.is_dataclass(tp):
        own = None if issubclass(tp, JsonFields) else getattr(tp, "from_dict", None)
        if callable(own):
            return own(v)
        return from_json(tp, v)
    if origin is list:
        return [_read(args[0], x) for x in v] if args else list(v)
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_read(args[0], x) for x in v)
        if len(args) != len(v):  # the wrong length: left to the class's own validation to name
            return tuple(v)
        return tuple(_read(a, x) for a, x in zip(args, v))
    if origin is dict or tp is dict:
        return dict(v)
    return v


class JsonFields:
    """Mixin: `to_dict`/`from_dict` of a dataclass whose JSON mirrors its fields (`as_json`/`from_json`).
    `JSON_IGNORE_UNKNOWN = True` on a class reads dicts of older/newer versions, dropping unknown keys."""

    JSON_IGNORE_UNKNOWN: typing.ClassVar[bool] = False

    def to_dict(self) -> dict:
        """Every field, JSON-ready (device.json_fields.as_json)."""
        return as_json(self)

    @classmethod
    def from_dict(cls, d: dict) -> Self:
        """Rebuild from `to_dict` output (device.json_fields.from_json)."""
        return from_json(cls, d, ignore_unknown=cls.JSON_IGNORE_UNKNOWN)

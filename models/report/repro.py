"""The reproducibility section as readable tables (settings, seeds, versions, datasets, models, repeats)
instead of raw JSON; the raw record goes beside the report as reproducibility.json (UTF-8, unescaped).

Nested records are laid out by shape: scalars of a level in one item/value table, a dict of scalars as its
own table, a list of records as a table with one column per field; long id lists are shown as ranges.
"""

from __future__ import annotations

import json

from models.report.table import Table

SECTION = "reproducibility"
RAW_JSON = "reproducibility.json"


def _ranges(xs: list[int]) -> str:
    """[1, 2, 3, 7, 9, 10] → "1–3, 7, 9–10" (n ids)."""
    xs = sorted(set(xs))
    parts, i = [], 0
    while i < len(xs):
        j = i
        while j + 1 < len(xs) and xs[j + 1] == xs[j] + 1:
            j += 1
        parts.append(str(xs[i]) if i == j else f"{xs[i]}–{xs[j]}")
        i = j + 1
    return f"{', '.join(parts)} ({len(xs)} ids)" if len(xs) > 3 else ", ".join(parts)


def cell(v) -> str:
    """A readable one-cell rendering of any JSON value (never escaped)."""
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, (str, int, float)):
        return str(v)
    if isinstance(v, list):
        if v and all(isinstance(x, int) and not isinstance(x, bool) for x in v):
            return _ranges(v)
        return ", ".join(cell(x) for x in v)
    if isinstance(v, dict):
        return "; ".join(f"{k}: {cell(x)}" for k, x in v.items())
    return json.dumps(v, ensure_ascii=False)


def _is_scalar(v) -> bool:
    return v is None or isinstance(v, (str, int, float, bool))


def _is_records(v) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def _slug(s: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in s.lower()).strip("_")


def repro_tables(
    repro: dict, title: str = "Reproducibility: settings and seeds", key: str = "reproducibility"
) -> list[Table]:
    """Tables of a reproducibility record: this level's scalars (and short lists) first, then one table per
    dict of scalars or list of records, recursively."""
    rows, nested = [], []
    for k, v in repro.items():
        if _is_scalar(v) or (isinstance(v, list) and not _is_records(v)) or (isinstance(v, dict) and not v):
            rows.append([k, cell(v)])
        else:
            nested.append((k, v))
    out = [Table(key, title, ["item", "value"], rows, SECTION)] if rows else []
    for k, v in nested:
        sub_key, sub_title = f"{key}_{_slug(k)}", f"Reproducibility: {k}"
        if _is_records(v):
            cols = list(dict.fromkeys(c for r in v for c in r))
            out.append(Table(sub_key, sub_title, cols, [[cell(r.get(c)) for c in cols] for r in v], SECTION))
        elif all(_is_scalar(x) for x in v.values()):
            out.append(Table(sub_key, sub_title, ["item", "value"], [[a, cell(b)] for a, b in v.items()], SECTION))
        else:
            out += repro_tables(v, sub_title, sub_key)
    return out


def raw_json(repro: dict) -> str:
    """The raw record, UTF-8 with Γ, κ, – as themselves (ensure_ascii=False)."""
    return json.dumps(repro, indent=1, sort_keys=True, ensure_ascii=False) + "\n"

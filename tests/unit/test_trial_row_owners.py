"""Issue 28 §1: one documented owner per trial-row field.  docs/contracts.md "Who writes a trial row" lists
every module that may insert or update `trials` and the fields each may write; this test reads that table
and the backend's source (AST) and fails on a writer or a field the table does not list."""

from __future__ import annotations

import ast
import re
from pathlib import Path

from backend.db.models import Trial

ROOT = Path(__file__).resolve().parents[2]
COLUMNS = {c.name for c in Trial.__table__.columns}
# migrations rewrite history once, at an upgrade, not while trials run
SKIP = ("backend/db/migrations/",)
RAW_SQL = re.compile(r"\b(UPDATE\s+trials|INSERT\s+INTO\s+trials)\b", re.IGNORECASE)


def documented_owners() -> dict[str, set[str]]:
    """module path → fields it may write (`all` → every column), from the table in docs/contracts.md."""
    text = (ROOT / "docs" / "contracts.md").read_text()
    section = text.split("### Who writes a trial row", 1)[1].split("\n#", 1)[0]
    owners = {}
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) >= 2 and cells[0].startswith("`backend/"):
            fields = set(re.findall(r"`(\w+)`", cells[1])) or ({"all"} if cells[1] == "all" else set())
            owners[cells[0].strip("`")] = COLUMNS if "all" in fields else fields
    return owners


def _is_trial_stmt(node: ast.AST) -> bool:
    """`update(Trial)` / `insert(Trial)` anywhere in this expression (a chain `.where(...).values(...)`)."""
    for sub in ast.walk(node):
        if (
            isinstance(sub, ast.Call)
            and isinstance(sub.func, ast.Name)
            and sub.func.id in ("update", "insert")
            and sub.args
            and isinstance(sub.args[0], ast.Name)
            and sub.args[0].id == "Trial"
        ):
            return True
    return False


def _loaded_trials(fn: ast.AST) -> set[str]:
    """Names bound to a Trial object in `fn`: `t = s.get(Trial, …)` or `t = s.scalar(select(Trial)…)`."""
    names = set()
    for sub in ast.walk(fn):
        if isinstance(sub, ast.Assign) and isinstance(sub.value, ast.Call):
            text = ast.unparse(sub.value)
            if re.search(r"\.get\(Trial\b|select\(Trial\)", text):
                names |= {t.id for t in sub.targets if isinstance(t, ast.Name)}
    return names


def _targets(node: ast.AST):
    if isinstance(node, ast.Tuple):
        for elt in node.elts:
            yield from _targets(elt)
    else:
        yield node


def writes_of(source: str) -> tuple[bool, set[str]]:
    """(does this source write `trials`, the column names it visibly writes)."""
    tree = ast.parse(source)
    writes, fields = bool(RAW_SQL.search(source)), set()
    for fn in [n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef)]:
        trial_objs = _loaded_trials(fn)
        in_writer = any(_is_trial_stmt(sub) for sub in ast.walk(fn))
        writes |= in_writer
        for sub in ast.walk(fn):
            if isinstance(sub, ast.Assign | ast.AugAssign):
                for tgt in _targets(sub.targets[0] if isinstance(sub, ast.Assign) else sub.target):
                    if (
                        isinstance(tgt, ast.Attribute)
                        and isinstance(tgt.value, ast.Name)
                        and tgt.value.id in trial_objs
                    ):
                        writes = True
                        fields.add(tgt.attr)
                    # vals["status"] = … in a function that inserts or updates trials
                    if in_writer and isinstance(tgt, ast.Subscript) and isinstance(tgt.slice, ast.Constant):
                        fields.add(str(tgt.slice.value))
            if in_writer and isinstance(sub, ast.Call):
                f = sub.func
                # .values(status=…), dict(m=…, q=…), vals.update(lease_owner=…)
                if (isinstance(f, ast.Attribute) and f.attr in ("values", "update")) or (
                    isinstance(f, ast.Name) and f.id == "dict"
                ):
                    fields |= {k.arg for k in sub.keywords if k.arg}
    return writes, fields & COLUMNS


def test_the_detector_sees_a_writer_the_table_does_not_list():
    """The check can fail: an update, an ORM assignment and raw SQL are each seen, with their fields."""
    upd = "def f(s):\n    s.execute(update(Trial).where(Trial.id == 1).values(status='completed', n_samples=3))\n"
    orm = "def f(s):\n    t = s.get(Trial, 1)\n    t.quality, t.flagged = {}, False\n"
    raw = "def f(c):\n    c.execute(\"UPDATE trials SET status = 'x'\")\n"
    assert writes_of(upd) == (True, {"status", "n_samples"})
    assert writes_of(orm) == (True, {"quality", "flagged"})
    assert writes_of(raw)[0] is True
    assert writes_of("def f(s):\n    return s.get(Trial, 1).quality\n") == (False, set())


def test_every_module_writing_a_trial_row_is_listed_with_the_fields_it_writes():
    owners = documented_owners()
    assert "backend/db/sample_writer.py" in owners and owners["backend/db/sample_writer.py"] == COLUMNS, owners
    seen, wrong = {}, []
    for path in sorted((ROOT / "backend").rglob("*.py")):
        rel = path.relative_to(ROOT).as_posix()
        if rel.startswith(SKIP):
            continue
        writes, fields = writes_of(path.read_text())
        if not writes:
            continue
        seen[rel] = fields
        if rel not in owners:
            wrong.append(f"{rel} writes trials ({sorted(fields)}) but docs/contracts.md does not list it")
        elif fields - owners[rel]:
            wrong.append(f"{rel} writes {sorted(fields - owners[rel])}, not in its row of docs/contracts.md")
    assert not wrong, "\n".join(wrong)
    # and the table names no module that no longer writes (a stale row is a wrong owner)
    assert set(owners) == set(seen), (sorted(owners), sorted(seen))

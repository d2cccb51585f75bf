"""The checks an imported row passes: the same rules as the API (docs/interchange.md "Checks").

* a subject (code, age band, handedness) through the API's own model, backend/schemas/design.py SubjectIn
  (the code rule: letters, digits, `_ . -`, 1–64 characters; so `<img …>`, NUL or `../../etc` are refused);
* a task snapshot through device/tasks (parse_spec: the TaskDesign union → build_task against the snapshot's own workspace,
  validated by device/workspace.py) as POST /api/tasks does: counts, radii, stiffness, seeds in their
  ranges, finite, inside the workspace;
* recording times: ISO 8601 (a time zone or UTC), ended not before started.

Each failure is an InterchangeError naming the file and the field (`metadata task.spec.K: …`).
"""

from __future__ import annotations

from datetime import UTC, datetime

from pydantic import ValidationError

from backend.interchange.trial_file import InterchangeError
from backend.schemas.design import SubjectIn
from device.tasks import TaskValidationError, build_task, parse_spec
from device.workspace import DEFAULT_WORKSPACE, Workspace, WorkspaceError

SNAPSHOT_KEYS = ("kind", "name", "spec", "workspace")


def _pydantic_reason(exc: ValidationError) -> tuple[str, str]:
    err = exc.errors()[0]
    return ".".join(str(p) for p in err["loc"]), err["msg"]


def check_subject(code: object, info: dict | None, file: str, field: str = "subject_code") -> dict:
    """{code, age_band, handedness} validated as POST /api/subjects validates them (notes never imported)."""
    info = info if isinstance(info, dict) else {}
    body = {"code": code, "age_band": info.get("age_band"), "handedness": info.get("handedness")}
    try:
        s = SubjectIn.model_validate(body)
    except ValidationError as exc:
        where, msg = _pydantic_reason(exc)
        name = field if where == "code" else f"{field} ({where})"
        raise InterchangeError(file, f"{name}: {msg} (got {str(body.get(where))[:80]!r})") from None
    return {"code": s.code, "age_band": s.age_band, "handedness": s.handedness}


def workspace_of(snapshot: dict, file: str) -> Workspace:
    """The snapshot's workspace (validated), the default one when it records none."""
    ws = snapshot.get("workspace")
    if ws is None:
        return DEFAULT_WORKSPACE
    if not isinstance(ws, dict):
        raise InterchangeError(file, "metadata task.workspace: must be an object")
    try:
        return Workspace.from_dict(ws)
    except WorkspaceError as exc:
        raise InterchangeError(file, f"metadata task.workspace.{exc.field}: {exc.reason}") from None
    except (TypeError, ValueError) as exc:
        raise InterchangeError(file, f"metadata task.workspace: {exc}") from None


def check_snapshot(snapshot: object, file: str) -> dict:
    """The task snapshot of a trial file, validated like a task sent to the API; returns it unchanged
    (so a round trip keeps it bit for bit)."""
    if not isinstance(snapshot, dict):
        raise InterchangeError(file, "metadata task: must be an object")
    extra = sorted(set(snapshot) - set(SNAPSHOT_KEYS))
    if extra:
        raise InterchangeError(file, f"metadata task.{extra[0]}: unknown field (a snapshot has {SNAPSHOT_KEYS})")
    name = snapshot.get("name")
    if name is not None and not (isinstance(name, str) and 0 < len(name) <= 200 and "\x00" not in name):
        raise InterchangeError(file, "metadata task.name: must be a string of 1 to 200 characters")
    ws = workspace_of(snapshot, file)
    try:
        build_task(parse_spec(snapshot.get("kind"), snapshot.get("spec")), ws)
    except TaskValidationError as exc:
        where = "kind" if exc.field == "kind" else f"spec.{exc.field}"
        raise InterchangeError(file, f"metadata task.{where}: {exc.reason}") from None
    except (TypeError, ValueError, OverflowError) as exc:
        raise InterchangeError(file, f"metadata task.spec: {exc}") from None
    return snapshot


def parse_time(value: object, file: str, field: str) -> datetime | None:
    """An ISO 8601 time (naive = UTC) or None."""
    if value is None:
        return None
    try:
        t = datetime.fromisoformat(str(value)) if isinstance(value, str) and len(value) <= 64 else None
    except ValueError:
        t = None
    if t is None:
        raise InterchangeError(file, f"metadata {field}: not an ISO 8601 time ({str(value)[:64]!r})")
    return t.astimezone(UTC) if t.tzinfo is not None else t.replace(tzinfo=UTC)  # stored as UTC on every backend


def recording_times(meta: dict, file: str) -> tuple[datetime | None, datetime | None]:
    start = parse_time(meta.get("started_at"), file, "trial.started_at")
    end = parse_time(meta.get("ended_at"), file, "trial.ended_at")
    if start is not None and end is not None and end < start:
        raise InterchangeError(file, "metadata trial.ended_at: before trial.started_at")
    return start, end


def json_problem(doc: object, depth: int = 64) -> str | None:
    """Why `doc` cannot be stored as JSON on every backend (nested deeper than `depth`; NUL in a string,
    which PostgreSQL's JSON refuses), else None."""
    stack = [(doc, 0, "")]
    while stack:
        node, d, path = stack.pop()
        if d > depth:
            return f"nested deeper than {depth} levels (at {path or 'top'})"
        if isinstance(node, str) and "\x00" in node:
            return f"NUL character in a text value (at {path or 'top'})"
        if isinstance(node, dict):
            for k, v in node.items():
                if "\x00" in k:
                    return f"NUL character in a key (at {path or 'top'})"
                stack.append((v, d + 1, f"{path}.{k}" if path else k))
        elif isinstance(node, list):
            stack.extend((v, d + 1, f"{path}[{i}]") for i, v in enumerate(node))
    return None

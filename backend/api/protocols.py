"""/api/protocols: ordered task lists {name, task_ids}; unknown task ids → 422 ["body", "task_ids", i].

/api/protocols/{id}/items/{position}/adaptive: PUT attaches live recognition to one item (schemas AdaptiveIn;
checked and its Γ computed here, before any session: backend/runner/adaptive_link.py), DELETE clears it.
A PUT of the protocol keeps an item's setting when the same task stays at the same position.

/api/protocols/{id}/blocks: PUT {"counterbalance": true} makes the sessions created from then on run every
item in a fixed and an adaptive block, in an order counterbalanced over subjects (backend/runner/blocks.py);
{"counterbalance": false} or DELETE clears it.  It needs an item with live recognition (else 422 naming
counterbalance) and is cleared with the last one (DELETE of the item's setting, or a PUT of the protocol
that keeps none)."""

from __future__ import annotations

from fastapi import APIRouter, Depends, HTTPException, Response
from sqlalchemy import func, select
from sqlalchemy.orm import Session

from backend.analysis_error import AnalysisError
from backend.api.deps import get_db, get_db_session, require_operator
from backend.api.paging import Page
from backend.db import Database
from backend.db.guards import protocol_delete_refusal
from backend.db.models import Protocol, ProtocolTask, SubjectSession, Task
from backend.runner import blocks
from backend.runner.adaptive_link import check_setting
from backend.schemas import AdaptiveIn, BlocksIn, ProtocolIn, ProtocolOut, field_error, loc_of

router = APIRouter(prefix="/api/protocols", tags=["protocols"], dependencies=[Depends(require_operator)])


def _out(p: Protocol) -> ProtocolOut:
    return ProtocolOut(
        id=p.id,
        name=p.name,
        task_ids=p.task_ids,
        adaptive=[it.adaptive for it in p.items],
        counterbalance=p.counterbalance,
        created_at=p.created_at,
        updated_at=p.updated_at,
    )


def _get(s: Session, protocol_id: int) -> Protocol:
    p = s.get(Protocol, protocol_id)
    if p is None:
        raise HTTPException(404, f"no protocol {protocol_id}")
    return p


def _check(s: Session, body: ProtocolIn, own_id: int | None = None) -> None:
    if not body.task_ids:
        raise field_error(["body", "task_ids"], "a protocol needs at least one task: add one from the task list")
    known = set(s.scalars(select(Task.id).where(Task.id.in_(set(body.task_ids)))))
    for i, tid in enumerate(body.task_ids):
        if tid not in known:
            raise field_error(["body", "task_ids", i], f"no task {tid}")
    clash = s.scalar(select(Protocol.id).where(Protocol.name == body.name))
    if clash is not None and clash != own_id:
        raise field_error(["body", "name"], f"a protocol named {body.name!r} exists already")


def _set_items(p: Protocol, task_ids: list[int], kept: dict | None = None) -> None:
    kept = kept or {}
    p.items = [ProtocolTask(position=i, task_id=tid, adaptive=kept.get((i, tid))) for i, tid in enumerate(task_ids)]


@router.get("", response_model=list[ProtocolOut])
def list_protocols(page: Page = Depends(Page.of), s: Session = Depends(get_db_session)):
    return [_out(p) for p in page.scalars(s, select(Protocol).order_by(Protocol.id))]


@router.post("", response_model=ProtocolOut, status_code=201)
def create_protocol(body: ProtocolIn, s: Session = Depends(get_db_session)):
    _check(s, body)
    p = Protocol(name=body.name)
    _set_items(p, body.task_ids)
    s.add(p)
    s.commit()
    return _out(p)


@router.get("/{protocol_id}", response_model=ProtocolOut)
def get_protocol(protocol_id: int, s: Session = Depends(get_db_session)):
    return _out(_get(s, protocol_id))


@router.put("/{protocol_id}", response_model=ProtocolOut)
def update_protocol(protocol_id: int, body: ProtocolIn, s: Session = Depends(get_db_session)):
    p = _get(s, protocol_id)
    _check(s, body, own_id=p.id)
    p.name = body.name
    kept = {(it.position, it.task_id): it.adaptive for it in p.items if it.adaptive}
    p.items = []
    s.flush()  # drop the old positions before inserting the new order
    _set_items(p, body.task_ids, kept)
    _keep_blocks(p)
    s.commit()
    return _out(p)


@router.delete("/{protocol_id}", status_code=204, response_class=Response)
def delete_protocol(protocol_id: int, s: Session = Depends(get_db_session)):
    p = _get(s, protocol_id)
    refusal = protocol_delete_refusal(p)
    if refusal:
        raise HTTPException(409, refusal)
    n = s.scalar(select(func.count(SubjectSession.id)).where(SubjectSession.protocol_id == protocol_id))
    if n:
        raise HTTPException(409, f"protocol {protocol_id} is used by {n} session(s)")
    s.delete(p)
    s.commit()
    return Response(status_code=204)


def _item(s: Session, protocol_id: int, position: int) -> ProtocolTask:
    p = _get(s, protocol_id)
    if not 0 <= position < len(p.items):
        raise HTTPException(404, f"protocol {protocol_id} has no item {position} (it has {len(p.items)})")
    return p.items[position]


@router.put("/{protocol_id}/items/{position}/adaptive", response_model=ProtocolOut)
def attach_adaptive(
    protocol_id: int,
    position: int,
    body: AdaptiveIn,
    s: Session = Depends(get_db_session),
    *,
    db: Database = Depends(get_db),
):
    """Attach a model, Sp and policy to one item; 422 naming the field for an unknown model, one of another
    task kind, or bad policy parameters."""
    item = _item(s, protocol_id, position)
    task = s.get(Task, item.task_id)
    assert task is not None  # a protocol item's task cannot be deleted (tasks.py refuses it)
    kind = task.kind
    try:
        setting = check_setting(db, body.model_dump(), kind)
    except AnalysisError as exc:
        raise field_error(["body", *loc_of(exc.field)], exc.reason) from None
    item.adaptive = setting
    s.commit()
    return _out(_get(s, protocol_id))


@router.delete("/{protocol_id}/items/{position}/adaptive", response_model=ProtocolOut)
def clear_adaptive(protocol_id: int, position: int, s: Session = Depends(get_db_session)):
    """The item runs with the fixed constraint again."""
    _item(s, protocol_id, position).adaptive = None
    _keep_blocks(_get(s, protocol_id))
    s.commit()
    return _out(_get(s, protocol_id))


def _keep_blocks(p: Protocol) -> None:
    """Blocks compare fixed with adaptive: they go with the protocol's last item with live recognition."""
    if not blocks.has_adaptive(p):
        p.counterbalance = False


@router.put("/{protocol_id}/blocks", response_model=ProtocolOut)
def set_blocks(protocol_id: int, body: BlocksIn, s: Session = Depends(get_db_session)):
    """Counterbalanced fixed/adaptive blocks for the sessions created from now on; 422 naming counterbalance
    when no item has live recognition (nothing to compare)."""
    p = _get(s, protocol_id)
    if body.counterbalance and not blocks.has_adaptive(p):
        raise field_error(
            ["body", "counterbalance"],
            f"protocol {protocol_id} has no item with live recognition: a fixed and an adaptive block would be "
            f"the same (attach one with PUT /api/protocols/{protocol_id}/items/{{position}}/adaptive first)",
        )
    p.counterbalance = body.counterbalance
    s.commit()
    return _out(_get(s, protocol_id))


@router.delete("/{protocol_id}/blocks", response_model=ProtocolOut)
def clear_blocks(protocol_id: int, s: Session = Depends(get_db_session)):
    """New sessions run the items once again (sessions created with blocks keep theirs)."""
    _get(s, protocol_id).counterbalance = False
    s.commit()
    return _out(_get(s, protocol_id))

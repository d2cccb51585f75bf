"""Counterbalanced fixed/adaptive blocks of a live protocol (docs/contracts.md "Adaptive protocol items").

A protocol with `counterbalance` set runs every item twice: in the fixed block (the fixed constraint, no
recogniser, whatever the item's adaptive setting) and in the adaptive block (each item with its setting;
an item without one runs fixed in both).  The blocks' order is the session's `block_order`, one of
models.block_orders ORDERS, chosen when the session is created (`assign_order`): a subject keeps the
order of its first session of the protocol; the k-th distinct subject to get one is given
ORDERS[(k + protocol id) mod 2], so the two orders never differ by more than one subject.
"""

from __future__ import annotations

from dataclasses import replace

from sqlalchemy import func, select, update
from sqlalchemy.orm import Session

from backend.db.models import Protocol, SubjectSession
from models.block_orders import ORDERS


def assign_order(s: Session, subject_id: int, protocol: Protocol) -> str | None:
    """The block order of a new session of `protocol` for `subject_id` (None: not counterbalanced)."""
    if not protocol.counterbalance:
        return None
    # Take the write lock first (a no-op UPDATE of the protocol's row: SQLite's single writer, PostgreSQL's row
    # lock), so concurrent creations count one after another and the orders stay balanced.
    s.execute(
        update(Protocol).where(Protocol.id == protocol.id).values(counterbalance=Protocol.counterbalance),
        execution_options={"synchronize_session": False},
    )
    mine = select(SubjectSession.block_order).where(
        SubjectSession.protocol_id == protocol.id,
        SubjectSession.subject_id == subject_id,
        SubjectSession.block_order.is_not(None),
    )
    kept = s.scalar(mine.order_by(SubjectSession.id).limit(1))
    if kept is not None:
        return kept
    k = s.scalar(
        select(func.count(func.distinct(SubjectSession.subject_id))).where(
            SubjectSession.protocol_id == protocol.id, SubjectSession.block_order.is_not(None)
        )
    )
    return ORDERS[(int(k or 0) + protocol.id) % 2]


def block_names(order: str) -> list[str]:
    """ "fixed-adaptive" → ["fixed", "adaptive"]."""
    if order not in ORDERS:
        raise ValueError(f"block_order: {order!r} is none of {', '.join(ORDERS)}")
    return order.split("-")


def sequence(items: list, order: str | None) -> list:
    """The session's run of protocol items (store_link.ProtocolItem): the items once (order None), or the
    items of each block in `order`, the fixed block's without their adaptive setting."""
    if order is None:
        return list(items)
    return [
        replace(it, block=b, adaptive=it.adaptive if b == "adaptive" else None)
        for b in block_names(order)
        for it in items
    ]


def has_adaptive(protocol: Protocol) -> bool:
    """Is there anything to compare: an item with live recognition attached?"""
    return any(it.adaptive for it in protocol.items)

"""/api/subjects: CRUD of subjects — a code, optional age band, handedness and notes; never a name
(unknown fields such as "name" are refused with 422)."""

from __future__ import annotations

from fastapi import APIRouter, Depends, HTTPException, Response
from sqlalchemy import func, select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from backend.api.deps import get_db_session, require_operator
from backend.api.paging import Page
from backend.db.models import Subject, SubjectSession, Trial
from backend.schemas import SubjectIn, SubjectOut, field_error

router = APIRouter(prefix="/api/subjects", tags=["subjects"], dependencies=[Depends(require_operator)])


def _get(s: Session, subject_id: int) -> Subject:
    sub = s.get(Subject, subject_id)
    if sub is None:
        raise HTTPException(404, f"no subject {subject_id}")
    return sub


def _unique_code(s: Session, code: str, own_id: int | None = None) -> None:
    other = s.scalar(select(Subject.id).where(Subject.code == code))
    if other is not None and other != own_id:
        raise field_error(["body", "code"], f"subject code {code!r} is taken")


@router.get("", response_model=list[SubjectOut])
def list_subjects(page: Page = Depends(Page.of), s: Session = Depends(get_db_session)):
    return page.scalars(s, select(Subject).order_by(Subject.id))


@router.post("", response_model=SubjectOut, status_code=201)
def create_subject(body: SubjectIn, s: Session = Depends(get_db_session)):
    _unique_code(s, body.code)
    sub = Subject(**body.model_dump())
    s.add(sub)
    try:
        s.commit()
    except IntegrityError:  # the same code created at the same moment by another request or server
        s.rollback()
        raise field_error(["body", "code"], f"subject code {body.code!r} is taken") from None
    return sub


@router.get("/{subject_id}", response_model=SubjectOut)
def get_subject(subject_id: int, s: Session = Depends(get_db_session)):
    return _get(s, subject_id)


@router.put("/{subject_id}", response_model=SubjectOut)
def update_subject(subject_id: int, body: SubjectIn, s: Session = Depends(get_db_session)):
    sub = _get(s, subject_id)
    _unique_code(s, body.code, own_id=sub.id)
    for k, v in body.model_dump().items():
        setattr(sub, k, v)
    s.commit()
    return sub


@router.delete("/{subject_id}", status_code=204, response_class=Response)
def delete_subject(subject_id: int, s: Session = Depends(get_db_session)):
    sub = _get(s, subject_id)
    n_trials = s.scalar(select(func.count(Trial.id)).where(Trial.subject_id == subject_id))
    n_sessions = s.scalar(select(func.count(SubjectSession.id)).where(SubjectSession.subject_id == subject_id))
    if n_trials or n_sessions:
        raise HTTPException(409, f"subject {subject_id} has {n_trials} trial(s) and {n_sessions} session(s)")
    s.delete(sub)
    s.commit()
    return Response(status_code=204)

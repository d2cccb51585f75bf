"""/api/auth: operator sign-in with the password (http-only cookie), sign-out, and who am I.
(The store's start-up — migrations, defaults, operator from ACLAB_OPERATOR_PASSWORD, interrupted trials —
runs first in backend/app.py's lifespan.)"""
from __future__ import annotations

from fastapi import APIRouter, Depends, HTTPException, Request, Response
from sqlalchemy.orm import Session

from backend import auth
from backend.api.deps import get_db_session
from backend.schemas import LoginIn, MeOut, SignedOut

router = APIRouter(prefix="/api/auth", tags=["auth"])


@router.post("/login", response_model=MeOut)
def login(body: LoginIn, response: Response, s: Session = Depends(get_db_session)) -> MeOut:
    if auth.check_operator_password(s, body.password) is None:
        raise HTTPException(401, "wrong password")
    auth.sign_in_operator(s, response)
    return MeOut(role="operator")


@router.post("/logout", response_model=SignedOut)
def logout(request: Request, response: Response, s: Session = Depends(get_db_session)) -> dict:
    auth.sign_out(s, request, response)
    return {"signed_out": True}


@router.get("/me", response_model=MeOut)
def me(request: Request, s: Session = Depends(get_db_session)) -> MeOut:
    if auth.is_operator(s, request):
        return MeOut(role="operator")
    row = auth.subject_token_row(s, request)
    if row is not None:
        return MeOut(role="subject", session_id=row.session_id)
    raise HTTPException(401, "not signed in")

"""/api/auth: operator sign-in with the password (http-only cookie), sign-out, and who am I.
(The store's start-up — migrations, defaults, operator from ACLAB_OPERATOR_PASSWORD, interrupted trials —
runs first in backend/app.py's lifespan.)"""

from __future__ import annotations

import math

from fastapi import APIRouter, Depends, HTTPException, Request, Response
from sqlalchemy.orm import Session

from backend import auth
from backend.api.deps import get_db_session, get_login_throttle, get_settings
from backend.config import Settings
from backend.schemas import LoginIn, MeOut, SignedOut
from backend.security.ratelimit import LoginThrottle

router = APIRouter(prefix="/api/auth", tags=["auth"])


@router.post(
    "/login",
    response_model=MeOut,
    responses={
        401: {"description": "wrong password"},
        429: {"description": "too many wrong passwords from this client: wait Retry-After s"},
    },
)
def login(
    body: LoginIn,
    request: Request,
    response: Response,
    s: Session = Depends(get_db_session),
    *,
    throttle: LoginThrottle = Depends(get_login_throttle),
    settings: Settings = Depends(get_settings),
) -> MeOut:
    key = _throttle_key(s, request)
    wait = throttle.begin(key)  # checks and counts in one step (backend/security/ratelimit.py)
    if wait > 0:
        raise HTTPException(
            429,
            f"too many wrong passwords: try again in {math.ceil(wait)} s",
            headers={"Retry-After": str(math.ceil(wait))},
        )
    if auth.check_operator_password(s, body.password) is None:
        throttle.failed(key)
        raise HTTPException(401, "wrong password")
    throttle.succeeded(key)
    auth.sign_in_operator(s, response, secure=settings.https)
    auth.remember_device(s, request, response, secure=settings.https)
    return MeOut(role="operator")


def _throttle_key(s: Session, request: Request) -> str:
    """Whose wrong passwords an attempt is counted with: a browser that signed in before (its device
    cookie) is throttled on its own; any other attempt by the client address (the socket's peer, or the
    forwarded one from a proxy named in ACLAB_TRUSTED_PROXIES)."""
    device = auth.known_device(s, request)
    if device is not None:
        return "device:" + device
    return "address:" + (request.client.host if request.client else "?")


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

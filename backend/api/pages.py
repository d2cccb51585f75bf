"""Operator pages: GET /ui/{name} serves frontend/pages/{name}.html to a signed-in operator, otherwise
redirects to /login?next=/ui/{name}; GET /login serves the sign-in page; GET /favicon.ico the lab's icon (every
page also names it: frontend/static/favicon.svg)."""

from __future__ import annotations

import re
from urllib.parse import quote

from fastapi import APIRouter, Depends, HTTPException, Request
from fastapi.responses import FileResponse, RedirectResponse
from sqlalchemy.orm import Session

import frontend
from backend.api.deps import get_db_session
from backend.auth import is_operator

PAGES = frontend.root() / "pages"
FAVICON = frontend.root() / "static" / "favicon.svg"
router = APIRouter(include_in_schema=False)
_NAME = re.compile(r"^[a-z0-9][a-z0-9_-]*$")


@router.get("/login", response_class=FileResponse)
def login_page() -> FileResponse:
    return FileResponse(PAGES / "login.html", headers={"Cache-Control": "no-store"})


@router.get("/ui/{name}", response_class=FileResponse)
def operator_page(name: str, request: Request, s: Session = Depends(get_db_session)):
    if not _NAME.match(name) or not (PAGES / f"{name}.html").is_file() or name == "login":
        raise HTTPException(404, f"no page {name!r}")
    if not is_operator(s, request):
        return RedirectResponse(f"/login?next={quote('/ui/' + name)}", status_code=303)
    return FileResponse(PAGES / f"{name}.html", headers={"Cache-Control": "no-store"})


@router.get("/favicon.ico", response_class=FileResponse)
def favicon() -> FileResponse:
    return FileResponse(FAVICON, media_type="image/svg+xml", headers={"Cache-Control": "max-age=86400"})

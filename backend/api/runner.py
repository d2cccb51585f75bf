"""Trial-runner endpoints: the subject's page, its viser view and pointer websocket; operator controls.

Subject (link-scoped, `require_subject_session`): GET /s/{token} (page; grants this browser the subject
cookie of that one session), GET /s/{token}/view/ + WS /s/{token}/view (viser, relayed), GET
/api/s/{token}/state, POST /api/s/{token}/begin, POST /api/s/{token}/start-end; WS /ws/s/{token}/pointer
(pointer samples in, the latest state out) is in backend/api/pointer_socket.py.
The viser view is loaded from a *second host name* of the same server and port when one exists
(ACLAB_VIEW_HOST, else 127.0.0.1 ↔ localhost), so the browser renders it in its own process and WebGL frames
never delay the page's pointer capture; watching the view needs only the link, driving needs the cookie.
Operator (`require_operator`): GET /api/runner/sessions, POST /api/sessions/{id}/start|pause|resume|abort|
skip-rest, WS /ws/sessions/{id}/live (strip-chart data and loop health at 20 Hz).
"""

from __future__ import annotations

import asyncio
import functools
import html
import json

from fastapi import APIRouter, Depends, HTTPException, Request, WebSocket, WebSocketDisconnect
from fastapi.responses import FileResponse, HTMLResponse
from pydantic import Field
from sqlalchemy import select

import frontend
from backend.api.deps import (
    get_db_session,
    get_session_manager,
    get_settings,
    require_operator,
    require_subject_session,
    session_manager_of,
)
from backend.api.openapi_errors import errors
from backend.api.paging import Page
from backend.auth import grant_subject_cookie, is_operator, subject_token_row
from backend.config import Settings
from backend.db.models import SubjectSession
from backend.runner import session_views
from backend.runner.live_session import LiveSession, SessionError
from backend.runner.manager import SessionManager
from backend.runner.viser_proxy import VISER_INDEX, relay
from backend.schemas import Body, LiveSessionOut, SessionStateOut, SubjectStateOut, field_error

FRONTEND = frontend.root()
router = APIRouter(tags=["runner"])
LIVE_HZ = 20.0
# the console's live rows, declared once: each message names its columns, console.js indexes by these names
LIVE_SAMPLE_COLUMNS = ("t", "f", "pen", "x", "y", "hx", "hy")  # s, N, m, m, m, m, m
LIVE_RECOGNITION_COLUMNS = ("t", "score", "gamma", "decision", "scale")  # an adaptive trial's recogniser


async def startup(app) -> None:
    """Create the session manager and start its first servo process warming up (seconds of imports and
    compiled kernels) in the background: the server takes requests at once, /api/health says `servo:
    "warming"` until the spare is warm, and a trial started before that waits for it (WarmPool.take)."""
    await asyncio.to_thread(session_manager_of, app)  # its WarmPool starts the spare warming


async def shutdown(app) -> None:
    mgr = getattr(app.state, "runner", None)
    if mgr is not None:
        await asyncio.to_thread(mgr.close)


def _live(mgr: SessionManager, session_id: int) -> LiveSession:
    try:
        live = mgr.get(session_id)
    except SessionError as exc:  # too many live sessions on this server
        raise HTTPException(409, str(exc)) from exc
    if live is None:
        raise HTTPException(404, f"session_id: no session {session_id}")
    return live


async def _act(fn, *args):
    try:
        await asyncio.to_thread(fn, *args)
    except SessionError as exc:
        raise HTTPException(409, str(exc)) from exc


# ---------------------------------------------------------------- subject
@router.get("/s/{token}", include_in_schema=False, response_class=FileResponse)
def subject_page(token: str, request: Request, s=Depends(get_db_session), settings=Depends(get_settings)):
    """The subject's page; for a revoked, expired or unknown link a page that says so in words (404)."""
    try:
        sess = require_subject_session(token, s)
    except HTTPException as exc:
        return HTMLResponse(_link_gone(str(exc.detail)), status_code=exc.status_code)
    own = subject_token_row(s, request)
    resp = FileResponse(FRONTEND / "subject.html", headers={"Cache-Control": "no-store"})
    if own is None or own.session_id != sess.id:
        grant_subject_cookie(s, resp, sess, secure=settings.https)
    return resp


GONE_REASONS = {  # require_subject_session's refusals, for the person holding the link
    "unknown session link": "It does not open a session: the session's link was revoked, or the address is mistyped.",
}


def _link_gone(detail: str) -> str:
    reason = GONE_REASONS.get(detail) or (
        "The session's link has expired." if "expired" in detail else "It does not open a session."
    )
    return _gone_page().replace("{reason}", html.escape(reason))


@functools.cache
def _gone_page() -> str:
    return (FRONTEND / "link_gone.html").read_text(encoding="utf-8")


@router.get("/s/{token}/view/", include_in_schema=False, response_class=HTMLResponse)
def subject_view(sess=Depends(require_subject_session)):
    return HTMLResponse(_viser_index())


# The subject sees the task only: viser's own overlays (its control panel with "Connected", and notifications
# such as the software-WebGL warning) are hidden by a style injected into the client's page.
HIDE_VISER_OVERLAYS = "<style>.mantine-Notifications-root, .mantine-Paper-root { display: none !important; }</style>"


@functools.cache
def _viser_index() -> str:
    return VISER_INDEX.read_text(encoding="utf-8").replace("<head>", "<head>" + HIDE_VISER_OVERLAYS, 1)


@router.get(
    "/api/s/{token}/state", response_model=SubjectStateOut, response_model_exclude_unset=True, responses=errors(409)
)
async def subject_state(
    aspect: float = 1.0,
    sess=Depends(require_subject_session),
    mgr: SessionManager = Depends(get_session_manager),
    settings: Settings = Depends(get_settings),
) -> dict:
    if not (0.05 < aspect < 20):
        raise field_error(["query", "aspect"], "must be a width/height ratio in (0.05, 20)")
    live = await asyncio.to_thread(_live, mgr, sess.id)
    return {
        **session_views.public_state(live),
        **session_views.scene_info(live, aspect),
        "view_host": settings.view_host,
    }


@router.post("/api/s/{token}/begin", response_model=SessionStateOut, response_model_exclude_unset=True)
async def subject_begin(
    sess=Depends(require_subject_session), mgr: SessionManager = Depends(get_session_manager)
) -> dict:
    live = await asyncio.to_thread(_live, mgr, sess.id)
    await _act(live.begin)
    return session_views.public_state(live)


class StartEnd(Body):
    end: int = Field(..., ge=0, le=1, description="0 = the path's first end, 1 = its last end")


@router.post("/api/s/{token}/start-end", response_model=SessionStateOut, response_model_exclude_unset=True)
async def subject_start_end(
    body: StartEnd, sess=Depends(require_subject_session), mgr: SessionManager = Depends(get_session_manager)
) -> dict:
    live = await asyncio.to_thread(_live, mgr, sess.id)
    await _act(live.choose_start, body.end)
    return session_views.public_state(live)


def _ws_session(app, token: str, ws: WebSocket, role: str) -> int | None:
    """Session id if this websocket's cookies allow it: the subject of that session (or an operator)."""
    db = session_manager_of(app).db
    with db.session() as s:
        sid = s.scalar(select(SubjectSession.id).where(SubjectSession.token == token))
        if sid is None:
            return None
        own = subject_token_row(s, ws)
        if own is not None and own.session_id == sid:
            return sid
        if role == "view" and (own is None or is_operator(s, ws)):
            return sid  # watching needs only the link (as require_subject_session); driving needs the cookie
        return None


async def _ws_live(ws: WebSocket, token: str, role: str):
    """The live session a websocket may reach, or None after closing it with 4403."""
    sid = await asyncio.to_thread(_ws_session, ws.app, token, ws, role)
    if sid is None:
        await ws.close(code=4403)
        return None
    try:
        return await asyncio.to_thread(_live, session_manager_of(ws.app), sid)
    except HTTPException as exc:  # too many live sessions: say so in the close reason
        await ws.close(code=4409, reason=str(exc.detail)[:120])
        return None


@router.websocket("/s/{token}/view")
async def subject_view_ws(ws: WebSocket, token: str):
    live = await _ws_live(ws, token, "view")
    view = live.view if live is not None else None
    if view is not None:
        await relay(ws, view.port)
    elif live is not None:
        await ws.close(code=4404)  # a finished session has no view any more


# ---------------------------------------------------------------- operator
class StartBody(Body):
    rest_s: float | None = Field(None, ge=0, le=3600, description="rest between the blocks, s (default 300)")


@router.get(
    "/api/runner/sessions",
    dependencies=[Depends(require_operator)],
    response_model=list[LiveSessionOut],
    response_model_exclude_unset=True,
)
async def live_sessions(
    page: Page = Depends(Page.of), mgr: SessionManager = Depends(get_session_manager)
) -> list[dict]:
    """The sessions this server runs now (held in memory), by session id, a page at a time."""
    return [_console_view(live) for live in page.items(sorted(mgr.live(), key=lambda live: live.rec.id))]


def _console_view(live: LiveSession) -> dict:
    """The operator's view of a live session: its state, subject, protocol, link token and run of items."""
    d = session_views.public_state(live)
    d.update(subject=live.rec.subject_code, protocol=live.rec.protocol_name, token=live.rec.token)
    d["items"] = session_views.run_items(live)
    return d


@router.get(
    "/api/runner/sessions/{session_id}",
    dependencies=[Depends(require_operator)],
    response_model=LiveSessionOut,
    response_model_exclude_unset=True,
    responses=errors(409),  # a session resumed after a restart while the server runs its most live sessions
)
async def live_session(session_id: int, mgr: SessionManager = Depends(get_session_manager)) -> dict:
    live = await asyncio.to_thread(_live, mgr, session_id)
    return _console_view(live)


@router.post(
    "/api/sessions/{session_id}/start",
    dependencies=[Depends(require_operator)],
    response_model=SessionStateOut,
    response_model_exclude_unset=True,
)
async def op_start(
    session_id: int, body: StartBody | None = None, mgr: SessionManager = Depends(get_session_manager)
) -> dict:
    live = await asyncio.to_thread(_live, mgr, session_id)
    await _act(mgr.start, live, body.rest_s if body else None)  # the cap of live sessions applies here
    return session_views.public_state(live)


def _op_action(name: str):
    async def action(session_id: int, mgr: SessionManager = Depends(get_session_manager)) -> dict:
        live = await asyncio.to_thread(_live, mgr, session_id)
        await _act(getattr(live, name.replace("-", "_")))
        return session_views.public_state(live)

    action.__name__ = f"op_{name.replace('-', '_')}"
    router.add_api_route(
        f"/api/sessions/{{session_id}}/{name}",
        action,
        methods=["POST"],
        dependencies=[Depends(require_operator)],
        response_model=SessionStateOut,
        response_model_exclude_unset=True,
    )


for _name in ("pause", "resume", "abort", "skip-rest"):
    _op_action(_name)


def _ws_operator(app, ws: WebSocket) -> bool:
    with session_manager_of(app).db.session() as s:
        return is_operator(s, ws)


@router.websocket("/ws/sessions/{session_id}/live")
async def live_ws(ws: WebSocket, session_id: int):
    if not await asyncio.to_thread(_ws_operator, ws.app, ws):
        await ws.close(code=4403)
        return
    try:
        live = await asyncio.to_thread(session_manager_of(ws.app).get, session_id)
    except SessionError as exc:
        await ws.close(code=4409, reason=str(exc)[:120])
        return
    if live is None:
        await ws.close(code=4404)
        return
    await ws.accept()
    sent_t, k = 0.0, 0
    try:
        while True:
            rows = [(t, s) for t, s in list(live.trials.history) if t > sent_t]
            if rows:
                sent_t = rows[-1][0]
            msg = {
                "type": "live",
                "session": session_views.public_state(live),
                "columns": {"samples": LIVE_SAMPLE_COLUMNS, "recognition": LIVE_RECOGNITION_COLUMNS},
                "samples": [[round(t, 4), *(s[c] for c in LIVE_SAMPLE_COLUMNS[1:])] for t, s in rows],
                "hand_rate_hz": live.hand.rate_hz(),
                "input": session_views.live_input(live),
                # an adaptive trial's recogniser per snapshot, LIVE_RECOGNITION_COLUMNS (null: NaN / ±inf)
                "recognition": [
                    [round(t, 4), *(a[c] for c in LIVE_RECOGNITION_COLUMNS[1:])]
                    for t, a in ((t, s.get("adaptive")) for t, s in rows)
                    if a
                ],
            }
            trial = live.trial
            if trial is not None and k % 10 == 0:
                msg["health"] = await asyncio.to_thread(trial.figures)
            await ws.send_text(json.dumps(msg))
            k += 1
            await asyncio.sleep(1.0 / LIVE_HZ)
    except (WebSocketDisconnect, RuntimeError):
        pass

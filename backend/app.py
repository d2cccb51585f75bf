"""FastAPI application factory: routers, static pages and the lifespan of background workers.

Each router lives in its own module listed in ROUTER_MODULES and exposes `router` (an APIRouter); a module
may also expose `async def startup(app)` / `async def shutdown(app)` for its workers.
"""

from __future__ import annotations

import importlib
import importlib.util
import uuid
from contextlib import asynccontextmanager
from pathlib import Path

from fastapi import FastAPI
from fastapi.openapi.docs import get_swagger_ui_html
from fastapi.responses import FileResponse, HTMLResponse
from fastapi.staticfiles import StaticFiles

import backend.security.logs  # noqa: F401  (security.logs.install in the lifespan)
import frontend
from backend import security
from backend.api import openapi_errors
from backend.config import Settings, get_settings
from backend.db import Database
from backend.db.startup_lock import serving
from backend.job_store import JobStore, default_station
from backend.jobs import JobManager
from backend.schemas import HealthOut

FRONTEND = frontend.root()
# Swagger UI 5 (renders OpenAPI 3.1) as shipped in the fastapi-offline package
_OFFLINE = importlib.util.find_spec("fastapi_offline")
assert _OFFLINE is not None and _OFFLINE.origin is not None  # a dependency (pyproject.toml)
SWAGGER_UI_DIR = Path(_OFFLINE.origin).parent / "static"

ROUTER_MODULES: list[str] = [
    "backend.api.auth",
    "backend.api.workspace",
    "backend.api.tasks",
    "backend.api.protocols",
    "backend.api.subjects",
    "backend.api.sessions",
    "backend.api.trials",
    "backend.api.pages",
    "backend.api.runner",
    "backend.api.pointer_socket",
    "backend.api.simulate",
    "backend.api.analysis",
    "backend.api.reports",
    "backend.api.datasets",
    "backend.api.demo",
    "backend.api.contract",
    "backend.api.interchange",
    "backend.api.recordings",
    "backend.api.sweeps",
]


def create_app(settings: Settings | None = None) -> FastAPI:
    """The application; `settings` default to the environment's, read here once (SettingsError if bad)."""
    settings = settings or get_settings()
    modules = [importlib.import_module(name) for name in ROUTER_MODULES]

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        security.logs.install()
        with serving(app.state.db.engine):  # held while serving: `aclab restore` refuses meanwhile
            # the store first: migrate to head, defaults once, operator from the env, "running" → "interrupted"
            app.state.db.startup(settings.password)
            # the lab's jobs in its store: listed, followed and cancelled from any station (backend/job_store.py)
            station = settings.station or default_station(settings.data_dir)
            store = JobStore(settings.database_url, station, owner=uuid.uuid4().hex[:12])
            app.state.jobs = JobManager(
                max_queued=settings.max_queued_jobs, memory_mb=settings.job_memory_mb, store=store
            )
            for m in modules:
                if hasattr(m, "startup"):
                    await m.startup(app)
            try:
                yield
            finally:
                for m in reversed(modules):
                    if hasattr(m, "shutdown"):
                        await m.shutdown(app)
                app.state.jobs.shutdown()

    app = FastAPI(title="aclab", version="0.1.0", lifespan=lifespan, docs_url=None, redoc_url=None)
    app.state.settings = settings
    app.state.db = Database(settings.database_url)
    security.install(app)
    openapi_errors.install(app)  # 401/403/404/409/413/422/429/503 in the OpenAPI document

    @app.get("/docs", include_in_schema=False, response_class=HTMLResponse)
    def docs() -> HTMLResponse:  # Swagger UI 5 from the fastapi-offline package: no CDN
        return get_swagger_ui_html(
            openapi_url=app.openapi_url or "/openapi.json",
            title="aclab — API",
            swagger_js_url="/docs-assets/swagger-ui-bundle.js",
            swagger_css_url="/docs-assets/swagger-ui.css",
            swagger_favicon_url="/docs-assets/favicon.png",
        )

    @app.get("/api/health", response_model=HealthOut)
    async def health() -> dict:  # async and store-free: it answers even when every worker thread is busy
        mgr = getattr(app.state, "runner", None)
        servo = mgr.servo_pool.state() if mgr is not None else "warming"
        return {"status": "ok", "service": "aclab", "servo": servo}

    @app.get("/", include_in_schema=False, response_class=FileResponse)
    def index() -> FileResponse:
        return FileResponse(FRONTEND / "index.html")

    for m in modules:
        app.include_router(m.router)
    app.mount("/static", StaticFiles(directory=FRONTEND / "static"), name="static")
    app.mount("/docs-assets", StaticFiles(directory=SWAGGER_UI_DIR), name="docs-assets")
    return app

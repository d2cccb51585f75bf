"""Shared test helpers: a real uvicorn server in a subprocess, and headless Debian Chromium."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from contextlib import ExitStack, contextmanager
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parent.parent
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
ARTIFACTS = ROOT / "test-artifacts"
OPERATOR_PASSWORD = "aclab-test-password"  # live_server sets ACLAB_OPERATOR_PASSWORD to this unless told otherwise


def load_script(rel: str):
    """Import a script of the repository that is not in a package (docs/…/x.py, bench/x.py) by its path."""
    import importlib.util

    path = ROOT / rel
    spec = importlib.util.spec_from_file_location(path.stem, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextmanager
def live_server(
    data_dir: Path,
    extra_env: dict[str, str] | None = None,
    init: bool = False,
    wait_servo: bool = True,
    prewarm: bool | None = None,
):
    """Start `aclab serve` in its own process on a free port with its own data folder; yield base URL.

    The server's own start-up migrates the store, loads the defaults and creates the operator from the
    environment (Database.startup), as `aclab init-db` would; `init=True` runs `aclab init-db` first anyway
    (what `make run` does).  The server answers before its first servo process is warm; with `wait_servo`
    (default) this waits for /api/health to say `servo: "warm"` too.  `prewarm` (default: `wait_servo`) is
    ACLAB_SERVO_PREWARM: a test that runs no trial does not wait for the servo, so its server warms none
    (~1 s of CPU per server taken from the test on 2 cores); a trial would still start one on demand."""
    port = free_port()
    env = dict(
        os.environ, ACLAB_DATA_DIR=str(data_dir), PYTHONUNBUFFERED="1", ACLAB_OPERATOR_PASSWORD=OPERATOR_PASSWORD
    )
    env["ACLAB_SERVO_PREWARM"] = "1" if (wait_servo if prewarm is None else prewarm) else "0"
    env.pop("DATABASE_URL", None)
    env.update(extra_env or {})
    if init and _has_command("init-db"):
        subprocess.run(
            [sys.executable, "-m", "backend.cli", "init-db"], env=env, cwd=ROOT, check=True, capture_output=True
        )
    log = open(data_dir / "server.log", "wb")
    proc = subprocess.Popen(
        [sys.executable, "-m", "backend.cli", "serve", "--port", str(port)],
        env=env,
        cwd=ROOT,
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    base = f"http://127.0.0.1:{port}"
    # one client for the polling: a new client per request (httpx.get) costs ~30 ms of CPU for its SSL
    # context, taken from the starting server on a 2-core machine
    poll = httpx.Client(timeout=1)
    try:
        deadline = time.monotonic() + 180  # generous: a loaded 2-core machine needs ~60 s
        while True:
            if proc.poll() is not None:
                raise RuntimeError("server exited: " + (data_dir / "server.log").read_text()[-3000:])
            try:
                r = poll.get(base + "/api/health")
                # answering, and (unless asked not to wait) its first servo process warm, so a test's first
                # trial starts at once as on a server that has been up a while
                if r.status_code == 200 and (not wait_servo or r.json().get("servo", "warm") == "warm"):
                    break
            except httpx.HTTPError:
                pass
            if time.monotonic() > deadline:
                raise RuntimeError("server did not start: " + (data_dir / "server.log").read_text()[-3000:])
            time.sleep(0.1)
        poll.close()
        proc.base_url = base  # type: ignore[attr-defined]
        proc.data_dir = Path(data_dir)  # type: ignore[attr-defined]
        proc.database_url = env.get("DATABASE_URL") or f"sqlite:///{Path(data_dir).resolve() / 'aclab.db'}"  # type: ignore[attr-defined]
        yield proc
    finally:
        poll.close()
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()
        log.close()


def start_together(stack: ExitStack, *servers):
    """Enter several `live_server(...)` context managers on `stack` at once (their start-ups overlap: each
    spends seconds importing); returns the servers in the order given.  The stack stops them all."""
    with ThreadPoolExecutor(len(servers)) as pool:
        return list(pool.map(stack.enter_context, servers))


class _SignedInClient(httpx.Client):
    def __enter__(self):  # already in use (it signed in): `with` only closes it at the end
        return self


def operator_client(base_url: str, password: str = OPERATOR_PASSWORD) -> httpx.Client:
    """An httpx client signed in as the operator (cookie kept); use it in `with` or close() it."""
    client = _SignedInClient(base_url=base_url, timeout=30)
    r = client.post("/api/auth/login", json={"password": password})
    if r.status_code != 200:
        client.close()
        raise RuntimeError(f"operator sign-in failed: {r.status_code} {r.text}")
    return client


def operator_login(page, base_url: str, password: str = OPERATOR_PASSWORD) -> None:
    """Sign a Playwright page in as the operator (sets the cookie in its browser context)."""
    r = page.context.request.post(base_url + "/api/auth/login", data={"password": password})
    if r.status != 200:
        raise RuntimeError(f"operator sign-in failed: {r.status} {r.text()}")


def _has_command(name: str) -> bool:
    from backend.cli import build_parser

    sub = next(a for a in build_parser()._actions if a.dest == "command")
    return name in sub.choices


_MODULE_BROWSER: list = []  # the browser a test module shares (module_chromium), while that module runs


@contextmanager
def _launched():
    """Debian's Chromium, headless, driven by Playwright's Python package; closed afterwards."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS)
        try:
            yield browser
        finally:
            browser.close()


@contextmanager
def module_chromium():
    """One Chromium for all pages of a test module (tests/browser/conftest.py `one_chromium`): chromium_page
    opens each page in a fresh browser context (its own cookies and storage) instead of launching a browser.
    Meanwhile asyncio.run() cannot be called on the main thread (Playwright's event loop is current there)."""
    with _launched() as browser:
        _MODULE_BROWSER.append(browser)
        try:
            yield browser
        finally:
            _MODULE_BROWSER.remove(browser)


@contextmanager
def chromium_page(viewport=(1280, 900)):
    """A fresh headless Chromium page in a new browser context: of the module's browser if it shares one
    (module_chromium), else of a browser launched for this page."""
    with ExitStack() as stack:
        browser = _MODULE_BROWSER[-1] if _MODULE_BROWSER else stack.enter_context(_launched())
        ctx = browser.new_context(viewport={"width": viewport[0], "height": viewport[1]}, accept_downloads=True)
        stack.callback(ctx.close)
        yield ctx.new_page()


def screenshot(page, name: str) -> Path:
    ARTIFACTS.mkdir(exist_ok=True)
    path = ARTIFACTS / f"{name}.png"
    page.screenshot(path=str(path), full_page=True)
    return path

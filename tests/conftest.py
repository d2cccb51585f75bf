import shutil

import pytest

from tests.support import chromium_page, live_server, operator_client


@pytest.fixture(scope="module", autouse=True)
def _module_scratch_removed(request, tmp_path_factory):
    """What a module's fixtures made with `tmp_path_factory.mktemp` (stores, cohorts, reports) is removed when
    the module ends, not when the session does, unless one of its tests failed (kept for the post-mortem).

    With `tmp_path_retention_policy = "failed"` (pyproject.toml) each passing test's own `tmp_path` goes at
    its end, so the suite's disk high-water mark is one module's data, not the sum of all (a CI machine ran
    out of disk at 60 % of the suite). Every `mktemp` user is module-scoped; this fixture, autouse, is set up
    before and torn down after them (their servers have stopped)."""
    base = tmp_path_factory.getbasetemp()
    before, failed = set(base.iterdir()), request.session.testsfailed
    yield
    if request.session.testsfailed == failed:
        for path in set(base.iterdir()) - before:
            if path.is_dir() and not path.is_symlink():
                shutil.rmtree(path, ignore_errors=True)


@pytest.fixture(scope="module")
def server(request, tmp_path_factory):
    """A real uvicorn server process with a real SQLite file in a temp data folder (one per test module).

    A module that runs no trial on it says so with `RUNS_TRIALS = False`: its tests start while the server's
    first servo process is still warming up instead of waiting for it."""
    data = tmp_path_factory.mktemp("aclab-data")
    with live_server(data, wait_servo=getattr(request.module, "RUNS_TRIALS", True)) as proc:
        yield proc


@pytest.fixture()
def page():
    with chromium_page() as pg:
        yield pg


@pytest.fixture(scope="module")
def op(server):
    """An httpx client signed in as the operator on the module's server."""
    with operator_client(server.base_url) as c:
        yield c


@pytest.fixture(scope="session")
def pg():
    """A real PostgreSQL server for the whole test session (tests/pg.py), started on first use."""
    from tests.pg import postgres_server

    with postgres_server() as server:
        yield server


@pytest.fixture(params=["sqlite", "postgresql"])
def store_url(request, tmp_path):
    """A fresh, empty store URL: a SQLite file, and a new database on the test PostgreSQL server."""
    if request.param == "sqlite":
        return f"sqlite:///{tmp_path / 'store.db'}"
    return request.getfixturevalue("pg").new_database()

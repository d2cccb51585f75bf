import pytest

from tests.support import chromium_page, live_server, operator_client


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

import pytest

from tests.support import chromium_page, live_server, operator_client


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    """A real uvicorn server process with a real SQLite file in a temp data folder (one per test module)."""
    data = tmp_path_factory.mktemp("aclab-data")
    with live_server(data) as proc:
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

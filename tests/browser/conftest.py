import pytest

from tests.support import module_chromium


@pytest.fixture(scope="module")
def one_chromium():
    """One Chromium for a module's tests (each page still in a fresh context): a browser launch less per test.
    For modules of several browser tests that never call asyncio.run() on the main thread."""
    with module_chromium() as browser:
        yield browser

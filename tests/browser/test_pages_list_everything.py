"""Pages that list a paged endpoint show every row (issue 31): with more rows than one page (PAGE) of
subjects, tasks, protocols, sessions, datasets, reports and sweeps, each select and table of the operator pages
holds all of them — the pages follow the Link rel="next" of GET /api/… (ACLAB.apiAll) instead of showing the
first page only.  Headless Chromium against a real server; the rows are written into its SQLite file."""

from __future__ import annotations

import sqlite3
from pathlib import Path

import pytest

from backend.limits import PAGE
from tests.list_rows import add_rows
from tests.support import chromium_page, live_server, operator_login

pytestmark = [pytest.mark.browser, pytest.mark.slow]  # one server start + Chromium, nine pages: ~10–20 s

OPTIONS = "#{} option:not([value=''])"  # a select's choices, without its "— pick … —" line
PAGES = [  # page, (selector, SQL count of what it must show) …
    (
        "trials",
        [
            (OPTIONS.format("f-subject"), "SELECT COUNT(*) FROM subjects"),
            (OPTIONS.format("f-task"), "SELECT COUNT(*) FROM tasks"),
            (OPTIONS.format("c-protocol"), "SELECT COUNT(*) FROM protocols"),
        ],
    ),
    (
        "sessions",
        [
            (OPTIONS.format("subject"), "SELECT COUNT(*) FROM subjects"),
            (OPTIONS.format("protocol"), "SELECT COUNT(*) FROM protocols"),
            ("#sessions tbody tr", "SELECT COUNT(*) FROM sessions"),
        ],
    ),
    ("subjects", [("#subjects tbody tr", "SELECT COUNT(*) FROM subjects")]),
    (
        "tasks",
        [
            (OPTIONS.format("protocol-picker"), "SELECT COUNT(*) FROM protocols"),
            ("#all-tasks tbody tr", "SELECT COUNT(*) FROM tasks"),
        ],
    ),
    ("path", [(OPTIONS.format("task-picker"), "SELECT COUNT(*) FROM tasks WHERE kind = 'path'")]),
    ("console", [("#sessions tbody tr", "SELECT COUNT(*) FROM sessions")]),
    (
        "analysis",
        [
            ("#datasets tbody tr, #sweep-datasets tbody tr", "SELECT COUNT(*) FROM datasets"),
            ("#reports tbody tr", "SELECT COUNT(*) FROM reports"),
        ],
    ),
    ("sweeps", [("#sweep-list li", "SELECT COUNT(*) FROM sweeps")]),
]


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    data = tmp_path_factory.mktemp("aclab-lists")
    with live_server(data, wait_servo=False) as proc:  # no trial
        add_rows(proc.database_url, PAGE + 3)
        yield proc


@pytest.fixture(scope="module")
def page(lab):
    with chromium_page() as pg:
        pg.set_default_timeout(20000)
        operator_login(pg, lab.base_url)
        yield pg


@pytest.mark.parametrize(("name", "shown"), PAGES, ids=[p for p, _ in PAGES])
def test_a_page_lists_every_row_of_a_list_longer_than_a_page(page, lab, name, shown):
    with sqlite3.connect(Path(lab.database_url.removeprefix("sqlite:///"))) as c:
        want = [(sel, c.execute(sql).fetchone()[0]) for sel, sql in shown]
    page.goto(f"{lab.base_url}/ui/{name}")
    for sel, n in want:
        assert n > PAGE  # more than one page to show
        try:
            page.wait_for_function("([s, n]) => document.querySelectorAll(s).length >= n", arg=[sel, n])
        finally:
            got = page.evaluate("s => document.querySelectorAll(s).length", sel)
            assert got == n, (name, sel, got, n)

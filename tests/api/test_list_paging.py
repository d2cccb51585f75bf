"""Every list endpoint pages the same way (issue 31; backend/api/paging.py), against a real server on a real
SQLite file: PAGE rows by default, X-Total-Count = the true number of matches (filters applied), a Link
rel="next" exactly while rows remain, pages that — followed — yield every row once in a stable order, and
a 422 naming `limit` or `offset` when they are out of range.

The store is filled beside the server (more rows than a default page of each table, written straight into
its SQLite file) and the live sessions are loaded into the server's memory by reading them."""

from __future__ import annotations

import sqlite3
from pathlib import Path

import pytest

from backend.limits import MAX_PAGE, PAGE
from tests.list_rows import add_rows

RUNS_TRIALS = False  # the module's server runs no trial (tests/conftest.py `server`)
N = PAGE + 3  # rows added to each stored list: more than one default page
N_LIVE = 5  # sessions loaded into the server's memory (GET /api/runner/sessions/{id} of a created session)
STEP = 40  # page size of the walks: three pages of a stored list

# path, query, SQL of the ids it must list (in its order), id column in the answer
LISTS = [
    ("/api/subjects", {}, "SELECT id FROM subjects ORDER BY id", "id"),
    ("/api/tasks", {}, "SELECT id FROM tasks ORDER BY id", "id"),
    ("/api/tasks", {"kind": "target"}, "SELECT id FROM tasks WHERE kind = 'target' ORDER BY id", "id"),
    ("/api/protocols", {}, "SELECT id FROM protocols ORDER BY id", "id"),
    ("/api/sessions", {}, "SELECT id FROM sessions ORDER BY id", "id"),
    (
        "/api/sessions",
        {"subject_id": "{subject}"},
        "SELECT id FROM sessions WHERE subject_id = {subject} ORDER BY id",
        "id",
    ),
    ("/api/datasets", {}, "SELECT id FROM datasets ORDER BY id", "id"),
    ("/api/models", {}, "SELECT id FROM fitted_models ORDER BY id", "id"),
    (
        "/api/models",
        {"dataset_id": "{dataset}"},
        "SELECT id FROM fitted_models WHERE dataset_id = {dataset} ORDER BY id",
        "id",
    ),
    ("/api/evaluations", {}, "SELECT id FROM evaluations ORDER BY id", "id"),
    (
        "/api/evaluations",
        {"model_id": "{model}"},
        "SELECT id FROM evaluations WHERE model_id = {model} ORDER BY id",
        "id",
    ),
    ("/api/reports", {}, "SELECT id FROM reports ORDER BY id", "id"),
    ("/api/sweeps", {}, "SELECT id FROM sweeps ORDER BY id DESC", "id"),
    ("/api/jobs", {}, "SELECT id FROM jobs ORDER BY created DESC, id", "id"),
    ("/api/jobs", {"kind": "training"}, "SELECT id FROM jobs WHERE kind = 'training' ORDER BY created DESC, id", "id"),
    ("/api/simulate", {}, "SELECT id FROM jobs WHERE kind = 'cohort' ORDER BY created DESC, id", "id"),
    ("/api/trials", {}, "SELECT id FROM trials ORDER BY id", "id"),
    ("/api/runner/sessions", {}, None, "session_id"),
]


@pytest.fixture(scope="module")
def lab(server, op):
    """The module's server with N more rows of every stored list and N_LIVE live sessions: {name: an id}."""
    ids = add_rows(server.database_url, N)
    created = [r["id"] for r in op.get("/api/sessions", params={"limit": N_LIVE}).json()]
    for sid in created:
        assert op.get(f"/api/runner/sessions/{sid}").status_code == 200
    return {**ids, "live": created}


def _expected(server, lab, sql: str | None) -> list:
    if sql is None:
        return sorted(lab["live"])
    path = Path(server.database_url.removeprefix("sqlite:///"))
    with sqlite3.connect(path) as c:
        return [row[0] for row in c.execute(sql.format(**lab))]


def _params(query: dict, lab: dict) -> dict:
    return {k: v.format(**lab) for k, v in query.items()}


def _next(r) -> str | None:
    link = r.headers.get("link")
    return link and link.split(">")[0].lstrip("<")


@pytest.mark.parametrize(("path", "query", "sql", "key"), LISTS, ids=[f"{p}{q or ''}" for p, q, _, _ in LISTS])
def test_a_list_pages_by_default_counts_every_match_and_links_its_pages(op, server, lab, path, query, sql, key):
    want = _expected(server, lab, sql)
    params = _params(query, lab)
    first = op.get(path, params=params)
    assert first.status_code == 200, first.text
    assert int(first.headers["x-total-count"]) == len(want)
    assert [x[key] for x in first.json()] == want[:PAGE]  # a default page, in the stable order
    assert (_next(first) is not None) == (len(want) > PAGE), first.headers.get("link")

    seen, url, pages = [], path, 0
    r = op.get(url, params={**params, "limit": STEP})
    while True:
        pages += 1
        assert r.status_code == 200 and int(r.headers["x-total-count"]) == len(want)
        seen += [x[key] for x in r.json()]
        url = _next(r)
        assert (url is None) == (len(seen) == len(want)), (len(seen), url)  # a next page exactly while rows remain
        if url is None:
            break
        r = op.get(url)
    assert seen == want and len(set(seen)) == len(seen)  # every row once: no overlap, no gap
    assert pages == max(1, -(-len(want) // STEP))
    if sql is not None and not query:  # a stored list: enough rows that the default page was a page, not the whole list
        assert len(want) > PAGE

    for bad, field in (({"limit": 0}, "limit"), ({"limit": MAX_PAGE + 1}, "limit"), ({"offset": -1}, "offset")):
        r = op.get(path, params={**params, **bad})
        assert r.status_code == 422, (bad, r.text)
        assert r.json()["detail"][0]["loc"] == ["query", field]

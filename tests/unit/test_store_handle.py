"""backend.db.Store, the handle the analysis chain passes from stage to stage: it crosses to another process
as its URL alone, opens one engine per process (the same one get_engine gives), and never prints a password."""

from __future__ import annotations

import multiprocessing as mp
import pickle

from sqlalchemy import text

from backend.db import Database, Store, get_engine


def _pid_and_count(store: Store) -> tuple[int, int]:
    import os

    with store.session() as s:
        return os.getpid(), int(s.execute(text("SELECT count(*) FROM tasks")).scalar_one())


def test_a_store_is_its_url_and_this_process_engine(tmp_path):
    url = f"sqlite:///{tmp_path / 'a.db'}"
    db = Database(url)
    db.startup()  # the default protocol's tasks: something to read
    store = db.store
    assert store == Store(url) == Store.of(url) == Store.of(db) == Store.of(store)
    assert store.engine is Store(url).engine is get_engine(url) is get_engine(store)  # opened once here
    assert pickle.loads(pickle.dumps(store)) == store
    assert b"Engine" not in pickle.dumps(store)  # the engine stays in its process
    ctx = mp.get_context("spawn")
    with ctx.Pool(1) as pool:  # a spawned worker opens its own engine from the URL and reads the same store
        pid, tasks = pool.apply(_pid_and_count, (store,))
    assert pid != mp.current_process().pid and tasks == _pid_and_count(store)[1] > 0


def test_a_store_never_shows_its_password():
    store = Store("postgresql+psycopg://aclab:s3cret-pw@db.example:5432/aclab")
    assert "s3cret-pw" not in repr(store) and "s3cret-pw" not in str(store)
    assert "aclab:***@db.example" in repr(store)

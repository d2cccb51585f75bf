"""No password in any output (issue 29 §4): every `aclab` command that opens the store, run with a DATABASE_URL
carrying a password — against a real PostgreSQL database (tests/pg.py; its trust authentication ignores the
password, so the commands really work on the store) and against a closed port (the error path, where a URL
is most likely to be printed) — prints neither the password nor a traceback; the URL appears, if at all,
with *** in its place."""

from __future__ import annotations

import io

import pytest

from backend.cli import main
from tests.support import free_port

SECRET = "Pa55-w0rd-never-printed"

# (argv, text the command prints once it has reached the store) — each opens the store through DATABASE_URL
COMMANDS = [
    (["init-db"], "database ready at"),
    (["create-operator", "--password-stdin"], "operator 'operator' created"),
    (["simulate", "--subjects", "1", "--protocol", "no-such-protocol"], "no protocol"),
    (["sweep", "--protocol", "no-such-protocol"], "no protocol"),
    (["calibrate", "--cohort", "999"], "no cohort 999"),
    (["analyse", "--out", "{tmp}/report"], "no completed trials"),
    (["export", "--cohort", "999", "--out", "{tmp}/study"], "no finished trial"),
    (["replay", "--trial", "999", "--model", "1"], "no trial 999"),
    (["backup", "{tmp}/b.db"], "SQLite file database only"),
]


def _run(argv: list[str], tmp_path, monkeypatch, capfd) -> tuple[int, str]:
    monkeypatch.setattr("sys.stdin", io.StringIO("a-long-operator-password\n"))
    try:
        code = main([a.format(tmp=tmp_path) for a in argv])
    except SystemExit as exc:  # backup/restore refuse through SystemExit(message)
        print(exc.code, file=__import__("sys").stderr)
        code = 1
    out = capfd.readouterr()
    return code, out.out + out.err


@pytest.mark.slow
def test_no_command_prints_the_database_password(pg, tmp_path, monkeypatch, capfd):
    url = pg.new_database("secrets").replace("aclab@", f"aclab:{SECRET}@")
    monkeypatch.setenv("DATABASE_URL", url)
    monkeypatch.setenv("ACLAB_DATA_DIR", str(tmp_path))
    for argv, reached in COMMANDS:
        code, text = _run(argv, tmp_path, monkeypatch, capfd)
        assert SECRET not in text, (argv, text)
        assert reached in text, (argv, code, text)  # it did reach the store (else the check proves nothing)
        assert "Traceback" not in text, (argv, text)
    code, text = _run(["init-db"], tmp_path, monkeypatch, capfd)
    assert code == 0 and f"aclab:***@127.0.0.1:{pg.port}/" in text, text  # the URL itself, redacted


def test_an_unreachable_database_is_one_line_without_the_password(tmp_path, monkeypatch, capfd):
    closed = free_port()  # nothing listens there
    monkeypatch.setenv("DATABASE_URL", f"postgresql+psycopg://aclab:{SECRET}@127.0.0.1:{closed}/aclab")
    monkeypatch.setenv("ACLAB_DATA_DIR", str(tmp_path))
    for argv, _ in [*COMMANDS, (["serve"], ""), (["import", "{tmp}/none"], "")]:
        if argv[0] in ("backup", "import"):
            continue  # they refuse before opening the store (covered above)
        code, text = _run(argv, tmp_path, monkeypatch, capfd)
        assert code != 0 and SECRET not in text and "Traceback" not in text, (argv, text)
        assert f"postgresql+psycopg://aclab:***@127.0.0.1:{closed}/aclab cannot be used" in text, (argv, text)


def test_a_malformed_url_is_named_without_its_password(tmp_path, monkeypatch, capfd):
    monkeypatch.setenv("DATABASE_URL", f"nosuchdb://aclab:{SECRET}@somewhere/x")
    monkeypatch.setenv("ACLAB_DATA_DIR", str(tmp_path))
    code, text = _run(["init-db"], tmp_path, monkeypatch, capfd)
    assert code == 1 and SECRET not in text and "DATABASE_URL (nosuchdb://aclab:***@somewhere/x)" in text, text

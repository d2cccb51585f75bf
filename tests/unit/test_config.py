"""backend/config.py: one settings object for every environment variable, bad values named at start-up."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from backend.config import Settings, SettingsError, get_settings

ROOT = Path(__file__).resolve().parents[2]
VARS = (
    "ACLAB_DATA_DIR",
    "DATABASE_URL",
    "ACLAB_HOST",
    "ACLAB_PORT",
    "ACLAB_OPERATOR_PASSWORD",
    "ACLAB_REST_S",
    "ACLAB_VIEW_HOST",
    "ACLAB_AUTO_COHORT",
    "ACLAB_MAX_BODY_BYTES",
    "ACLAB_DB_WAIT_S",
    "ACLAB_MAX_QUEUED_JOBS",
    "ACLAB_JOB_MEMORY_MB",
    "ACLAB_SUBJECT_LINK_DAYS",
    "ACLAB_HTTPS",
    "ACLAB_TRUSTED_ORIGINS",
    "ACLAB_LOGIN_FAILURES",
)


@pytest.fixture
def clean_env(monkeypatch):
    for v in VARS:
        monkeypatch.delenv(v, raising=False)
    return monkeypatch


def test_defaults(clean_env, tmp_path):
    clean_env.chdir(tmp_path)
    s = get_settings()
    assert s.data_dir == tmp_path.resolve() / "data"
    assert s.database_url == f"sqlite:///{tmp_path.resolve() / 'data' / 'aclab.db'}"
    assert (s.host, s.port, s.password, s.rest_s, s.view_host, s.auto_cohort) == (
        "127.0.0.1",
        8000,
        None,
        300.0,
        None,
        False,
    )


def test_every_variable_is_read(clean_env, tmp_path):
    for k, v in {
        "ACLAB_DATA_DIR": str(tmp_path),
        "DATABASE_URL": "sqlite:///elsewhere.db",
        "ACLAB_HOST": "0.0.0.0",
        "ACLAB_PORT": "9123",
        "ACLAB_OPERATOR_PASSWORD": "s3cret",
        "ACLAB_REST_S": "12.5",
        "ACLAB_VIEW_HOST": "view.local",
        "ACLAB_AUTO_COHORT": "1",
    }.items():
        clean_env.setenv(k, v)
    s = get_settings()
    assert (s.data_dir, s.database_url, s.host, s.port, s.password, s.rest_s, s.view_host, s.auto_cohort) == (
        tmp_path.resolve(),
        "sqlite:///elsewhere.db",
        "0.0.0.0",
        9123,
        "s3cret",
        12.5,
        "view.local",
        True,
    )
    assert "s3cret" not in repr(s)  # the password never shows in a log line
    clean_env.setenv("ACLAB_AUTO_COHORT", "0")
    clean_env.setenv("ACLAB_OPERATOR_PASSWORD", "")  # empty = unset
    assert get_settings().auto_cohort is False and get_settings().password is None


@pytest.mark.parametrize(
    "var, value, reason",
    [
        ("ACLAB_PORT", "abc", "valid integer"),
        ("ACLAB_PORT", "70000", "less than or equal to 65535"),
        ("ACLAB_REST_S", "-1", "greater than or equal to 0"),
        ("ACLAB_REST_S", "soon", "valid number"),
        ("ACLAB_AUTO_COHORT", "maybe", "valid boolean"),
        ("ACLAB_MAX_BODY_BYTES", "10", "greater than or equal to 1024"),
        ("ACLAB_HTTPS", "perhaps", "valid boolean"),
        ("ACLAB_JOB_MEMORY_MB", "1", "greater than or equal to 256"),
        ("ACLAB_MAX_TRIAL_S", "0", "greater than 0"),
        ("ACLAB_MAX_TRIAL_S", "nan", "less than or equal to 86400"),
    ],
)
def test_a_bad_value_is_an_error_naming_the_variable(clean_env, var, value, reason):
    clean_env.setenv(var, value)
    with pytest.raises(SettingsError, match=rf"{var}='{value}': .*{reason}"):
        get_settings()


def test_the_cli_refuses_to_start_on_a_bad_value_and_says_which(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in VARS}
    env.update(ACLAB_DATA_DIR=str(tmp_path), ACLAB_PORT="abc")
    p = subprocess.run(
        [sys.executable, "-m", "backend.cli", "serve"], cwd=ROOT, env=env, capture_output=True, text=True, timeout=120
    )
    assert p.returncode == 2 and "ACLAB_PORT='abc'" in p.stderr and "integer" in p.stderr
    assert not (tmp_path / "aclab.db").exists()  # nothing started, nothing written


def test_create_app_keeps_its_settings(tmp_path):
    from backend.app import create_app

    s = Settings(data_dir=tmp_path, rest_s=7.0)
    app = create_app(s)
    assert app.state.settings is s and app.state.db.url == s.database_url


def test_no_module_reads_the_environment_itself():
    """Only backend/config.py reads environment variables (everything else gets Settings passed down)."""
    pattern = re.compile(r"os\.environ|getenv\(")
    offenders = [
        str(p.relative_to(ROOT))
        for d in ("backend", "device", "models")
        for p in (ROOT / d).rglob("*.py")
        if p.name != "config.py" and pattern.search(p.read_text(encoding="utf-8"))
    ]
    assert offenders == []

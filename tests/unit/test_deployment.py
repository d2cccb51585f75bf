"""The documented deployment (issue 29 §4), checked with the real Compose where Debian packages one.

Debian bookworm packages Compose v1 only (`docker-compose` 1.29; no `docker-compose-plugin`, `make compose`
installs it): its `config` interpolates and validates the file as v2 does — every service, active profile or
not — and needs no Docker engine.  No engine runs here, so the image itself is not built: the Dockerfile is
checked for installing from the lock, and aclab-pg's refusal of an empty password by running its command."""

from __future__ import annotations

import os
import re
import shutil
import subprocess

import pytest
import yaml

from tests.support import ROOT

OPERATOR = "a-long-operator-password"


def _compose() -> list[str]:
    if shutil.which("docker") and subprocess.run(["docker", "compose", "version"], capture_output=True).returncode == 0:
        return ["docker", "compose"]
    if shutil.which("docker-compose"):
        return ["docker-compose"]
    pytest.skip("no Compose installed (`make compose` installs Debian's docker-compose)")


def _config(env: dict[str, str], *args: str) -> subprocess.CompletedProcess:
    clean = {"PATH": os.environ["PATH"], "HOME": os.environ.get("HOME", "/tmp"), **env}  # nothing else set
    return subprocess.run(
        [*_compose(), "-f", str(ROOT / "docker-compose.yml"), *args, "config"],
        env=clean,
        capture_output=True,
        text=True,
        timeout=60,
    )


def test_compose_up_needs_only_the_operator_password():
    r = _config({"ACLAB_OPERATOR_PASSWORD": OPERATOR})
    assert r.returncode == 0, r.stderr
    svc = yaml.safe_load(r.stdout)["services"]["aclab"]
    assert svc["environment"]["ACLAB_OPERATOR_PASSWORD"] == OPERATOR
    assert "DATABASE_URL" not in svc["environment"]  # SQLite on the volume
    refused = _config({})
    assert refused.returncode != 0 and "set ACLAB_OPERATOR_PASSWORD" in refused.stderr


def test_the_postgres_profile_takes_its_password_outside_the_url():
    r = _config({"ACLAB_OPERATOR_PASSWORD": OPERATOR, "POSTGRES_PASSWORD": "pg-secret-1"}, "--profile", "postgres")
    assert r.returncode == 0, r.stderr
    svc = yaml.safe_load(r.stdout)["services"]
    env = svc["aclab-pg"]["environment"]
    assert env["DATABASE_URL"] == "postgresql+psycopg://aclab@postgres:5432/aclab"  # no password to print
    assert env["PGPASSWORD"] == svc["postgres"]["environment"]["POSTGRES_PASSWORD"] == "pg-secret-1"


def test_the_postgres_profile_refuses_to_start_without_its_password(tmp_path):
    """aclab-pg's own command (Compose's `$$` is `$` in the container) exits 2 naming POSTGRES_PASSWORD
    before anything runs; with the password it goes on to `aclab init-db` (here a stand-in that says so)."""
    r = _config({"ACLAB_OPERATOR_PASSWORD": OPERATOR}, "--profile", "postgres")
    assert r.returncode == 0, r.stderr
    cmd = yaml.safe_load(r.stdout)["services"]["aclab-pg"]["command"]
    assert cmd[:2] == ["sh", "-c"]
    script = cmd[2].replace("$$", "$")
    (tmp_path / "aclab").write_text('#!/bin/sh\necho stand-in aclab "$@"\n')
    (tmp_path / "aclab").chmod(0o755)
    path = f"{tmp_path}:{os.environ['PATH']}"
    empty = subprocess.run(["sh", "-c", script], env={"PATH": path, "PGPASSWORD": ""}, capture_output=True, text=True)
    assert empty.returncode == 2 and "set POSTGRES_PASSWORD" in empty.stderr and "stand-in" not in empty.stdout
    ok = subprocess.run(["sh", "-c", script], env={"PATH": path, "PGPASSWORD": "x"}, capture_output=True, text=True)
    assert ok.returncode == 0 and "stand-in aclab init-db" in ok.stdout, ok


def test_the_image_installs_from_the_lock():
    text = (ROOT / "Dockerfile").read_text()
    copies = [line for line in text.splitlines() if line.startswith("COPY") and "constraints.txt" in line]
    installs = [line for line in text.splitlines() if re.search(r"\bpip install\b", line)]
    assert copies and installs
    assert text.index(copies[0]) < text.index(installs[0])  # the lock is in the image before the install
    assert all("-c constraints.txt" in line for line in installs), installs

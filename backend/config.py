"""Settings of the aclab service: every environment variable the code reads, in one pydantic-settings object.

Read once, at start-up (`create_app`, each CLI command) and passed down; no other module reads the
environment.  A bad value stops the start with a message naming the variable (`SettingsError`).

ACLAB_DATA_DIR           folder for the database and reports (default ./data)
DATABASE_URL             SQLAlchemy URL (default sqlite:///<data dir>/aclab.db)
ACLAB_HOST / ACLAB_PORT  where `aclab serve` listens (default 127.0.0.1:8000)
ACLAB_OPERATOR_PASSWORD  creates the operator on a store without one (never overwrites an existing one)
ACLAB_REST_S             rest between the path-following and target-reaching blocks, s (default 300)
ACLAB_VIEW_HOST          host name the subject page loads the task view from (default: the loopback alias)
ACLAB_PUBLIC_URL         base of the subject links and their QR codes, e.g. http://lab-pc.local:8000 (default: the
                         address the operator's page used)
ACLAB_AUTO_COHORT        1: generate the default virtual cohort on an empty store at start-up (default 0)
ACLAB_STATION            this station's name in the lab's job list (default: host name + a hash of the data dir)
Hardening (docs/security.md):
ACLAB_MAX_BODY_BYTES     request-body limit, bytes (default 1 MiB)
ACLAB_DB_WAIT_S          wait for a free database slot before 503 (default 10 s)
ACLAB_MAX_QUEUED_JOBS    jobs waiting before 429 (default 8)
ACLAB_JOB_MEMORY_MB      address-space limit per job process (default 6144 MiB)
ACLAB_SUBJECT_LINK_DAYS  life of a subject link (default 30 days)
ACLAB_HTTPS              1: Secure cookies (default 0)
ACLAB_TRUSTED_ORIGINS    extra origins allowed to post, comma-separated (default: only the server's own)
ACLAB_LOGIN_FAILURES     wrong passwords per client before the 429 back-off (default 5)
ACLAB_TRUSTED_PROXIES    addresses of reverse proxies whose X-Forwarded-For/-Proto are believed, comma-separated
                         (IPs or CIDR ranges; default none: the client is the socket's peer, headers ignored)
Live trials (backend/runner):
ACLAB_INPUT_GAP_S        no pointer update for longer than this holds the hand target still (default 0.1 s)
ACLAB_HAND_SPEED_MAX     the hand target never moves faster than this (default 0.5 m/s)
ACLAB_RECONNECT_GRACE_S  a subject page's connection lost for less than this keeps its running trial (default 2 s)
ACLAB_TRIAL_LEASE_S      lease of a live trial in the database, renewed every quarter of it (default 15 s)
ACLAB_SESSION_IDLE_S     a live session untouched (no trial, no subject page) this long is released (default 600 s)
ACLAB_MAX_LIVE_SESSIONS  live sessions (viser view, threads, port) at once on one server (default 8)
ACLAB_MAX_TRIAL_S        a live or virtual trial running longer is ended (default 600 s)
ACLAB_SERVO_PREWARM      1: warm a servo process at start-up, the first trial starts within ms (default 1); 0: not
                         until a trial asks (a station that only analyses; the first trial waits for the warm-up)
ACLAB_LSL                1: every live trial streams its samples and events as LSL outlets (default 0)
ACLAB_LSL_SCOPE          how far LSL discovery reaches: machine (default, loopback only), link, site
LSLAPICFG                liblsl's own configuration file; when set it wins over the one aclab writes
ACLAB_IMPORT_MAX_MB      largest study upload POST /api/interchange/import accepts, MB (default 512)
ACLAB_IMPORT_MAX_UNPACKED_MB  a study zip's members may unpack to at most this, MB (default 1024)
ACLAB_IMPORT_MAX_ENTRIES entries of a study zip or folder (default 10000)
ACLAB_IMPORT_MAX_ROWS    samples in one imported trial file (default 1000000: 16.7 min at 1 kHz)
ACLAB_IMPORT_MAX_TOTAL_ROWS  samples in one import (default 20000000)
"""

from __future__ import annotations

import math
import os
from datetime import timedelta
from pathlib import Path
from typing import Literal
from urllib.parse import urlsplit

from pydantic import AliasChoices, Field, SecretStr, ValidationError, field_validator, model_validator
from pydantic.fields import FieldInfo
from pydantic_settings import BaseSettings, SettingsConfigDict

__all__ = ["Settings", "SettingsError", "export_env", "get_settings"]


def _env(name: str, field: str, default, **constraints):
    """A field read from the environment variable `name` (or given as `field=` by tests and the CLI)."""
    return Field(default, validation_alias=AliasChoices(name, field), **constraints)


class SettingsError(ValueError):
    """A bad environment variable: the message names each variable and the reason."""


class Settings(BaseSettings):
    model_config = SettingsConfigDict(
        frozen=True, extra="ignore", case_sensitive=True, populate_by_name=True, env_ignore_empty=True
    )  # VAR= is unset

    data_dir: Path = _env("ACLAB_DATA_DIR", "data_dir", Path("data"))
    database_url: str = _env("DATABASE_URL", "database_url", "")
    host: str = _env("ACLAB_HOST", "host", "127.0.0.1", min_length=1)
    port: int = _env("ACLAB_PORT", "port", 8000, ge=1, le=65535)
    operator_password: SecretStr | None = _env("ACLAB_OPERATOR_PASSWORD", "operator_password", None)
    rest_s: float = _env("ACLAB_REST_S", "rest_s", 300.0, ge=0.0, le=86400.0)
    view_host: str | None = _env("ACLAB_VIEW_HOST", "view_host", None)
    public_url: str | None = _env("ACLAB_PUBLIC_URL", "public_url", None)
    auto_cohort: bool = _env("ACLAB_AUTO_COHORT", "auto_cohort", False)
    station: str | None = _env("ACLAB_STATION", "station", None, min_length=1, max_length=120)
    max_body_bytes: int = _env("ACLAB_MAX_BODY_BYTES", "max_body_bytes", 1 << 20, ge=1024, le=1 << 31)
    db_wait_s: float = _env("ACLAB_DB_WAIT_S", "db_wait_s", 10.0, gt=0.0, le=600.0)
    max_queued_jobs: int = _env("ACLAB_MAX_QUEUED_JOBS", "max_queued_jobs", 8, ge=0, le=1000)
    job_memory_mb: int = _env("ACLAB_JOB_MEMORY_MB", "job_memory_mb", 6144, ge=256, le=1 << 20)
    subject_link_days: float = _env("ACLAB_SUBJECT_LINK_DAYS", "subject_link_days", 30.0, gt=0.0, le=3650.0)
    https: bool = _env("ACLAB_HTTPS", "https", False)
    trusted_origins: str = _env("ACLAB_TRUSTED_ORIGINS", "trusted_origins", "")
    login_failures: int = _env("ACLAB_LOGIN_FAILURES", "login_failures", 5, ge=1, le=1000)
    trusted_proxies: str = _env("ACLAB_TRUSTED_PROXIES", "trusted_proxies", "")
    input_gap_s: float = _env("ACLAB_INPUT_GAP_S", "input_gap_s", 0.1, gt=0.0, le=10.0)
    hand_speed_max: float = _env("ACLAB_HAND_SPEED_MAX", "hand_speed_max", 0.5, gt=0.0, le=10.0)
    reconnect_grace_s: float = _env("ACLAB_RECONNECT_GRACE_S", "reconnect_grace_s", 2.0, ge=0.0, le=60.0)
    trial_lease_s: float = _env("ACLAB_TRIAL_LEASE_S", "trial_lease_s", 15.0, ge=1.0, le=3600.0)
    session_idle_s: float = _env("ACLAB_SESSION_IDLE_S", "session_idle_s", 600.0, gt=0.0, le=86400.0)
    max_live_sessions: int = _env("ACLAB_MAX_LIVE_SESSIONS", "max_live_sessions", 8, ge=1, le=1000)
    max_trial_s: float = _env("ACLAB_MAX_TRIAL_S", "max_trial_s", 600.0, gt=0.0, le=86400.0)
    servo_prewarm: bool = _env("ACLAB_SERVO_PREWARM", "servo_prewarm", True)
    lsl: bool = _env("ACLAB_LSL", "lsl", False)
    lsl_scope: Literal["machine", "link", "site"] = _env("ACLAB_LSL_SCOPE", "lsl_scope", "machine")
    lsl_api_cfg: str | None = _env("LSLAPICFG", "lsl_api_cfg", None)
    import_max_mb: float = _env("ACLAB_IMPORT_MAX_MB", "import_max_mb", 512.0, gt=0.0, le=65536.0)
    import_max_unpacked_mb: float = _env(
        "ACLAB_IMPORT_MAX_UNPACKED_MB", "import_max_unpacked_mb", 1024.0, gt=0.0, le=1 << 20
    )
    import_max_entries: int = _env("ACLAB_IMPORT_MAX_ENTRIES", "import_max_entries", 10_000, ge=1, le=1_000_000)
    import_max_rows: int = _env("ACLAB_IMPORT_MAX_ROWS", "import_max_rows", 1_000_000, ge=2, le=100_000_000)
    import_max_total_rows: int = _env(
        "ACLAB_IMPORT_MAX_TOTAL_ROWS", "import_max_total_rows", 20_000_000, ge=2, le=1_000_000_000
    )

    @field_validator("data_dir")
    @classmethod
    def _absolute(cls, v: Path) -> Path:
        return v.resolve()

    @field_validator("operator_password", "view_host", "public_url", mode="before")
    @classmethod
    def _empty_is_unset(cls, v):
        return None if v == "" else v

    @field_validator("trusted_proxies")
    @classmethod
    def _addresses(cls, v: str) -> str:
        import ipaddress

        for part in (p.strip() for p in v.split(",") if p.strip()):
            try:
                ipaddress.ip_network(part, strict=False)
            except ValueError:
                raise ValueError(f"{part!r} is not an IP address or CIDR range") from None
        return v

    @field_validator("public_url")
    @classmethod
    def _http_url(cls, v: str | None) -> str | None:
        if v is None:
            return v
        u = urlsplit(v)
        if u.scheme not in ("http", "https") or not u.hostname or u.path not in ("", "/") or u.query:
            raise ValueError("must be a base URL such as http://lab-pc.local:8000 (no path)")
        return v.rstrip("/")

    @field_validator(
        "rest_s", "input_gap_s", "hand_speed_max", "reconnect_grace_s", "trial_lease_s", "session_idle_s", "max_trial_s"
    )
    @classmethod
    def _finite(cls, v: float) -> float:
        if not math.isfinite(v):
            raise ValueError("must be a finite number of seconds")
        return v

    @model_validator(mode="after")
    def _default_database(self) -> Settings:
        if not self.database_url:  # the SQLite file in the data folder
            object.__setattr__(self, "database_url", f"sqlite:///{self.data_dir / 'aclab.db'}")
        return self

    @property
    def trusted(self) -> tuple[str, ...]:
        """ACLAB_TRUSTED_ORIGINS as a tuple of origins."""
        return tuple(o.strip() for o in self.trusted_origins.split(",") if o.strip())

    @property
    def proxies(self) -> tuple[str, ...]:
        """ACLAB_TRUSTED_PROXIES as a tuple of addresses (empty: proxy headers are not believed)."""
        return tuple(p.strip() for p in self.trusted_proxies.split(",") if p.strip())

    @property
    def link_ttl(self) -> timedelta:
        return timedelta(days=self.subject_link_days)

    @property
    def password(self) -> str | None:
        """ACLAB_OPERATOR_PASSWORD in clear (None when unset or empty)."""
        return self.operator_password.get_secret_value() if self.operator_password else None


def _env_name(f: FieldInfo) -> str:
    """The first environment name of a setting (each field's AliasChoices, above)."""
    assert isinstance(f.validation_alias, AliasChoices)
    return str(f.validation_alias.choices[0])


_ENV_NAME = {name: _env_name(f) for name, f in Settings.model_fields.items()}


def get_settings(**overrides) -> Settings:
    """The settings from the environment (and `overrides`); SettingsError names every bad variable."""
    try:
        return Settings(**overrides)
    except ValidationError as exc:
        lines = []
        for err in exc.errors():
            field = str(err["loc"][0]) if err["loc"] else "?"
            var = _ENV_NAME.get(field, field)  # a keyword override is reported by its variable too
            lines.append(f"{var}={err.get('input')!r}: {err['msg']}")
        raise SettingsError("aclab: bad setting — " + "; ".join(lines)) from None


def export_env(name: str, value: str) -> None:
    """Hand a setting to a C library that reads it from this process's environment (liblsl: LSLAPICFG),
    unless the environment already has one — the one place besides Settings that touches the environment."""
    os.environ.setdefault(name, value)

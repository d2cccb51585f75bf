"""Settings of the aclab service: every environment variable the code reads, in one pydantic-settings object.

Read once, at start-up (`create_app`, each CLI command) and passed down; no other module reads the
environment.  A bad value stops the start with a message naming the variable (`SettingsError`).

ACLAB_DATA_DIR           folder for the database and reports (default ./data)
DATABASE_URL             SQLAlchemy URL (default sqlite:///<data dir>/aclab.db)
ACLAB_HOST / ACLAB_PORT  where `aclab serve` listens (default 127.0.0.1:8000)
ACLAB_OPERATOR_PASSWORD  creates the operator on a store without one (never overwrites an existing one)
ACLAB_REST_S             rest between the path-following and target-reaching blocks, s (default 300)
ACLAB_VIEW_HOST          host name the subject page loads the task view from (default: the loopback alias)
ACLAB_AUTO_COHORT        1: generate the default virtual cohort on an empty store at start-up (default 0)
"""
from __future__ import annotations

import math
from pathlib import Path

from pydantic import AliasChoices, Field, SecretStr, ValidationError, field_validator, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

__all__ = ["Settings", "SettingsError", "get_settings"]


def _env(name: str, field: str, default, **constraints):
    """A field read from the environment variable `name` (or given as `field=` by tests and the CLI)."""
    return Field(default, validation_alias=AliasChoices(name, field), **constraints)


class SettingsError(ValueError):
    """A bad environment variable: the message names each variable and the reason."""


class Settings(BaseSettings):
    model_config = SettingsConfigDict(frozen=True, extra="ignore", case_sensitive=True,
                                      populate_by_name=True, env_ignore_empty=True)  # VAR= is unset

    data_dir: Path = _env("ACLAB_DATA_DIR", "data_dir", Path("data"))
    database_url: str = _env("DATABASE_URL", "database_url", "")
    host: str = _env("ACLAB_HOST", "host", "127.0.0.1", min_length=1)
    port: int = _env("ACLAB_PORT", "port", 8000, ge=1, le=65535)
    operator_password: SecretStr | None = _env("ACLAB_OPERATOR_PASSWORD", "operator_password", None)
    rest_s: float = _env("ACLAB_REST_S", "rest_s", 300.0, ge=0.0, le=86400.0)
    view_host: str | None = _env("ACLAB_VIEW_HOST", "view_host", None)
    auto_cohort: bool = _env("ACLAB_AUTO_COHORT", "auto_cohort", False)

    @field_validator("data_dir")
    @classmethod
    def _absolute(cls, v: Path) -> Path:
        return v.resolve()

    @field_validator("operator_password", "view_host", mode="before")
    @classmethod
    def _empty_is_unset(cls, v):
        return None if v == "" else v

    @field_validator("rest_s")
    @classmethod
    def _finite(cls, v: float) -> float:
        if not math.isfinite(v):
            raise ValueError("must be a finite number of seconds")
        return v

    @model_validator(mode="after")
    def _default_database(self) -> Settings:
        if not self.database_url:   # the SQLite file in the data folder
            object.__setattr__(self, "database_url", f"sqlite:///{self.data_dir / 'aclab.db'}")
        return self

    @property
    def password(self) -> str | None:
        """ACLAB_OPERATOR_PASSWORD in clear (None when unset or empty)."""
        return self.operator_password.get_secret_value() if self.operator_password else None


_ENV_NAME = {name: f.validation_alias.choices[0] for name, f in Settings.model_fields.items()}


def get_settings(**overrides) -> Settings:
    """The settings from the environment (and `overrides`); SettingsError names every bad variable."""
    try:
        return Settings(**overrides)
    except ValidationError as exc:
        lines = []
        for err in exc.errors():
            field = str(err["loc"][0]) if err["loc"] else "?"
            var = _ENV_NAME.get(field, field)           # a keyword override is reported by its variable too
            lines.append(f"{var}={err.get('input')!r}: {err['msg']}")
        raise SettingsError("aclab: bad setting — " + "; ".join(lines)) from None

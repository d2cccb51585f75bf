"""Settings of the aclab service, read from the environment once.

ACLAB_DATA_DIR   folder for the database and reports (default ./data)
DATABASE_URL     SQLAlchemy URL (default sqlite:///<data dir>/aclab.db)
ACLAB_HOST/PORT  where `aclab serve` listens (default 127.0.0.1:8000)
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path


@dataclass(frozen=True)
class Settings:
    data_dir: Path = field(default_factory=lambda: Path(os.environ.get("ACLAB_DATA_DIR", "data")).resolve())
    database_url: str = ""
    host: str = field(default_factory=lambda: os.environ.get("ACLAB_HOST", "127.0.0.1"))
    port: int = field(default_factory=lambda: int(os.environ.get("ACLAB_PORT", "8000")))

    def __post_init__(self) -> None:
        if not self.database_url:
            url = os.environ.get("DATABASE_URL") or f"sqlite:///{self.data_dir / 'aclab.db'}"
            object.__setattr__(self, "database_url", url)


def get_settings() -> Settings:
    return Settings()

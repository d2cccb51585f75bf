"""aclab's pages and static assets (HTML, JS, CSS; no CDN), installed with the package as package data.

`root()` is where the backend serves them from, whether aclab is installed editable or from a wheel.
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path


def root() -> Path:
    """The folder holding index.html, demo.html, subject.html, pages/ and static/.

    Returns
    -------
    pathlib.Path
        The installed `frontend` package's directory (found by importlib.resources).
    """
    return Path(str(files(__name__)))

"""Log redaction: subject link tokens (/s/{token}…, /api/s/{token}…, /ws/s/{token}…) never reach a log line;
the path keeps its shape with the token replaced by "…".

uvicorn writes HTTP requests to "uvicorn.access" but websocket handshakes ('… "WebSocket /ws/s/{token}/pointer"
[accepted]', "403") to "uvicorn.error", and the app's own loggers ("aclab.*") propagate to the root logger:
the filter is attached to each of those loggers and to every handler they write through, so a record is
redacted whichever logger made it (a handler's filter also sees the records propagated to it)."""

from __future__ import annotations

import logging
import re

TOKEN_IN_PATH = re.compile(r"(/s/)[^/?#\s\"']+")
LOGGERS = ("uvicorn", "uvicorn.access", "uvicorn.error", "aclab", "")  # "": the root logger


def redact(text: str) -> str:
    return TOKEN_IN_PATH.sub(r"\1…", text)


class RedactTokens(logging.Filter):
    def filter(self, record: logging.LogRecord) -> bool:
        if isinstance(record.msg, str):
            record.msg = redact(record.msg)
        if isinstance(record.args, tuple):
            record.args = tuple(redact(a) if isinstance(a, str) else a for a in record.args)
        elif isinstance(record.args, dict):
            record.args = {k: redact(v) if isinstance(v, str) else v for k, v in record.args.items()}
        return True


def _attach(target) -> None:
    if not any(isinstance(f, RedactTokens) for f in target.filters):
        target.addFilter(RedactTokens())


def install() -> None:
    """Attach the filter to the loggers and their handlers once (after uvicorn has configured logging)."""
    for name in LOGGERS:
        log = logging.getLogger(name)
        _attach(log)
        for h in log.handlers:
            _attach(h)
    if logging.lastResort is not None:  # where "aclab.*" records go while the root logger has no handler
        _attach(logging.lastResort)

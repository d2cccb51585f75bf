"""The one error of the interchange (a file that cannot be imported or exported) and bounded JSON parsing."""

from __future__ import annotations

import json

SOURCES = ("topic", "stream", "column", "columns")


class InterchangeError(ValueError):
    """A file that cannot be imported: `file`, `column`, `row` (None where they do not apply), `reason`."""

    def __init__(self, file: str, reason: str, column: str | None = None, row: int | None = None):
        self.file, self.column, self.row, self.reason = file, column, row, reason
        if column and column.split(" ", 1)[0] in SOURCES:  # a rig's "topic /x", "stream 'x'", "column 'x'"
            where = f", {column}" + (f", sample {row}" if row is not None else "")
        else:
            where = "".join([f", column {column!r}" if column else "", f", row {row}" if row is not None else ""])
        super().__init__(f"{file}{where}: {reason}")


def load_json(data: bytes | str, file: str, limit: int) -> object:
    """JSON of a manifest, subjects file or metadata: bounded in size; a nesting too deep is refused (the
    parser's RecursionError), never a 500."""
    if len(data) > limit:
        raise InterchangeError(file, f"{len(data)} bytes of JSON, more than the limit of {limit}")
    try:
        return json.loads(data)
    except RecursionError:
        raise InterchangeError(file, "JSON nested too deeply") from None
    except (ValueError, UnicodeDecodeError) as exc:
        raise InterchangeError(file, f"not JSON ({exc})") from None

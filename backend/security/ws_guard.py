"""Guard of the pointer websocket's receive/parse step (issue 14): every frame passes `FrameGuard.take`.

- frame-size limit: a text frame above `max_bytes` (64 KiB; a real batch is < 2 KiB) is dropped unparsed;
  uvicorn's ws_max_size (1 MiB, backend/cli/serve.py) closes the socket on anything larger before it is
  buffered whole;
- rate limit: `rate` frames/s per socket with bursts of `burst` (the page sends ≤ ~250/s); frames past it
  are dropped unparsed, and after every FLOOD_EVERY dropped frames the reader yields for ~1 ms, so a
  flood is slowed by TCP back-pressure instead of taking the event loop;
- malformed frames (binary, not JSON, not an object or with a batch that is not a list) are dropped, and
  so is a frame nested too deeply for the JSON parser (`too_deep`: 64 KiB of "[" raises RecursionError,
  which used to end the socket — and with it the trial);
- each frame is counted by outcome (`counts`: accepted or the drop's reason).  The counts are the live
  session's, over all its connections (backend/runner/pointer_hand.py `frames`): the subject's page gets
  them in its state messages and each trial's quality record keeps its own share ("frames").  The socket
  and the trial live on.  Parsing a ≤ 64 KiB frame takes well under a millisecond.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

from backend.security.ratelimit import TokenBucket

MAX_FRAME_BYTES = 64 * 1024
MAX_SAMPLES = 256  # samples of one pointer batch kept (the rest dropped)
RATE_HZ = 500.0
BURST = 250.0
FLOOD_PAUSE_S = 0.001
FLOOD_EVERY = 10


OUTCOMES = ("accepted", "too_large", "rate_limited", "malformed", "too_deep")


class FrameGuard:
    def __init__(
        self, max_bytes: int = MAX_FRAME_BYTES, rate: float = RATE_HZ, burst: float = BURST, counts: dict | None = None
    ):
        """`counts`: the dict to count into (a live session's, shared by its connections; default a new one)."""
        self.max_bytes = max_bytes
        self.bucket = TokenBucket(rate, burst)
        self.counts = counts if counts is not None else {}
        for k in OUTCOMES:
            self.counts.setdefault(k, 0)

    def take(self, message: Mapping[str, Any]) -> tuple[dict | None, bool]:
        """(parsed object or None, pause): `pause` asks the reader to yield FLOOD_PAUSE_S (a flood)."""
        text = message.get("text")
        if text is None:
            self.counts["malformed"] += 1  # binary frame
            return None, False
        if len(text) > self.max_bytes:
            self.counts["too_large"] += 1
            return None, False
        if not self.bucket.take():
            self.counts["rate_limited"] += 1
            return None, self.counts["rate_limited"] % FLOOD_EVERY == 0
        try:
            obj = json.loads(text)
        except ValueError:
            obj = None
        except RecursionError:  # nested deeper than the parser's stack: dropped, the socket lives on
            self.counts["too_deep"] += 1
            return None, False
        if not isinstance(obj, dict) or ("samples" in obj and not isinstance(obj["samples"], list)):
            self.counts["malformed"] += 1
            return None, False
        if "samples" in obj and len(obj["samples"]) > MAX_SAMPLES:
            obj["samples"] = obj["samples"][-MAX_SAMPLES:]
        self.counts["accepted"] += 1
        return obj, False

"""A chunked recorder of the sample channels (declared in device/contract.py; Eq. 2.70–2.71).

One float64 row per servo sample.  The Recorder fills a preallocated chunk row by row (no allocation per
sample); each full chunk is copied into the in-memory list and handed to the sink (the store writes it as
one row); flush() hands over the partial chunk.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from device.contract import CHANNEL_NAMES, CHANNELS, CHUNK_SAMPLES, COL, N_CHANNELS

__all__ = ["CHANNELS", "CHANNEL_NAMES", "N_CHANNELS", "COL", "Recorder"]


class Recorder:
    """Chunked in-memory sample buffer; `sink(chunk)` gets each full (chunk_samples, N_CHANNELS) array."""

    def __init__(
        self, sink: Callable[[np.ndarray], None] | None = None, chunk_samples: int = CHUNK_SAMPLES, keep: bool = True
    ):
        """keep=False: chunks go to the sink only (bounded memory for endless runs such as the live demo);
        to_array() then returns just the unflushed tail."""
        if int(chunk_samples) < 1:
            raise ValueError("chunk_samples: must be >= 1")
        self.sink = sink
        self.keep = bool(keep)
        self.chunk_samples = int(chunk_samples)
        self._buf = np.empty((self.chunk_samples, N_CHANNELS))
        self._n = 0
        self._chunks: list[np.ndarray] = []
        self._last: np.ndarray | None = None
        self.n_samples = 0

    def append(self, row: tuple[float, ...]) -> None:
        """One sample; len(row) == N_CHANNELS."""
        self._buf[self._n] = row
        self._n += 1
        self.n_samples += 1
        if self._n == self.chunk_samples:
            self._emit()

    def _emit(self) -> None:
        chunk = self._buf[: self._n].copy()
        self._n = 0
        if self.keep:
            self._chunks.append(chunk)
        self._last = chunk[-1]
        if self.sink is not None:
            self.sink(chunk)

    def flush(self) -> None:
        """Hand the partial chunk (if any) to the sink."""
        if self._n:
            self._emit()

    def to_array(self) -> np.ndarray:
        """(N, N_CHANNELS): everything recorded so far, including the unflushed partial chunk."""
        parts = self._chunks + ([self._buf[: self._n].copy()] if self._n else [])
        if not parts:
            return np.empty((0, N_CHANNELS))
        return np.concatenate(parts)

    def last(self) -> np.ndarray | None:
        """The most recent row (a view), or None before the first sample."""
        if self._n:
            return self._buf[self._n - 1]
        return self._last

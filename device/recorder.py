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
    """Chunked in-memory sample buffer; `sink(chunk)` gets each full (chunk_samples, width) array.

    Parameters
    ----------
    sink : callable, optional
        `sink(chunk)` receives each full chunk, a float64 array of shape (chunk_samples, N_CHANNELS).
    chunk_samples : int, optional
        Rows per chunk (≥ 1); default CHUNK_SAMPLES.
    keep : bool, optional
        True (default) keeps every chunk in memory. False: chunks go to the sink only (bounded memory for
        endless runs such as the live demo); to_array() then returns just the unflushed tail.
    width : int, optional
        Values per row; default N_CHANNELS (the sample channels).  Other row streams recorded beside the
        samples use it too (models/replay.py: the assist's channels).

    Raises
    ------
    ValueError
        If `chunk_samples` < 1 or `width` < 1.
    """

    def __init__(
        self,
        sink: Callable[[np.ndarray], None] | None = None,
        chunk_samples: int = CHUNK_SAMPLES,
        keep: bool = True,
        width: int = N_CHANNELS,
    ):
        if int(chunk_samples) < 1:
            raise ValueError("chunk_samples: must be >= 1")
        if int(width) < 1:
            raise ValueError("width: must be >= 1")
        self.sink = sink
        self.keep = bool(keep)
        self.chunk_samples = int(chunk_samples)
        self.width = int(width)
        self._buf = np.empty((self.chunk_samples, self.width))
        self._n = 0
        self._chunks: list[np.ndarray] = []
        self._last: np.ndarray | None = None
        self.n_samples = 0

    def append(self, row: tuple[float, ...]) -> None:
        """Record one sample.

        Parameters
        ----------
        row : tuple of float
            One value per channel, len(row) == width (N_CHANNELS: in the units of device/contract.py).
        """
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
        """Return everything recorded so far, including the unflushed partial chunk.

        Returns
        -------
        numpy.ndarray
            Shape (N, width), float64 (only the unflushed tail when keep=False).
        """
        parts = self._chunks + ([self._buf[: self._n].copy()] if self._n else [])
        if not parts:
            return np.empty((0, self.width))
        return np.concatenate(parts)

    def held(self) -> int:
        """Rows held in memory: every kept row plus the unflushed tail (at most chunk_samples without keep).

        Returns
        -------
        int
        """
        return sum(len(c) for c in self._chunks) + self._n

    def last(self) -> np.ndarray | None:
        """Return the most recent row.

        Returns
        -------
        numpy.ndarray or None
            Shape (width,), a view; None before the first sample.
        """
        if self._n:
            return self._buf[self._n - 1]
        return self._last

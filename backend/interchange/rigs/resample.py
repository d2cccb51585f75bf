"""A rig's streams onto aclab's 1 kHz sample grid (docs/interchange.md "Resampling").

Method (written by hand: a few lines of np.interp, no library does exactly this):
  1. each stream (tip position, force, joints) is checked on its own: at least 2 samples, finite values,
     strictly increasing times, no gap longer than `max_gap_s` — each failure names the stream (topic,
     XDF stream or CSV column) and the 0-based sample;
  2. the grid is t_k = t0 + k·T (T = 1 ms), k = 0 … ⌊(t1 − t0)/T⌋, over the span all required streams
     cover (t0 = the latest first sample, t1 = the earliest last one);
  3. every channel is linearly interpolated onto the grid from its own stream (np.interp); a grid time
     within 1 ns of a sample takes that sample's value; no extrapolation, no smoothing.  A stream faster than 1 kHz is not low-pass filtered first (the Omni's
     drivers publish at ≤ 1 kHz); its rate is recorded in the provenance with every stream's.
The stored t_sim is t_k − t0 (the trial starts at 0 s); t0 in the source's clock is kept in the provenance.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from backend.interchange.errors import InterchangeError
from device.contract import T


@dataclass
class Stream:
    """Samples of one source: times (s, the source's clock) and values (n, k) in SI units."""

    name: str  # e.g. "topic /phantom/pose", "stream 'aclab-samples'", "column 'x'"
    t: np.ndarray
    values: np.ndarray

    def summary(self) -> dict:
        dt = np.diff(self.t)
        return {
            "source": self.name,
            "samples": int(len(self.t)),
            "rate_hz": float(1.0 / np.median(dt)) if len(dt) else None,
            "t_first": float(self.t[0]),
            "t_last": float(self.t[-1]),
        }


def check_stream(s: Stream, file: str, max_gap_s: float) -> None:
    if len(s.t) < 2:
        raise InterchangeError(file, f"{len(s.t)} samples: a stream needs at least 2", s.name)
    bad = np.flatnonzero(~np.isfinite(s.t))
    if len(bad):
        raise InterchangeError(file, "time is not a finite number", s.name, int(bad[0]))
    rows = np.flatnonzero(~np.isfinite(s.values).all(axis=1))
    if len(rows):
        raise InterchangeError(file, "value is not a finite number", s.name, int(rows[0]))
    dt = np.diff(s.t)
    back = np.flatnonzero(dt <= 0)
    if len(back):
        k = int(back[0]) + 1
        raise InterchangeError(
            file, f"time not increasing ({float(s.t[k])!r} s after {float(s.t[k - 1])!r} s)", s.name, k
        )
    gap = np.flatnonzero(dt > max_gap_s)
    if len(gap):
        k = int(gap[0]) + 1
        raise InterchangeError(
            file, f"gap of {dt[k - 1]:.4g} s before this sample (longer than max_gap_s = {max_gap_s:g} s)", s.name, k
        )


def grid(streams: list[Stream], file: str, max_rows: int) -> np.ndarray:
    """The 1 kHz grid over the span every stream covers (source clock)."""
    t0 = max(float(s.t[0]) for s in streams)
    t1 = min(float(s.t[-1]) for s in streams)
    if t1 - t0 < T:
        spans = ", ".join(f"{s.name} {s.t[0]:.6g}…{s.t[-1]:.6g} s" for s in streams)
        raise InterchangeError(file, f"the streams share less than 1 ms of time ({spans})")
    n = int(np.floor((t1 - t0) / T + 1e-3)) + 1  # 1 µs of slack: stamps in ns, epoch times in float64
    if n > max_rows:
        raise InterchangeError(file, f"{n} samples at 1 kHz, more than the limit of {max_rows} (ACLAB_IMPORT_MAX_ROWS)")
    return t0 + np.arange(n) * T


SAME_INSTANT = 1e-9  # s: a grid time this close to a sample's time is that sample (no interpolation)


def onto(s: Stream, tk: np.ndarray) -> np.ndarray:
    """(len(tk), k) values of `s` linearly interpolated at tk; a grid time within SAME_INSTANT of a sample
    takes the sample's value as it is (a 1 kHz source on the grid comes back bit for bit)."""
    out = np.column_stack([np.interp(tk, s.t, s.values[:, j]) for j in range(s.values.shape[1])])
    j = np.clip(np.searchsorted(s.t, tk), 1, len(s.t) - 1)
    near = np.where(np.abs(s.t[j] - tk) <= np.abs(s.t[j - 1] - tk), j, j - 1)
    hit = np.abs(s.t[near] - tk) < SAME_INSTANT
    out[hit] = s.values[near[hit]]
    return out

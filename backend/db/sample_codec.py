"""Chunk encoding of the sample store (docs/method.md §5): (n, C) float64 rows ↔ one compressed blob.

Encoding (column `encoding`, so other encodings stay readable), chosen with bench/bench_store.py (output:
bench/results/store.txt):
  "f64-shuffle-zstd1" (default): the chunk transposed to channel-major float64, its bytes shuffled (byte k
  of every value together, HDF5/Blosc's shuffle filter) and compressed by zstandard level 1.  Lossless
  (bitwise round-trip); ≈ 5.5 MB per trial-minute on a simulated-Omni trial against 15.8 MB raw; zstd
  decodes ~4x faster than zlib at the same size.  Level 3 (the default until virtual cohorts became
  write-bound) is 4 % smaller and 30 % slower to encode: a cohort's parent process spends most of its CPU
  encoding, so level 1 (stored cohorts at level 3 stay readable: the encoding is per chunk).  "f32-shuffle-zstd3"
  (times kept float64) halves the size again at float32 precision (rel. 6e-8) — available to callers
  (`encoding=`) but not the default: the analysis should see exactly what the servo loop computed.
  Also readable: "f64", "f64-shuffle", "f64-zlib1", "f64-shuffle-zlib1", "f32…" variants.
  Hand-written (numba): only the byte shuffle/unshuffle loops, in backend/db/byte_shuffle.py (imported on
  the first shuffled chunk, so that importing the store does not load numba).
"""

from __future__ import annotations

import threading
import zlib

import numpy as np
import zstandard

DEFAULT_ENCODING = "f64-shuffle-zstd1"
N_TIME = 2  # t_sim, t_cpu: always float64
_LOCAL = threading.local()  # zstd (de)compressor objects are not thread-safe: one set per thread


def _codec(encoding: str) -> tuple[str, bool, str | None]:
    """ "f64-shuffle-zstd3" → ("f64", True, "zstd3"): precision, byte shuffle, compressor."""
    parts = encoding.split("-")
    prec, shuffle = parts[0], "shuffle" in parts[1:]
    comp = next((p for p in parts[1:] if p != "shuffle"), None)
    if prec not in ("f64", "f32") or comp not in (None, "zlib1", "zstd1", "zstd3") or len(parts) > 3:
        raise ValueError(f"encoding: unknown sample encoding {encoding!r}")
    return prec, shuffle, comp


def _compress(raw: bytes, comp: str | None) -> bytes:
    if comp is None:
        return raw
    if comp == "zlib1":
        return zlib.compress(raw, 1)
    cache = _LOCAL.__dict__.setdefault("c", {})
    if comp not in cache:
        cache[comp] = zstandard.ZstdCompressor(level=int(comp[4:]))
    return cache[comp].compress(raw)


def _decompress(blob: bytes, comp: str | None) -> bytes:
    if comp is None:
        return blob
    if comp == "zlib1":
        return zlib.decompress(blob)
    if not hasattr(_LOCAL, "d"):
        _LOCAL.d = zstandard.ZstdDecompressor()
    return _LOCAL.d.decompress(blob)


def _pack(cols: np.ndarray, shuffle: bool) -> bytes:
    raw = np.ascontiguousarray(cols).view(np.uint8).ravel()
    if not shuffle:
        return raw.tobytes()
    if cols.itemsize != 8:  # float32 variant: numpy's strided transpose is fast enough there
        return np.ascontiguousarray(raw.reshape(-1, cols.itemsize).T).tobytes()
    from backend.db.byte_shuffle import shuffle8  # lazy: numba (see the module docstring)

    out = np.empty_like(raw)
    shuffle8(raw, out)
    return out.tobytes()


def _unpack(raw: np.ndarray, dtype: str, shuffle: bool) -> np.ndarray:
    size = np.dtype(dtype).itemsize
    if not shuffle:
        return raw.view(dtype)
    if size != 8:
        return np.ascontiguousarray(raw.reshape(size, -1).T).view(dtype).ravel()
    from backend.db.byte_shuffle import unshuffle8  # lazy: numba (see the module docstring)

    out = np.empty(raw.size, dtype=np.uint8)
    unshuffle8(raw, out)
    return out.view(dtype)


def encode_chunk(arr: np.ndarray, encoding: str = DEFAULT_ENCODING) -> bytes:
    """(n, C) float64 → blob: channel-major; "f32" keeps the two time channels float64."""
    prec, shuffle, comp = _codec(encoding)
    cols = np.ascontiguousarray(np.asarray(arr, dtype="<f8").T)
    if prec == "f64":
        raw = _pack(cols, shuffle)
    else:
        raw = _pack(np.ascontiguousarray(cols[:N_TIME]), shuffle) + _pack(cols[N_TIME:].astype("<f4"), shuffle)
    return _compress(raw, comp)


def decode_into(out: np.ndarray, blob: bytes, encoding: str) -> None:
    """Decode a chunk into `out`, a channel-major (C, n) float64 slice."""
    prec, shuffle, comp = _codec(encoding)
    raw = np.frombuffer(_decompress(blob, comp), dtype=np.uint8)
    c, n = out.shape
    if prec == "f64":
        out[:] = _unpack(raw, "<f8", shuffle).reshape(c, n)
    else:
        k = N_TIME * n * 8
        out[:N_TIME] = _unpack(raw[:k], "<f8", shuffle).reshape(N_TIME, n)
        out[N_TIME:] = _unpack(raw[k:], "<f4", shuffle).reshape(c - N_TIME, n)


def decode_chunk(blob: bytes, n: int, c: int, encoding: str) -> np.ndarray:
    """blob → (n, c) float64 (a transposed view of a channel-major buffer)."""
    out = np.empty((c, n))
    decode_into(out, blob, encoding)
    return out.T

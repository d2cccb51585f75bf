"""The byte shuffle of the "…-shuffle-…" sample encodings (backend/db/sample_codec.py): byte k of every
float64 value together, HDF5/Blosc's shuffle filter, and its inverse.

Hand-written (numba): numpy's strided byte transpose is ~30x slower and no library of the stack offers the
filter (Blosc would).  A module of its own so that numba loads with the first chunk encoded or decoded,
not with every process that imports the store (the server's start-up).
"""

from __future__ import annotations

import numba


# The byte size is a literal so that numba unrolls the inner loop (0.5 ms per 60 s trial instead of 40).
@numba.njit(cache=True, nogil=True)
def shuffle8(src, dst):
    n = src.size // 8
    for j in range(n):
        for k in range(8):
            dst[k * n + j] = src[j * 8 + k]


@numba.njit(cache=True, nogil=True)
def unshuffle8(src, dst):
    n = src.size // 8
    for j in range(n):
        for k in range(8):
            dst[j * 8 + k] = src[k * n + j]

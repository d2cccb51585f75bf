"""Features of a force segment f̄ (thesis §2.3.2.2).

Statistical (Eq. 2.49–2.55), order STAT_NAMES = μ, σ², IV, E, MV, WL, AAC:
  μ = Σp/N, σ² unbiased (N−1), IV = Σp, E = Σp², MV = max p, WL = Σ|p_{n+1} − p_n|, AAC = WL/(N−1).
  Decision (docs/method.md §6): AAC uses N−1 in both the batch (Eq. 2.55) and incremental (Eq. 2.81 writes
  WL/N) forms.  For N = 1, σ² and AAC are defined as 0 (no spread, no change yet).
  - `statistical_features(p)`: batch, numpy.
  - `IncrementalStats`: O(1) per sample (Eq. 2.74–2.81).  σ² uses Welford's update instead of Eq. 2.78's
    (E − Nμ²)/(N−1), which is the same quantity without the cancellation.
  - `prefix_features(p)`: all N prefixes at once from cumulative sums (the variance from sums of p − p₀,
    shifted by the first sample to keep the cancellation small).

Wavelet energy (Eq. 2.67–2.69, 2.82–2.83): `wavelet_energy(p)` → 10 values E_k% = 100·E_k/E_0 for
cD1…cD9 then cA9, PyWavelets db1 (Haar), mode "periodization" (orthogonal).  If the buffer is too short
for 9 levels, the deepest level `pywt.dwt_max_level` allows is used and the missing detail bands are 0
(the approximation band holds the rest).  Odd lengths: at a level whose input has odd length,
periodization extends it by repeating its last sample, which adds that sample's energy; so E_0 is
*defined* as E_cA + Σ E_cD (Eq. 2.68), and the percentages always sum to 100.  When N is a multiple of
2^level every level is even and E_0 = Σ p² (Eq. 2.67) holds exactly (tested to 1e-9).
"""

from __future__ import annotations

import math

import numpy as np
import pywt

STAT_NAMES = ("mean", "var", "iv", "energy", "max", "wl", "aac")
WAVELET_LEVELS = 9
WAVELET_NAMES = tuple(f"cD{k}" for k in range(1, WAVELET_LEVELS + 1)) + (f"cA{WAVELET_LEVELS}",)
WAVELET = "db1"
WAVELET_MODE = "periodization"
_WAVELET = pywt.Wavelet(WAVELET)  # built once: pywt re-creates it from the name on every call


def statistical_features(p: np.ndarray) -> np.ndarray:
    """The seven statistical features of a force buffer, batch form (Eq. 2.49–2.55).

    Parameters
    ----------
    p : ndarray, shape (N,)
        Force modulus f̄, N; N ≥ 1.

    Returns
    -------
    ndarray, shape (7,)
        μ, σ² (unbiased; 0 for N = 1), IV, E, MV, WL, AAC = WL/(N−1) (0 for N = 1), in STAT_NAMES order.
    """
    p = np.asarray(p, dtype=float)
    n = len(p)
    if n == 0:
        raise ValueError("force: empty buffer")
    wl = float(np.abs(np.diff(p)).sum())
    return np.array(
        [p.mean(), p.var(ddof=1) if n > 1 else 0.0, p.sum(), np.dot(p, p), p.max(), wl, wl / (n - 1) if n > 1 else 0.0]
    )


class IncrementalStats:
    """Eq. 2.74–2.81: the seven features updated in O(1) per new sample s(t)."""

    __slots__ = ("n", "mean", "m2", "iv", "energy", "max", "wl", "last")

    def __init__(self):
        self.reset()

    def reset(self) -> None:
        self.n = 0
        self.mean = self.m2 = self.iv = self.energy = self.wl = 0.0
        self.max = -math.inf
        self.last = 0.0

    def update(self, s: float) -> None:
        s = float(s)
        self.n += 1
        n = self.n
        delta = s - self.mean
        self.mean += delta / n  # Eq. 2.75 ((N−1)μ + s)/N, rearranged
        self.m2 += delta * (s - self.mean)  # Welford: Σ(p − μ)²
        self.iv += s  # Eq. 2.76
        self.energy += s * s  # Eq. 2.77
        if s > self.max:  # Eq. 2.79
            self.max = s
        if n > 1:
            self.wl += abs(s - self.last)  # Eq. 2.80
        self.last = s

    def values(self) -> tuple[float, ...]:
        n = self.n
        if n == 0:
            raise ValueError("force: no sample yet")
        var = self.m2 / (n - 1) if n > 1 else 0.0  # Eq. 2.78
        aac = self.wl / (n - 1) if n > 1 else 0.0  # Eq. 2.81 with N−1 (decision)
        return (self.mean, var, self.iv, self.energy, self.max, self.wl, aac)


def prefix_features(p: np.ndarray) -> np.ndarray:
    """The statistical features of every prefix at once, from cumulative sums (Eq. 2.49–2.55).

    Parameters
    ----------
    p : ndarray, shape (N,)
        Force modulus f̄, N.

    Returns
    -------
    ndarray, shape (N, 7)
        Row k equals `statistical_features(p[:k + 1])`.
    """
    p = np.asarray(p, dtype=float)
    n = len(p)
    if n == 0:
        return np.zeros((0, 7))
    count = np.arange(1, n + 1, dtype=float)
    iv = np.cumsum(p)
    energy = np.cumsum(p * p)
    d = p - p[0]
    sd, sd2 = np.cumsum(d), np.cumsum(d * d)
    nm1 = np.maximum(count - 1, 1.0)
    var = np.where(count > 1, np.maximum(sd2 - sd * sd / count, 0.0) / nm1, 0.0)
    wl = np.concatenate(([0.0], np.cumsum(np.abs(np.diff(p)))))
    aac = np.where(count > 1, wl / nm1, 0.0)
    return np.column_stack([iv / count, var, iv, energy, np.maximum.accumulate(p), wl, aac])


def wavelet_level(n: int, levels: int = WAVELET_LEVELS) -> int:
    return min(levels, pywt.dwt_max_level(n, _WAVELET.dec_len)) if n > 0 else 0


def wavelet_band_energies(p: np.ndarray, levels: int = WAVELET_LEVELS) -> np.ndarray:
    """Band energies of a db1 periodization decomposition (Eq. 2.67–2.69).

    Parameters
    ----------
    p : ndarray, shape (N,)
        Force modulus f̄, N; N ≥ 1.
    levels : int
        Decomposition depth asked for (9); a shorter buffer uses the deepest level it allows.

    Returns
    -------
    ndarray, shape (levels + 1,)
        Energies of cD1…cD_levels, then of the approximation at the deepest level used; missing bands 0.
    """
    p = np.asarray(p, dtype=float)
    if len(p) == 0:
        raise ValueError("force: empty buffer")
    level = wavelet_level(len(p), levels)
    out = np.zeros(levels + 1)
    if level == 0:
        out[levels] = float(np.dot(p, p))
        return out
    coeffs = pywt.wavedec(p, _WAVELET, mode=WAVELET_MODE, level=level)  # [cA_L, cD_L, …, cD1]
    out[levels] = float(np.dot(coeffs[0], coeffs[0]))
    for k, c in enumerate(reversed(coeffs[1:]), start=1):
        out[k - 1] = float(np.dot(c, c))
    return out


def wavelet_energy(p: np.ndarray, levels: int = WAVELET_LEVELS) -> np.ndarray:
    """Wavelet-energy percentages E_k% = 100·E_k/E_0, E_0 = E_cA + Σ E_cD (Eq. 2.83, 2.68).

    Parameters
    ----------
    p : ndarray, shape (N,)
        Force modulus f̄, N; N ≥ 1.
    levels : int
        Decomposition depth (9).

    Returns
    -------
    ndarray, shape (levels + 1,)
        Percentages of cD1…cD_levels then cA; they sum to 100 (all 0 for an all-zero buffer).
    """
    e = wavelet_band_energies(p, levels)
    total = e.sum()
    return 100.0 * e / total if total > 0 else np.zeros_like(e)


def wavelet_prefix_features(p: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """Wavelet-energy percentages of several prefixes (Eq. 2.83).

    Parameters
    ----------
    p : ndarray, shape (N,)
        Force modulus f̄, N.
    lengths : ndarray of int
        Prefix lengths n, 1 ≤ n ≤ N.

    Returns
    -------
    ndarray, shape (len(lengths), 10)
        Row i equals `wavelet_energy(p[:lengths[i]])`.
    """
    return np.array([wavelet_energy(p[: int(n)]) for n in lengths]).reshape(-1, WAVELET_LEVELS + 1)

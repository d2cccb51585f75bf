"""Features of a contact *so far*, updated in O(1) per sample (issue 27): the inputs of the prefix boosting
recogniser (models/prefix_boost.py), offline (all prefixes of a segment) and live (one sample at a time).

Two named sets; every figure says which one it used.

- `force` (the thesis's information, |f| only), at prefix length n (t = n / 1000 s):
    f_now          f[n−1]                                      N
    f_mean         Σ f / n                                     N
    f_max          max f                                       N
    f_sd           population standard deviation (Welford)      N
    f_slope50      (f[n−1] − f[n−51]) / 0.05 s; before 51 samples (f[n−1] − f[0]) / ((n−1) T), 0 at n = 1   N/s
    f_last100      mean of the last min(n, 100) samples         N
    t, log_t       n / 1000 s and its logarithm
    f_share_half   share of the n samples above half the maximum so far, on a log grid of 32 bins per octave
                   (bin(f) = ⌊32 log2(f / F0)⌋, F0 = 2⁻¹² N; "above half" = bin > bin(max) − 32; f ≤ 0 never
                   counts), so the count is updated in amortised O(1): a histogram whose threshold only rises
- `device` = `force` + what a real Omni also measures (models.device_signals; no hand force, no hidden
  state of the virtual subject):
    pen_now, pen_max                        penetration now and its maximum so far   m
    pen_rate10                              (p[n−1] − p[n−11]) / 0.01 s (before 11 samples: from p[0])   m/s
    speed_now                               |v| of the FOAW velocity                 m/s
    v_normal_now, v_normal_last100          velocity into the constraint, now and mean of the last 100 samples
    v_tangential_now, v_tangential_mean     velocity across the normal, now and mean so far
    force_cos_now, force_cos_mean           direction of the force against the normal, now and mean so far

The state is a few running sums, maxima, ring buffers (128 force and normal-velocity samples, 16
penetration samples) and the histogram: `_step` takes one sample, `_emit` writes every feature of the
prefix seen so far.  `features_at` (training, scoring offline) and `PrefixStream` (live) run the same two
compiled functions, so a live score equals the offline one bit for bit.  Hand-written: no library keeps
these running features of a stream.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numba import njit

from models.device_signals import ROW_COLUMNS, signal_row

FORCE_FEATURES = ("f_now", "f_mean", "f_max", "f_sd", "f_slope50", "f_last100", "t", "log_t", "f_share_half")
DEVICE_FEATURES = (
    "pen_now",
    "pen_max",
    "pen_rate10",
    "speed_now",
    "v_normal_now",
    "v_normal_last100",
    "v_tangential_now",
    "v_tangential_mean",
    "force_cos_now",
    "force_cos_mean",
)
ALL_FEATURES = FORCE_FEATURES + DEVICE_FEATURES
FEATURE_SETS = {"force": FORCE_FEATURES, "device": ALL_FEATURES}
# groups of the device features, for the ablation table
DEVICE_GROUPS = {
    "penetration": ("pen_now", "pen_max", "pen_rate10"),
    "speed": ("speed_now",),
    "normal velocity": ("v_normal_now", "v_normal_last100"),
    "tangential velocity": ("v_tangential_now", "v_tangential_mean"),
    "force direction": ("force_cos_now", "force_cos_mean"),
}

BINS_PER_OCTAVE = 32
F0 = 2.0**-12  # N: lowest bin edge of the share histogram
N_BINS = 20 * BINS_PER_OCTAVE  # up to 2⁸ N; larger forces fall into the top bin
RING_F, RING_P = 128, 16  # ring buffer lengths (≥ 100 and 51; ≥ 11)
# state slots
_N, _SUM_F, _MAX_F, _W_MEAN, _W_M2, _SUM_F100, _F_FIRST, _P_FIRST, _MAX_P = range(9)
_SUM_VN100, _SUM_VT, _SUM_COS, _MAX_BIN, _ABOVE, _F, _P, _SPEED, _VN, _VT, _COS = range(9, 20)
N_STATE = 20
_RF, _RV, _RP = 0, RING_F, 2 * RING_F  # ring offsets: force, normal velocity, penetration
N_RING = 2 * RING_F + RING_P


def share_bin(f: float) -> int:
    """The share histogram's bin of a force (−1 for f ≤ 0): ⌊32 log2(f / F0)⌋ clipped to [0, N_BINS − 1]."""
    return int(_bin(float(f)))


@njit(cache=True)
def _bin(f):
    if not f > 0.0:
        return -1
    b = int(math.floor(BINS_PER_OCTAVE * math.log2(f / F0)))
    return min(max(b, 0), N_BINS - 1)


@njit(cache=True)
def _new_state(st, ring, hist):
    st[:] = 0.0
    ring[:] = 0.0
    hist[:] = 0
    st[_MAX_BIN] = -1.0


@njit(cache=True)
def _step(st, ring, hist, f, p, speed, vn, vt, cos):
    """Take one sample: force f̄ (N), penetration p (m) and the device signals."""
    n = int(st[_N])
    if n >= 100:
        st[_SUM_F100] -= ring[_RF + (n - 100) % RING_F]
        st[_SUM_VN100] -= ring[_RV + (n - 100) % RING_F]
    ring[_RF + n % RING_F] = f
    ring[_RV + n % RING_F] = vn
    ring[_RP + n % RING_P] = p
    st[_SUM_F100] += f
    st[_SUM_VN100] += vn
    if n == 0:
        st[_F_FIRST], st[_P_FIRST], st[_MAX_F], st[_MAX_P] = f, p, f, p
    else:
        st[_MAX_F] = max(st[_MAX_F], f)
        st[_MAX_P] = max(st[_MAX_P], p)
    n1 = n + 1
    st[_SUM_F] += f
    delta = f - st[_W_MEAN]
    st[_W_MEAN] += delta / n1
    st[_W_M2] += delta * (f - st[_W_MEAN])
    st[_SUM_VT] += vt
    st[_SUM_COS] += cos
    b = _bin(f)
    max_bin = int(st[_MAX_BIN])
    if b > max_bin:  # the threshold rises: bins it passes no longer count as above half the maximum
        for k in range(max(max_bin - BINS_PER_OCTAVE + 1, 0), b - BINS_PER_OCTAVE + 1):
            st[_ABOVE] -= hist[k]
        st[_MAX_BIN] = b
        max_bin = b
    if b >= 0:
        hist[b] += 1
        if b > max_bin - BINS_PER_OCTAVE:
            st[_ABOVE] += 1.0
    st[_F], st[_P], st[_SPEED], st[_VN], st[_VT], st[_COS] = f, p, speed, vn, vt, cos
    st[_N] = n1


@njit(cache=True)
def _emit(st, ring, out):
    """Write the ALL_FEATURES of the prefix seen so far into out[0:19]."""
    n = int(st[_N])
    t = n / 1000.0
    f = st[_F]
    if n > 50:
        slope = (f - ring[_RF + (n - 51) % RING_F]) / 0.05
    elif n > 1:
        slope = (f - st[_F_FIRST]) / ((n - 1) / 1000.0)
    else:
        slope = 0.0
    p = st[_P]
    if n > 10:
        rate = (p - ring[_RP + (n - 11) % RING_P]) / 0.01
    elif n > 1:
        rate = (p - st[_P_FIRST]) / ((n - 1) / 1000.0)
    else:
        rate = 0.0
    k = min(n, 100)
    out[0] = f
    out[1] = st[_SUM_F] / n
    out[2] = st[_MAX_F]
    out[3] = math.sqrt(max(st[_W_M2] / n, 0.0))
    out[4] = slope
    out[5] = st[_SUM_F100] / k
    out[6] = t
    out[7] = math.log(t)
    out[8] = st[_ABOVE] / n
    out[9] = p
    out[10] = st[_MAX_P]
    out[11] = rate
    out[12] = st[_SPEED]
    out[13] = st[_VN]
    out[14] = st[_SUM_VN100] / k
    out[15] = st[_VT]
    out[16] = st[_SUM_VT] / n
    out[17] = st[_COS]
    out[18] = st[_SUM_COS] / n


@njit(cache=True)
def _features_at(force, pen, dev, lengths):
    """ALL_FEATURES at each prefix length of `lengths` (ascending, 1 ≤ n ≤ len(force))."""
    out = np.empty((lengths.shape[0], len(ALL_FEATURES)))
    st, ring, hist = np.empty(N_STATE), np.empty(N_RING), np.empty(N_BINS, np.int64)
    _new_state(st, ring, hist)
    j = 0
    for k in range(force.shape[0]):
        if j >= lengths.shape[0]:
            break
        _step(st, ring, hist, force[k], pen[k], dev[k, 0], dev[k, 1], dev[k, 2], dev[k, 3])
        while j < lengths.shape[0] and lengths[j] == k + 1:
            _emit(st, ring, out[j])
            j += 1
    return out


def features_at(segment, lengths: np.ndarray, device: bool) -> np.ndarray:
    """Return ALL_FEATURES of the prefixes segment[:n] for n in `lengths`.

    Parameters
    ----------
    segment : Segment
        The contact (models.segments); with `device`, its `device` signals are needed.
    lengths : numpy.ndarray
        Prefix lengths (samples), each in [1, segment.n], any order.
    device : bool
        Compute the device features too (else they are 0).

    Returns
    -------
    numpy.ndarray
        Shape (len(lengths), len(ALL_FEATURES)).

    Raises
    ------
    ValueError
        When `device` is asked and the segment has no device signals.
    """
    f = np.ascontiguousarray(segment.force, dtype=np.float64)
    p = np.ascontiguousarray(segment.penetration, dtype=np.float64)
    if device:
        if segment.device is None:
            raise ValueError(
                "segment: has no device signals (cut before they were recorded: segment the trial again) — "
                "the device feature set needs them"
            )
        dev = np.ascontiguousarray(segment.device, dtype=np.float64)
    else:
        dev = np.zeros((len(f), 4))
    lengths = np.asarray(lengths, dtype=np.int64)
    uniq, inv = np.unique(lengths, return_inverse=True)
    if uniq.size and (uniq[0] < 1 or uniq[-1] > len(f)):
        raise ValueError(f"lengths: must lie in [1, {len(f)}]")
    return _features_at(f, p, dev, uniq)[inv]


@njit(cache=True)
def _push_row(st, ring, hist, sig, f, p, row, use_dev):
    """One live sample: its device signals from the recorded row (ROW_CHANNELS order), then `_step`."""
    if use_dev:
        signal_row(row[0], row[1], row[2], row[3], row[4], row[5], row[6], row[7], row[8], sig)
    else:
        sig[:] = 0.0
    _step(st, ring, hist, f, p, sig[0], sig[1], sig[2], sig[3])


class PrefixStream:
    """The features of the open contact, one sample at a time (the live counterpart of `features_at`).

    Parameters
    ----------
    device : bool
        Keep the device signals (each `push` then needs the recorded row).
    """

    def __init__(self, device: bool):
        self.device = bool(device)
        self._st, self._ring = np.empty(N_STATE), np.empty(N_RING)
        self._hist = np.empty(N_BINS, np.int64)
        self._sig, self._row = np.zeros(4), np.zeros(len(ROW_COLUMNS))
        self.out = np.empty(len(ALL_FEATURES))
        self.reset()

    def reset(self) -> None:
        """Start a new contact."""
        _new_state(self._st, self._ring, self._hist)

    @property
    def n(self) -> int:
        """Samples taken since the last reset."""
        return int(self._st[_N])

    def push(self, fbar: float, penetration: float, row: Sequence[float] | None = None) -> None:
        """Take the next sample of the contact.

        Parameters
        ----------
        fbar : float
            Force modulus f̄ (the nominal f̄₀ under an assist), N.
        penetration : float
            Penetration, m.
        row : sequence of float, optional
            The recorded row (device/contract.py order); needed with the device signals.
        """
        if self.device:
            if row is None:
                raise ValueError("row: the device feature set needs the recorded row of every sample")
            r = self._row
            for i, c in enumerate(ROW_COLUMNS.tolist()):
                r[i] = row[c]
        _push_row(self._st, self._ring, self._hist, self._sig, float(fbar), float(penetration), self._row, self.device)

    def features(self) -> np.ndarray:
        """ALL_FEATURES of the contact so far (a view, overwritten by the next call).

        Returns
        -------
        numpy.ndarray
            Shape (len(ALL_FEATURES),).
        """
        if self.n < 1:
            raise ValueError("stream: no sample since the last reset")
        _emit(self._st, self._ring, self.out)
        return self.out

"""Interaction segments of the constraint-force modulus (thesis Eq. 2.70–2.73).

f̄(t) = sqrt(fx² + fy²) (Eq. 2.71) is computed from the *constraint* force channels only, never the
workspace-boundary spring (fb*).  A segment is a maximal run of f̄ > 0 (Eq. 2.72); two runs separated by
fewer than `gap` = 50 zero samples (50 ms at 1 kHz) are one segment (Eq. 2.73, the 50 ms rule: a segment
starts after ≥ 50 ms of zeros and ends when ≥ 50 ms of zeros follow).  Hand-written: it is a run-length
pass over a boolean mask in numpy.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from device import contract
from device.contract import TASK_KINDS

FS = contract.FS  # Hz, servo rate
GAP_SAMPLES = 50  # the 50 ms rule at 1 kHz
CONTACT_THRESHOLD = 0.0  # N: a sample is in contact when f̄ > this (Eq. 2.72)


def channel_names() -> list[str]:
    """Names of the recorded channels, in column order (device/contract.py)."""
    return list(contract.CHANNEL_NAMES)


def channel_index() -> dict[str, int]:
    return {name: i for i, name in enumerate(channel_names())}


@dataclass
class Segment:
    """One interaction between the tip and the constraint (see docs/contracts.md)."""

    trial_id: int
    subject: str
    task_kind: str  # "path" | "target"
    start: int  # sample index into the trial (inclusive)
    end: int  # sample index into the trial (exclusive)
    t_start: float  # s
    t_end: float  # s
    force: np.ndarray  # f̄ samples (N), 1 kHz
    penetration: np.ndarray  # m
    label: int = 0  # +1 intentional, −1 unintentional (models.labels); 0 = not yet
    truth: int | None = None  # ground-truth intent (virtual subjects) or None
    tip: np.ndarray | None = None  # (N, 2) tip x, y in m — for the labeller
    element: np.ndarray | None = None  # (N,) nearest obstacle / active target index
    intent: np.ndarray | None = None  # (N,) recorded intent channel (+1/−1/0)
    device: np.ndarray | None = None  # (N, 4) models.device_signals DEVICE_SIGNALS (what a real Omni measures)
    id: int | None = None  # store id once persisted
    extra: dict = field(default_factory=dict)

    @property
    def n(self) -> int:
        return int(len(self.force))

    @property
    def duration(self) -> float:
        return self.n / FS

    @property
    def key(self) -> str:
        """Stable identifier: the store id when persisted, else "trial:start"."""
        return str(self.id) if self.id is not None else f"{self.trial_id}:{self.start}"


def check_gap(gap: int) -> int:
    """The merging gap as an int ≥ 1 (samples); ValueError naming `gap` otherwise."""
    if int(gap) != gap or gap < 1:
        raise ValueError(f"gap: must be a whole number of samples ≥ 1, got {gap!r}")
    return int(gap)


def joins(zeros: int, gap: int = GAP_SAMPLES) -> bool:
    """The 50 ms rule (Eq. 2.73): a contact after `zeros` zero samples continues the previous interaction
    iff zeros < gap.  The one statement of the rule: the offline cutter (`segment_force`) and the online
    tracker (models.online.SegmentTracker) both decide with it.

    Parameters
    ----------
    zeros : int
        Zero samples since the last contact sample.
    gap : int
        The merging gap in samples (50 = the 50 ms rule at 1 kHz).

    Returns
    -------
    bool
        True when the next contact sample belongs to the same segment.
    """
    return zeros < gap


def segment_force(
    fbar: np.ndarray, gap: int = GAP_SAMPLES, threshold: float = CONTACT_THRESHOLD
) -> list[tuple[int, int]]:
    """Segments of a force signal: runs of f̄ > threshold merged across short gaps (Eq. 2.72–2.73).

    Parameters
    ----------
    fbar : ndarray, shape (N,)
        Force modulus f̄, N.
    gap : int
        Runs separated by fewer than `gap` zero samples are one segment (50 = the 50 ms rule).
    threshold : float
        Force above which a sample is in contact, N.

    Returns
    -------
    list of (int, int)
        (start, end) sample indices, end exclusive.
    """
    gap = check_gap(gap)
    active = np.asarray(fbar, dtype=float) > threshold
    if not active.any():
        return []
    edges = np.diff(np.concatenate(([0], active.astype(np.int8), [0])))
    starts = np.flatnonzero(edges == 1)
    ends = np.flatnonzero(edges == -1)
    merged: list[tuple[int, int]] = []
    cur_s, cur_e = int(starts[0]), int(ends[0])
    for s, e in zip(starts[1:], ends[1:]):
        if joins(int(s - cur_e), gap):  # fewer than `gap` zeros between runs: the same interaction
            cur_e = int(e)
        else:
            merged.append((cur_s, cur_e))
            cur_s, cur_e = int(s), int(e)
    merged.append((cur_s, cur_e))
    return merged


def force_modulus(samples: np.ndarray) -> np.ndarray:
    """The force modulus f̄ = √(fx² + fy²) of the constraint force, never the boundary spring (Eq. 2.71).

    Parameters
    ----------
    samples : ndarray, shape (N, C)
        A trial's samples in the channel order of `channel_names()`.

    Returns
    -------
    ndarray, shape (N,)
        f̄, N.
    """
    idx = channel_index()
    return np.hypot(samples[:, idx["fx"]], samples[:, idx["fy"]])


def majority_intent(intent: np.ndarray | None) -> int | None:
    """Ground truth of a segment: the sign of the mean recorded intent (+1/−1), None when unknown (all 0)."""
    if intent is None or len(intent) == 0:
        return None
    m = float(np.mean(intent))
    return 1 if m > 0 else (-1 if m < 0 else None)


def segments_from_trial(samples: np.ndarray, meta: dict, gap: int = GAP_SAMPLES) -> list[Segment]:
    """Cut a trial into force segments (Eq. 2.70–2.73).

    Parameters
    ----------
    samples : ndarray, shape (N, C)
        The trial's samples in the channel order of `channel_names()`.
    meta : dict
        The trial's id, task kind and subject.
    gap : int
        The merging gap in samples (the 50 ms rule).

    Returns
    -------
    list of Segment
        Unlabelled segments (label 0) with force, penetration, tip, element and device-signal samples.
    """
    samples = np.asarray(samples, dtype=float)
    idx = channel_index()
    if samples.ndim != 2 or samples.shape[1] != len(idx):
        raise ValueError(f"samples: expected shape (N, {len(idx)}), got {samples.shape}")
    kind = meta.get("task_kind") or meta.get("kind")
    if kind not in TASK_KINDS:
        raise ValueError(f"meta.task_kind: must be 'path' or 'target', got {kind!r}")
    trial_id = int(meta.get("trial_id", meta.get("id", 0)) or 0)
    subject = str(meta.get("subject") or meta.get("subject_code") or "")
    fbar = force_modulus(samples)
    t = samples[:, idx["t_sim"]]
    cuts = segment_force(fbar, gap=gap)
    from models.device_signals import signals_of_rows  # numba: loaded when a trial is cut, not at server start-up

    device = signals_of_rows(samples) if cuts else None
    out = []
    for s, e in cuts:
        intent = samples[s:e, idx["intent"]].copy()
        out.append(
            Segment(
                trial_id=trial_id,
                subject=subject,
                task_kind=kind,
                start=s,
                end=e,
                t_start=float(t[s]),
                t_end=float(t[e - 1]),
                force=fbar[s:e].copy(),
                penetration=samples[s:e, idx["penetration"]].copy(),
                tip=samples[s:e][:, [idx["x"], idx["y"]]].copy(),
                element=samples[s:e, idx["element"]].copy(),
                intent=intent,
                truth=majority_intent(intent),
                device=device[s:e].copy(),  # type: ignore[index]  # cuts non-empty here
            )
        )
    return out


def penetration_peaks(segments: Sequence[Segment], use_truth: bool = False) -> tuple[float, float]:
    """Average penetration peak and average time to it over the intentional segments (Tables 3.1, 3.5).

    Parameters
    ----------
    segments : sequence of Segment
        Labelled segments.
    use_truth : bool
        Select intentional segments by recorded intent instead of by label.

    Returns
    -------
    (float, float)
        (APP in m, ATP in s); NaN when there is no intentional segment.
    """
    peaks, times = [], []
    for seg in segments:
        lab = seg.truth if use_truth else seg.label
        if lab != 1 or seg.n == 0:
            continue
        k = int(np.argmax(seg.penetration))
        peaks.append(float(seg.penetration[k]))
        times.append(k / FS)
    if not peaks:
        return float("nan"), float("nan")
    return float(np.mean(peaks)), float(np.mean(times))

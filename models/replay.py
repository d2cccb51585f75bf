"""The adaptive assist of the servo loop, and the replay of a recorded trial through it
(docs/contracts.md "The assist hook and the replay channels").

`AdaptiveAssist` implements device.adaptation `Assist`: at step k `scale(t, element, penetration)` asks the
policy with the recogniser's state after row k−1; `observe(row_k)` feeds the recorded row to the
`OnlineScorer` (models.online) and, for "modulate", turns the score into p with an `IntentCalibrator`.

The scorer sees the *nominal* force modulus f̄₀ — what the fixed constraint would exert for the same
motion, the force the classifier was trained on: rows recorded under the assist carry f = s·f₀, so
f̄₀ = f̄ / s with s the scale applied to that row (s ≥ floor > 0).  Yielding thus never feeds back into the
score (no chatter between "yield" and "revert").  `replay(samples, …)` drives the same object over stored
rows — `scaled=True` for rows recorded under an assist, False (default) for fixed-constraint trials — so a
live run and its replay give the same channels (equal bit for bit; the tests hold them to 1e-9).

Channels, one value per row k: `segment` (id, −1 outside), `score` (NaN outside or before the segment's
first decision instant), `decision` (0/1, after row k), `scale` (applied at step k, from rows ≤ k−1),
`p` (calibrated probability after row k; 0 without a calibrator).  They are held by a device/recorder.py
Recorder of width 5, as the samples are: rows fill a preallocated chunk of CHUNK_SAMPLES (no allocation
per sample); each full chunk is copied, kept (`keep`, default) and handed to `sink`; with keep=False (and
the scorer's own keep=False) an endless stream holds one chunk, whatever its length.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from device.adaptation import Policy
from device.contract import CHUNK_SAMPLES, COL
from device.recorder import Recorder
from models.base import Classifier
from models.intent_probability import IntentCalibrator
from models.online import DECISION_PERIOD, OnlineScorer

CHANNELS = ("segment", "score", "decision", "scale", "p")
INT_CHANNELS = frozenset({"segment", "decision"})  # held as float64 (exact), returned as int64
_T, _FX, _FY, _PEN, _EL = COL["t_sim"], COL["fx"], COL["fy"], COL["penetration"], COL["element"]


class AdaptiveAssist:
    """Online scorer + policy behind the servo loop's assist hook (see the module docstring).

    Parameters
    ----------
    scorer : OnlineScorer
        The causal scorer (its model, Γ, period and rule).
    policy : Policy
        device.adaptation policy ("none", "yield", "modulate"); reset here.
    calibrator : IntentCalibrator, optional
        Needed by "modulate" (p); optional otherwise (the `p` channel is then 0).
    scaled : bool, optional
        True (default, the live loop): the observed rows carry the scaled force f = s·f₀.
    sink : callable, optional
        `sink(chunk)` receives each full chunk (and the partial one on `flush`) as `channels()` gives them.
    keep : bool, optional
        True (default) keeps every chunk; False: chunks go to the sink only, `channels()` then returns just
        the unflushed tail.
    chunk_samples : int, optional
        Rows per chunk (≥ 1); default CHUNK_SAMPLES.

    Raises
    ------
    ValueError
        If "modulate" comes without a calibrator, or `chunk_samples` < 1.
    """

    def __init__(
        self,
        scorer: OnlineScorer,
        policy: Policy,
        calibrator: IntentCalibrator | None = None,
        scaled: bool = True,
        sink: Callable[[dict[str, np.ndarray]], None] | None = None,
        keep: bool = True,
        chunk_samples: int = CHUNK_SAMPLES,
    ):
        if policy.name == "modulate" and calibrator is None:
            raise ValueError("calibrator: the modulate policy needs a calibrated probability (IntentCalibrator)")
        if int(chunk_samples) < 1:
            raise ValueError(f"chunk_samples: must be >= 1, got {chunk_samples!r}")
        self.scorer, self.policy, self.calibrator, self.scaled = scorer, policy, calibrator, bool(scaled)
        self.sink, self.keep, self.chunk_samples = sink, bool(keep), int(chunk_samples)
        self.reset()

    def reset(self) -> None:
        """Start a new stream: scorer and policy reset, channels emptied."""
        self.scorer.reset()
        self.policy.reset()
        self._decision, self._p, self._s, self._score = 0, 0.0, 1.0, math.nan
        sink = self.sink
        self._rows = Recorder(  # one row per sample, CHANNELS order
            None if sink is None else (lambda chunk: sink(_as_channels(chunk))),
            self.chunk_samples,
            self.keep,
            width=len(CHANNELS),
        )
        self.n_observed = 0

    def scale(self, t: float, element: int, penetration: float) -> float:
        """Scale of step k from the state after row k−1 (see device.adaptation `Assist.scale`)."""
        self._s = self.policy.scale(element, penetration, self._decision, self._p)
        return self._s

    def observe(self, sample: Sequence[float]) -> None:
        """Feed row k to the scorer (see device.adaptation `Assist.observe`)."""
        fbar = math.hypot(sample[_FX], sample[_FY])
        if self.scaled and self._s > 0.0:  # the policies keep s ≥ floor > 0; a zero scale leaves f̄ = 0
            fbar /= self._s
        seg, score, decision = self.scorer.update(fbar, sample[_PEN], sample)
        self._decision, self._score = decision, score
        self._p = self.calibrator(score) if self.calibrator is not None else 0.0
        self._rows.append((seg, score, decision, self._s, self._p))
        self.n_observed += 1

    def observe_applied(self, sample: Sequence[float], scale: float) -> None:
        """Feed row k whose scale the compiled step applied (device.adaptation `CompiledAssist`).

        Parameters
        ----------
        sample : sequence of float
            The row.
        scale : float
            The policy's scale of the row, as the kernel computed it (recorded, and un-scales the force).
        """
        self._s = scale
        self.observe(sample)

    def recogniser_state(self) -> tuple[int, float]:
        """(decision, p) after the last row: the policy's input at the next step (0, 0 before any row).

        Returns
        -------
        tuple of (int, float)
        """
        return self._decision, self._p

    def steady_rows(self) -> int:
        """Rows the recogniser's state is known to hold for (models.online `OnlineScorer.steady_rows`).

        Returns
        -------
        int
            n ≥ 1, or 0: no segment open (the state holds up to the first row with a force, inclusive).
        """
        return self.scorer.steady_rows()

    def flush(self) -> None:
        """Hand the partial chunk (if any) to the sink (kept too, with keep)."""
        self._rows.flush()

    def held(self) -> int:
        """Rows of channels held in memory (every row with keep; at most `chunk_samples` without).

        Returns
        -------
        int
            Kept rows plus the unflushed tail.
        """
        return self._rows.held()

    def latest(self) -> tuple[float, float, float, float]:
        """(score, decision, scale, p) of the latest observed row (NaN, 0, 1, 0 before any row).

        Returns
        -------
        tuple of float
            What the live console shows (backend/runner/servo_layout.py ADAPTIVE_FIELDS).
        """
        if not self.n_observed:
            return math.nan, 0.0, 1.0, 0.0
        return float(self._score), float(self._decision), float(self._s), float(self._p)

    def channels(self) -> dict[str, np.ndarray]:
        """The channels so far (see the module docstring).

        Returns
        -------
        dict of str to numpy.ndarray
            segment (int64), score, decision (int64), scale, p — one value per observed row (with
            keep=False, per row not yet handed to the sink).
        """
        return _as_channels(self._rows.to_array())


def _as_channels(rows: np.ndarray) -> dict[str, np.ndarray]:
    """Rows (n, len(CHANNELS)) as the channels dict (segment and decision as int64)."""
    return {
        name: rows[:, j].astype(np.int64) if name in INT_CHANNELS else rows[:, j].copy()
        for j, name in enumerate(CHANNELS)
    }


def replay(
    samples: np.ndarray,
    model: Classifier,
    policy: Policy,
    gamma: float,
    *,
    period: int = DECISION_PERIOD,
    rule: str = "revert",
    calibrator: IntentCalibrator | None = None,
    scaled: bool = False,
    task_kind: str = "path",
) -> dict[str, np.ndarray]:
    """Re-run a recorded trial through a model and a policy: what the adaptive constraint would have done.

    Parameters
    ----------
    samples : numpy.ndarray
        Shape (N, N_CHANNELS), the trial's rows (device/contract.py).
    model : Classifier
        A fitted classifier.
    policy : Policy
        The policy (reset before the replay).
    gamma : float
        Threshold Γ (models.online `trigger_gamma`).
    period : int, optional
        Samples between decision instants (default 35).
    rule : str, optional
        "revert" (default) or "latch".
    calibrator : IntentCalibrator, optional
        p(score); needed by "modulate".
    scaled : bool, optional
        True when the rows were recorded under an assist (their force is s·f₀); default False.
    task_kind : str, optional
        The trial's task kind.

    Returns
    -------
    dict of str to numpy.ndarray
        The channels of `AdaptiveAssist.channels`, one value per row.
    """
    a = np.asarray(samples, dtype=float)
    if a.ndim != 2 or a.shape[1] != len(COL):
        raise ValueError(f"samples: expected shape (N, {len(COL)}), got {a.shape}")
    assist = AdaptiveAssist(OnlineScorer(model, gamma, period, rule, task_kind), policy, calibrator, scaled)
    for row in a.tolist():  # Python floats, as the loop records them
        assist.scale(row[_T], int(row[_EL]), row[_PEN])
        assist.observe(row)
    return assist.channels()


def summary(channels: dict[str, np.ndarray], t: np.ndarray) -> dict:
    """Per-segment summary of replay channels: decisions, first decision time, lowest scale.

    Parameters
    ----------
    channels : dict of str to numpy.ndarray
        As returned by `replay`.
    t : numpy.ndarray
        Shape (N,), the rows' t_sim, s.

    Returns
    -------
    dict
        n_segments, n_decided, min_scale and `segments`: one dict per segment with id, t_start (s),
        n_samples, decided, first_decision (s after the segment start, None if never), min_scale.
    """
    seg = channels["segment"]
    out = []
    for sid in np.unique(seg[seg >= 0]):
        idx = np.flatnonzero(seg == sid)
        dec = idx[channels["decision"][idx] == 1]
        out.append(
            {
                "id": int(sid),
                "t_start": float(t[idx[0]]),
                "n_samples": int(idx.size),
                "decided": bool(dec.size),
                "first_decision": round(float(t[dec[0]] - t[idx[0]]), 9) if dec.size else None,
                "min_scale": float(channels["scale"][idx].min()),
            }
        )
    return {
        "n_segments": len(out),
        "n_decided": sum(s["decided"] for s in out),
        "min_scale": float(channels["scale"].min()) if channels["scale"].size else 1.0,
        "segments": out,
    }

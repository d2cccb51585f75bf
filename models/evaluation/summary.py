"""One validation set in all three conventions, with held-out operating points: the `analysis` of a report's
task section (models.report.online)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from models.evaluation.active import evaluate_active, survival
from models.evaluation.bootstrap import B_DEFAULT
from models.evaluation.heldout import ScoredPool, cross_calibrated, evaluate_cohorts, segment_arrays
from models.evaluation.thesis import penetration_at_times
from models.evaluation.trigger import evaluate_trigger
from models.evaluation.verdicts import baseline_verdicts

PROTOCOL = (
    "Γ for each Sp level is chosen on one half of the validation subjects and applied to the other half, and "
    "the reverse (models.evaluation.heldout): every validation subject is scored at an operating point chosen "
    "on other subjects; the in-sample false-alarm share (Γ chosen on the scored segments) is shown only as a "
    "diagnostic"
)


def analyse_heldout(
    names: list[str],
    scores: list[np.ndarray],
    segments: Sequence,
    times: np.ndarray,
    *,
    n_boot: int = B_DEFAULT,
    boot_seed: int = 0,
    split_seed: int = 0,
    executor=None,
) -> dict:
    """Analyse one validation set: survival, the active convention, the trigger at held-out operating points.

    Parameters
    ----------
    names : list of str
        Classifier names.
    scores : list of numpy.ndarray
        One (n, n_t) score matrix per classifier on `segments`.
    segments : sequence of Segment
        The validation segments.
    times : numpy.ndarray
        Grid (s).
    n_boot : int, optional
        Bootstrap resamples (0: point values only); default 1000.
    boot_seed : int, optional
        Bootstrap seed; default 0.
    split_seed : int, optional
        Seed of the split of the validation subjects into the two calibrating halves; default 0.
    executor : concurrent.futures.Executor, optional
        Runs the bootstraps (one per evaluation: labels, truth); the figures are the same.

    Returns
    -------
    dict
        JSON-ready: conventions, protocol, survival, active, insample (trigger with Γ on the scored set, a
        diagnostic), heldout {"labels", and "truth" for virtual cohorts: HeldoutResult dicts}, verdicts.
    """
    return finish_heldout(
        start_heldout(
            names, scores, segments, times, n_boot=n_boot, boot_seed=boot_seed, split_seed=split_seed, executor=executor
        )
    )


def _heldout_dict(cohort, n_boot: int, seed: int) -> dict:
    """One held-out evaluation's dict (module-level: it runs in a worker process too)."""
    return evaluate_cohorts([cohort], n_boot=n_boot, seed=seed).to_dict()


class _Done:
    """A result (or its ValueError) computed here, read like a Future."""

    def __init__(self, fn, *args):
        try:
            self._value, self._error = fn(*args), None
        except ValueError as exc:
            self._value, self._error = None, exc

    def result(self):
        if self._error is not None:
            raise self._error
        return self._value


def start_heldout(
    names: list[str],
    scores: list[np.ndarray],
    segments: Sequence,
    times: np.ndarray,
    *,
    n_boot: int = B_DEFAULT,
    boot_seed: int = 0,
    split_seed: int = 0,
    executor=None,
) -> dict:
    """`analyse_heldout` with its bootstraps submitted to `executor` (or run here): "heldout" holds futures
    until `finish_heldout`, so the bootstraps of several validation sets can run at once."""
    from models.evaluation import CONVENTIONS

    times = np.asarray(times, float)
    labels = np.array([s.label for s in segments])
    lengths = np.array([s.n for s in segments])
    pen = np.vstack([penetration_at_times(s.penetration, times) for s in segments])
    out: dict = {
        "conventions": CONVENTIONS,
        "protocol": PROTOCOL,
        "survival": survival(lengths, labels, times),
        "active": [evaluate_active(n, s, labels, times, lengths=lengths).to_dict() for n, s in zip(names, scores)],
        "insample": [
            evaluate_trigger(n, s, labels, times, lengths=lengths, penetration=pen).to_dict()
            for n, s in zip(names, scores)
        ],
        "heldout": {},
        "verdicts": [],
    }
    if len({s.subject for s in segments}) < 2:
        out["protocol"] = "one validation subject: no held-out operating point (the in-sample figures only)"
        return out
    for against in ("labels", "truth"):
        if against == "truth" and any(s.truth not in (-1, 1) for s in segments):
            continue
        pool = ScoredPool(names, scores, times=times, **segment_arrays(segments, against))
        try:
            cohort = cross_calibrated("this split", pool, split_seed)
        except ValueError:
            continue
        args = (cohort, n_boot, boot_seed)
        out["heldout"][against] = (
            _Done(_heldout_dict, *args) if executor is None else executor.submit(_heldout_dict, *args)
        )
    return out


def finish_heldout(out: dict) -> dict:
    """The analysis of `start_heldout` with its bootstraps' results (an evaluation that raised ValueError is
    left out, as `analyse_heldout` leaves it out) and the verdicts against the two rules."""
    pending, out["heldout"] = out["heldout"], {}
    for against, fut in pending.items():
        try:
            out["heldout"][against] = fut.result()
        except ValueError:
            continue
    if "labels" in out["heldout"]:
        out["verdicts"] = baseline_verdicts(out["heldout"]["labels"]["rows"], [a["name"] for a in out["active"]])
    return out

"""The adaptive-vs-fixed experiment with virtual subjects, offline (docs/method.md §9 "Adaptive vs fixed").

1. A *training cohort* (other people: cohort seed = seed + TRAIN_SEED_OFFSET) runs the task list under the
   fixed constraint; per task kind its segments, labelled by the recorded intent, are split by subject
   (models.datasets `split_by_subject`); the classifier is fitted on one half and Γ taken on the other at
   the specificity level `sp` in the trigger convention (models.online `trigger_gamma`).
2. Each *study subject* runs the task list twice: block "fixed" (the constraint as designed; the
   recogniser's decisions are replayed over the rows, policy "none", so both blocks have the same
   channels) and block "adaptive" (the servo loop's assist hook drives models.replay `AdaptiveAssist`).
3. Block order is counterbalanced by a seeded balanced assignment (`assign_orders`): a random half of the
   subjects (⌈n/2⌉ or ⌊n/2⌋) run fixed first.  Virtual subjects neither learn nor tire, so order cannot
   change their behaviour; it is recorded to mirror the live protocol.  Both blocks of a subject draw the
   same trial streams (task index j in either block): a paired design in which only the constraint differs.

The subject's response to the force it meets is the CorrectingHand law (device/virtual/motion.py): the
push effort regulates the hand towards the planned tip position under a comfortable force, so a softer
wall lets the tip reach the plan with less force, and a target subject reaches the target sooner.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from device.adaptation import NoAdaptation, make_policy
from device.tasks import spec_kind
from device.virtual.cohort import simulate_trial
from device.virtual.params import Population, draw_subjects
from device.virtual.params import population as preset_population
from models.base import Classifier
from models.block_orders import ORDERS
from models.datasets import split_by_subject
from models.evaluation.specs import make_classifier
from models.intent_probability import IntentCalibrator, fit_calibrator
from models.online import DECISION_PERIOD, OnlineScorer, trigger_gammas
from models.replay import AdaptiveAssist, replay
from models.segments import Segment, segments_from_trial

TRAIN_SEED_OFFSET = 7919  # the training cohort's seed is seed + this: other people than the study's
_ORDER_STREAM = 0xAD  # extra entropy word of the order assignment's generator


@dataclass
class Recogniser:
    """A fitted classifier of one task kind with its Γ (and calibrator for "modulate")."""

    model: Classifier
    gamma: float
    calibrator: IntentCalibrator | None = None
    n_train: int = 0
    n_validation: int = 0
    sp: float | None = None  # the specificity level Γ was taken at
    n_validation_unintentional: int = 0  # the validation segments Γ is a quantile of (label −1)


@dataclass
class BlockTrial:
    """One trial of one block: the rows, the recogniser's channels and the simulator's metadata."""

    subject: int
    block: str
    position: int  # 0 or 1: the block's place in the subject's session
    task_index: int
    kind: str
    samples: np.ndarray
    channels: dict
    meta: dict


@dataclass
class AdaptiveStudy:
    settings: dict
    orders: list[str]
    recognisers: dict[str, Recogniser]
    trials: list[BlockTrial] = field(default_factory=list)


def assign_orders(n_subjects: int, seed: int) -> list[str]:
    """Seeded balanced assignment of the block orders: ⌈n/2⌉ subjects get one order, ⌊n/2⌋ the other.

    Parameters
    ----------
    n_subjects : int
        Subjects (≥ 1).
    seed : int
        Study seed.

    Returns
    -------
    list of str
        ORDERS[0] or ORDERS[1] per subject.
    """
    perm = np.random.default_rng([int(seed), _ORDER_STREAM]).permutation(int(n_subjects))
    return [ORDERS[int(p) % 2] for p in perm]


def _population(population: Population | str) -> Population:
    return preset_population(population) if isinstance(population, str) else population


def train_recognisers(
    specs: list,
    model_name: str,
    sp: float,
    seed: int,
    *,
    n_train: int,
    population: Population | str = "novice",
    policy: str = "yield",
    period: int = DECISION_PERIOD,
    max_trial_s: float | None = None,
) -> dict[str, Recogniser]:
    """Fit one recogniser per task kind of `specs` on a separate training cohort (see the module docstring).

    Parameters
    ----------
    specs : list
        The task specs.
    model_name : str
        A classifier of models.registry (e.g. "baseline").
    sp : float
        Specificity level of Γ, in (0, 1].
    seed : int
        Study seed (the training cohort's is seed + TRAIN_SEED_OFFSET).
    n_train : int
        Training subjects (≥ 2: the split is by subject).
    population : Population or str, optional
        Preset name or Population; default "novice".
    policy : str, optional
        "modulate" also fits an isotonic calibrator on the validation half.
    period : int, optional
        Samples between decisions.
    max_trial_s : float or None, optional
        Longest simulated trial, s.

    Returns
    -------
    dict of str to Recogniser
    """
    return fit_recognisers(
        specs,
        model_name,
        [sp],
        seed,
        n_train=n_train,
        population=population,
        policy=policy,
        period=period,
        max_trial_s=max_trial_s,
    )[0]


def training_segments(
    specs: list, seed: int, n_train: int, population: Population | str = "novice", *, max_trial_s: float | None = None
) -> dict[str, list[Segment]]:
    """The training cohort's segments per task kind, labelled by their recorded intent: `n_train` people
    (codes T01…) of cohort seed + TRAIN_SEED_OFFSET — other people than the study's (codes V01…, `seed`)."""
    tseed = int(seed) + TRAIN_SEED_OFFSET
    by_kind: dict[str, list[Segment]] = {}
    for subj in draw_subjects(n_train, tseed, _population(population), prefix="T"):
        for j, spec in enumerate(specs):
            samples, meta = simulate_trial(subj, spec, tseed, j, max_trial_s=max_trial_s)
            meta["trial_id"] = subj.index * len(specs) + j + 1
            for seg in segments_from_trial(samples, meta):
                if seg.truth in (-1, 1):
                    seg.label = int(seg.truth)
                    by_kind.setdefault(seg.task_kind, []).append(seg)
    return by_kind


def fit_recognisers(
    specs: list,
    model_name: str,
    sps: list[float],
    seed: int,
    *,
    n_train: int,
    population: Population | str = "novice",
    policy: str = "yield",
    period: int = DECISION_PERIOD,
    max_trial_s: float | None = None,
) -> list[dict[str, Recogniser]]:
    """`train_recognisers` at several specificity levels: one training cohort, one fit per task kind, Γ at
    each level in `sps` from one scoring of the validation half.

    Returns
    -------
    list of dict of str to Recogniser
        One {kind: Recogniser} per level of `sps`, in its order.
    """
    if int(n_train) < 2:
        raise ValueError(f"train_subjects: at least 2 (the split is by subject), got {n_train}")
    for sp in sps:
        if not 0.0 < sp <= 1.0:
            raise ValueError(f"sp: specificity must be in (0, 1], got {sp}")
    by_kind = training_segments(specs, seed, n_train, population, max_trial_s=max_trial_s)
    out: list[dict[str, Recogniser]] = [{} for _ in sps]
    for kind, segs in by_kind.items():
        train, val = split_by_subject(segs, kind, seed=int(seed)).select(segs)
        for label, what in ((-1, "unintentional"), (1, "intentional")):
            if not any(v.label == label for v in val) or not any(v.label == label for v in train):
                raise ValueError(
                    f"train_subjects: a half of the {n_train} training subjects has no {what} {kind} segments "
                    "(more training subjects, or other tasks)"
                )
        model: Classifier = make_classifier(model_name, 0)  # a registry name, or "pboost:device" (specs.py)
        model = model.fit(train)
        cal = fit_calibrator(model, val, "isotonic", period) if policy == "modulate" else None
        n_neg = sum(v.label == -1 for v in val)
        for recs, sp, gamma in zip(out, sps, trigger_gammas(model, val, sps, period)):
            recs[kind] = Recogniser(model, gamma, cal, len(train), len(val), float(sp), n_neg)
    return out


def run_adaptive_study(
    n_subjects: int,
    specs: list,
    model_name: str = "baseline",
    policy: str = "yield",
    *,
    sp: float = 0.9,
    seed: int = 1,
    n_train: int = 6,
    population: Population | str = "novice",
    policy_params: dict | None = None,
    period: int = DECISION_PERIOD,
    max_trial_s: float | None = None,
    recognisers: dict[str, Recogniser] | None = None,
) -> AdaptiveStudy:
    """Run the fixed and adaptive blocks of every study subject (see the module docstring).

    Parameters
    ----------
    n_subjects : int
        Study subjects (≥ 2: intervals are over subjects).
    specs : list
        The task list of a block.
    model_name, policy, sp, seed, n_train, population, period, max_trial_s
        As in `train_recognisers`; `policy` is the adaptive block's ("yield" or "modulate").
    policy_params : dict, optional
        Keyword arguments of device.adaptation `make_policy` (floor, ramp, restore, hard).
    recognisers : dict of str to Recogniser, optional
        Already fitted on the training cohort of (seed, n_train, population) at `sp` (`fit_recognisers`:
        several Sp levels from one fit); default: fitted here.

    Returns
    -------
    AdaptiveStudy
        Settings, orders, recognisers and the 2 × n_subjects × len(specs) trials in session order.
    """
    if int(n_subjects) < 2:
        raise ValueError(f"subjects: at least 2 (the intervals are over subjects), got {n_subjects}")
    if policy not in ("yield", "modulate"):
        raise ValueError(f"policy: the adaptive block needs 'yield' or 'modulate', got {policy!r}")
    if not specs:
        raise ValueError("specs: the task list is empty")
    params = dict(policy_params or {})
    make_policy(policy, **params)  # refuse bad parameters before any simulation
    if recognisers is not None and any(r.sp != sp for r in recognisers.values()):
        raise ValueError(f"sp: the recognisers were fitted at Sp {[r.sp for r in recognisers.values()]}, not {sp}")
    recs = recognisers or train_recognisers(
        specs,
        model_name,
        sp,
        seed,
        n_train=n_train,
        population=population,
        policy=policy,
        period=period,
        max_trial_s=max_trial_s,
    )
    missing = sorted({spec_kind(s) for s in specs} - set(recs))
    if missing:
        raise ValueError(f"specs: the training cohort gave no labelled {missing[0]} segments")
    settings = {
        "subjects": int(n_subjects),
        "train_subjects": int(n_train),
        "seed": int(seed),
        "train_seed": int(seed) + TRAIN_SEED_OFFSET,
        "model": model_name,
        "policy": policy,
        "policy_params": {k: (list(v) if k == "hard" else v) for k, v in params.items()},
        "sp": float(sp),
        "period": int(period),
        "population": population if isinstance(population, str) else "custom",
        "tasks": [str(spec_kind(s).value) for s in specs],
        "gamma": {str(getattr(k, "value", k)): r.gamma for k, r in recs.items()},
        "validation_unintentional": {
            str(getattr(k, "value", k)): r.n_validation_unintentional for k, r in recs.items()
        },
    }
    study = AdaptiveStudy(settings, assign_orders(n_subjects, seed), recs)
    for subj in draw_subjects(n_subjects, int(seed), _population(population)):
        blocks = study.orders[subj.index].split("-")
        for position, block in enumerate(blocks):
            for j, spec in enumerate(specs):
                kind = spec_kind(spec)
                rec = recs[kind]
                if block == "fixed":
                    samples, meta = simulate_trial(subj, spec, int(seed), j, max_trial_s=max_trial_s)
                    ch = replay(samples, rec.model, NoAdaptation(), rec.gamma, period=period, task_kind=kind)
                else:
                    scorer = OnlineScorer(rec.model, rec.gamma, period, "revert", kind)
                    assist = AdaptiveAssist(scorer, make_policy(policy, **params), rec.calibrator)
                    samples, meta = simulate_trial(subj, spec, int(seed), j, max_trial_s=max_trial_s, assist=assist)
                    ch = assist.channels()
                study.trials.append(BlockTrial(subj.index, block, position, j, kind, samples, ch, meta))
    return study

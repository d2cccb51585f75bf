"""Per-subject behaviour parameters of a virtual subject and the population they are drawn from.

A cohort is reproducible bit for bit from its seed: subject i's parameters come from the numpy Generator of
`SeedSequence(cohort_seed, spawn_key=(i, 0))` and trial j of subject i uses `spawn_key=(i, 1, j)` — the
same streams `SeedSequence(cohort_seed).spawn(...)` would give, but addressable directly so a trial can be
simulated alone in any worker process.

Population distributions (log-normal for positive scale quantities, uniform for bounded ones) are the
calibration knobs of `aclab calibrate`; all values SI (m, s).  Four presets (`PRESETS`):
- `easy`: the first subject model (fixed 0.2 s reflex and 0.12 s contact reaction, no human mechanisms);
  kept bit for bit for regression — its draws and trials are those of population version 1;
- `novice` (the default): non-expert people as the thesis's 12 subjects — variable per-event reaction
  times, leaning on helpful walls, drift during holds, corner-cutting and overshoot after detours, probing
  touches, slow build-up, pauses and aborted pushes (see target_subject.py / path_subject.py);
- `expert`: the same mechanisms, rarer and quicker (surgeons: the thesis's future work);
- `learning`: the novice people over a session — practice and fatigue change them from trial to trial
  (`device.virtual.practice.at_trial`); the other presets are the same person in every trial.
The human-behaviour fields come last in SubjectParams, so the earlier draws of every subject are the same
under every preset; a trial's per-event draws of those mechanisms come from their own stream
(`event_seed`), so `easy` trials consume exactly the random numbers they always did.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

import numpy as np

from device.json_fields import JsonFields

# 3: the novice and expert momentum hits shortened (0.2–0.7 → 0–0.3 and 0.2–0.6 → 0–0.25 of the reflex)
POPULATION_VERSION = 3


@dataclass(frozen=True)
class SubjectParams(JsonFields):
    """One virtual person.  Units: m, s, Hz; gains dimensionless.

    Parameters
    ----------
    code : str
        Subject code, e.g. "V01".
    index : int
        Subject index in the cohort (0-based).
    **fields : float
        Motor noise, path-following, target-reaching and human-mechanism parameters: one field each,
        unit and meaning in the comment beside it.
    """

    code: str
    index: int
    # motor noise (both tasks)
    tremor_amp: float  # m, RMS per axis of the 8–12 Hz physiological tremor (tens of µm)
    tremor_freq: float  # Hz
    drift_sigma: float  # m, stationary std of the Ornstein–Uhlenbeck wander (fraction of a mm)
    drift_tau: float  # s, correlation time of the wander
    correction_tau: float  # s, time constant of the visual correction that pushes against a constraint
    path_push_force: float  # N, the largest guidance force the subject pushes against in a detour
    wall_push_force: float  # N, the largest wall force the subject pushes against to reach a target
    effort_stiffness: float  # N/m, detour effort per metre the tip still is from where the subject wants it
    # path-following
    speed: float  # m/s, tracking speed along the path
    detour_speed: float  # fraction of `speed` kept while circumventing an obstacle
    detour_clearance: float  # m, margin beyond the obstacle radius the tip aims for
    detour_width: float  # half-length of the detour along the path, in obstacle radii
    left_bias: float  # probability of passing an obstacle on the left of the direction of travel
    forward_bias: float  # probability of choosing the path's "start" end as the start
    # target-reaching
    reach_time: float  # s, minimum-jerk centre→target duration for a 40 mm reach
    return_time: float  # s, target→centre duration factor (× reach_time)
    reaction_time: float  # s, pause before each movement
    overshoot: float  # m, median distance a reach overshoots the target (then corrected)
    hold_jitter: float  # m, RMS of the slow jitter while holding on the target
    hesitation: float  # s, pause at a not-helpful wall before pushing through it
    wall_caution: float  # probability that a reach toward a not-helpful wall ends gently on it
    # human mechanisms (defaults: off, the `easy` behaviour).  Per-event times are log-normal around these
    event_spread: float = 0.0  # log-space std of every per-event reaction time below
    reflex_time: float = 0.20  # s, helpful wall felt → corrective movement
    contact_reaction: float = 0.12  # s, not-helpful wall felt → the hand stops
    lean_prob: float = 0.0  # per helpful reach whose overshoot touches the wall: rest on it as a stop …
    lean_time: float = 0.0  # s … for this long (median) before going back to the target
    hold_drift_prob: float = 0.0  # per helpful hold: the hand drifts slowly into the helpful wall …
    hold_drift_speed: float = 0.0  # m/s … at this speed, corrected a reaction time after the wall is felt
    probe_prob: float = 0.0  # per not-helpful reach: a light probing touch and back before pushing
    pause_prob: float = 0.0  # per push: one pause inside it …
    pause_time: float = 0.0  # s … of this length (median)
    abort_prob: float = 0.0  # per push: give up part-way, back off (intent −1), then try again
    push_build: float = 1.0  # × the push's duration (slow force build-up)
    momentum: float = 0.0  # fraction of the reflex time the hand keeps going after a helpful wall is hit
    corner_preview: float = 0.0  # s, path: the plan follows the path averaged over speed × this (cuts corners)
    detour_overshoot: float = 0.0  # path: after a detour the plan swings this × the detour height to the far side
    # over the session (defaults: off; see device/virtual/practice.py)
    practice: float = 0.0  # power-law exponent of practice: trial j's times and slips × (j + 1)^−practice
    fatigue: float = 0.0  # per trial: trial j's tremor, hold jitter and wander × (1 + fatigue · j)

    JSON_IGNORE_UNKNOWN = True  # from_dict reads the subjects of older/newer versions, dropping unknown keys


def _lognormal(rng: np.random.Generator, median: float, spread: float) -> float:
    """Log-normal draw with the given median and log-space std `spread`."""
    return float(median * np.exp(spread * rng.standard_normal()))


@dataclass(frozen=True)
class Population(JsonFields):
    """Distributions of SubjectParams across people (medians and log-spreads / ranges).

    Parameters
    ----------
    **fields : tuple of float
        One pair per SubjectParams field: (median, log-space std) of a log-normal, or (low, high) of a
        uniform for the names in `UNIFORM`; medians and bounds in the field's unit.
    """

    tremor_amp: tuple[float, float] = (25e-6, 0.3)
    tremor_freq: tuple[float, float] = (8.0, 12.0)
    drift_sigma: tuple[float, float] = (0.45e-3, 0.3)
    drift_tau: tuple[float, float] = (0.6, 0.3)
    correction_tau: tuple[float, float] = (0.6, 0.25)
    path_push_force: tuple[float, float] = (0.8, 0.25)
    wall_push_force: tuple[float, float] = (0.45, 0.25)
    effort_stiffness: tuple[float, float] = (140.0, 0.25)
    speed: tuple[float, float] = (15e-3, 0.25)
    detour_speed: tuple[float, float] = (0.3, 0.5)
    detour_clearance: tuple[float, float] = (0.4e-3, 0.4)
    detour_width: tuple[float, float] = (2.4, 3.4)
    left_bias: tuple[float, float] = (0.2, 0.8)
    forward_bias: tuple[float, float] = (0.3, 0.9)
    reach_time: tuple[float, float] = (1.1, 0.2)
    return_time: tuple[float, float] = (1.0, 0.15)
    reaction_time: tuple[float, float] = (0.35, 0.3)
    overshoot: tuple[float, float] = (3.5e-3, 0.25)
    hold_jitter: tuple[float, float] = (0.12e-3, 0.3)
    hesitation: tuple[float, float] = (0.5, 0.4)
    wall_caution: tuple[float, float] = (0.5, 1.0)
    event_spread: tuple[float, float] = (0.0, 0.0)
    reflex_time: tuple[float, float] = (0.20, 0.0)
    contact_reaction: tuple[float, float] = (0.12, 0.0)
    lean_prob: tuple[float, float] = (0.0, 0.0)
    lean_time: tuple[float, float] = (0.0, 0.0)
    hold_drift_prob: tuple[float, float] = (0.0, 0.0)
    hold_drift_speed: tuple[float, float] = (0.0, 0.0)
    probe_prob: tuple[float, float] = (0.0, 0.0)
    pause_prob: tuple[float, float] = (0.0, 0.0)
    pause_time: tuple[float, float] = (0.0, 0.0)
    abort_prob: tuple[float, float] = (0.0, 0.0)
    push_build: tuple[float, float] = (1.0, 0.0)
    momentum: tuple[float, float] = (0.0, 0.0)
    corner_preview: tuple[float, float] = (0.0, 0.0)
    detour_overshoot: tuple[float, float] = (0.0, 0.0)
    practice: tuple[float, float] = (0.0, 0.0)
    fatigue: tuple[float, float] = (0.0, 0.0)

    UNIFORM = (
        "tremor_freq",
        "detour_speed",
        "detour_width",
        "left_bias",
        "forward_bias",
        "wall_caution",
        "event_spread",
        "lean_prob",
        "hold_drift_prob",
        "probe_prob",
        "pause_prob",
        "abort_prob",
        "momentum",
        "detour_overshoot",
        "practice",
        "fatigue",
    )

    def draw(self, rng: np.random.Generator, index: int, code: str | None = None) -> SubjectParams:
        """Draw one person.

        Parameters
        ----------
        rng : numpy.random.Generator
            The subject's stream.
        index : int
            Subject index.
        code : str, optional
            Subject code; default "V{index + 1:02d}".

        Returns
        -------
        SubjectParams
        """
        values = {}
        for f in fields(SubjectParams):
            if f.name in ("code", "index"):
                continue
            a, b = getattr(self, f.name)
            values[f.name] = float(rng.uniform(a, b)) if f.name in self.UNIFORM else _lognormal(rng, a, b)
        return SubjectParams(code=code or f"V{index + 1:02d}", index=index, **values)


EASY = Population()
# non-expert people (the thesis's 12 subjects); see the module docstring and docs/calibration.md
NOVICE = replace(
    EASY,
    correction_tau=(1.0, 0.35),
    wall_push_force=(0.45, 0.3),
    path_push_force=(0.8, 0.35),
    drift_sigma=(0.55e-3, 0.35),
    drift_tau=(2.0, 0.35),
    overshoot=(4.0e-3, 0.35),
    wall_caution=(0.2, 0.9),
    event_spread=(0.45, 0.65),
    reflex_time=(0.25, 0.25),
    contact_reaction=(0.15, 0.25),
    lean_prob=(0.3, 0.7),
    lean_time=(1.0, 0.4),
    hold_drift_prob=(0.05, 0.25),
    hold_drift_speed=(1.5e-3, 0.3),
    probe_prob=(0.03, 0.25),
    pause_prob=(0.1, 0.4),
    pause_time=(0.4, 0.3),
    abort_prob=(0.03, 0.12),
    push_build=(1.4, 0.25),
    # 0–30 % of the reflex (≤ ~75 ms of the reach at the median 0.25 s): the hand keeps going only until the
    # reflexes stop it; 0.2–0.7 made accidental hits harder at 100 ms than deliberate pushes (docs/calibration.md)
    momentum=(0.0, 0.3),
    corner_preview=(1.3, 0.3),
    detour_overshoot=(0.3, 0.6),
)
EXPERT = replace(
    NOVICE,
    correction_tau=(0.5, 0.2),
    wall_push_force=(0.5, 0.25),
    drift_sigma=(0.35e-3, 0.25),
    drift_tau=(0.6, 0.25),
    overshoot=(3.0e-3, 0.25),
    wall_caution=(0.6, 1.0),
    event_spread=(0.25, 0.4),
    reflex_time=(0.18, 0.15),
    contact_reaction=(0.11, 0.15),
    lean_prob=(0.05, 0.2),
    lean_time=(0.4, 0.3),
    hold_drift_prob=(0.0, 0.05),
    probe_prob=(0.1, 0.3),
    pause_prob=(0.0, 0.1),
    abort_prob=(0.0, 0.05),
    push_build=(1.0, 0.15),
    momentum=(0.0, 0.25),
    corner_preview=(0.6, 0.3),
    detour_overshoot=(0.05, 0.2),
)
# the novice people over a session: quicker and steadier with practice, shakier as they tire (practice.py)
LEARNING = replace(NOVICE, practice=(0.05, 0.2), fatigue=(0.0, 0.02))
PRESETS = {"novice": NOVICE, "expert": EXPERT, "easy": EASY, "learning": LEARNING}
DEFAULT_PRESET = "novice"
DEFAULT_POPULATION = PRESETS[DEFAULT_PRESET]


def population(preset: str) -> Population:
    """Return the population of a preset name.

    Parameters
    ----------
    preset : str
        "novice", "expert", "easy" or "learning".

    Returns
    -------
    Population

    Raises
    ------
    ValueError
        For an unknown preset (naming the field).
    """
    if preset not in PRESETS:
        raise ValueError(f"preset: must be one of {', '.join(PRESETS)}, got {preset!r}")
    return PRESETS[preset]


def subject_seed(cohort_seed: int, subject: int) -> np.random.SeedSequence:
    """Return the stream of a subject's parameter draws.

    Parameters
    ----------
    cohort_seed : int
        Cohort seed.
    subject : int
        Subject index.

    Returns
    -------
    numpy.random.SeedSequence
    """
    return np.random.SeedSequence(int(cohort_seed), spawn_key=(int(subject), 0))


def trial_seed(cohort_seed: int, subject: int, trial: int) -> np.random.SeedSequence:
    """Return the stream of a trial's draws (plan, tremor, noise).

    Parameters
    ----------
    cohort_seed : int
        Cohort seed.
    subject : int
        Subject index.
    trial : int
        Task index.

    Returns
    -------
    numpy.random.SeedSequence
    """
    return np.random.SeedSequence(int(cohort_seed), spawn_key=(int(subject), 1, int(trial)))


def event_seed(cohort_seed: int, subject: int, trial: int) -> np.random.SeedSequence:
    """Return the stream of a trial's per-event draws of the human mechanisms (separate from `trial_seed`).

    Parameters
    ----------
    cohort_seed : int
        Cohort seed.
    subject : int
        Subject index.
    trial : int
        Task index.

    Returns
    -------
    numpy.random.SeedSequence
    """
    return np.random.SeedSequence(int(cohort_seed), spawn_key=(int(subject), 2, int(trial)))


def draw_subjects(
    n_subjects: int, seed: int, population: Population = DEFAULT_POPULATION, prefix: str = "V"
) -> list[SubjectParams]:
    """Draw the cohort's people: subject i from its own stream (independent of n_subjects).

    Parameters
    ----------
    n_subjects : int
        Subjects (≥ 1).
    seed : int
        Cohort seed.
    population : Population, optional
        Default the "novice" preset.
    prefix : str, optional
        Code prefix; default "V".

    Returns
    -------
    list of SubjectParams

    Raises
    ------
    ValueError
        If n_subjects < 1.
    """
    if int(n_subjects) < 1:
        raise ValueError("subjects: must be at least 1")
    return [
        population.draw(np.random.default_rng(subject_seed(seed, i)), i, f"{prefix}{i + 1:02d}")
        for i in range(int(n_subjects))
    ]

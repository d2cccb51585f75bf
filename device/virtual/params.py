"""Per-subject behaviour parameters of a virtual subject and the population they are drawn from.

A cohort is reproducible bit for bit from its seed: subject i's parameters come from the numpy Generator of
`SeedSequence(cohort_seed, spawn_key=(i, 0))` and trial j of subject i uses `spawn_key=(i, 1, j)` — the
same streams `SeedSequence(cohort_seed).spawn(...)` would give, but addressable directly so a trial can be
simulated alone in any worker process.

Population distributions (log-normal for positive scale quantities, uniform for bounded ones) are the
calibration knobs of `aclab calibrate`; all values SI (m, s).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, fields

import numpy as np

POPULATION_VERSION = 1


@dataclass(frozen=True)
class SubjectParams:
    """One virtual person.  Units: m, s, Hz; gains dimensionless."""

    code: str
    index: int
    # motor noise (both tasks)
    tremor_amp: float          # m, RMS per axis of the 8–12 Hz physiological tremor (tens of µm)
    tremor_freq: float         # Hz
    drift_sigma: float         # m, stationary std of the Ornstein–Uhlenbeck wander (fraction of a mm)
    drift_tau: float           # s, correlation time of the wander
    correction_tau: float      # s, time constant of the visual correction that pushes against a constraint
    path_push_force: float     # N, the largest guidance force the subject pushes against in a detour
    wall_push_force: float     # N, the largest wall force the subject pushes against to reach a target
    effort_stiffness: float    # N/m, detour effort per metre the tip still is from where the subject wants it
    # path-following
    speed: float               # m/s, tracking speed along the path
    detour_speed: float        # fraction of `speed` kept while circumventing an obstacle
    detour_clearance: float    # m, margin beyond the obstacle radius the tip aims for
    detour_width: float        # half-length of the detour along the path, in obstacle radii
    left_bias: float           # probability of passing an obstacle on the left of the direction of travel
    forward_bias: float        # probability of choosing the path's "start" end as the start
    # target-reaching
    reach_time: float          # s, minimum-jerk centre→target duration for a 40 mm reach
    return_time: float         # s, target→centre duration factor (× reach_time)
    reaction_time: float       # s, pause before each movement
    overshoot: float           # m, median distance a reach overshoots the target (then corrected)
    hold_jitter: float         # m, RMS of the slow jitter while holding on the target
    hesitation: float          # s, pause at a not-helpful wall before pushing through it
    wall_caution: float        # probability that a reach toward a not-helpful wall ends gently on it

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> SubjectParams:
        names = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in d.items() if k in names})


def _lognormal(rng: np.random.Generator, median: float, spread: float) -> float:
    """Log-normal draw with the given median and log-space std `spread`."""
    return float(median * np.exp(spread * rng.standard_normal()))


@dataclass(frozen=True)
class Population:
    """Distributions of SubjectParams across people (medians and log-spreads / ranges)."""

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

    UNIFORM = ("tremor_freq", "detour_speed", "detour_width", "left_bias", "forward_bias", "wall_caution")

    def draw(self, rng: np.random.Generator, index: int, code: str | None = None) -> SubjectParams:
        values = {}
        for f in fields(SubjectParams):
            if f.name in ("code", "index"):
                continue
            a, b = getattr(self, f.name)
            values[f.name] = float(rng.uniform(a, b)) if f.name in self.UNIFORM else _lognormal(rng, a, b)
        return SubjectParams(code=code or f"V{index + 1:02d}", index=index, **values)


DEFAULT_POPULATION = Population()


def subject_seed(cohort_seed: int, subject: int) -> np.random.SeedSequence:
    return np.random.SeedSequence(int(cohort_seed), spawn_key=(int(subject), 0))


def trial_seed(cohort_seed: int, subject: int, trial: int) -> np.random.SeedSequence:
    return np.random.SeedSequence(int(cohort_seed), spawn_key=(int(subject), 1, int(trial)))


def draw_subjects(n_subjects: int, seed: int, population: Population = DEFAULT_POPULATION,
                  prefix: str = "V") -> list[SubjectParams]:
    """The cohort's people: subject i drawn from its own stream (independent of n_subjects)."""
    if int(n_subjects) < 1:
        raise ValueError("subjects: must be at least 1")
    return [population.draw(np.random.default_rng(subject_seed(seed, i)), i, f"{prefix}{i + 1:02d}")
            for i in range(int(n_subjects))]

"""A virtual person over a session: practice and fatigue from one trial to the next (preset `learning`).

The drawn SubjectParams are the person at the first trial; `at_trial` gives them at any later one.  With
practice = fatigue = 0 — every preset but `learning` — the person is the same in every trial.
"""

from __future__ import annotations

from dataclasses import replace

from device.virtual.params import SubjectParams

# what practice shortens (times, s) and makes rarer or smaller (slips, probabilities and metres) …
PRACTISED = (
    "reaction_time",
    "reach_time",
    "hesitation",
    "pause_time",
    "lean_time",
    "overshoot",
    "lean_prob",
    "hold_drift_prob",
    "abort_prob",
)
# … and what fatigue makes larger (m)
FATIGUED = ("tremor_amp", "hold_jitter", "drift_sigma")


def at_trial(subject: SubjectParams, trial: int) -> SubjectParams:
    """Return the person as they are at trial `trial` (0-based position in the session).

    Practice follows the power law of practice (Newell & Rosenbloom 1981): trial j's times and slips
    (`PRACTISED`) are the first trial's × (j + 1)^−practice and the path speed ÷ the same factor, so the
    subject gets quicker and more accurate at once; probabilities only shrink, so they stay in [0, 1].
    Fatigue grows linearly: the motor noise (`FATIGUED`) is × (1 + fatigue · j).  Trial 0 is the drawn
    person exactly, and with practice = fatigue = 0 (every preset but `learning`) every trial is.

    Parameters
    ----------
    subject : SubjectParams
        The drawn person.
    trial : int
        Position of the trial in the session (≥ 0).

    Returns
    -------
    SubjectParams
        `subject` itself when nothing changes, else a copy with the practised and fatigued fields.

    Raises
    ------
    ValueError
        If trial < 0.
    """
    if int(trial) < 0:
        raise ValueError(f"trial: must be ≥ 0, got {trial}")
    if int(trial) == 0 or (subject.practice == 0.0 and subject.fatigue == 0.0):
        return subject
    k = float((int(trial) + 1) ** -subject.practice)
    f = 1.0 + subject.fatigue * int(trial)
    changed = {name: getattr(subject, name) * k for name in PRACTISED}
    changed.update({name: getattr(subject, name) * f for name in FATIGUED})
    changed["speed"] = subject.speed / k
    return replace(subject, **changed)

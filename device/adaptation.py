"""Constraints that adapt to the recognised intent: the servo loop's `Assist` hook and the policies
(docs/method.md "Online recognition and adaptive constraints"; docs/contracts.md "The assist hook").

The spring-damper law f = −K·e − D·ẋ (Eq. 2.16–2.19) is linear in K and D, so scaling the constraint force
by s is exactly scaling K and D by s: the loop multiplies (fx, fy) by the assist's scale, before the
workspace boundary spring is added and before torque saturation — neither is ever scaled.

Policies map the recogniser's state after sample k−1 (decision 0/1, calibrated probability p) and the
geometry of sample k (element index, penetration) to the scale of sample k:

* `NoAdaptation` ("none"): s = 1 always (the recogniser still runs and is recorded).
* `YieldPolicy` ("yield"): on a decision, while the tip violates a soft element, s falls at the rate
  (1 − floor)/ramp to `floor`; when the decision is reverted with the tip still outside, s rises at
  (1 − floor)/restore back to 1 (no force step deep inside the constraint); as soon as the tip is back
  inside (penetration ≤ 0, where the law gives no force, so no step either) s = 1 at once — a segment
  ends only after the tip has been inside for 50 ms, so it is restored then too.
* `ModulatePolicy` ("modulate"): s = max(floor, 1 − p) (the thesis's proposal), p held between decisions.

Safety: an element in `hard` always gets s = 1 exactly (and resets the yield ramp); the floor is > 0, so a
contact never disappears from the recorded force and its nominal f̄ = f̄_recorded / s stays known.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Protocol

from device.contract import T

POLICIES = ("none", "yield", "modulate")
DEFAULT_FLOOR = 0.1  # scale at full yield (K and D at 10 %)
DEFAULT_RAMP = 0.1  # s, from 1 to the floor
DEFAULT_RESTORE = 0.1  # s, from the floor back to 1 after a reverted decision (tip still outside)


class Assist(Protocol):
    """What the servo loop asks of an assist object (device/loop.py ServoLoop `assist`).

    At step k the loop calls `scale(t_k, element_k, penetration_k)` once, after the constraint force and
    before the boundary spring, and multiplies (fx, fy) by it; after recording the sample it calls
    `observe(row_k)` with the recorded row.  The scale of step k may use rows ≤ k−1 only.
    """

    def scale(self, t: float, element: int, penetration: float) -> float:
        """Scale of the constraint force (K and D) at this step.

        Parameters
        ----------
        t : float
            Simulated time of the step, s.
        element : int
            Index of the element of the step (the recorded `element` channel), −1 none.
        penetration : float
            Signed penetration of the step, m (> 0 violating; 0 when the force is not applied).

        Returns
        -------
        float
            s in (0, 1].
        """
        ...

    def observe(self, sample: Sequence[float]) -> None:
        """Take the recorded row of the step (channels of device/contract.py, in column order).

        Parameters
        ----------
        sample : sequence of float
            The row, len == N_CHANNELS.
        """
        ...


class CompiledAssist(Assist, Protocol):
    """An assist whose scale is its `policy`'s, so the compiled step (device/fast/assisted.py) can apply the
    policy itself and feed the recogniser between kernel calls.

    Offering these methods promises that `scale(t, element, penetration)` is
    `policy.scale(element, penetration, *recogniser_state())`.
    """

    policy: Policy

    def steady_rows(self) -> int:
        """Rows that may run on the recogniser's present state: only the last of them may change it.

        Returns
        -------
        int
            n ≥ 1; or 0 — no segment open: the state stays up to the first row with a force, inclusive.
        """
        ...

    def recogniser_state(self) -> tuple[int, float]:
        """(decision, p) after the last observed row: what the policy sees at the next step.

        Returns
        -------
        tuple of (int, float)
        """
        ...

    def observe_applied(self, sample: Sequence[float], scale: float) -> None:
        """`observe(sample)` of a row whose scale the compiled step applied (in place of `scale`).

        Parameters
        ----------
        sample : sequence of float
            The row, len == N_CHANNELS.
        scale : float
            The scale applied to the row.
        """
        ...


class Policy(Protocol):
    """An adaptation policy: the scale of a step from the recogniser's state and the step's geometry."""

    name: str

    def scale(self, element: int, penetration: float, decision: int, p: float) -> float:
        """Scale of the constraint force at this step (called once per step).

        Parameters
        ----------
        element : int
            Element of the step (−1 none).
        penetration : float
            Signed penetration of the step, m.
        decision : int
            1 when the recogniser decided "intentional" (rows up to the previous step), else 0.
        p : float
            Calibrated probability of intent (0 outside segments and before the first decision).

        Returns
        -------
        float
            s in [floor, 1].
        """
        ...

    def reset(self) -> None:
        """Back to the initial state (before any step)."""
        ...


def _fraction(name: str, value: float) -> float:
    value = float(value)
    if not (math.isfinite(value) and 0.0 < value <= 1.0):
        raise ValueError(f"{name}: must be in (0, 1], got {value!r}")
    return value


def _duration(name: str, value: float) -> float:
    value = float(value)
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name}: must be a positive time in s, got {value!r}")
    return value


def _hard(hard: Iterable[int]) -> frozenset[int]:
    out = set()
    for h in hard:
        if int(h) != h:
            raise ValueError(f"hard: element indices must be whole numbers, got {h!r}")
        out.add(int(h))
    return frozenset(out)


class NoAdaptation:
    """Policy "none": s = 1 always (the recogniser still runs and is recorded).

    Parameters
    ----------
    hard : iterable of int, optional
        Elements marked hard (kept for a uniform interface: nothing is scaled anyway).
    """

    name = "none"

    def __init__(self, hard: Iterable[int] = ()):
        self.hard = _hard(hard)

    def scale(self, element: int, penetration: float, decision: int, p: float) -> float:
        """Return 1 (see `Policy.scale`)."""
        return 1.0

    def reset(self) -> None:
        """Nothing to reset."""


class YieldPolicy:
    """Policy "yield": ramp to `floor` on a decision, restore on revert or when the tip is back inside.

    Parameters
    ----------
    floor : float, optional
        Scale at full yield, in (0, 1] (default 0.1).
    ramp : float, optional
        Time from 1 to the floor, s (default 0.1).
    restore : float, optional
        Time from the floor back to 1 after a reverted decision with the tip still outside, s (default 0.1).
    hard : iterable of int, optional
        Elements that never yield.
    dt : float, optional
        Step period, s (default T = 1 ms).
    """

    name = "yield"

    def __init__(
        self,
        floor: float = DEFAULT_FLOOR,
        ramp: float = DEFAULT_RAMP,
        restore: float = DEFAULT_RESTORE,
        hard: Iterable[int] = (),
        dt: float = T,
    ):
        self.floor = _fraction("floor", floor)
        self.ramp = _duration("ramp", ramp)
        self.restore = _duration("restore", restore)
        self.hard = _hard(hard)
        self.dt = _duration("dt", dt)
        self._down = (1.0 - self.floor) * self.dt / self.ramp  # per step
        self._up = (1.0 - self.floor) * self.dt / self.restore
        self.reset()

    def reset(self) -> None:
        """Full stiffness, no ramp under way."""
        self.s = 1.0

    def scale(self, element: int, penetration: float, decision: int, p: float) -> float:
        """The rate-limited scale of this step (see the class docstring and `Policy.scale`)."""
        if element in self.hard or not penetration > 0.0:
            self.s = 1.0
        elif decision:
            self.s = max(self.floor, self.s - self._down)
        else:
            self.s = min(1.0, self.s + self._up)
        return self.s


class ModulatePolicy:
    """Policy "modulate": s = max(floor, 1 − p) on soft elements, 1 on hard ones.

    Parameters
    ----------
    floor : float, optional
        Lowest scale, in (0, 1] (default 0.1).
    hard : iterable of int, optional
        Elements that are never scaled.
    """

    name = "modulate"

    def __init__(self, floor: float = DEFAULT_FLOOR, hard: Iterable[int] = ()):
        self.floor = _fraction("floor", floor)
        self.hard = _hard(hard)

    def scale(self, element: int, penetration: float, decision: int, p: float) -> float:
        """1 − p clipped to [floor, 1]; 1 for a hard element or p ≤ 0 or NaN (see `Policy.scale`)."""
        if element in self.hard or not p > 0.0:
            return 1.0
        return min(1.0, max(self.floor, 1.0 - p))

    def reset(self) -> None:
        """Stateless: nothing to reset."""


def compiles(assist) -> bool:
    """True when the compiled step (device/fast/assisted.py) can run `assist`: it offers the `CompiledAssist`
    methods and its policy is exactly one of the classes above (a subclass may scale otherwise).

    Parameters
    ----------
    assist : Assist or None
        The trial's assist.

    Returns
    -------
    bool
    """
    names = ("steady_rows", "recogniser_state", "observe_applied")
    return all(hasattr(assist, n) for n in names) and type(getattr(assist, "policy", None)) in (
        NoAdaptation,
        YieldPolicy,
        ModulatePolicy,
    )


def make_policy(name: str, **params) -> NoAdaptation | YieldPolicy | ModulatePolicy:
    """A policy by name ("none", "yield", "modulate") with its parameters.

    Parameters
    ----------
    name : str
        One of POLICIES.
    **params
        The policy's keyword arguments (floor, ramp, restore, hard, dt); an unknown one is a ValueError.

    Returns
    -------
    Policy

    Raises
    ------
    ValueError
        For an unknown policy or parameter, or a parameter out of range (the message names it).
    """
    classes = {"none": NoAdaptation, "yield": YieldPolicy, "modulate": ModulatePolicy}
    if name not in classes:
        raise ValueError(f"policy: must be one of {', '.join(POLICIES)}, got {name!r}")
    try:
        return classes[name](**params)
    except TypeError:
        known = {"none": "hard", "yield": "floor, ramp, restore, hard, dt", "modulate": "floor, hard"}[name]
        raise ValueError(f"policy: {name} takes {known}; got {', '.join(sorted(params))}") from None

"""The servo loop's sample state and the two inputs it reads each step (thesis Fig. 2.4).

`LoopState` is the latest sample, read by hand inputs (virtual subjects), the task view and the demo;
`HandInput` is the source of the hand position and intent label; `TaskFlow` is the task's phase machine
(device/task_flow.py) as the loop sees it; `FixedHand` holds the hand at one point (tests, benches).
"""

from __future__ import annotations

from typing import Protocol


class LoopState:
    """The latest sample, readable by hand inputs (virtual subjects), the task view and the demo."""

    __slots__ = (
        "t",
        "t_cpu",
        "q",
        "x",
        "y",
        "z",
        "vx",
        "vy",
        "vz",
        "hx",
        "hy",
        "hz",
        "fx",
        "fy",
        "fbx",
        "fby",
        "fbz",
        "f",
        "penetration",
        "element",
        "xeq_x",
        "xeq_y",
        "intent",
        "phase",
        "saturated",
        "steps",
        "lag",
        "done",
    )

    def __init__(self) -> None:
        self.t = self.t_cpu = self.lag = 0.0
        self.q = (0.0, 0.0, 0.0)
        self.x = self.y = self.z = self.vx = self.vy = self.vz = 0.0
        self.hx = self.hy = self.hz = 0.0
        self.fx = self.fy = self.fbx = self.fby = self.fbz = self.f = self.penetration = 0.0
        self.xeq_x = self.xeq_y = 0.0
        self.element = -1
        self.intent = 0
        self.phase = 0
        self.saturated = 0
        self.steps = 0
        self.done = False


class HandInput(Protocol):
    """A source of the hand position (a virtual subject, a fixed hand, a recorded path)."""

    def hand(self, t: float, state: LoopState) -> tuple[float, float, int]:
        """Return the hand position and the intent label at simulated time `t`.

        Parameters
        ----------
        t : float
            Simulated time (s).
        state : LoopState
            The latest sample.

        Returns
        -------
        tuple of (float, float, int)
            (hx, hy, intent): hand position (m); intent +1 intentional / −1 unintentional / 0 unknown.
        """


class TaskFlow(Protocol):
    """The task's phase machine as the servo loop sees it (device/task_flow.py).

    Attributes
    ----------
    phase : int
        Current task phase.
    element : int
        Index of the active constraint element (−1: none).
    enforce : bool
        Whether the constraint force is applied in this phase.
    done : bool
        True once the task has finished.
    active_target : int
        The target being reached or held (−1: none; always −1 on a path).
    hold_time : float
        How long the tip holds on a target before it counts (s; 0: the flow never holds).
    """

    phase: int
    element: int
    enforce: bool
    done: bool
    active_target: int
    hold_time: float

    def update(self, t: float, x: float, y: float) -> None:
        """Advance the phase machine with the tip position.

        Parameters
        ----------
        t : float
            Simulated time (s).
        x, y : float
            Tip position (m).
        """
        ...


class FixedHand:
    """A hand held at one point (tests, benches).

    Parameters
    ----------
    x, y : float
        Hand position (m).
    intent : int, optional
        Intent label: +1 intentional, −1 unintentional, 0 unknown (default).
    """

    def __init__(self, x: float, y: float, intent: int = 0):
        self.x, self.y, self.intent = x, y, intent

    def hand(self, t: float, state: LoopState) -> tuple[float, float, int]:
        """Return the fixed hand position.

        Parameters
        ----------
        t : float
            Simulated time (s); unused.
        state : LoopState
            The latest sample; unused.

        Returns
        -------
        tuple of (float, float, int)
            (x, y, intent): position (m) and intent label.
        """
        return self.x, self.y, self.intent

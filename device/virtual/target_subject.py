"""Target-reaching virtual subject (thesis §2.2.3.2): a HandInput driven by the trial flow's phases.

The subject reacts to the flow (device/task_flow.py: CENTRE → REACH k → HOLD → RETURN → … → DONE): on each
phase change it plans minimum-jerk movements (Flash & Hogan) after a reaction pause:
- REACH to a target with a helpful wall (beyond the target): a reach that overshoots by a per-reach amount
  (subject's mean × log-normal) then a corrective sub-movement back — a large overshoot or the hold jitter
  touches the wall lightly (unintentional contacts);
- REACH to a target behind a not-helpful wall (target in the forbidden region): the reach hits the wall, the
  subject stops and hesitates, then pushes through toward the target (intentional; effort-limited pushing of
  motion.CorrectingHand: the force rises over ~τ_c up to the subject's comfortable wall force);
- HOLD: the plan stays on the target with a slow Ornstein–Uhlenbeck jitter; RETURN: back to the centre.
`intent` is +1 during REACH/HOLD of a not-helpful target (the subject means to enter the forbidden region),
−1 otherwise.  All random draws are made at construction (per-reach tables), so a trial is reproducible.
"""
from __future__ import annotations

import math

import numpy as np

from device.virtual.motion import T, CorrectingHand, force_xy, min_jerk, ou_noise, tremor
from device.virtual.params import SubjectParams

REF_REACH = 0.040       # m, reach distance at which a reach lasts `reach_time`
CORRECTION_TIME = 0.35  # s, corrective sub-movement after an overshoot
CONTACT_REACTION = 0.12  # s, the hand keeps going this long after the wall is first felt
PUSH_TIME = 1.0         # s, duration of the push from the wall to the target (× subject's reach_time)
MAX_REACHES = 64
ESCALATION = 0.7        # s: a subject who cannot get onto the target pushes harder, +100 % every 0.7 s


class TargetSubject(CorrectingHand):
    """HandInput for a TargetTask; `flow` exposes `phase` and `element` (the active target; device/task_flow.py)."""

    def __init__(self, task, params: SubjectParams, rng: np.random.Generator, flow, phases: dict,
                 start_xy: tuple[float, float], max_duration: float):
        self.task = task
        self.params = params
        self.flow = flow
        self.phases = phases
        self.centre = (float(task.centre[0]), float(task.centre[1]))
        self.targets = [(float(x), float(y)) for x, y in np.asarray(task.targets)]
        self.helpful = [bool(h) for h in np.asarray(task.helpful)]
        n = int(max_duration / T) + 1
        # per-reach random tables (drawn once: reproducible whatever the flow's timing)
        m = MAX_REACHES
        self._overshoot = (params.overshoot * np.exp(0.6 * rng.standard_normal(m))).tolist()
        self._duration = np.exp(0.15 * rng.standard_normal(m)).tolist()
        self._reaction = (params.reaction_time * np.exp(0.3 * rng.standard_normal(m))).tolist()
        self._hesitation = (params.hesitation * np.exp(0.4 * rng.standard_normal(m))).tolist()
        jitter = ou_noise(rng, n, params.hold_jitter, 0.3)
        self._jx, self._jy = jitter[:, 0].tolist(), jitter[:, 1].tolist()
        super().__init__(tremor(rng, n, params.tremor_amp, params.tremor_freq), params.correction_tau,
                         push_force=params.wall_push_force, effort_stiffness=params.effort_stiffness,
                         escalation=ESCALATION)
        self._moves: list[tuple[float, float, float, float, float, float]] = []   # t0, dur, x0, y0, x1, y1
        self._pos = (float(start_xy[0]), float(start_xy[1]))
        self._key = None
        self._count = 0
        self._waiting_contact = False
        self._holding = False
        self._push_at = math.inf
        self._last = None

    # -- movement planning --------------------------------------------------------------------------
    def _move_to(self, t0: float, x1: float, y1: float, duration: float) -> None:
        x0, y0 = self._moves[-1][4:6] if self._moves else self._pos
        self._moves.append((t0, duration, x0, y0, x1, y1))

    def _reach_duration(self, x0, y0, x1, y1, factor: float) -> float:
        dist = math.hypot(x1 - x0, y1 - y0)
        return max(0.25, factor * self.params.reach_time * math.sqrt(max(dist, 1e-4) / REF_REACH))

    def _current(self, t: float) -> tuple[float, float]:
        while len(self._moves) > 1 and t >= self._moves[1][0]:
            m = self._moves.pop(0)
            self._pos = (m[4], m[5])
        if not self._moves:
            return self._pos
        t0, dur, x0, y0, x1, y1 = self._moves[0]
        s = min_jerk((t - t0) / dur)
        return x0 + (x1 - x0) * s, y0 + (y1 - y0) * s

    def _replan(self, t: float, x: float, y: float) -> None:
        """Drop the remaining movements and continue from the current planned point (x, y)."""
        self._moves = []
        self._pos = (x, y)

    def _on_phase(self, t: float, phase: int, target: int, here: tuple[float, float]) -> None:
        ph = self.phases
        previous, self._last = self._last, (phase, target)
        if phase == ph["HOLD"] or (phase == ph["REACH"] and previous == (ph["HOLD"], target)):
            # on the target (or slipped out of the hold tolerance): the planned movement already ends on
            # the target (overshoot and correction included) — keep it.  A subject pushing through a wall
            # holds the push that got them there (frozen) and pushes again if they slip out.
            self._holding = True
            if self.pushing or self.frozen:
                self.pushing, self.frozen = phase != ph["HOLD"], phase == ph["HOLD"]
            return
        self.frozen = False
        self._replan(t, *here)
        self.pushing = False
        self._waiting_contact = False
        self._holding = False
        self._push_at = math.inf
        i = min(self._count, MAX_REACHES - 1)
        if phase == ph["REACH"] and 0 <= target < len(self.targets):
            self._count += 1
            cx, cy = self.centre
            tx, ty = self.targets[target]
            t0 = t + self._reaction[i]
            if self.helpful[target]:
                over = self._overshoot[i]
                gx, gy = tx + over * (tx - cx), ty + over * (ty - cy)
                d = self._reach_duration(*here, gx, gy, self._duration[i])
                self._move_to(t0, gx, gy, d)
                self._move_to(t0 + d, tx, ty, CORRECTION_TIME)
            else:
                d = self._reach_duration(*here, tx, ty, self._duration[i])
                self._move_to(t0, tx, ty, d)
                self._waiting_contact = True
                self._push_time = PUSH_TIME * self.params.reach_time * self._duration[i]
                self._hes = self._hesitation[i]
        elif phase in (ph["RETURN"], ph["CENTRE"]):
            cx, cy = self.centre
            self._move_to(t + self._reaction[i], cx, cy,
                          self._reach_duration(*here, cx, cy, self._duration[i] * self.params.return_time))
        # DONE / anything else: stay where the plan is

    def _plan(self, k: int, t: float, state) -> tuple[float, float]:
        flow = self.flow
        key = (flow.phase, flow.element)
        if key != self._key:
            here = self._current(t)
            self._key = key
            self._on_phase(t, key[0], key[1], here)
            target = key[1]
            self.intent = 1 if (key[0] in (self.phases["REACH"], self.phases["HOLD"])
                                and 0 <= target < len(self.helpful) and not self.helpful[target]) else -1
        if self._waiting_contact:
            fx, fy = force_xy(state)
            if fx != 0.0 or fy != 0.0:                  # the wall is felt: stop, hesitate, push through
                self._waiting_contact = False
                stop_t = t + CONTACT_REACTION
                sx, sy = self._current(stop_t)
                tx, ty = self._moves[-1][4:6]
                self._replan(t, *self._current(t))
                self._move_to(t, sx, sy, CONTACT_REACTION)
                self._move_to(stop_t + self._hes, tx, ty, self._push_time)
                self._push_at = stop_t + self._hes
        elif t >= self._push_at:
            self._push_at = math.inf
            if self._key[0] == self.phases["HOLD"]:
                self.frozen = True
            else:
                self.pushing = True
        px, py = self._current(t)
        if self._holding:
            if k >= len(self._jx):
                k = len(self._jx) - 1
            px += self._jx[k]
            py += self._jy[k]
        return px, py

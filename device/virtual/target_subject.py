"""Target-reaching virtual subject (thesis §2.2.3.2): a HandInput driven by the trial flow's phases.

The subject reacts to the flow (device/task_flow.py: CENTRE → REACH k → HOLD → RETURN → … → DONE): on each
phase change it plans minimum-jerk movements (Flash & Hogan) after a reaction pause:
- REACH to a target with a helpful wall (beyond the target): a reach that overshoots by a per-reach distance
  (subject's median × log-normal) then a corrective sub-movement back; a large overshoot touches the wall,
  and the subject corrects at once on feeling it (a light, short, unintentional contact);
- REACH to a target behind a not-helpful wall (target in the forbidden region): the reach either hits the
  wall on its way to the target or (a careful reach, probability wall_caution) ends gently on the wall; the
  subject stops and hesitates, then pushes through toward the target centre (intentional; effort-limited
  pushing of motion.CorrectingHand: the force rises over ~τ_c up to the subject's comfortable wall force);
  the subject aims at the centre, not at the edge of the flow's hold tolerance: once the tip is within
  AIM_TOL of the centre they stop pushing, hold that push and ease off a little (the penetration peaks
  early in the hold, about as deep as the target);
- HOLD: the plan stays on the target with a slow Ornstein–Uhlenbeck jitter (a pushing subject keeps
  pushing until on the centre even if the flow's HOLD began earlier); RETURN: back to the centre.
`intent` is +1 during REACH/HOLD of a not-helpful target (the subject means to enter the forbidden region),
−1 otherwise.  All random draws are made at construction (per-reach tables), so a trial is reproducible.

Human mechanisms (momentum hits, leaning, drift while holding, probing touches, slow build-up, pauses,
aborted pushes): device/virtual/target_mechanisms.py; the queue of minimum-jerk movements:
device/virtual/min_jerk_plan.py.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from device.contract import FS, T
from device.hand import HAND_STIFFNESS
from device.virtual.motion import CorrectingHand, force_xy, ou_noise, tip_xy, tremor
from device.virtual.params import SubjectParams
from device.virtual.target_mechanisms import APPROACH_DEPTH, CORRECTION_TIME, INF, TargetMechanisms

CONTACT_REACTION = 0.12  # s, the hand keeps going this long after the wall is first felt
PUSH_TIME = 1.0  # s, duration of the push from the wall to the target (× subject's reach_time)
MAX_REACHES = 64
OVERSHOOT_SPREAD = 0.25  # log-normal spread of the overshoot from reach to reach
AIM_TOL = 0.25e-3  # m, a pushing subject judges the tip on the target centre within this, then settles
RELAX = 0.6  # fraction of the settling step given back while holding …
RELAX_TIME = 3.0  # s … over this time
SLIP_STEP = 0.3e-3  # m, how much deeper a subject pushes after slipping out of the hold tolerance …
SLIP_PATIENCE = 0.4  # s … for this long (shorter slips come back with the jitter)
REFLEX = 0.20  # s, from feeling a helpful wall to the corrective movement
ESCALATION = 0.7  # s: a subject who cannot get onto the target pushes harder, +100 % every 0.7 s


class TargetSubject(TargetMechanisms, CorrectingHand):
    """HandInput for a TargetTask; `flow` exposes `phase` and `element` (the active target; device/task_flow.py).

    Plans minimum-jerk reaches on every phase change of the flow and pushes (intent +1) through
    not-helpful walls; the per-reach and per-event random tables are drawn at construction.

    Parameters
    ----------
    task : TargetTask
        The task (centre, targets, walls in m).
    params : SubjectParams
        The person.
    rng : numpy.random.Generator
        The trial's stream (per-reach tables, hold jitter, tremor).
    flow : TargetFlow
        The task flow whose phase and element drive the plan.
    phases : dict
        Phase codes by name (START, CENTRE, REACH, HOLD, RETURN, DONE, …).
    start_xy : tuple of float
        Start position (m).
    max_duration : float
        Longest trial the tables cover (s).
    events : numpy.random.Generator, optional
        The per-event stream of the human mechanisms; default a fixed-seed generator.
    """

    def __init__(
        self,
        task,
        params: SubjectParams,
        rng: np.random.Generator,
        flow,
        phases: dict,
        start_xy: tuple[float, float],
        max_duration: float,
        events: np.random.Generator | None = None,
    ):
        self.task = task
        self.params = params
        self.flow = flow
        self.phases = phases
        self.centre = (float(task.centre[0]), float(task.centre[1]))
        self.targets = [(float(x), float(y)) for x, y in np.asarray(task.targets)]
        self.helpful = [bool(h) for h in np.asarray(task.helpful)]
        self.normals = [(float(x), float(y)) for x, y in np.asarray(task.normals)]
        self.wall_points = [(float(x), float(y)) for x, y in np.asarray(task.wall_points)]
        n = int(max_duration / T) + 1
        # per-reach random tables (drawn once: reproducible whatever the flow's timing)
        m = MAX_REACHES
        self._overshoot = (params.overshoot * np.exp(OVERSHOOT_SPREAD * rng.standard_normal(m))).tolist()
        self._duration = np.exp(0.15 * rng.standard_normal(m)).tolist()
        self._reaction = (params.reaction_time * np.exp(0.3 * rng.standard_normal(m))).tolist()
        self._hesitation = (params.hesitation * np.exp(0.4 * rng.standard_normal(m))).tolist()
        self._careful = (rng.random(m) < params.wall_caution).tolist()
        ev = events if events is not None else np.random.default_rng(0)
        e = params.event_spread

        def per_event(median: float) -> list:
            return (median * np.exp(e * ev.standard_normal(m))).tolist()

        def chance(p: float) -> list:
            return (ev.random(m) < p).tolist()

        self._reflex_t, self._contact_t = per_event(params.reflex_time), per_event(params.contact_reaction)
        self._lean, self._lean_t = chance(params.lean_prob), per_event(params.lean_time)
        self._drift, self._drift_start = chance(params.hold_drift_prob), ev.uniform(0.3, 2.0, m).tolist()
        self._drift_t = per_event(params.reaction_time)
        self._probe, self._pause, self._pause_t = (
            chance(params.probe_prob),
            chance(params.pause_prob),
            per_event(params.pause_time),
        )
        self._pause_at, self._abort, self._abort_at = (
            ev.uniform(0.2, 0.7, m).tolist(),
            chance(params.abort_prob),
            ev.uniform(0.3, 0.8, m).tolist(),
        )
        self.jitter = ou_noise(rng, n, params.hold_jitter, 0.3)  # (n, 2) m
        super().__init__(
            tremor(rng, n, params.tremor_amp, params.tremor_freq),
            params.correction_tau,
            push_force=params.wall_push_force,
            effort_stiffness=math.inf,
            escalation=ESCALATION,
        )
        self._moves: list[tuple[float, float, float, float, float, float]] = []  # t0, dur, x0, y0, x1, y1
        self._pos = (float(start_xy[0]), float(start_xy[1]))
        self._key: Any = None
        self._count = 0
        self._waiting_contact = False
        self._holding = False
        self._push_at = math.inf
        self._reflex = False
        self._settled = False
        self._j0 = (0.0, 0.0)
        self._slip_at = math.inf
        self._last: Any = None
        self._i = 0
        self._timers()

    def _timers(self) -> None:
        """Reset the human mechanisms' pending events (on every new phase)."""
        self._drift_at = self._pause_start = self._resume_at = self._abort_t = self._retry_at = INF
        self._wait_at = self._push_end = INF
        self._drift_watch = self._probe_pending = self._may_abort = False

    def _settle(self, t: float, target: tuple[float, float], tip: tuple[float, float]) -> None:
        """On the centre: keep the hand's push (frozen correction), move the rest of the way to the centre
        (the hand moves dist·(1 + K/K_h) for the tip to move dist: force balance K_h Δh_rel = K Δp), then ease
        off a little while holding (the penetration peaks early in the hold).  Once per target."""
        self._settled = True
        tx, ty = target
        px, py = tip
        here = self._current(t)
        step = 1.0 + self.task.K / HAND_STIFFNESS
        self._replan(t, *here)
        sx, sy = here[0] + step * (tx - px), here[1] + step * (ty - py)
        self._move_to(t, sx, sy, CORRECTION_TIME)
        ux, uy = self.normals[self._key[1]]
        back = RELAX * AIM_TOL * step
        self._move_to(t + CORRECTION_TIME, sx - back * ux, sy - back * uy, RELAX_TIME)
        self._waiting_contact = False
        self._push_at = math.inf
        self.pushing, self.frozen = False, True

    def _on_phase(self, t: float, phase: int, target: int, here: tuple[float, float], tip: tuple[float, float]) -> None:
        ph = self.phases
        previous, self._last = self._last, (phase, target)
        if phase == ph["HOLD"] or (phase == ph["REACH"] and previous == (ph["HOLD"], target)):
            # on the target (or slipped out of the hold tolerance).  A helpful reach keeps its planned
            # overshoot and correction; a subject pushing through a wall keeps pushing toward the centre
            # (settling there, see _plan); once settled, if they slip out for long, they push back in a little.
            if not self._holding:
                self._holding = True
                kj = min(int(t * FS + 0.5), len(self.jitter) - 1)
                self._j0 = (float(self.jitter[kj, 0]), float(self.jitter[kj, 1]))  # the jitter starts from zero
                if 0 <= target < len(self.helpful) and self.helpful[target] and self._drift[self._i]:
                    self._drift_at = t + self._drift_start[self._i]
                self._abort_t = self._pause_start = INF  # on the target: no more giving up or pausing
            if 0 <= target < len(self.helpful) and not self.helpful[target] and self._settled:
                # slipped out: if still out after SLIP_PATIENCE, a small push back in (see _plan)
                self._slip_at = t + SLIP_PATIENCE if phase == ph["REACH"] else math.inf
            return
        self.frozen = False
        self._replan(t, *here)
        self.pushing = False
        self._waiting_contact = False
        self._holding = False
        self._push_at = math.inf
        self._reflex = False
        self._settled = False
        self._slip_at = math.inf
        self._timers()
        i = self._i = min(self._count, MAX_REACHES - 1)
        if phase == ph["REACH"] and 0 <= target < len(self.targets):
            self._count += 1
            cx, cy = self.centre
            tx, ty = self.targets[target]
            t0 = t + self._reaction[i]
            if self.helpful[target]:
                over = self._overshoot[i] / max(math.hypot(tx - cx, ty - cy), 1e-6)
                gx, gy = tx + over * (tx - cx), ty + over * (ty - cy)
                d = self._reach_duration(*here, gx, gy, self._duration[i])
                self._move_to(t0, gx, gy, d)
                self._move_to(t0 + d, tx, ty, CORRECTION_TIME)
                self._reflex = True
            else:
                if self._careful[i]:
                    # a careful reach ends just at the wall (touching it gently), then the subject pushes on
                    nx, ny = self.normals[target]
                    wx, wy = self.wall_points[target]
                    gx, gy = wx + APPROACH_DEPTH * nx, wy + APPROACH_DEPTH * ny
                else:
                    gx, gy = tx, ty  # a reach straight at the target that hits the wall
                d = self._reach_duration(*here, gx, gy, self._duration[i])
                self._move_to(t0, gx, gy, d)
                self._target_xy = (tx, ty)
                self._waiting_contact = True
                self._push_time = PUSH_TIME * self.params.reach_time * self._duration[i] * self.params.push_build
                self._hes = self._hesitation[i]
                self._probe_pending, self._may_abort = self._probe[i], self._abort[i]
        elif phase in (ph["RETURN"], ph["CENTRE"]):
            cx, cy = self.centre
            self._move_to(
                t + self._reaction[i],
                cx,
                cy,
                self._reach_duration(*here, cx, cy, self._duration[i] * self.params.return_time),
            )
        # DONE / anything else: stay where the plan is

    def _plan(self, k: int, t: float, state) -> tuple[float, float]:
        flow = self.flow
        key = (flow.phase, flow.element)
        if key != self._key:
            here = self._current(t)
            self._key = key
            self._on_phase(t, key[0], key[1], here, tip_xy(state))
            target = key[1]
            self.intent = (
                1
                if (
                    key[0] in (self.phases["REACH"], self.phases["HOLD"])
                    and 0 <= target < len(self.helpful)
                    and not self.helpful[target]
                )
                else -1
            )
        if self.pushing and not self._settled:  # pushing through a wall: on the centre yet?
            tx, ty = self.targets[self._key[1]]
            px, py = tip_xy(state)
            if math.hypot(tx - px, ty - py) <= AIM_TOL:
                self._settle(t, (tx, ty), (px, py))
        if t >= self._slip_at:  # still out of the hold tolerance: push SLIP_STEP deeper
            self._slip_at = math.inf
            tx, ty = self.targets[self._key[1]]
            px, py = tip_xy(state)
            here = self._current(t)
            dist = math.hypot(tx - px, ty - py)
            step = min(SLIP_STEP, dist) * (1.0 + self.task.K / HAND_STIFFNESS) / max(dist, 1e-9)
            self._replan(t, *here)
            self._move_to(t, here[0] + step * (tx - px), here[1] + step * (ty - py), CORRECTION_TIME)
        if self._reflex:
            fx, fy = force_xy(state)
            if fx != 0.0 or fy != 0.0:  # touched the helpful wall: correct back after a reflex
                self._reflex = False
                self._on_helpful_wall(t, self._reflex_t[self._i], self._lean[self._i])
        if t >= self._drift_at:  # holding: the hand creeps toward the helpful wall
            self._drift_at = INF
            self._start_drift(t)
        if self._drift_watch:
            fx, fy = force_xy(state)
            if fx != 0.0 or fy != 0.0:
                self._drift_watch = False
                self._on_helpful_wall(t, self._drift_t[self._i], False)
        if t >= self._wait_at:  # backed off: the next touch of the wall counts again
            self._wait_at = INF
            self._waiting_contact = True
        self._push_events(t)
        if self._waiting_contact:
            fx, fy = force_xy(state)
            if fx != 0.0 or fy != 0.0:  # the wall is felt: stop, hesitate, push through
                self._waiting_contact = False
                react = self._contact_t[self._i]
                stop_t = t + react
                sx, sy = self._current(stop_t)
                tx, ty = self._target_xy
                self._replan(t, *self._current(t))
                self._move_to(t, sx, sy, react)
                if self._probe_pending:  # a probing touch: back off, then a gentle approach
                    self._probe_pending = False
                    self._back_off(stop_t, self._hes)
                else:
                    self._move_to(stop_t + self._hes, tx, ty, self._push_time)
                    self._push_at = stop_t + self._hes
                    self._push_end = self._push_at + self._push_time
        elif t >= self._push_at:
            self._push_at = math.inf
            self.pushing = True
            i = self._i
            if self._pause[i]:
                self._pause_start = t + self._pause_at[i] * self._push_time
            if self._may_abort:
                self._may_abort = False
                self._abort_t = t + self._abort_at[i] * self._push_time
        px, py = self._current(t)
        if self._holding:
            if k >= len(self.jitter):
                k = len(self.jitter) - 1
            px += float(self.jitter[k, 0]) - self._j0[0]
            py += float(self.jitter[k, 1]) - self._j0[1]
        return px, py

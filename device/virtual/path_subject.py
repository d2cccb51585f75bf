"""Path-following virtual subject (thesis §2.2.3.2): a HandInput that tracks the path and detours obstacles.

The whole intended tip trajectory is precomputed per trial in numpy (1 kHz table):
- progress along the arc length at the subject's speed, slower near obstacles, from rest at the chosen
  start end, a little past the opposite end (so the flow sees the end reached);
- lateral offset = Ornstein–Uhlenbeck wander (fraction of a mm → occasional accidental tube exits:
  unintentional, short, weak) + at each obstacle a detour bump of height R_o + clearance on the subject's
  chosen side, cos² in arc length over ±detour_width·R_o (intentional; the tip is pushed against the
  guidance force by the visual correction of motion.CorrectingHand, whose force rises over ~τ_c up to the
  subject's comfortable pushing force, then falls as the plan returns to the path);
- tremor on the hand.
`intent` is +1 where the planned detour is more than INTENT_FRACTION·r off the path (the subject means to
leave the tube), −1 elsewhere.

Human mechanisms (off in the `easy` preset):
- corner-cutting at speed: the plan follows the path averaged over the arc window speed × `corner_preview`
  (a centred moving average: on a bend of radius ρ it runs ≈ w²/(24ρ) inside the bend), so on curves the tip
  slides along the inner tube wall (long, weak, unintentional contacts, longer at speed);
- overshoot after a detour: on the way back the plan swings through the path to the far side by
  `detour_overshoot` × the detour height (a half sine over the next detour half-length; unintentional).
"""

from __future__ import annotations

from functools import cached_property

import numpy as np
from scipy.integrate import cumulative_trapezoid
from scipy.ndimage import uniform_filter1d

from device.contract import T
from device.virtual.motion import CorrectingHand, ou_noise, tremor
from device.virtual.params import SubjectParams

START_PAUSE = 0.3  # s, still at the start before moving
END_OVERRUN = 0.003  # m, the plan continues this far past the end point
END_HOLD = 1.0  # s, still at the end afterwards (the flow normally ends the trial before)
RAMP = 0.004  # m of arc over which the speed ramps up from 25 %
INTENT_FRACTION = 0.5  # the subject means to leave the tube once the planned detour exceeds this × r
CUT_STEP = 1e-4  # m, arc step of the averaged (corner-cutting) path


class PathSubject(CorrectingHand):
    """HandInput for a PathTask.  `forward` True: from the path's first point to its last.

    The whole plan (speed profile, lateral drift, detours around the obstacles) is drawn at construction;
    the hand then follows it through the CorrectingHand law, pushing (intent +1) inside planned detours.

    Parameters
    ----------
    task : PathTask
        The task (path, arc lengths, obstacles in m).
    params : SubjectParams
        The person.
    rng : numpy.random.Generator
        The trial's stream (direction, sides, drift, tremor).
    push_force : float
        Comfortable push force against the guidance (N).
    events : numpy.random.Generator, optional
        The trial's per-event stream; accepted for a signature common with TargetSubject, not used.
    """

    def __init__(
        self,
        task,
        params: SubjectParams,
        rng: np.random.Generator,
        push_force: float,
        events: np.random.Generator | None = None,
    ):
        self.task = task
        self.params = params
        self.forward = bool(rng.random() < params.forward_bias)
        pts = np.asarray(task.path.points, dtype=float)
        s_pts = np.asarray(task.arclength, dtype=float)
        s_obs = np.asarray(task.obstacle_arclength, dtype=float)
        L = float(task.length)
        if not self.forward:
            pts, s_pts, s_obs = pts[::-1], L - s_pts[::-1], np.sort(L - s_obs)
        sides = np.where(rng.random(len(s_obs)) < params.left_bias, 1.0, -1.0)
        R_o = float(task.obstacle_radius)
        half = params.detour_width * R_o
        self.detours = [(float(s), float(side), half) for s, side in zip(s_obs, sides)]

        # arc-length grid → speed profile → time of each arc position → arc position at each servo tick
        s = np.arange(0.0, L + END_OVERRUN, 2e-5)
        slow = np.zeros_like(s)
        for sk, _, h in self.detours:
            u = np.clip(np.abs(s - sk) / (1.3 * h), 0.0, 1.0)
            slow = np.maximum(slow, np.cos(0.5 * np.pi * u) ** 2)
        v = params.speed * (1.0 - (1.0 - params.detour_speed) * slow)
        v *= 0.25 + 0.75 * np.clip(s / RAMP, 0.0, 1.0)
        t_of_s = cumulative_trapezoid(1.0 / v, s, initial=0.0)
        n_move = int(np.ceil(t_of_s[-1] / T))
        n_start, n_end = int(START_PAUSE / T), int(END_HOLD / T)
        n = n_start + n_move + n_end
        t = np.arange(n) * T
        arc = np.interp(t - START_PAUSE, t_of_s, s)  # clamps to 0 before, s_end after

        if params.corner_preview > 0.0:
            base, tangent = _cut_corners(pts, s_pts, arc, params.speed * params.corner_preview)
        else:
            base, tangent = _along(pts, s_pts, arc)
        normal = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)  # left of the direction of travel
        lateral = ou_noise(rng, n, params.drift_sigma, params.drift_tau, dims=1)[:, 0]
        lateral[:n_start] = lateral[n_start]  # still at the start
        in_detour = np.zeros(n, dtype=bool)
        amp = R_o + params.detour_clearance
        r = float(task.tube_radius)
        for sk, side, h in self.detours:
            u = (arc - sk) / h
            w = np.abs(u) < 1.0
            bump = amp * np.cos(0.5 * np.pi * u[w]) ** 2
            lateral[w] += side * bump
            in_detour[np.flatnonzero(w)[bump > INTENT_FRACTION * r]] = True
            if params.detour_overshoot > 0.0:  # the swing through to the far side on the way back
                after = (u >= 1.0) & (u < 2.0)
                lateral[after] -= side * params.detour_overshoot * amp * np.sin(np.pi * (u[after] - 1.0))
        plan = base + lateral[:, None] * normal
        self.plan = plan
        self.in_detour = in_detour
        self.duration = n * T
        self._len = n
        self.start_point = (float(pts[0, 0]), float(pts[0, 1]))
        self.end_point = (float(pts[-1, 0]), float(pts[-1, 1]))
        super().__init__(
            tremor(rng, n, params.tremor_amp, params.tremor_freq),
            params.correction_tau,
            push_force=push_force,
            effort_stiffness=params.effort_stiffness,
        )

    @cached_property
    def _px(self) -> list:
        """The plan as lists for the per-sample Python path (made on first use; the compiled step takes
        `plan` and `in_detour` as they are)."""
        return self.plan[:, 0].tolist()

    @cached_property
    def _py(self) -> list:
        return self.plan[:, 1].tolist()

    @cached_property
    def _push(self) -> list:
        return self.in_detour.tolist()

    def _plan(self, k: int, t: float, state) -> tuple[float, float]:
        if k >= self._len:
            k = self._len - 1
        push = self._push[k]
        self.pushing = push
        self.intent = 1 if push else -1
        return self._px[k], self._py[k]


def _along(pts: np.ndarray, s_pts: np.ndarray, arc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points and unit tangents of the dense path at arc positions (linear interpolation; past the end the
    path continues straight along the last tangent)."""
    d = np.diff(pts, axis=0)
    seg_len = np.hypot(d[:, 0], d[:, 1])
    tang = d / np.maximum(seg_len, 1e-15)[:, None]
    i = np.clip(np.searchsorted(s_pts, arc, side="right") - 1, 0, len(pts) - 2)
    frac = (arc - s_pts[i])[:, None]
    return pts[i] + tang[i] * frac, tang[i]


def _cut_corners(pts: np.ndarray, s_pts: np.ndarray, arc: np.ndarray, window: float) -> tuple[np.ndarray, np.ndarray]:
    """Points and unit tangents of the path averaged over `window` m of arc (centred moving average,
    scipy.ndimage.uniform_filter1d; straight continuation past the ends), at arc positions `arc`."""
    half = 0.5 * window
    grid = np.arange(-half - CUT_STEP, float(s_pts[-1]) + half + 2 * CUT_STEP, CUT_STEP)
    p, _ = _along(pts, s_pts, grid)
    size = max(1, int(round(window / CUT_STEP)) | 1)
    smooth = uniform_filter1d(p, size=size, axis=0, mode="nearest")
    d = np.gradient(smooth, axis=0)
    tang = d / np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-15)[:, None]
    x = np.interp(arc, grid, smooth[:, 0]), np.interp(arc, grid, smooth[:, 1])
    tx, ty = np.interp(arc, grid, tang[:, 0]), np.interp(arc, grid, tang[:, 1])
    norm = np.maximum(np.hypot(tx, ty), 1e-15)
    return np.stack(x, axis=1), np.stack([tx / norm, ty / norm], axis=1)

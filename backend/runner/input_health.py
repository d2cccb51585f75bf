"""Input health of a mouse trial, in the servo process: the hand target the loop may trust, and the
trial's input-quality record.

`GuardedHand` wraps the hand input the pointer feeds (servo_child.SharedHand: latest sample and its
sequence number `seq`) and is what the ServoLoop reads, once per 1 kHz step:
  * a *distinct update* is a new sequence number (the page sends its position at ≥ 50 Hz even when the
    mouse rests, frontend/static/subject.js), counted per second of trial time;
  * **hold**: when no update has arrived for longer than `gap_s` (default 0.1 s, ACLAB_INPUT_GAP_S) the
    hand target stays where it is — an event "hold" (start, duration) is recorded when input resumes;
  * **bounded speed**: the hand target never moves faster than `v_max` (default 0.5 m/s,
    ACLAB_HAND_SPEED_MAX): it steps at most v_max·dt toward the latest sample.  So after a gap, a pointer
    that jumped 80 mm arrives in 160 ms along a straight line instead of in one sample (the hand–stylus
    spring would otherwise pull with K_h·0.08 m = 32 N).  An episode of limiting that had to cover
    ≥ JUMP_M is a "rate_limit" event (start, distance, duration).
`record()` (at the end of the trial) is the quality record stored with the trial (trials.quality):
distinct updates/s median and 5th percentile over the trial's whole seconds, longest gap, holds and
rate-limited jumps with their events, the loop's misses and max lag, and the flags (FLAG_RULES) that keep
the trial out of new datasets unless the operator includes it.  Plain floats only on the servo path.
"""

from __future__ import annotations

import math

JUMP_M = 0.005  # a limited episode covering ≥ 5 mm is a rate-limited jump (event + flag)
MIN_RATE_HZ = 20.0  # p5 of distinct updates/s below this: flag "low_rate"
LOOP_LAG_FLAG_S = 0.05  # a servo step ≥ 50 ms late: flag "loop_lag"
MAX_EVENTS = 200  # events kept per trial (counts stay exact beyond)
FLAG_RULES = {
    "input_gap": "no pointer update for longer than the gap: the hand target was held",
    "jump": "the pointer jumped ≥ 5 mm: the hand target was moved there at the bounded speed",
    "low_rate": f"5th percentile of distinct pointer updates below {MIN_RATE_HZ:.0f} per second",
    "loop_lag": f"a servo step started ≥ {1e3 * LOOP_LAG_FLAG_S:.0f} ms late",
    "reconnect": "the subject's page reconnected during the trial",
    "samples_lost": 'samples recorded by the loop never reached the store (quality record "store" says why)',
    "samples_pending": "samples wait in the station's spill file for the store (replayed when it answers)",
}
FLAG_LABELS = {  # the flags in plain words (the pages' lists and tables)
    "input_gap": "input paused",
    "jump": "pointer jumped",
    "low_rate": "few input updates",
    "loop_lag": "servo loop late",
    "reconnect": "page reconnected",
    "samples_lost": "samples lost",
    "samples_pending": "samples not yet stored",
}


def percentile(values: list[float], q: float) -> float:
    """Linear-interpolation percentile (numpy's default method) of a short list; NaN if empty."""
    if not values:
        return math.nan
    v = sorted(values)
    pos = (len(v) - 1) * q / 100.0
    lo = int(pos)
    hi = min(lo + 1, len(v) - 1)
    return v[lo] + (v[hi] - v[lo]) * (pos - lo)


class GuardedHand:
    """HandInput: the inner hand's latest sample, held through gaps and approached at ≤ v_max."""

    def __init__(
        self, inner, gap_s: float = 0.1, v_max: float = 0.5, dt: float = 1e-3, start: tuple[float, float] | None = None
    ):
        if not (gap_s > 0 and v_max > 0 and dt > 0):
            raise ValueError("gap_s, v_max, dt: must be > 0")
        self.inner, self.gap_s, self.v_max, self.dt = inner, float(gap_s), float(v_max), float(dt)
        self.step_max = self.v_max * self.dt
        self.tx, self.ty = start if start is not None else (math.nan, math.nan)
        self._seq = getattr(inner, "seq", None)
        self._last_t = 0.0  # trial time of the latest distinct update (the start counts as one)
        self.holding = False
        self._limit_t0 = -1.0  # start of the current limited episode (-1: none)
        self._limit_d = 0.0  # largest distance left to cover in it
        self.updates = 0
        self.longest_gap = 0.0
        self.holds = 0
        self.jumps = 0
        self.events: list[dict] = []
        self._second = 0
        self._count = 0
        self.per_second: list[int] = []  # distinct updates in each whole second of the trial

    def hand(self, t: float, state) -> tuple[float, float, int]:
        x, y, intent = self.inner.hand(t, state)
        sec = int(t)
        while sec > self._second:  # close the finished second(s)
            self.per_second.append(self._count)
            self._count = 0
            self._second += 1
        seq = getattr(self.inner, "seq", None)
        if seq != self._seq:  # a distinct update
            self._seq = seq
            gap = t - self._last_t
            if gap > self.longest_gap:
                self.longest_gap = gap
            if self.holding:
                self.holding = False
                self._event(
                    {
                        "kind": "hold",
                        "t": round(self._last_t + self.gap_s, 4),
                        "duration": round(t - self._last_t - self.gap_s, 4),
                    }
                )
            self._last_t = t
            self.updates += 1
            self._count += 1
        elif not self.holding and t - self._last_t > self.gap_s:
            self.holding = True
            self.holds += 1
        if self.tx != self.tx:  # first sample (NaN start): take it as it is
            self.tx, self.ty = x, y
            return x, y, intent
        if self.holding or not (x == x and y == y):
            return self.tx, self.ty, intent
        dx, dy = x - self.tx, y - self.ty
        d = math.sqrt(dx * dx + dy * dy)
        if d > self.step_max:
            if self._limit_t0 < 0:
                self._limit_t0, self._limit_d = t, d
            elif d > self._limit_d:
                self._limit_d = d
            k = self.step_max / d
            self.tx += dx * k
            self.ty += dy * k
        else:
            if self._limit_t0 >= 0:
                self._end_limit(t)
            self.tx, self.ty = x, y
        return self.tx, self.ty, intent

    def _end_limit(self, t: float) -> None:
        if self._limit_d >= JUMP_M:
            self.jumps += 1
            self._event(
                {
                    "kind": "rate_limit",
                    "t": round(self._limit_t0, 4),
                    "distance": round(self._limit_d, 5),
                    "duration": round(t - self._limit_t0, 4),
                }
            )
        self._limit_t0, self._limit_d = -1.0, 0.0

    def _event(self, ev: dict) -> None:
        if len(self.events) < MAX_EVENTS:
            self.events.append(ev)

    def rates(self, t: float) -> tuple[float, float]:
        """(median, p5) of distinct updates/s over the whole seconds so far (over the partial first
        second while the trial is shorter than one)."""
        if not self.per_second:
            rate = self._count / max(t - self._second, 1e-3)
            return rate, rate
        return percentile(self.per_second, 50), percentile(self.per_second, 5)

    def live(self, t: float) -> tuple[float, float, float, float, float]:
        """(median Hz, p5 Hz, longest gap s — the running one included —, holds, jumps) for publication."""
        med, p5 = self.rates(t)
        gap = max(self.longest_gap, t - self._last_t)
        return med, p5, gap, float(self.holds), float(self.jumps)

    def record(self, t_end: float, loop: dict | None = None, reconnects: int = 0) -> dict:
        """The quality record of the finished trial (JSON-ready)."""
        if self._limit_t0 >= 0:
            self._end_limit(t_end)
        if self.holding:
            self.holding = False
            self._event(
                {
                    "kind": "hold",
                    "t": round(self._last_t + self.gap_s, 4),
                    "duration": round(t_end - self._last_t - self.gap_s, 4),
                    "open": True,
                }
            )
        self.longest_gap = max(self.longest_gap, t_end - self._last_t)
        med, p5 = self.rates(t_end)
        loop = {
            k: (float(v) if isinstance(v, (int, float)) and v is not None else None)
            for k, v in (loop or {}).items()
            if k in ("samples", "misses", "lag_max", "lag_p99")
        }
        rec = {
            "input": {
                "updates": self.updates,
                "rate_median_hz": _num(med),
                "rate_p5_hz": _num(p5),
                "longest_gap_s": round(self.longest_gap, 4),
                "holds": self.holds,
                "jumps": self.jumps,
            },
            "loop": loop,
            "reconnects": int(reconnects),
            "events": self.events,
            "settings": {"gap_s": self.gap_s, "v_max": self.v_max},
        }
        rec["flags"] = flags_of(rec)
        return rec


def flags_of(rec: dict) -> list[str]:
    """The flags a quality record carries (names of FLAG_RULES)."""
    inp, loop = rec.get("input") or {}, rec.get("loop") or {}
    out = []
    if inp.get("holds", 0) > 0:
        out.append("input_gap")
    if inp.get("jumps", 0) > 0:
        out.append("jump")
    p5 = inp.get("rate_p5_hz")
    if p5 is not None and p5 < MIN_RATE_HZ:
        out.append("low_rate")
    if (loop.get("lag_max") or 0.0) >= LOOP_LAG_FLAG_S:
        out.append("loop_lag")
    if rec.get("reconnects", 0) > 0:
        out.append("reconnect")
    store = rec.get("store") or {}
    if store.get("lost_samples", 0) > 0:
        out.append("samples_lost")
    if store.get("pending_samples", 0) > 0:
        out.append("samples_pending")
    return out


def _num(v: float) -> float | None:
    return round(v, 3) if isinstance(v, float) and math.isfinite(v) else None

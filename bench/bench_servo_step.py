"""Servo-step cost in fast mode: the full ServoLoop.step (encoders → FK + J → FOAW → hand → task flow →
closest point on the task's dense path + guidance force → boundary spring → J^T F → saturation → aba +
semi-implicit Euler → recording), per-step median and p99 (µs), × real time, and a breakdown: each
component timed on the same inputs in the same run.  Beside it, in the same run on the same hand input,
the compiled fast step (device/fast: the whole step in one numba kernel over a chunk of samples):
µs per step (CPU time of this thread), × real time (goal ≥ 500× per core, ≤ 2 µs per step), the ratio
to the Python step, the kernel's start-up (loading the cached compiled code) and the largest difference
between the two steps' samples (they must agree to 1e-9).
Run: .venv/bin/python bench/bench_servo_step.py [--steps N]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from bench.header import header  # noqa: E402
from device.constraints import GuidanceConstraint  # noqa: E402
from device.default_protocol import DEFAULT_PROTOCOL  # noqa: E402
from device.foaw import FOAW  # noqa: E402
from device.loop import ServoLoop  # noqa: E402
from device.omni import SimulatedOmni  # noqa: E402
from device.recorder import COL, Recorder  # noqa: E402
from device.task_flow import PathFlow  # noqa: E402
from device.tasks import DEFAULT_WORKSPACE, PathTaskSpec, build_task  # noqa: E402

perf_ns = time.perf_counter_ns


class WeavingHand:
    """Hand along the path at 20 mm/s, weaving ±6 mm across it at 0.5 Hz (leaves the tube regularly)."""

    def __init__(self, path: np.ndarray, n: int):
        seg = np.hypot(*np.diff(path, axis=0).T)
        s = np.concatenate([[0.0], np.cumsum(seg)])
        t = np.arange(n) * 1e-3
        si = np.minimum(0.02 * t, s[-1])
        x, y = np.interp(si, s, path[:, 0]), np.interp(si, s, path[:, 1])
        tx, ty = np.gradient(x), np.gradient(y)
        norm = np.maximum(np.hypot(tx, ty), 1e-12)
        off = 0.006 * np.sin(2 * np.pi * 0.5 * t)
        self.x = (x - ty / norm * off).tolist()
        self.y = (y + tx / norm * off).tolist()

    def hand(self, t, state):
        k = int(t * 1000.0 + 0.5)
        return self.x[k], self.y[k], -1


def time_calls(fn, args_list) -> np.ndarray:
    out = np.empty(len(args_list))
    for i, a in enumerate(args_list):
        t0 = perf_ns()
        fn(*a)
        out[i] = perf_ns() - t0
    return out / 1e3


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=20000)
    n = ap.parse_args().steps
    print(header())
    warm = 2000
    spec = next(s for s in DEFAULT_PROTOCOL if isinstance(s, PathTaskSpec))
    task = build_task(spec, DEFAULT_WORKSPACE)
    pts = task.path.points
    dev = SimulatedOmni()
    dev.place_tip(float(pts[0, 0]), float(pts[0, 1]), DEFAULT_WORKSPACE.z_plane)
    constraint = GuidanceConstraint(task.path, task.tube_radius, task.K, task.D)
    flow = PathFlow(task, start_end=0, end_tol=1e-12)  # the bench runs on past the path's end
    hand = WeavingHand(pts, 2 * n + warm + 10)
    q_start = tuple(dev.q)
    loop = ServoLoop(dev, constraint, Recorder(), hand, DEFAULT_WORKSPACE, flow=flow)
    for _ in range(warm):
        loop.step()
    step_us = np.empty(n)
    for i in range(n):
        t0 = perf_ns()
        loop.step()
        step_us[i] = perf_ns() - t0
    step_us /= 1e3
    rec = loop.recorder.to_array()[warm:]
    outside = float(np.mean(rec[:, COL["penetration"]] > 0))
    sat = float(np.mean(rec[:, COL["saturated"]]))

    # ---- breakdown: every component on the inputs the run produced ----------------------------------
    k = min(n, 5000)
    xs, ys, zs = (rec[:k, COL[c]].tolist() for c in ("x", "y", "z"))
    vxs, vys = rec[:k, COL["vx"]].tolist(), rec[:k, COL["vy"]].tolist()
    ts = rec[:k, COL["t_sim"]].tolist()
    probe = SimulatedOmni()

    def fk_jacobian():
        probe._stamp = -1  # invalidate the per-state cache: a fresh encoder read + FK + J
        probe.sample()

    def read_and_advance(tau):
        fk_jacobian()
        probe.command_torques(tau)
        probe.advance(1e-3)

    probe.set_hand(0.01, -0.01, 0.0)
    foaw = FOAW()
    foaw.reset((xs[0], ys[0], zs[0]))
    rec2 = Recorder()
    row = tuple(rec[0].tolist())
    flow2 = PathFlow(task, start_end=0)
    parts = {
        "encoders + FK + Jacobian (pinocchio)": time_calls(fk_jacobian, [()] * k),
        "FOAW velocity (3 axes)": time_calls(foaw.update, [((a, b, c),) for a, b, c in zip(xs, ys, zs)]),
        "hand input": time_calls(hand.hand, [(t, loop.state) for t in ts]),
        "task flow": time_calls(flow2.update, list(zip(ts, xs, ys))),
        "closest point + guidance force": time_calls(constraint.force, list(zip(xs, ys, vxs, vys))),
        "  of which closest point": time_calls(task.path.closest, list(zip(xs, ys))),
        "torques + aba + Euler (advance)": time_calls(read_and_advance, [((0.01, -0.02, 0.005),)] * k),
        "recorder append": time_calls(rec2.append, [(row,)] * k),
    }
    # advance alone = (read + advance) − read, medians
    parts["torques + aba + Euler (advance)"] = parts["torques + aba + Euler (advance)"] - float(
        np.median(parts["encoders + FK + Jacobian (pinocchio)"])
    )
    # batch figures: wall clock and this thread's CPU time over the same number of steps
    w0, c0 = time.perf_counter(), time.thread_time()
    for _ in range(n):
        loop.step()
    wall_us, cpu_us = (time.perf_counter() - w0) / n * 1e6, (time.thread_time() - c0) / n * 1e6
    med = float(np.median(step_us))
    print(
        f"servo step, fast mode: {n} steps on the default protocol's first path task "
        f"(dense path M = {len(pts)} points, tube r = {task.tube_radius * 1e3:.1f} mm, "
        f"K = {task.K:.0f} N/m); tip outside the tube {outside:.0%} of samples, saturated {sat:.0%}"
    )
    print(
        f"  full step  median {med:6.2f} µs   p99 {np.percentile(step_us, 99):6.2f} µs   mean {step_us.mean():6.2f} µs"
    )
    print(f"  batch of {n} steps: {wall_us:6.2f} µs/step wall clock, {cpu_us:6.2f} µs/step CPU (this thread)")
    print(
        f"  × real time: {1000.0 / cpu_us:6.1f}× per core (CPU time), {1000.0 / wall_us:6.1f}× wall clock, "
        f"{1000.0 / med:6.1f}× at the median step   (goal ≥ 60×, ≤ 16.7 µs/step)"
    )
    # ---- the compiled fast step on the same task and hand input -----------------------------------
    from device.fast.runner import FastLoop, HandPlan

    def fast_loop():
        d = SimulatedOmni()
        d.reset(q_start)
        return FastLoop(
            d,
            GuidanceConstraint(task.path, task.tube_radius, task.K, task.D),
            PathFlow(task, start_end=0, end_tol=1e-12),
            HandPlan.replay(hand.x, hand.y, -np.ones(len(hand.x))),
            DEFAULT_WORKSPACE,
        )

    s0 = time.perf_counter()
    fl = fast_loop()
    fl.run_chunk(np.empty((1, rec.shape[1])))  # first call: loads the cached compiled kernel
    startup = time.perf_counter() - s0
    fl = fast_loop()
    out = np.empty((2 * n + warm, rec.shape[1]))
    c0 = time.thread_time()
    got = fl.run_chunk(out)
    fast_us = (time.thread_time() - c0) / got * 1e6
    ref_all = loop.recorder.to_array()
    cols = [i for i in range(ref_all.shape[1]) if i != COL["t_cpu"]]
    diff = float(np.nanmax(np.abs(out[:got][:, cols] - ref_all[:got][:, cols])))
    print(
        f"  compiled fast step (device/fast): {got} steps in one kernel call: {fast_us:6.3f} µs/step CPU "
        f"(this thread) = {1000.0 / fast_us:7.1f}× real time per core (goal ≥ 500×, ≤ 2 µs/step); "
        f"{cpu_us / fast_us:5.1f}× faster than the Python step; start-up (cached kernel load) "
        f"{startup * 1e3:6.1f} ms; max |fast − Python| over the samples {diff:.1e} (must be ≤ 1e-9)"
    )
    print("  breakdown (median µs per call, same inputs, same run):")
    total = 0.0
    for name, us in parts.items():
        m = float(np.median(us))
        if not name.startswith("  "):
            total += m
        print(f"    {name:<40s} {m:6.2f}")
    print(f"    {'loop glue (clamp, boundary, J^T F, saturation, state)':<40s} {med - total:6.2f}  (= full − parts)")


if __name__ == "__main__":
    main()

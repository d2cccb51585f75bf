"""Whole cohorts of virtual subjects through the real servo loop (SimulatedOmni + constraint + recorder +
task flow, device/loop_runners.py `run_fast`), faster than real time and reproducible bit for bit from a seed.

The unit of work is one trial (subject i, task j): `simulate_trial` rebuilds everything it needs from plain
picklable values (subject parameters, the task spec — a frozen pydantic dataclass — cohort seed, indices), so any
`concurrent.futures.Executor` (ProcessPoolExecutor by default; Dask distributed / Ray executors expose the
same `submit`) can run it; `simulate_cohort` submits all units and yields the results in (subject, task)
order whatever the completion order.
"""

from __future__ import annotations

import copy
import os
import time
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Executor, ProcessPoolExecutor
from functools import lru_cache
from typing import Any

import numpy as np

from device import task_flow as _flows
from device.adaptation import Assist, compiles
from device.constraints import GuidanceConstraint, RegionalConstraint
from device.contract import COL, FS, T
from device.default_protocol import DEFAULT_PROTOCOL
from device.loop import ServoLoop
from device.loop_runners import run_fast
from device.omni import SimulatedOmni
from device.recorder import Recorder
from device.tasks import PathTask, TaskSpec, build_task, spec_kind, spec_to_dict
from device.virtual.motion import CorrectingHand
from device.virtual.params import (
    DEFAULT_PRESET,
    POPULATION_VERSION,
    Population,
    SubjectParams,
    draw_subjects,
    event_seed,
    trial_seed,
)
from device.virtual.params import population as preset_population
from device.virtual.path_subject import PathSubject
from device.virtual.practice import at_trial
from device.virtual.target_subject import TargetSubject
from device.workspace import DEFAULT_WORKSPACE, Workspace

TARGET_TIME_PER_TARGET = 20.0  # s, cap on a target-reaching trial per target (a stuck flow ends "incomplete")
PATH_EXTRA_TIME = 10.0  # s, cap beyond the subject's planned path duration
# Either cap is further limited by `max_trial_s` (the service passes ACLAB_MAX_TRIAL_S, the same cap as for
# live trials); a trial stopped by it ends incomplete with meta["end_reason"] "max trial length (… s)".


PHASES = {name: getattr(_flows, name) for name in ("START", "FOLLOW", "CENTRE", "REACH", "HOLD", "RETURN", "DONE")}


def _default_protocol() -> list:
    return list(DEFAULT_PROTOCOL)


_pristine_task = lru_cache(maxsize=64)(build_task)  # specs and workspaces are frozen (hashable) values


def task_for(spec: TaskSpec, ws: Workspace):
    """`build_task(spec, ws)`, built once per process for each (spec, workspace) and handed out as a deep copy
    (a cohort runs every task once per subject; building a path task's index costs ~5 ms, copying it ~0.1 ms).
    The copy is of a never-used task, so each trial starts from exactly what a fresh build gives."""
    return copy.deepcopy(_pristine_task(spec, ws))


def simulate_trial(
    subject: SubjectParams | dict,
    spec,
    cohort_seed: int,
    task_index: int,
    *,
    workspace: Workspace | dict | None = None,
    engine: str = "fast",
    max_trial_s: float | None = None,
    assist: Assist | None = None,
) -> tuple[np.ndarray, dict]:
    """Simulate one trial of one virtual subject.

    engine "fast": trials run in the compiled kernel (device/fast; target trials with the subject's reactions
    in Python at the kernel's stops, device/virtual/target_compiled.py), the same samples as the reference to
    1e-9; an adaptive `assist` (device/adaptation.py CompiledAssist, e.g. models.replay AdaptiveAssist) has
    its policy in the kernel and its recogniser fed between kernel calls (device/fast/assisted.py); any
    other assist keeps the Python loop.  engine "reference": everything through device/loop.py ServoLoop.

    Parameters
    ----------
    subject : SubjectParams or dict
        The subject (a dict as from `SubjectParams.to_dict`).
    spec : PathTaskSpec or TargetTaskSpec
        The task spec.
    cohort_seed : int
        Cohort seed (with the subject and task index it seeds the trial's draws).
    task_index : int
        Index of the task in the protocol (also the trial's place in the session: practice and fatigue, `at_trial`).
    workspace : Workspace or dict or None, optional
        Default DEFAULT_WORKSPACE.
    engine : str, optional
        "fast" (default) or "reference".
    max_trial_s : float or None, optional
        Longest simulated time (s, > 0); None: the per-kind caps above only.
    assist : Assist or None, optional
        Adaptive-constraint hook of the servo loop (device/adaptation.py); compiled with engine "fast" when
        `device.fast.assisted.compiles(assist)`, else in the Python loop.

    Returns
    -------
    samples : numpy.ndarray
        Shape (N, len(CHANNELS)).
    meta : dict
        Trial metadata (subject, task spec, seed, completed, n_samples, duration in s, wall/cpu time, engine, …;
        "params_at_trial" when practice or fatigue changed the person, `at_trial`).

    Raises
    ------
    ValueError
        For an unknown engine or max_trial_s ≤ 0.
    """
    if engine not in ("fast", "reference"):
        raise ValueError(f"engine: must be 'fast' or 'reference', got {engine!r}")
    if isinstance(subject, dict):
        subject = SubjectParams.from_dict(subject)
    person = at_trial(subject, task_index)  # practice and fatigue (preset `learning`); else `subject` itself
    ws = Workspace.from_dict(workspace) if isinstance(workspace, dict) else (workspace or DEFAULT_WORKSPACE)
    kind = spec_kind(spec)
    task = task_for(spec, ws)
    rng = np.random.default_rng(trial_seed(cohort_seed, subject.index, task_index))
    events = np.random.default_rng(event_seed(cohort_seed, subject.index, task_index))
    device = SimulatedOmni()
    recorder = Recorder()
    z = ws.z_plane
    constraint: GuidanceConstraint | RegionalConstraint
    flow: _flows.PathFlow | _flows.TargetFlow
    hand: PathSubject | TargetSubject
    if isinstance(task, PathTask):
        constraint = GuidanceConstraint(task.path, task.tube_radius, task.K, task.D)
        hand = PathSubject(task, person, rng, person.path_push_force, events)
        flow = _flows.PathFlow(task, start_end=0 if hand.forward else 1)
        start = hand.start_point
        max_t = _capped(hand.duration + PATH_EXTRA_TIME, max_trial_s)
    else:
        constraint = RegionalConstraint(list(task.walls), task.K, task.D)
        flow = _flows.TargetFlow(task, constraint)
        offset = rng.normal(0.0, 3e-3, 2)
        start = (float(task.centre[0] + offset[0]), float(task.centre[1] + offset[1]))
        planned_t = TARGET_TIME_PER_TARGET * len(task.targets) + 10.0
        hand = TargetSubject(task, person, rng, flow, PHASES, start, planned_t, events)
        max_t = _capped(planned_t, max_trial_s)  # the subject plans as ever; the cap only cuts the trial short
    device.place_tip(start[0], start[1], z)
    # the kernel mirrors CorrectingHand.hand, PathSubject._plan and (between its reactions, which run in
    # Python) TargetSubject._plan: a subclass overriding any of them runs in the Python loop
    compiled = (
        engine == "fast"
        and (assist is None or compiles(assist))
        and type(hand).hand is CorrectingHand.hand
        and type(hand)._plan in (PathSubject._plan, TargetSubject._plan)
    )
    t0, c0 = time.perf_counter(), time.process_time()
    if compiled:
        from device.fast.runner import FastLoop, HandPlan
        from device.virtual.target_compiled import ReactiveTargetLoop

        fast = (
            FastLoop(device, constraint, flow, HandPlan.from_path_subject(hand), ws)
            if isinstance(hand, PathSubject)
            else ReactiveTargetLoop(device, constraint, flow, hand, ws)
        )
        samples = fast.run(int(max_t * FS), assist=assist)
        flow.done = bool(len(samples)) and samples[-1, COL["phase"]] == _flows.DONE
    else:
        loop = ServoLoop(device, constraint, recorder, hand, ws, flow=flow, assist=assist)
        run_fast(loop, until=lambda st: st.done, max_steps=int(max_t * FS))
        samples = recorder.to_array()
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    meta = {
        "source": "virtual",
        "subject": subject.code,
        "subject_index": subject.index,
        "task_index": int(task_index),
        "task_kind": kind,
        "task_spec": spec_to_dict(spec),
        "seed": int(cohort_seed),
        "population_version": POPULATION_VERSION,
        "params": subject.to_dict(),
        "completed": bool(flow.done),
        "n_samples": int(len(samples)),
        "duration": float(len(samples) * T),
        "wall_time": wall,
        "cpu_time": cpu,
        "engine": "compiled" if compiled else "python",
    }
    if person is not subject:  # "params" is the drawn person (what re-runs the trial), this who did it
        meta["params_at_trial"] = person.to_dict()
    if isinstance(hand, PathSubject):
        meta["forward"] = hand.forward
    if not flow.done and max_trial_s is not None and max_t == max_trial_s:
        meta["end_reason"] = f"max trial length ({max_trial_s:g} s)"
    return samples, meta


def _capped(max_t: float, max_trial_s: float | None) -> float:
    if max_trial_s is None:
        return max_t
    if not max_trial_s > 0:
        raise ValueError(f"max_trial_s: must be > 0 s, got {max_trial_s!r}")
    return min(max_t, float(max_trial_s))


def _unit(args: tuple) -> tuple[Any, dict]:
    subject, spec, seed, j, ws, engine, max_trial_s, finish = args
    samples, meta = simulate_trial(subject, spec, seed, j, workspace=ws, engine=engine, max_trial_s=max_trial_s)
    return (samples if finish is None else finish(samples, meta)), meta


def simulate_cohort(
    n_subjects: int,
    seed: int,
    specs: Sequence | None = None,
    executor: Executor | None = None,
    *,
    population: Population | str = DEFAULT_PRESET,
    workspace: Workspace | None = None,
    max_pending: int = 16,
    max_trial_s: float | None = None,
    finish: Callable[[np.ndarray, dict], Any] | None = None,
) -> Iterator[tuple[SubjectParams, object, Any, dict]]:
    """Yield (subject_params, task, samples (N, C), meta) for every subject × spec, in that order.

    Parameters
    ----------
    n_subjects : int
        Subjects to draw.
    seed : int
        Cohort seed.
    specs : sequence of task specs, optional
        The protocol; default DEFAULT_PROTOCOL.
    executor : Executor, optional
        Any concurrent.futures-style executor (`submit(fn, *args) -> future`); default a
        ProcessPoolExecutor with os.cpu_count() workers (created and shut down here).
    population : Population or str, optional
        A preset name of device.virtual.params.PRESETS (default "novice") or a Population.
    workspace : Workspace, optional
        Default DEFAULT_WORKSPACE.
    max_pending : int, optional
        Most trials in flight at once, so memory stays bounded whatever the cohort size; default 16.
    max_trial_s : float or None, optional
        No trial runs longer (simulated time, s).
    finish : callable, optional
        `finish(samples, meta)`, run where the trial ran (a worker process), its result yielded in place of
        the samples: e.g. the store's encoded chunks, so raw samples (264 B per sample) never cross the
        process boundary.  Module-level (picklable).  Default None: the samples.

    Yields
    ------
    tuple
        (SubjectParams, built task, samples (N, C) array or finish's result, meta dict).
    """
    specs = list(specs) if specs is not None else _default_protocol()
    ws = workspace or DEFAULT_WORKSPACE
    preset = population if isinstance(population, str) else None
    if isinstance(population, str):
        population = preset_population(population)
    subjects = draw_subjects(n_subjects, seed, population)
    tasks = [task_for(s, ws) for s in specs]
    units = [
        (subj.to_dict(), specs[j], int(seed), j, ws.to_dict(), "fast", max_trial_s, finish)
        for subj in subjects
        for j in range(len(specs))
    ]
    own = executor is None
    ex = executor or ProcessPoolExecutor(max_workers=os.cpu_count())
    window = max(1, int(max_pending))
    pending: deque = deque()
    try:
        queue = iter(units)
        for u in queue:  # keep at most `window` trials in flight (bounded memory)
            pending.append((u, ex.submit(_unit, u)))
            if len(pending) >= window:
                break
        while pending:
            u, fut = pending.popleft()
            samples, meta = fut.result()
            meta["preset"] = preset
            nxt = next(queue, None)
            if nxt is not None:
                pending.append((nxt, ex.submit(_unit, nxt)))
            yield subjects[u[0]["index"]], tasks[u[3]], samples, meta
    finally:
        for _, fut in pending:
            fut.cancel()
        if own:
            ex.shutdown(wait=True, cancel_futures=True)

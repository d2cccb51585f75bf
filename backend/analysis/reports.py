"""Reports as background jobs: study assembly from the store (datasets, their newest fitted models, their
evaluations — evaluating what is missing), then models.report.write_report into <data dir>/reports/<id>/, and
every file of it into the store (backend/analysis/report_files.py), from where every station serves it.
The whole chain in one call (segments → … → report) is backend/analysis/chain.py."""

from __future__ import annotations

import multiprocessing as mp
import os
import subprocess
from collections.abc import Iterator, Sequence
from concurrent.futures import Executor, ProcessPoolExecutor
from contextlib import contextmanager
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.analysis.datasets import load_dataset
from backend.analysis.datasets_store import load_fitted_model
from backend.analysis.evaluation_store import evaluate_models, latest_evaluation, unpack
from backend.analysis.progress import Progress, no_progress, scaled
from backend.analysis.report_files import store_files
from backend.analysis.training import latest_models, model_info
from backend.analysis_error import AnalysisError
from backend.db.engine import Store
from backend.db.models import Cohort, Report, Trial
from backend.db.samples import read_trial
from device import tasks as T
from models.evaluation import confusion_entries
from models.labels import agreement
from models.registry import DEFAULT_CLASSIFIERS
from models.report import ExampleTrial, ScoreTrace, Study, TaskStudy, headline_table, library_versions, write_report
from models.segments import channel_index, force_modulus, penetration_peaks

DISPLAY_DECIMATION = 10  # example trial traces at 100 Hz in the report (the store keeps 1 kHz)
REPORT_WORKERS = (
    1  # a pool for the bootstraps and the PDF costs more (spawned imports) than the batched bootstrap takes
)
POOL_NICE = 10  # as the training pool's: the server and the servo loop come first


def _pool_init() -> None:
    os.nice(POOL_NICE)
    import models.evaluation.heldout  # noqa: F401  (imported while the job assembles the study)
    import models.report.pdf  # noqa: F401


@contextmanager
def report_pool(workers: int) -> Iterator[Executor | None]:
    """A spawned process pool of `workers` for the report's bootstraps and PDF, or None for 1 (all here)."""
    if workers <= 1:
        yield None
        return
    with ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn"), initializer=_pool_init) as pool:
        yield pool


def _median_segment(segs, label):
    cand = sorted((s for s in segs if s.label == label), key=lambda s: s.n)
    return cand[len(cand) // 2] if cand else None


def example_trial(store: Store, trial_ids: Sequence[int], segments) -> ExampleTrial | None:
    """The trial with the most segments of both classes, its tip trace, |f|(t), segments and geometry."""
    by_trial: dict[int, list] = {}
    for s in segments:
        by_trial.setdefault(s.trial_id, []).append(s)
    if not by_trial:
        return None
    best = max(by_trial, key=lambda t: (len({s.label for s in by_trial[t]}), len(by_trial[t]), -t))
    samples, meta = read_trial(store, best)
    idx, d = channel_index(), DISPLAY_DECIMATION
    geometry: dict = {}
    try:
        kind = meta["task_kind"]
        task = T.build_task(T.parse_spec(kind, meta["task_spec"]))
        geometry = T.task_geometry_dict(task)
    except Exception as exc:  # a trial whose task no longer builds: the trace is still worth showing
        geometry = {"error": f"{type(exc).__name__}: {exc}"}
    segs = sorted(by_trial[best], key=lambda s: s.start)
    return ExampleTrial(
        best,
        samples[::d, idx["t_sim"]].copy(),
        samples[::d, idx["x"]].copy(),
        samples[::d, idx["y"]].copy(),
        force_modulus(samples)[::d].copy(),
        [(s.t_start, s.t_end, int(s.label)) for s in segs],
        geometry,
    )


def task_study(
    store: Store,
    dataset_id: int,
    cache: dict,
    progress: Progress = no_progress,
    *,
    span: tuple[float, float] = (0.0, 1.0),
    t_max: float = 4.0,
    n_boot: int = 1000,
    boot_seed: int = 0,
    executor=None,
) -> tuple[TaskStudy, list[dict]]:
    """A TaskStudy for one dataset from its newest model of each classifier (evaluated if needed).  Its
    `analysis` holds the bootstraps' futures (models.evaluation.summary.start_heldout) until
    `finish_heldout`: they run on `executor` (or here) while the next dataset is assembled."""
    rows = latest_models(store, dataset_id)
    if not rows:
        raise AnalysisError("dataset_ids", f"dataset {dataset_id} has no trained models; train it first")
    if dataset_id not in cache:
        cache[dataset_id] = load_dataset(store, dataset_id)
    info, train_segs, validation = cache[dataset_id]
    evaluations, traces, confusion, models_meta, all_scores = [], [], [], [], []
    examples = [s for s in (_median_segment(validation, 1), _median_segment(validation, -1)) if s is not None]
    for i, row in enumerate(rows):
        progress(span[0] + (span[1] - span[0]) * i / len(rows), f"{info['kind']}: {row.name}")
        ev_row = latest_evaluation(store, row.id)
        if ev_row is None:
            evaluate_models(no_progress, store, [row.id], t_max=t_max, cache=cache)
            ev_row = latest_evaluation(store, row.id)
        if ev_row is None or ev_row.data is None:
            raise AnalysisError("dataset_ids", f"model {row.id} has no stored evaluation")
        e, scores, labels, keys = unpack(ev_row.data)
        if keys != [seg.key for seg in validation]:
            raise AnalysisError("dataset_ids", f"evaluation {ev_row.id} was scored on other segments")
        evaluations.append(e)
        all_scores.append(scores)
        confusion += confusion_entries(e, scores, labels)
        model = load_fitted_model(store, row.id)
        for seg in examples:
            traces.append(
                ScoreTrace(
                    e.name,
                    int(seg.label),
                    f"trial {seg.trial_id} @ {seg.t_start:.2f} s",
                    e.times,
                    np.asarray(model.score_over_time(seg, e.times), float),
                )
            )
        models_meta.append({**model_info(row), "evaluation_id": ev_row.id})
    app, atp = penetration_peaks(validation)
    return TaskStudy(
        info["kind"],
        {**info, "sizes": info.get("sizes", {})},
        evaluations,
        float(np.nan_to_num(app)),
        float(np.nan_to_num(atp)),
        example_trial(store, info["trial_ids"], train_segs + validation),
        traces,
        agreement(train_segs + validation),
        confusion,
        conventions_analysis(evaluations, all_scores, validation, n_boot, boot_seed=boot_seed, executor=executor),
    ), models_meta


def conventions_analysis(
    evaluations, scores: list[np.ndarray], validation, n_boot: int = 1000, *, boot_seed: int = 0, executor=None
) -> dict:
    """models.evaluation.summary.start_heldout of one validation set (all classifiers' scores): Γ from one
    half of the validation subjects, figures on the other half, and the reverse (finish_heldout settles it)."""
    from models.evaluation.summary import start_heldout

    names = [e.name for e in evaluations]
    return start_heldout(
        names, scores, validation, evaluations[0].times, n_boot=n_boot, boot_seed=boot_seed, executor=executor
    )


def _git_commit() -> str:
    try:
        return (
            subprocess.run(
                ["git", "rev-parse", "HEAD"],
                capture_output=True,
                text=True,
                timeout=5,
                cwd=Path(__file__).resolve().parent,
            ).stdout.strip()
            or "unknown"
        )
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def cohort_presets(store: Store, trial_ids: Sequence[int]) -> list[dict]:
    """The virtual cohorts behind these trials: id, seed, subjects and the population preset each used."""
    ids = [int(i) for i in trial_ids or []]
    with store.session() as s:
        cohort_ids = sorted({c for c in s.scalars(select(Trial.cohort_id).where(Trial.id.in_(ids))) if c})
        return [
            {
                "cohort": c.id,
                "preset": c.params.get("preset", "easy (population version 1)"),
                "seed": c.params.get("seed"),
                "subjects": c.params.get("n_subjects"),
            }
            for c in s.scalars(select(Cohort).where(Cohort.id.in_(cohort_ids)).order_by(Cohort.id))
        ]


def assemble_study(
    store: Store,
    dataset_ids: Sequence[int],
    title: str,
    cache: dict | None = None,
    *,
    progress: Progress = no_progress,
    n_boot: int = 1000,
    boot_seed: int = 0,
    executor=None,
) -> Study:
    """The Study of the datasets; the bootstraps of every dataset run on `executor` (or here) at once."""
    from models.evaluation.summary import finish_heldout

    cache = {} if cache is None else cache
    tasks, models, datasets = [], [], []
    for n, did in enumerate(dataset_ids):
        ts, mm = task_study(
            store,
            int(did),
            cache,
            progress,
            span=(0.8 * n / len(dataset_ids), 0.8 * (n + 1) / len(dataset_ids)),
            n_boot=n_boot,
            boot_seed=boot_seed,
            executor=executor,
        )
        tasks.append(ts)
        models += mm
        datasets.append(
            {
                k: ts.dataset.get(k)
                for k in ("id", "name", "kind", "method", "seed", "filters", "labeller", "n_trials", "trial_ids")
            }
        )
    for ts in tasks:
        ts.analysis = finish_heldout(ts.analysis)
    tasks.sort(key=lambda t: t.task_kind)
    modes = sorted({m["mode"] for m in models if m.get("mode")})
    grid = tasks[0].evaluations[0].times if tasks and tasks[0].evaluations else np.array([0.0])
    repro = {
        "created": datetime.now(UTC).isoformat(timespec="seconds"),
        "training mode (nets)": ", ".join(modes) or "n/a",
        "evaluation grid": f"{grid[0]:.3f}–{grid[-1]:.3f} s, {len(grid)} times (35 ms + ROC times)",
        "decision rule": "intentional iff score > Γ; thesis tables: Γ(t) = lowest threshold with Sp(t) ≥ level "
        "on the scored segments; headline (trigger): Γ with at most 1 − Sp of other subjects' unintentional "
        "segments ever flagged",
        "virtual cohorts (population preset)": cohort_presets(
            store, sorted({i for d in datasets for i in (d.get("trial_ids") or [])})
        )
        or "none",
        "bootstrap": f"cluster bootstrap over subjects, B = {n_boot}, seed {boot_seed}, percentile 95 %",
        "datasets": datasets,
        "models": [
            {
                k: m.get(k)
                for k in (
                    "id",
                    "name",
                    "dataset_kind",
                    "dataset_id",
                    "mode",
                    "seed",
                    "params",
                    "evaluation_id",
                    "versions",
                )
            }
            for m in models
        ],
        "versions": library_versions(),
        "git commit": _git_commit(),
    }
    return Study(title, tasks, repro)


def report_folder(data_dir: str | Path, report_id: int) -> Path:
    return Path(data_dir) / "reports" / str(int(report_id))


def build_report(
    progress: Progress,
    store: Store,
    data_dir: str,
    report_id: int,
    *,
    dataset_ids: Sequence[int],
    title: str,
    cache: dict | None = None,
    out: str | None = None,
    n_boot: int = 1000,
    boot_seed: int = 0,
    headline: dict | None = None,
    replicate: bool = False,
    workers: int | None = None,
) -> dict:
    """Job: assemble the study and write the report files (into `out`, default <data dir>/reports/<id>);
    the Report row's meta gets status, files (with the folder) and the headline table.  `replicate` (the
    analysis page) first runs the held-out protocol over the virtual cohorts behind the datasets' trials
    (backend.analysis.replication) and writes headline.json beside the report; `headline` is the summary of
    one already run (backend.analysis.chain).  The bootstraps and the PDF run on a pool of `workers`
    processes (default REPORT_WORKERS; 1: all here) — the same files either way."""
    engine = store.engine
    head_json = None
    workers = REPORT_WORKERS if workers is None else int(workers)
    try:
        if replicate:
            head_json, headline = _replicate(progress, store, dataset_ids, cache, n_boot, boot_seed, workers)
            progress = scaled(progress, 0.5, 0.5)
        with report_pool(workers) as pool:
            study = assemble_study(
                store, dataset_ids, title, cache, progress=progress, n_boot=n_boot, boot_seed=boot_seed, executor=pool
            )
            if headline:
                study.reproducibility["replicated headline"] = headline
            progress(0.85, "writing HTML, PDF, CSV and ZIP")
            files = write_report(study, Path(out) if out else report_folder(data_dir, report_id), executor=pool)
    except BaseException as exc:
        with Session(engine) as s, s.begin():
            row = s.get(Report, int(report_id))
            if row is not None:  # else the report was deleted meanwhile: nothing to mark
                row.meta = {**(row.meta or {}), "status": "failed", "error": f"{type(exc).__name__}: {exc}"}
        raise
    if head_json is not None:
        from backend.analysis.headline import write_headline

        files.headline = write_headline(files.folder / "headline.json", head_json)
    head = headline_table(study)
    stored = store_files(store, report_id, files.folder)  # every station serves it from the store
    with Session(engine) as s, s.begin():
        row = s.get(Report, int(report_id))
        if row is None:
            raise AnalysisError("report_id", f"report {report_id} was deleted while it was written")
        row.meta = {
            **(row.meta or {}),
            "status": "done",
            "files": {**files.to_dict(), "stored": len(stored)},
            "headline": {"header": head.header, "rows": head.rows, "title": head.title},
        }
    progress(1.0, "report written")
    return {"report_id": int(report_id), **files.to_dict()}


def _replicate(progress, store, dataset_ids, cache, n_boot, boot_seed, workers) -> tuple[dict, dict]:
    """The held-out protocol over the cohorts of the datasets' trials: (headline.json dict, its summary)."""
    from backend.analysis.headline import build_headline, git_revision
    from backend.analysis.replication import run_replication

    cache = {} if cache is None else cache
    trial_ids = {
        t
        for did in dataset_ids
        for t in (cache.get(did) or cache.setdefault(did, load_dataset(store, did)))[0]["trial_ids"]
    }
    with store.session() as s:
        cohort_ids = sorted({c for c in s.scalars(select(Trial.cohort_id).where(Trial.id.in_(trial_ids))) if c})
    if not cohort_ids:
        raise AnalysisError("replicate", "the datasets' trials come from no virtual cohort (nothing to replicate)")
    load, rev = list(os.getloadavg()), git_revision()
    rep = run_replication(
        scaled(progress, 0.0, 0.5),
        store,
        list(DEFAULT_CLASSIFIERS),
        cohort_ids=cohort_ids,
        workers=workers,
        n_boot=n_boot,
        boot_seed=boot_seed,
    )
    head = build_headline(
        rep, command="analysis page: replicate over the datasets' cohorts", load_start=load, revision=rev
    )
    return head, {"cohorts": rep["cohorts"], "protocol": rep["protocol"]}


def create_report_row(store: Store, dataset_ids: Sequence[int], title: str) -> int:
    with store.session() as s, s.begin():
        row = Report(title=title, meta={"status": "building", "dataset_ids": [int(i) for i in dataset_ids]})
        s.add(row)
        s.flush()
        return row.id

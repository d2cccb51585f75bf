"""Issue 27's answer: do causal early recognisers beat the simple rules out of sample?  Every recogniser of the
lab (old and new) beside force-now and contact-time, on fresh virtual cohorts, by the held-out protocol of
models/evaluation/heldout.py (docs/method.md §8), with two-level cluster-bootstrap intervals (cohorts, then
subjects).

    .venv/bin/python docs/recognisers/study.py [--seeds 201,202,203,204,205] [--expert 301,302,303]
        [--learning 401,402,403] [--subjects 12] [--boot 1000] [--workers 2] [--cache DIR]
        > docs/recognisers/study.json
    .venv/bin/python docs/recognisers/render.py        # docs/recognisers.md from study.json

Per cohort (12 subjects, the default protocol) and task kind, as backend/analysis/replication.py does: the
subjects are split (seeded) into a training half, which fits every recogniser on the automatic labels, and a
held-out half, split again into two groups that calibrate each other (Γ on one group, figures on the other
and the reverse).  The figures are scored against the recorded intent ("truth", the headline) and against
the automatic labels.  Parts:

* main: every recogniser on the novice cohorts (`--seeds`);
* signals: prefix boosting with the `force` and `device` feature sets and the ablations of the device
  feature groups (each group dropped from `device`, each group alone added to `force`), novice, truth;
* generalisation: the learned recognisers fitted on each population (novice, expert, learning: the first
  cohorts of each, paired by position) and tested on the held-out subjects of every population, so the
  change is a paired difference within the same bootstrap draws;
* wald: the sequential test's calibrated Γ beside Wald's bound A = log((1 − β)/α), and what A gives.

The JSON keeps the command, time, git revision, load at start and end, seeds, settings, fit times and every
kept figure row (levels 0.9 and 0.95).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import pickle
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent.parent
sys.path.insert(0, str(ROOT))

from backend.analysis.replication import split_subjects  # noqa: E402
from bench.header import header  # noqa: E402

LEVELS = (0.9, 0.95)
SPLIT_SEED = 0
MAIN = ("baseline", "contact_time", "hmm", "hmm_sprt", "hmm_sprt:cusum", "stnn", "spnn", "pboost:force",
        "pboost:device", "teaser")  # fmt: skip
GENERAL = ("pboost:force", "pboost:device", "stnn", "hmm_sprt")
BASE = ("baseline", "contact_time")
SPAWN = mp.get_context("spawn")


def ablation_specs() -> list[str]:
    from models.prefix_features import DEVICE_GROUPS

    return (
        ["pboost:force", "pboost:device"]
        + [f"pboost:device-{g}" for g in DEVICE_GROUPS]
        + [f"pboost:force+{g}" for g in DEVICE_GROUPS]
    )


def display(spec: str) -> str:
    from models.evaluation.specs import spec_name

    if spec.startswith("pboost:device-"):
        return f"PBoost (device − {spec.split('-', 1)[1]})"
    if spec.startswith("pboost:force+"):
        return f"PBoost (force + {spec.split('+', 1)[1]})"
    return spec_name(spec)


def make(spec: str, seed: int):
    """An unfitted recogniser of a spec (the ablations build prefix boosting with `exclude`)."""
    from models.evaluation.specs import make_classifier
    from models.prefix_boost import PrefixBoost
    from models.prefix_features import DEVICE_FEATURES, DEVICE_GROUPS

    if spec.startswith("pboost:device-"):
        return PrefixBoost(feature_set="device", exclude=DEVICE_GROUPS[spec.split("-", 1)[1]], seed=seed)
    if spec.startswith("pboost:force+"):
        keep = set(DEVICE_GROUPS[spec.split("+", 1)[1]])
        return PrefixBoost(feature_set="device", exclude=[f for f in DEVICE_FEATURES if f not in keep], seed=seed)
    return make_classifier(spec, seed)


# ---------------------------------------------------------------- cohorts (simulated once, cached)


def cohort_path(cache: Path, pop: str, seed: int, n: int) -> Path:
    return cache / f"{pop}-{seed}-{n}.pkl"


def simulate(args: tuple) -> dict:
    """Simulate one cohort, cut and label its segments (with device signals), cache them; → its summary."""
    from concurrent.futures import ThreadPoolExecutor

    from device.virtual.cohort import simulate_cohort
    from models.labels import labelled_segments

    pop, seed, n, cache = args
    path = cohort_path(cache, pop, seed, n)
    t0 = time.process_time()
    if not path.exists():
        segs = []
        with ThreadPoolExecutor(1) as ex:  # in this worker process: the pool gives the parallelism
            for i, (_, task, samples, meta) in enumerate(simulate_cohort(n, seed, executor=ex, population=pop)):
                for s in labelled_segments(samples, {**meta, "trial_id": i}, task):
                    s.tip = s.element = s.intent = None  # the recognisers read force, penetration, device
                    segs.append(s)
        tmp = path.with_suffix(".tmp")
        tmp.write_bytes(pickle.dumps(segs))
        tmp.replace(path)
    segs = pickle.loads(path.read_bytes())
    kinds = {k: sum(s.task_kind == k for s in segs) for k in ("path", "target")}
    return {"population": pop, "seed": seed, "subjects": n, "segments": kinds, "cpu_s": time.process_time() - t0}


def load_kind(cache: Path, pop: str, seed: int, n: int, kind: str) -> list:
    return [s for s in pickle.loads(cohort_path(cache, pop, seed, n).read_bytes()) if s.task_kind == kind]


def halves(segs: list) -> tuple[list, list]:
    train_subj, _ = split_subjects([s.subject for s in segs], SPLIT_SEED)
    keep = set(train_subj)
    return [s for s in segs if s.subject in keep], [s for s in segs if s.subject not in keep]


# ---------------------------------------------------------------- fits (one job per cohort, kind, spec group)


def fit_job(job: tuple) -> list[dict]:
    """Fit the specs of one (population, seed, kind) on its training half; score every target's held-out half."""
    from models.evaluation.thesis import default_times, score_matrix
    from models.hmm_sequential import SequentialHMM

    cache, n, pop, seed, kind, specs, targets = job
    train, _ = halves(load_kind(cache, pop, seed, n, kind))
    held = {t: halves(load_kind(cache, t[0], t[1], n, kind))[1] for t in targets}
    out, hmm = [], None
    for spec in specs:
        t0 = time.process_time()
        if spec.startswith("hmm_sprt") and hmm is not None:  # the same HMM pair, another decision rule
            model = SequentialHMM.from_hmm(hmm, spec.partition(":")[2] or "sprt")
        else:
            model = make(spec, SPLIT_SEED).fit(train)
        if spec == "hmm":
            hmm = model
        fit_s = time.process_time() - t0
        scores = {}
        for t, segs in held.items():
            if t != (pop, seed) and spec not in GENERAL + BASE:  # other populations: the generalisation specs
                continue
            if hasattr(model, "prime"):
                model.prime(segs)
            scores[t] = score_matrix(model, segs, default_times())
        out.append({"pop": pop, "seed": seed, "kind": kind, "spec": spec, "fit_cpu_s": fit_s,
                    "score_cpu_s": time.process_time() - t0 - fit_s, "n_train": len(train), "scores": scores})  # fmt: skip
    return out


# ---------------------------------------------------------------- pools and bootstraps


def pools(cache: Path, n: int, scores: dict, names: dict, targets: list, kind: str, against: str) -> list:
    """One cross-calibrated Cohort per target cohort, with the recognisers `names` {display: (pop, seed, spec)}."""
    from models.evaluation.heldout import ScoredPool, cross_calibrated, segment_arrays
    from models.evaluation.thesis import default_times

    out = []
    for i, t in enumerate(targets):
        held = halves(load_kind(cache, t[0], t[1], n, kind))[1]
        arr = segment_arrays(held, against)
        mats = [scores[(*src(i), kind, spec, t)] for src, spec in names.values()]
        pool = ScoredPool(list(names), mats, times=default_times(), **arr)
        out.append(cross_calibrated(f"{t[0]} seed {t[1]}", pool, SPLIT_SEED))
    return out


def boot_job(job: tuple) -> tuple:
    from models.evaluation.heldout import evaluate_cohorts

    part, key, cohorts, n_boot = job
    t0 = time.process_time()
    res = evaluate_cohorts(cohorts, levels=LEVELS, n_boot=n_boot, seed=0).to_dict()
    res["rows"] = [r for r in res["rows"] if keep_row(r)]
    res.pop("curves", None)
    return part, key, res, time.process_time() - t0


def keep_row(r: dict) -> bool:
    """The figures the page shows: per recogniser, and paired differences against the two simple rules."""
    if r["figure"] in ("false_alarm_insample", "tmin", "latency_rmst") and r["level"] == 0.95:
        return False
    if "|" in r["who"]:
        a, b = r["who"].split("|")
        return bool({a, b} & {"baseline", "contact time", "PBoost (device)", "PBoost (force)"}) or "[" in r["who"]
    return True


def finite(x) -> float | None:
    return float(x) if np.isfinite(x) else None


def wald(cohorts: list, name: str, levels=(0.9, 0.95), beta: float = 0.1) -> list[dict]:
    """Per level: Wald's A, the calibrated Γ of each fold, and the realised false-alarm share and Se at 1 s
    with Γ = A on the test contacts (pooled over the folds of each cohort)."""
    from models.evaluation.trigger import event_threshold
    from models.hmm_sequential import wald_bounds

    out = []
    for lv in levels:
        A = wald_bounds(1 - lv, beta)[0]
        per = []
        for c in cohorts:
            pool, groups = c.pool, c.indices()
            k = pool.names.index(name)
            r, lab = pool._r[k], pool.labels
            cal = [r[groups[a]][lab[groups[a]] == -1, -1] for a, _ in c.folds]
            gam = [event_threshold(x, lv) if x.size else float("nan") for x in cal]
            test = np.concatenate([groups[b] for _, b in c.folds])
            neg, pos = test[lab[test] == -1], test[lab[test] == 1]
            j1 = int(np.argmin(np.abs(pool.times - 1.0)))
            per.append({"cohort": c.name, "gamma": [finite(g) for g in gam],
                        "fa_at_A": finite((r[neg, -1] > A).mean() if neg.size else np.nan),
                        "se1_at_A": finite((r[pos, j1] > A).mean() if pos.size else np.nan)})  # fmt: skip
        out.append({"level": lv, "beta": beta, "A": A, "cohorts": per})
    return out


# ---------------------------------------------------------------- the run


def parse() -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ints = lambda s: [int(x) for x in s.split(",") if x]  # noqa: E731
    ap.add_argument("--seeds", type=ints, default=[201, 202, 203, 204, 205])
    ap.add_argument("--expert", type=ints, default=[301, 302, 303])
    ap.add_argument("--learning", type=ints, default=[401, 402, 403])
    ap.add_argument("--subjects", type=int, default=12)
    ap.add_argument("--boot", type=int, default=1000)
    ap.add_argument("--boot-parts", type=int, default=1000, help="B of the signals and generalisation parts")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--cache", type=Path, default=Path("/tmp/aclab-recognisers"))
    ap.add_argument("--reuse-fits", action="store_true", help="take the fits of an earlier run from the cache")
    return ap.parse_args()


def main() -> int:
    a = parse()
    head, t_start = header(), time.time()
    a.cache.mkdir(parents=True, exist_ok=True)
    novice = [("novice", s) for s in a.seeds]
    other = {"expert": [("expert", s) for s in a.expert], "learning": [("learning", s) for s in a.learning]}
    k = min(len(a.expert), len(a.learning), len(a.seeds))
    by_pop = {"novice": novice[:k], **{p: v[:k] for p, v in other.items()}}
    cohorts = novice + other["expert"] + other["learning"]
    n = a.subjects
    with ProcessPoolExecutor(a.workers, mp_context=SPAWN) as ex:
        sims = list(ex.map(simulate, [(p, s, n, a.cache) for p, s in cohorts]))
        print(f"cohorts simulated: {time.time() - t_start:.0f} s", file=sys.stderr, flush=True)
        saved = a.cache / f"fits-{'-'.join(map(str, a.seeds + a.expert + a.learning))}-{n}.pkl"
        if a.reuse_fits and saved.exists():  # a crash after the fits does not cost them again
            fits = pickle.loads(saved.read_bytes())
        else:
            fits = [f for part in ex.map(fit_job, fit_jobs(a, novice, by_pop, k)) for f in part]
            saved.write_bytes(pickle.dumps(fits))
        print(f"fits done: {time.time() - t_start:.0f} s", file=sys.stderr, flush=True)
    scores = {(f["pop"], f["seed"], f["kind"], f["spec"], t): m for f in fits for t, m in f["scores"].items()}
    bjobs = boot_jobs(a, scores, novice, by_pop, k)
    results: dict = {}
    boot_cpu = {}
    with ProcessPoolExecutor(a.workers, mp_context=SPAWN) as ex:
        for part, key, res, sec in ex.map(boot_job, bjobs):
            results.setdefault(part, {})[key] = res
            boot_cpu[f"{part} {key}"] = sec
    wald_out = {kind: wald(pools(a.cache, n, scores, main_names(novice), novice, kind, "truth"), "HMM-SPRT")
                for kind in ("path", "target")}  # fmt: skip
    doc = {
        "header": head,
        "command": " ".join(sys.argv),
        "load_end": list(os.getloadavg()),
        "wall_s": time.time() - t_start,
        "settings": {
            "subjects": n,
            "seeds": {"novice": a.seeds, "expert": a.expert, "learning": a.learning},
            "generalisation_cohorts": k,
            "levels": list(LEVELS),
            "boot": a.boot,
            "boot_parts": a.boot_parts,
            "split_seed": SPLIT_SEED,
            "training_labels": "automatic (models.labels)",
            "main": list(MAIN),
            "general": list(GENERAL),
            "signals": ablation_specs(),
        },  # fmt: skip
        "cohorts": sims,
        "fits": [{k2: v for k2, v in f.items() if k2 != "scores"} for f in fits],
        "boot_cpu_s": boot_cpu,
        "results": results,
        "wald": wald_out,
    }
    json.dump(doc, sys.stdout, indent=1, allow_nan=False, default=float)
    return 0


def fit_jobs(a, novice, by_pop, k) -> list[tuple]:
    n, jobs = a.subjects, []
    for kind in ("path", "target"):
        for i, (pop, seed) in enumerate(novice):
            own = [(pop, seed)]
            tgt = own + ([t[i] for p, t in by_pop.items() if p != "novice"] if i < k else [])
            main = [s for s in MAIN if s != "teaser"]
            jobs.append((a.cache, n, pop, seed, kind, main, tgt))
            jobs.append((a.cache, n, pop, seed, kind, ["teaser"], own))
            jobs.append((a.cache, n, pop, seed, kind, [s for s in ablation_specs() if s not in MAIN], own))
        for pop in ("expert", "learning"):
            for i, (p, seed) in enumerate(by_pop[pop]):
                tgt = [(p, seed)] + [t[i] for q, t in by_pop.items() if q != pop]
                jobs.append((a.cache, n, p, seed, kind, list(BASE) + [s for s in GENERAL if s != "hmm_sprt"], tgt))
                jobs.append((a.cache, n, p, seed, kind, ["hmm", "hmm_sprt"], tgt))
    return sorted(jobs, key=lambda j: "teaser" not in j[5])  # the longest first


def main_names(novice) -> dict:
    return {display(s): ((lambda i, _c=novice: _c[i]), s) for s in MAIN}


def boot_jobs(a, scores, novice, by_pop, k) -> list[tuple]:
    n, jobs = a.subjects, []
    for kind in ("path", "target"):
        for against in ("truth", "labels"):
            jobs.append(("main", f"{kind} {against}", pools(a.cache, n, scores, main_names(novice), novice, kind,
                                                            against), a.boot))  # fmt: skip
        names = {display(s): ((lambda i, _c=novice: _c[i]), s) for s in ablation_specs() + list(BASE)}
        jobs.append(("signals", kind, pools(a.cache, n, scores, names, novice, kind, "truth"), a.boot_parts))
        for test_pop, targets in by_pop.items():
            names = {display(s): ((lambda i, _c=targets: _c[i]), s) for s in BASE}
            for train_pop, src in by_pop.items():
                for s in GENERAL:
                    names[f"{display(s)} [{train_pop}]"] = ((lambda i, _c=src: _c[i]), s)
            jobs.append(("general", f"{kind} {test_pop}",
                         pools(a.cache, n, scores, names, targets, kind, "truth"), a.boot_parts))  # fmt: skip
    return jobs


if __name__ == "__main__":
    sys.exit(main())

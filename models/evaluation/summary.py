"""One validation set in all three conventions, with intervals: the `analysis` of a report's task section."""

from __future__ import annotations

from models.evaluation.active import evaluate_active, survival
from models.evaluation.bootstrap import B_DEFAULT, EvaluationSet, bootstrap_set
from models.evaluation.compare import baseline_flags, findings, paired_comparisons
from models.evaluation.trigger import evaluate_trigger


def analyse_set(es: EvaluationSet, n_boot: int = B_DEFAULT, boot_seed: int = 0) -> dict:
    """Analyse one validation set in all three conventions, with intervals.

    Survival curves, active and trigger evaluations of every classifier, the cluster bootstrap over
    subjects of every figure, paired comparisons, baseline flags and findings.

    Parameters
    ----------
    es : EvaluationSet
        The validation set.
    n_boot : int, optional
        Bootstrap resamples (0: no bootstrap, comparisons, flags or findings); default 1000.
    boot_seed : int, optional
        Bootstrap seed; default 0.

    Returns
    -------
    dict
        JSON-ready analysis: conventions, survival, active, trigger, bootstrap, comparisons, flags, findings.
    """
    from models.evaluation import CONVENTIONS

    rows = bootstrap_set(es, n_boot, boot_seed) if n_boot else []
    return {
        "conventions": CONVENTIONS,
        "survival": survival(es.lengths, es.labels, es.times),
        "active": [
            evaluate_active(n, s, es.labels, es.times, es.lengths, es.min_active).to_dict()
            for n, s in zip(es.names, es.scores)
        ],
        "trigger": [
            evaluate_trigger(n, s, es.labels, es.times, es.lengths, es.penetration, es.levels).to_dict()
            for n, s in zip(es.names, es.scores)
        ],
        "bootstrap": {"B": int(n_boot), "seed": int(boot_seed), "clusters": "subjects", "rows": rows},
        "comparisons": paired_comparisons(rows, es.names, es.levels, es.roc_times) if rows else [],
        "flags": baseline_flags(rows, es.names) if rows else [],
        "findings": findings(rows, es.names) if rows else [],
    }

"""The report's curves as long-format CSV tables: AUC(t), the five sensitivity profiles, ROC curves, score
traces and the example trial.
"""

from __future__ import annotations

from models.report.study import Study
from models.report.table import Table


def curve_tables(study: Study) -> list[Table]:
    """Every curve as a long-format CSV table."""
    out = []
    for task in study.tasks:
        k = task.task_kind
        out.append(
            Table(
                f"{k}_curve_auc",
                "AUC(t)",
                ["classifier", "t s", "auc"],
                [[e.name, f"{t:.3f}", f"{a:.6f}"] for e in task.evaluations for t, a in zip(e.times, e.auc)],
                f"{k}-auc",
            )
        )
        out.append(
            Table(
                f"{k}_curve_sensitivity",
                "Sensitivity profiles",
                ["classifier", "Sp level", "t s", "threshold", "Se", "Sp achieved"],
                [
                    [
                        e.name,
                        e.levels[i],
                        f"{t:.3f}",
                        f"{e.thresholds[i, j]:.6g}",
                        f"{e.sensitivity[i, j]:.6f}",
                        f"{e.specificity[i, j]:.6f}",
                    ]
                    for e in task.evaluations
                    for i in range(len(e.levels))
                    for j, t in enumerate(e.times)
                ],
                f"{k}-sensitivity",
            )
        )
        out.append(
            Table(
                f"{k}_curve_roc",
                "ROC curves",
                ["classifier", "t s", "fpr", "tpr", "threshold"],
                [
                    [e.name, f"{t:g}", f"{f:.6f}", f"{p:.6f}", f"{th:.6g}"]
                    for e in task.evaluations
                    for t, (fpr, tpr, ths) in e.roc.items()
                    for f, p, th in zip(fpr, tpr, ths)
                ],
                f"{k}-roc",
            )
        )
        out.append(
            Table(
                f"{k}_curve_scores",
                "Example score traces",
                ["classifier", "label", "segment", "t s", "score"],
                [
                    [s.classifier, s.label, s.segment, f"{t:.3f}", f"{v:.6g}"]
                    for s in task.score_traces
                    for t, v in zip(s.times, s.scores)
                ],
                f"{k}-scores",
            )
        )
        ex = task.example_trial
        if ex is not None:
            out.append(
                Table(
                    f"{k}_curve_example_trial",
                    f"Example trial {ex.trial_id}",
                    ["t s", "x m", "y m", "force N"],
                    [
                        [f"{a:.3f}", f"{b:.6g}", f"{c:.6g}", f"{d:.6g}"]
                        for a, b, c, d in zip(ex.t, ex.x, ex.y, ex.force)
                    ],
                    f"{k}-example",
                )
            )
    return out

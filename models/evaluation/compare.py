"""Verdicts from intervals: paired comparisons, baseline flags, the thesis's qualitative findings.

Input: the rows of models.evaluation.bootstrap.bootstrap_set (or rows of the same shape aggregated over
repeats by models.evaluation.repeats).  A difference is decided only when its whole 95 % interval lies on
one side of 0: t_min_a − t_min_b < 0 → "faster", > 0 → "slower", else "undecided"; the same for AUC
("higher" / "lower").  A classifier "beats" a baseline when it is faster at Sp 90 % (trigger t_min);
every classifier that does not beat both baselines is flagged.  "A higher Sp delays the profile" holds
by construction (Γ grows with the Sp level, so Se(t) can only fall) and is reported as such, not as a
finding.
"""

from __future__ import annotations

from itertools import combinations

BASELINES = ("baseline", "contact time")  # display names of the two trivial references
HEADLINE_LEVEL = 0.9


def index(rows: list[dict]) -> dict:
    """Index figure rows by (who, figure, at).

    Parameters
    ----------
    rows : list of dict
        Rows {"who", "figure", "at", "value", "lo", "hi"} of `bootstrap_set` or `repeats.aggregate`.

    Returns
    -------
    dict
        {(who, figure, at): row}.
    """
    return {(r["who"], r["figure"], r["at"]): r for r in rows}


def side(lo, hi) -> int:
    """Tell on which side of 0 an interval lies.

    Parameters
    ----------
    lo, hi : float or None
        Interval bounds; None = unknown.

    Returns
    -------
    int
        +1 if the interval lies above 0, −1 below, 0 otherwise (or unknown).
    """
    if lo is None or hi is None:
        return 0
    return 1 if lo > 0 else (-1 if hi < 0 else 0)


def _diff(ix: dict, a: str, b: str, fig: str, at) -> tuple[dict | None, int]:
    """Row of a − b (the stored pair may be b|a: then the sign flips)."""
    r = ix.get((f"{a}|{b}", fig, at))
    if r is not None:
        return r, 1
    r = ix.get((f"{b}|{a}", fig, at))
    return r, -1


def verdict_tmin(ix: dict, a: str, b: str, level: float) -> str:
    """Compare the trigger t_min of `a` and `b` at one Sp level by the interval of t_min_a − t_min_b.

    Parameters
    ----------
    ix : dict
        Rows indexed by `index`.
    a, b : str
        Classifier display names.
    level : float
        Specificity level (e.g. 0.9).

    Returns
    -------
    str
        "faster", "slower" or "undecided" (also when the pair is missing).
    """
    r, sgn = _diff(ix, a, b, "d_tmin", level)
    s = 0 if r is None else sgn * side(r["lo"], r["hi"])
    return {-1: "faster", 1: "slower", 0: "undecided"}[s]


def verdict_auc(ix: dict, a: str, b: str, t: float) -> str:
    """Compare the active AUC of `a` and `b` at one ROC time by the interval of AUC_a − AUC_b.

    Parameters
    ----------
    ix : dict
        Rows indexed by `index`.
    a, b : str
        Classifier display names.
    t : float
        ROC time (s).

    Returns
    -------
    str
        "higher", "lower" or "undecided" (also when the pair is missing).
    """
    r, sgn = _diff(ix, a, b, "d_auc", t)
    s = 0 if r is None else sgn * side(r["lo"], r["hi"])
    return {1: "higher", -1: "lower", 0: "undecided"}[s]


def paired_comparisons(rows: list[dict], names: list[str], levels, roc_times) -> list[dict]:
    """For every pair: the difference in t_min (each Sp level) and AUC (each ROC time) with interval and verdict.

    Parameters
    ----------
    rows : list of dict
        Rows {"who", "figure", "at", "value", "lo", "hi"} of `bootstrap_set` or `repeats.aggregate`.
    names : list of str
        Classifier display names.
    levels : sequence of float
        Specificity levels.
    roc_times : sequence of float
        ROC times (s).

    Returns
    -------
    list of dict
        {"a", "b", "figure" ("t_min" in s or "AUC"), "at", "value", "lo", "hi", "verdict"}.
    """
    ix, out = index(rows), []

    def row(a, b, figure, diff_key, at, verdict):
        r, _ = _diff(ix, a, b, diff_key, at)
        v = {k: r and r[k] for k in ("value", "lo", "hi")}
        return {"a": a, "b": b, "figure": figure, "at": at, **v, "verdict": verdict(ix, a, b, at)}

    for a, b in combinations(names, 2):
        out += [row(a, b, "t_min", "d_tmin", lv, verdict_tmin) for lv in levels]
        out += [row(a, b, "AUC", "d_auc", t, verdict_auc) for t in roc_times]
    return out


def baseline_flags(rows: list[dict], names: list[str], level: float = HEADLINE_LEVEL) -> list[dict]:
    """For every non-baseline classifier: its verdict against each baseline and whether it is flagged.

    Parameters
    ----------
    rows : list of dict
        Rows {"who", "figure", "at", "value", "lo", "hi"} of `bootstrap_set` or `repeats.aggregate`.
    names : list of str
        Classifier display names (baselines included).
    level : float, optional
        Specificity level of the trigger t_min; default 0.9.

    Returns
    -------
    list of dict
        {"classifier", "sp_level", "against": {baseline: verdict}, "flagged"}; flagged unless "faster"
        than every baseline present.
    """
    ix, out = index(rows), []
    present = [b for b in BASELINES if b in names]
    for n in names:
        if n in BASELINES:
            continue
        v = {b: verdict_tmin(ix, n, b, level) for b in present}
        out.append(
            {
                "classifier": n,
                "sp_level": level,
                "against": v,
                "flagged": not present or any(x != "faster" for x in v.values()),
            }
        )
    return out


def findings(rows: list[dict], names: list[str], level: float = HEADLINE_LEVEL) -> list[dict]:
    """Return the thesis's qualitative findings marked holds / fails / undecided (or by construction).

    Parameters
    ----------
    rows : list of dict
        Rows {"who", "figure", "at", "value", "lo", "hi"} of `bootstrap_set` or `repeats.aggregate`.
    names : list of str
        Classifier display names.
    level : float, optional
        Specificity level of the t_min comparisons; default 0.9.

    Returns
    -------
    list of dict
        {"finding", "value", "lo", "hi", "status"} (and "detail" for the comparisons).
    """
    ix, out = index(rows), []
    for n in names:
        r = ix.get((n, "auc_gain", None))
        s = side(r["lo"], r["hi"]) if r else 0
        out.append(
            {
                "finding": f"{n}: AUC grows with time (active AUC 0.25 s − 0.1 s > 0)",
                "value": r and r["value"],
                "lo": r and r["lo"],
                "hi": r and r["hi"],
                "status": {1: "holds", -1: "fails", 0: "undecided"}[s],
            }
        )
    for n in names:
        out.append(
            {
                "finding": f"{n}: a higher Sp delays the profile",
                "value": None,
                "lo": None,
                "hi": None,
                "status": "by construction",
            }
        )
    if all(n in names for n in ("StNN", "HMM", "SpNN")):
        v = [verdict_tmin(ix, "StNN", "HMM", level), verdict_tmin(ix, "HMM", "SpNN", level)]
        status = "holds" if v == ["faster", "faster"] else ("fails" if "slower" in v else "undecided")
        out.append(
            {
                "finding": f"fastest at Sp {100 * level:g} %: StNN, then HMM, then SpNN (thesis)",
                "value": None,
                "lo": None,
                "hi": None,
                "status": status,
                "detail": f"StNN vs HMM {v[0]}, HMM vs SpNN {v[1]}",
            }
        )
    for f in baseline_flags(rows, names, level):
        out.append(
            {
                "finding": f"{f['classifier']} beats both trivial baselines (t_min at Sp {100 * level:g} %)",
                "value": None,
                "lo": None,
                "hi": None,
                "status": "fails"
                if f["flagged"] and "slower" in f["against"].values()
                else ("holds" if not f["flagged"] else "undecided"),
                "detail": ", ".join(f"vs {b}: {x}" for b, x in f["against"].items()),
            }
        )
    return out

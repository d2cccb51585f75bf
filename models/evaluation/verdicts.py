"""Verdicts from held-out figures (models.evaluation.heldout rows), with the cohorts each holds in.

A difference is decided only when its whole 95 % two-level interval lies on one side of 0.  The verdicts
rest on the restricted mean detection latency at Sp 90 % (PRIMARY: it uses the whole Kaplan–Meier latency
distribution, so it can move where t_min at Se > 90 % is censored for everything); the median latency,
Se at fixed times and the active AUC stand beside it.  A verdict states in how many cohorts it holds: the
cohorts whose own (subject-level) interval lies on the same side.  A faster recogniser whose realised
false-alarm share is higher (interval above 0) is marked so: its speed may be bought with false alarms.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

BASELINES = ("baseline", "contact time")  # force now; contact time so far
LEVEL = 0.9
PRIMARY = ("latency_rmst", LEVEL, None)
NETS = ("StNN", "SpNN")


def index(rows: Sequence[dict]) -> dict:
    """Index rows by (who, figure, level, at).

    Parameters
    ----------
    rows : sequence of dict
        HeldoutResult.rows().

    Returns
    -------
    dict
    """
    return {(r["who"], r["figure"], r["level"], r["at"]): r for r in rows}


def side(lo, hi) -> int:
    """+1 if the interval [lo, hi] lies above 0, −1 below, 0 otherwise or unknown (None)."""
    if lo is None or hi is None:
        return 0
    return 1 if lo > 0 else (-1 if hi < 0 else 0)


def difference(ix: Mapping, a: str, b: str, key: tuple) -> dict | None:
    """The row of a − b for one figure (the stored pair may be b|a: signs flipped), or None.

    Parameters
    ----------
    ix : mapping
        Rows indexed by `index`.
    a, b : str
        Recogniser names.
    key : tuple
        The figure's key (figure, level, at).

    Returns
    -------
    dict or None
        {value, lo, hi, cohorts, cohorts_lo, cohorts_hi} of a − b.
    """
    r = ix.get((f"{a}|{b}", *key))
    if r is not None:
        return r
    r = ix.get((f"{b}|{a}", *key))
    if r is None:
        return None
    neg = lambda x: None if x is None else -x  # noqa: E731
    return {
        "value": neg(r["value"]),
        "lo": neg(r["hi"]),
        "hi": neg(r["lo"]),
        "cohorts": [neg(x) for x in r["cohorts"]],
        "cohorts_lo": [neg(x) for x in r["cohorts_hi"]],
        "cohorts_hi": [neg(x) for x in r["cohorts_lo"]],
    }


def holds_in(row: dict | None, sign: int) -> int:
    """Cohorts whose own interval of `row` lies on the side `sign` (+1 above 0, −1 below)."""
    if row is None or sign == 0:
        return 0
    return sum(side(lo, hi) == sign for lo, hi in zip(row["cohorts_lo"], row["cohorts_hi"]))


def compare(ix: Mapping, a: str, b: str, figure=PRIMARY) -> dict:
    """Paired comparison of a against b on a latency figure: "faster", "slower" or "undecided".

    Parameters
    ----------
    ix : mapping
        Rows indexed by `index`.
    a, b : str
        Recogniser names.
    figure : tuple, optional
        (figure, level, at); default PRIMARY (restricted mean latency at Sp 90 %).

    Returns
    -------
    dict
        a, b, figure, value, lo, hi, verdict, holds_in (cohorts), n_cohorts, and more_false_alarms
        (a's realised false-alarm share higher than b's, interval above 0).
    """
    d = difference(ix, a, b, figure)
    s = 0 if d is None else side(d["lo"], d["hi"])
    fa = difference(ix, a, b, ("false_alarm", figure[1], None))
    return {
        "a": a,
        "b": b,
        "figure": list(figure),
        "value": d and d["value"],
        "lo": d and d["lo"],
        "hi": d and d["hi"],
        "verdict": {-1: "faster", 1: "slower", 0: "undecided"}[s],
        "holds_in": holds_in(d, s) if s else holds_in(d, -1),
        "n_cohorts": len(d["cohorts"]) if d else 0,
        "more_false_alarms": bool(fa and side(fa["lo"], fa["hi"]) == 1),
    }


def baseline_verdicts(rows: Sequence[dict], names: Sequence[str], figure=PRIMARY) -> list[dict]:
    """Every non-baseline recogniser against force-now and contact-time, and whether it beats both.

    Parameters
    ----------
    rows : sequence of dict
        HeldoutResult.rows().
    names : sequence of str
        Recogniser names (baselines included).
    figure : tuple, optional
        The figure compared; default PRIMARY.

    Returns
    -------
    list of dict
        {"recogniser", "against": {baseline: compare(...)}, "beats_both", "holds_in"} — holds_in: cohorts
        where it is faster than both (each cohort's own intervals).
    """
    ix = index(rows)
    present = [b for b in BASELINES if b in names]
    out = []
    for n in names:
        if n in BASELINES:
            continue
        v = {b: compare(ix, n, b, figure) for b in present}
        both = bool(present) and all(x["verdict"] == "faster" for x in v.values())
        per = [difference(ix, n, b, figure) for b in present]
        n_c = len(per[0]["cohorts"]) if per and per[0] else 0
        k = sum(
            all(d is not None and side(d["cohorts_lo"][c], d["cohorts_hi"][c]) == -1 for d in per) for c in range(n_c)
        )
        out.append({"recogniser": n, "against": v, "beats_both": both, "holds_in": k if present else 0})
    return out


def nets_mode(results: Mapping[str, Sequence[dict]], figure=PRIMARY) -> dict:
    """The nets' training mode decided by the paired whole − prefixes figure over tasks and nets.

    "prefixes" when prefixes is faster (whole − prefixes > 0) in every pair and the interval lies above 0
    in at least one and below in none; "whole" the other way round; else "undecided" (the thesis's whole
    stays the default).

    Parameters
    ----------
    results : mapping of str to rows
        Task kind → HeldoutResult.rows() of the headline evaluation.
    figure : tuple, optional
        Default PRIMARY.

    Returns
    -------
    dict
        mode, default, pairs (list of {kind, net, value, lo, hi, auc_0.25: {...}}), slower, faster, min, max.
    """
    pairs = []
    for kind, rows in sorted(results.items()):
        ix = index(rows)
        for net in NETS:
            d = difference(ix, f"{net} (whole)", f"{net} (prefixes)", figure)
            if d is None:
                continue
            auc = difference(ix, f"{net} (whole)", f"{net} (prefixes)", ("auc", None, 0.25))
            s = side(d["lo"], d["hi"])
            pairs.append(
                {
                    "kind": kind,
                    "net": net,
                    "value": d["value"],
                    "lo": d["lo"],
                    "hi": d["hi"],
                    "side": s,
                    "holds_in": holds_in(d, s),
                    "slower_in": holds_in(d, 1),  # cohorts where whole is slower (own interval above 0)
                    "faster_in": holds_in(d, -1),
                    "n_cohorts": len(d["cohorts"]),
                    "auc_025": auc and {k: auc[k] for k in ("value", "lo", "hi")},
                }
            )
    vals = [p["value"] for p in pairs if p["value"] is not None]
    slower = sum(p["side"] == 1 for p in pairs)  # whole slower than prefixes
    faster = sum(p["side"] == -1 for p in pairs)
    complete = bool(pairs) and len(vals) == len(pairs)
    if complete and all(v > 0 for v in vals) and slower and not faster:
        mode = "prefixes"
    elif complete and all(v < 0 for v in vals) and faster and not slower:
        mode = "whole"
    else:
        mode = "undecided"
    return {
        "mode": mode,
        "default": "whole" if mode == "undecided" else mode,
        "figure": list(figure),
        "pairs": pairs,
        "slower": slower,
        "faster": faster,
        "min": min(vals) if vals else None,
        "max": max(vals) if vals else None,
    }

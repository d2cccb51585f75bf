"""The calibration table: exact on hand-built segments, the targets' loosened bounds on a small novice cohort."""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from sklearn.metrics import roc_auc_score

from backend.calibration import (
    ROWS,
    UNDECIDED,
    band,
    calibrate,
    format_calibrate,
    intent_room,
    intent_runs,
    meets,
    rows_of,
    segment_table,
    verdict,
)
from device.default_protocol import DEFAULT_PATH_TASKS, DEFAULT_TARGET_TASKS
from device.virtual.cohort import simulate_cohort
from models.segments import Segment, penetration_peaks
from tests.support import ROOT, load_script


def _seg(subject: str, n: int, peak_f: float, peak_p: float, truth: int, label: int) -> Segment:
    shape = np.sin(np.linspace(0, np.pi, n + 2)[1:-1])  # > 0 inside, peak at the middle
    return Segment(
        trial_id=1,
        subject=subject,
        task_kind="path",
        start=0,
        end=n,
        t_start=0.0,
        t_end=n * 1e-3,
        force=peak_f * shape,
        penetration=peak_p * shape,
        truth=truth,
        label=label,
    )


def test_rows_are_exact_on_constructed_segments():
    segs = [
        _seg("A", 2001, 2.0, 1.8e-3, 1, 1),
        _seg("A", 1201, 0.5, 0.2e-3, -1, -1),
        _seg("B", 601, 0.1, 0.1e-3, -1, 1),
        _seg("B", 81, 0.3, 0.1e-3, -1, -1),
        _seg("B", 3001, 1.0, 1.0e-3, 1, 1),
    ]
    tab = segment_table(segs)
    tab["oof"] = np.full(len(segs), np.nan)
    r = rows_of(tab, np.arange(len(segs)))
    assert r["APP_mm"] == pytest.approx((1.8 + 1.0) / 2)
    assert r["ATP_s"] == pytest.approx((1.0 + 1.5) / 2, abs=2e-3)  # peaks at the middles
    app, atp = penetration_peaks(segs, use_truth=True)  # the thesis module's own figure
    assert r["APP_mm"] == pytest.approx(app * 1e3, rel=1e-12) and r["ATP_s"] == pytest.approx(atp, rel=1e-12)
    assert r["unint_in_contact_0.5s"] == pytest.approx(2 / 3)  # 1201 and 601 of (1201, 601, 81) samples
    assert r["unint_in_contact_1s"] == pytest.approx(1 / 3)
    y = np.array([1, 0, 0, 1])  # the 81-sample segment is gone at 100 ms
    f100 = [s.force[99] for s in (segs[0], segs[1], segs[2], segs[4])]
    assert r["force_auc_100ms"] == pytest.approx(roc_auc_score(y, f100))
    assert r["duration_auc"] == 1.0  # both intentional outlast the others
    assert r["labeller_agreement"] == pytest.approx(4 / 5)
    # the active convention at 1 s: segments 0, 1 and 4 (≥ 1000 samples); force at 1 s ranks them
    assert r["best_auc_1s"] == 1.0
    app_band = band("APP_mm", "±", 0.2, "path")
    assert meets(1.28 * 1.19, app_band) and not meets(1.28 * 1.21, app_band)
    assert meets(0.2, band("x", ">=", 0.2, "path")) and not meets(0.71, band("x", "<=", 0.7, "path"))
    assert not meets(math.nan, band("x", ">=", 0.2, "path"))
    assert band("force_auc_100ms", "within", (0.35, 0.65), "path") == (0.35, 0.65)


def test_the_verdict_looks_at_the_interval_not_the_point():
    """PASS when the interval lies inside the band, FAIL when wholly outside, undecided across a bound or
    without an interval; two-sided, one-sided and ± bands alike."""
    two = (0.35, 0.65)
    assert verdict(0.40, 0.60, two) == "PASS"
    assert verdict(0.20, 0.34, two) == "FAIL" and verdict(0.66, 0.90, two) == "FAIL"  # inverted or separable
    assert verdict(0.30, 0.45, two) == UNDECIDED == verdict(0.55, 0.70, two) == verdict(0.2, 0.8, two)
    assert verdict(math.nan, math.nan, two) == UNDECIDED  # a point alone decides nothing
    at_least = band("x", ">=", 0.2, "path")
    assert verdict(0.25, 0.4, at_least) == "PASS" and verdict(0.1, 0.19, at_least) == "FAIL"
    assert verdict(0.15, 0.3, at_least) == UNDECIDED
    app = band("APP_mm", "±", 0.2, "target")  # 0.75 mm ± 20 %: [0.6, 0.9]
    assert verdict(0.61, 0.89, app) == "PASS" and verdict(0.52, 0.59, app) == "FAIL"
    assert verdict(0.52, 0.62, app) == UNDECIDED


def test_intent_runs_and_room_on_constructed_channels():
    """Runs of a constructed intent channel: 0.3 s edge, 1.2 s push, 0.4 s gap, 2.0 s push, 0.7 s edge; the
    room's AUC of pushes against gaps equals scikit-learn's on the same durations."""
    a = np.r_[-np.ones(300), np.ones(1200), -np.ones(400), np.ones(2000), -np.ones(700)]
    runs = intent_runs(a)
    assert runs == {"push": [1.2, 2.0], "gap": [0.4], "edge": [0.3, 0.7]}
    assert intent_runs(-np.ones(50)) == {"push": [], "gap": [], "edge": [0.05]}
    b = np.r_[np.ones(500), -np.ones(1500), np.ones(100)]  # a push first and last: the −1 run is a gap
    assert intent_runs(b) == {"push": [0.5, 0.1], "gap": [1.5], "edge": []}
    room = intent_room([a, b])
    assert room["push"]["n"] == 4 and room["gap"]["n"] == 2 and room["edge"]["n"] == 2
    assert room["gap"]["median"] == pytest.approx(np.median([0.4, 1.5])) and room["gap"]["share_ge_1s"] == 0.5
    want = roc_auc_score([1, 1, 1, 1, 0, 0], [1.2, 2.0, 0.5, 0.1, 0.4, 1.5])
    assert room["push_vs_gap_duration_auc"] == pytest.approx(want)
    assert math.isnan(intent_room([-np.ones(10)])["push_vs_gap_duration_auc"])  # no push: undefined


@pytest.mark.slow
def test_small_novice_cohort_meets_the_targets_loosened():
    """4 subjects × 2 + 2 tasks of the default novice preset.  Bounds loosened by a factor 2 on each margin
    (shares halved, AUC ceilings moved halfway to 1, APP/ATP ±40 %, labeller 80 % / κ 0.6).  Rows the full
    12-subject cohort fails (docs/calibration.md) are not asserted: target APP,
    path duration AUC.  The duration AUC rests on rare events (probes, aborted pushes, long slides) and is
    too noisy on 4 subjects × 2 tasks to compare with its target (measured here: 0.99 target-reaching); it is
    only required to be below 1."""
    specs = DEFAULT_PATH_TASKS[1:3] + DEFAULT_TARGET_TASKS[1:3]
    with ThreadPoolExecutor(max_workers=1) as ex:
        trials = [(a, m) for _, _, a, m in simulate_cohort(4, 2, specs, ex)]
    assert all(m["completed"] and m["preset"] == "novice" for _, m in trials)
    cal = calibrate(trials, bootstrap=20)
    assert cal["preset"] == "novice"
    loose = {
        "unint_in_contact_0.5s": (">=", 0.10),
        "unint_in_contact_1s": (">=", 0.05),
        "force_auc_100ms": ("within", (0.15, 0.85)),
        "duration_auc": ("within", (0.0001, 0.9999)),
        "labeller_agreement": (">=", 0.80),
        "labeller_kappa": (">=", 0.6),
        "best_auc_1s": (">=", 0.70),
    }
    known_fail = {("path", "duration_auc"), ("target", "APP_mm")}
    bad = []
    for kind, tab in cal["kinds"].items():
        rows = [(k, c, b) for k, (c, b) in loose.items()] + [("APP_mm", "±", 0.4), ("ATP_s", "±", 0.4)]
        for key, cmp, bound in rows:
            if (kind, key) not in known_fail and not meets(tab[key]["value"], band(key, cmp, bound, kind)):
                bad.append((kind, key, round(tab[key]["value"], 3)))
            assert not tab[key]["lo"] > tab[key]["hi"]  # an interval, NaN only when undefined
    assert not bad, bad
    text = format_calibrate(cal)
    verdicts = [line.split()[-1] for line in text.splitlines()[2:-1]]
    assert len(verdicts) == 2 * len(ROWS) + 1 and set(verdicts) <= {"PASS", "FAIL", UNDECIDED}
    assert "preset: novice" in text


def test_readme_calibration_table_is_rendered_from_the_committed_json():
    mod = load_script("docs/calibration/render_readme.py")
    assert mod.main(["--check"]) == 0, "docs/calibration.md table is stale: run docs/calibration/render_readme.py"


def test_app_parts_split_short_intentional_segments_and_use_the_labels():
    """docs/calibration/seeds.py app_parts on constructed segments: the mean peak of the intentional segments
    ≥ 0.5 s and < 0.5 s (truth), and APP over the automatic labels, each a plain mean of the peaks."""
    mod = load_script("docs/calibration/seeds.py")
    segs = [
        _seg("a", 800, 1.0, 1.0e-3, 1, 1),
        _seg("a", 600, 1.0, 0.6e-3, 1, -1),  # long, intentional, labelled unintentional
        _seg("b", 200, 0.2, 0.2e-3, 1, 1),  # short intentional
        _seg("b", 300, 0.1, 0.1e-3, -1, 1),  # unintentional, labelled intentional
    ]
    peak = [s.penetration.max() for s in segs]
    got = mod.app_parts(segs)
    assert got["n_long"] == 2 and got["n_short"] == 1
    assert got["app_long_mm"] == pytest.approx(1e3 * (peak[0] + peak[1]) / 2)
    assert got["app_short_mm"] == pytest.approx(1e3 * peak[2])
    assert got["app_by_label_mm"] == pytest.approx(1e3 * (peak[0] + peak[2] + peak[3]) / 3)


def _same(a, b) -> bool:
    return a == b or (a is not None and b is not None and math.isnan(a) and math.isnan(b))


def _committed(name: str) -> dict:
    import json

    return json.loads((ROOT / "docs" / "calibration" / name).read_text())


def test_committed_seed_study_agrees_with_the_committed_calibration():
    """seeds.json's seed-1 cohort is novice.json's cohort (same seed, subjects, preset, bootstrap): every row's
    value, interval and verdict is the same, so the two committed outputs describe one set of trials."""
    seeds, novice = _committed("seeds.json"), _committed("novice.json")
    assert seeds["settings"]["subjects"] == novice["settings"]["subjects"] and 1 in seeds["settings"]["seeds"]
    assert seeds["settings"]["cohort_bootstrap"] == {**novice["bootstrap"], "over": "subjects"}
    one = seeds["seeds"]["1"]["kinds"]
    for kind, tab in novice["kinds"].items():
        for key, *_ in ROWS:
            for f in ("value", "lo", "hi", "verdict", "meets"):
                assert _same(one[kind][key][f], tab[key][f]), (kind, key, f)


def test_every_committed_verdict_follows_its_interval_and_the_counts_its_cohorts():
    """The committed outputs obey the rule they state: each verdict is `verdict` of its own interval and
    band, and each pooled row's counts are those of the cohorts' own entries; ≥ 5 cohorts are pooled."""
    seeds = _committed("seeds.json")
    assert len(seeds["settings"]["seeds"]) >= 5 and seeds["settings"]["subjects"] == 12
    tables = [seeds["pooled"]] + list(seeds["seeds"].values())
    tables += [_committed(f"{p}.json") for p in ("novice", "expert", "easy", "learning")]
    for t in tables:
        for kind, rows in t["kinds"].items():
            for key, *_ in ROWS:
                r = rows[key]
                b = tuple(math.inf * (1 if i else -1) if v is None else v for i, v in enumerate(r["band"]))
                assert r["verdict"] == verdict(r["lo"], r["hi"], b), (kind, key)
                assert r["meets"] == meets(r["value"], b)
    for kind, rows in seeds["pooled"]["kinds"].items():
        for key, *_ in ROWS:
            own = [s["kinds"][kind][key] for s in seeds["seeds"].values()]
            c = rows[key]["cohorts"]
            assert c["n"] == len(own) and c["meets"] == sum(o["meets"] for o in own)
            assert [c["PASS"], c["undecided"], c["FAIL"]] == [sum(o["verdict"] == v for o in own) for v in
                                                              ("PASS", UNDECIDED, "FAIL")]  # fmt: skip

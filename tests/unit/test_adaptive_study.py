"""The adaptive-vs-fixed experiment with virtual subjects (models/adaptive_study.py, adaptive_figures.py,
models/report/adaptive.py, `aclab adaptive-study`) on a tiny cohort: 4 subjects × (1 path + 1 target task)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from backend.cli import main
from device.contract import COL, T
from device.default_protocol import DEFAULT_PROTOCOL
from device.virtual.cohort import simulate_trial
from device.virtual.params import draw_subjects, population
from models.adaptive_figures import ACCIDENTAL_MARGIN, FIGURES, compare, pooled_compare, subject_figures
from models.adaptive_study import (
    ORDERS,
    TRAIN_SEED_OFFSET,
    assign_orders,
    fit_recognisers,
    run_adaptive_study,
    train_recognisers,
    training_segments,
)
from models.report.adaptive import write_report

SPECS = [DEFAULT_PROTOCOL[5], DEFAULT_PROTOCOL[10]]  # a 1-obstacle path, a 3-target reaching task


@pytest.fixture(scope="module")
def study():
    return run_adaptive_study(4, SPECS, model_name="baseline", policy="yield", sp=0.9, seed=1, n_train=2)


@pytest.fixture(scope="module")
def result(study):
    return compare(study, n_boot=400, boot_seed=0)


def test_the_adaptive_block_lowers_the_intentional_push_force(result):
    for name in ("push_mean", "push_peak"):
        d = result["figures"][name]["difference"]
        assert d["hi"] < 0.0, (name, d)  # the whole paired interval below 0
    assert result["push_lowered"] is True
    fixed, adaptive = (result["figures"]["push_mean"][b]["value"] for b in ("fixed", "adaptive"))
    assert adaptive < 0.6 * fixed  # yielding to 10 % stiffness: the push falls by far more than noise


def test_the_force_baselines_false_yields_are_what_deepen_accidental_contacts(result):
    """docs/adaptive/findings.md: under the force baseline accidental contacts get deeper (its pooled interval
    lies above 0 at every Sp). The cause, per subject of the tiny cohort: a subject whose accidental contacts
    were never yielded to keeps them as deep as under the fixed constraint; those with false yields get
    them deeper on average."""
    fy = np.array(result["per_subject"]["adaptive"]["false_yields"])
    d = np.array(result["per_subject"]["adaptive"]["accidental_pen"]) - np.array(
        result["per_subject"]["fixed"]["accidental_pen"]
    )
    assert (fy == 0).any() and (fy > 0).any()  # both kinds of subject in the cohort
    assert np.all(np.abs(d[fy == 0]) < 0.02e-3)  # no false yield: as deep as when fixed
    assert d[fy > 0].mean() > 0.1e-3  # false yields: deeper, by more than tremor
    assert result["figures"]["accidental_pen"]["difference"]["value"] > 0.0


@pytest.fixture(scope="module")
def three():
    """Issue 17's experiment on 8 study subjects of seed 1 (not a seed of docs/adaptive/findings.md) for the
    three recognisers at Sp 0.9, Γ from 12 validation subjects of a 24-subject training cohort."""
    return {
        m: run_adaptive_study(8, SPECS, model_name=m, policy="yield", sp=0.9, seed=1, n_train=24)
        for m in ("baseline", "stnn", "hmm")
    }


@pytest.mark.slow
def test_every_recogniser_lowers_the_push_and_the_force_baseline_deepens_accidental_contacts_most(three):
    """What the pooled findings over seeds 41–45 support, replicated on another cohort: each recogniser
    lowers the mean intentional push force (interval below 0: 5 of 5 cohorts for each at Sp 0.9); the force
    baseline makes accidental contacts deeper (interval above 0: 4 of 5 cohorts); the StNN and the HMMs
    make them less deep than the baseline does on the same subjects (paired by subject; point value lower
    in 5 of 5 cohorts for each)."""
    res = {m: compare(st, 400) for m, st in three.items()}
    for m, r in res.items():
        assert r["figures"]["push_mean"]["difference"]["hi"] < 0.0, m
        assert r["push_lowered"] is True
    assert res["baseline"]["figures"]["accidental_pen"]["difference"]["lo"] > 0.0
    per = {m: subject_figures(st) for m, st in three.items()}
    k = FIGURES.index("accidental_pen")
    deeper = {m: p["adaptive"][:, k] - p["fixed"][:, k] for m, p in per.items()}  # the same 8 people in each
    for m in ("stnn", "hmm"):
        assert np.nanmean(deeper["baseline"] - deeper[m]) > 0.0, m


def test_the_margin_verdict_follows_the_interval(result):
    hi = result["figures"]["accidental_pen"]["difference"]["hi"]
    assert result["accidental_within_margin"] is (hi <= ACCIDENTAL_MARGIN)
    assert result["margin"] == ACCIDENTAL_MARGIN == 0.2e-3


def test_gamma_comes_from_other_people_than_the_study_subjects(study):
    """The recogniser is fitted, and Γ taken, on the training cohort (seed + TRAIN_SEED_OFFSET, codes T…):
    no study subject (codes V…, the study seed) is among them, as people or as codes."""
    assert TRAIN_SEED_OFFSET != 0 and study.settings["train_seed"] == study.settings["seed"] + TRAIN_SEED_OFFSET
    segs = training_segments(SPECS[:1], study.settings["seed"], 2)
    assert {s.subject for ss in segs.values() for s in ss} == {"T01", "T02"}

    def person(p):
        return tuple(v for k, v in p.to_dict().items() if k not in ("code", "index"))

    scored = {person(p) for p in draw_subjects(4, study.settings["seed"], population("novice"))}
    trained = {person(p) for p in draw_subjects(2, study.settings["train_seed"], population("novice"), prefix="T")}
    assert not scored & trained
    assert {tr.meta["subject"] for tr in study.trials} == {"V01", "V02", "V03", "V04"}


def test_gamma_at_several_levels_from_one_fit_equals_one_fit_per_level():
    sps = [0.8, 0.9, 0.99]
    many = fit_recognisers(SPECS[:1], "baseline", sps, 1, n_train=2)
    for sp, recs in zip(sps, many):
        one = train_recognisers(SPECS[:1], "baseline", sp, 1, n_train=2)
        assert {k: r.gamma for k, r in recs.items()} == {k: r.gamma for k, r in one.items()}
        assert all(r.sp == sp for r in recs.values())
    assert [m["path"].gamma for m in many] == sorted(m["path"].gamma for m in many)  # stricter Sp, higher Γ
    with pytest.raises(ValueError, match="sp"):  # recognisers fitted at another level are refused
        run_adaptive_study(2, SPECS[:1], sp=0.9, seed=1, n_train=2, recognisers=many[2])


def test_pooled_figures_of_one_study_are_its_own_and_of_two_the_mean_over_all_subjects(study, result):
    per = subject_figures(study)
    one = pooled_compare([per], n_boot=50)
    for name in FIGURES:
        for part in ("fixed", "adaptive", "difference"):
            assert one["figures"][name][part]["value"] == pytest.approx(
                result["figures"][name][part]["value"], nan_ok=True
            )
    half = {b: v[:2] for b, v in per.items()}
    rest = {b: v[2:] for b, v in per.items()}
    two = pooled_compare([half, rest], n_boot=200)
    assert two["n_studies"] == 2 and two["n_subjects"] == 4
    for k, name in enumerate(FIGURES):
        d = two["figures"][name]["difference"]
        want = np.nanmean(per["adaptive"][:, k] - per["fixed"][:, k])
        assert d["value"] == pytest.approx(want, nan_ok=True)
        if d["lo"] is not None:
            assert d["lo"] <= d["value"] <= d["hi"]


def test_block_orders_are_balanced_and_seeded():
    for n in (2, 5, 6, 9):
        for seed in (0, 1, 7):
            orders = assign_orders(n, seed)
            counts = [orders.count(o) for o in ORDERS]
            assert sum(counts) == n and abs(counts[0] - counts[1]) <= 1
            assert assign_orders(n, seed) == orders
    assert len({tuple(assign_orders(8, s)) for s in range(6)}) > 1  # the seed matters


def test_the_session_follows_each_subjects_order(study):
    for i, order in enumerate(study.orders):
        blocks = [tr.block for tr in study.trials if tr.subject == i]
        assert blocks == [b for b in order.split("-") for _ in SPECS]
        assert [tr.position for tr in study.trials if tr.subject == i] == [0, 0, 1, 1]


def test_same_seed_same_figures():
    again = compare(run_adaptive_study(2, SPECS[:1], sp=0.9, seed=1, n_train=2), n_boot=50)
    twice = compare(run_adaptive_study(2, SPECS[:1], sp=0.9, seed=1, n_train=2), n_boot=50)
    assert json.dumps(again, sort_keys=True) == json.dumps(twice, sort_keys=True)


def test_the_blocks_differ_only_by_the_assist(study):
    """Paired trial streams: with no decision ever, the adaptive trial would be the fixed one — so the
    rows before the first decision of a subject's adaptive trial equal the fixed trial's."""
    for i in range(2):
        for j in range(len(SPECS)):
            fx, ad = (
                next(tr for tr in study.trials if (tr.subject, tr.block, tr.task_index) == (i, b, j))
                for b in ("fixed", "adaptive")
            )
            first = int(np.argmax(ad.channels["scale"] < 1.0))
            assert first > 100
            cols = [c for c in range(len(COL)) if c != COL["t_cpu"]]
            np.testing.assert_array_equal(ad.samples[:first][:, cols], fx.samples[:first][:, cols])


def _brute(trials) -> dict:
    """The block figures by plain loops over the stored rows and channels."""
    push, peaks, total, acc, fy, lat = [], [], 0.0, [], 0, []
    for tr in trials:
        rows, ch = tr.samples, tr.channels
        total += len(rows) * T
        trial_push = []
        segs: dict[int, list[int]] = {}
        for k, r in enumerate(rows):
            if r[COL["intent"]] == 1 and r[COL["penetration"]] > 0:
                trial_push.append(math.hypot(r[COL["fx"]], r[COL["fy"]]))
            if ch["segment"][k] >= 0:
                segs.setdefault(int(ch["segment"][k]), []).append(k)
        push += trial_push
        if trial_push:
            peaks.append(max(trial_push))
        for ks in segs.values():
            votes = sum(1 if rows[k, COL["intent"]] > 0 else -1 if rows[k, COL["intent"]] < 0 else 0 for k in ks)
            decided = [k for k in ks if ch["decision"][k] == 1]
            if votes < 0:
                acc.append(max(rows[k, COL["penetration"]] for k in ks))
                fy += bool(decided)
            elif votes > 0 and decided:
                lat.append(rows[decided[0], COL["t_sim"]] - rows[ks[0], COL["t_sim"]])
    mean = lambda x: sum(x) / len(x) if x else math.nan  # noqa: E731
    return {"push_mean": mean(push), "push_peak": mean(peaks), "time": total, "accidental_pen": mean(acc),
            "false_yields": fy / len(trials), "latency": mean(lat)}  # fmt: skip


def test_the_figures_against_a_brute_force_computation(study, result):
    per = subject_figures(study)
    for block in ("fixed", "adaptive"):
        want = _brute([tr for tr in study.trials if tr.subject == 1 and tr.block == block])
        for k, name in enumerate(FIGURES):
            got = per[block][1, k]
            assert (math.isnan(got) and math.isnan(want[name])) or got == pytest.approx(want[name], rel=1e-12), name
            assert result["per_subject"][block][name][1] == (None if math.isnan(got) else pytest.approx(got))
    d = result["figures"]["push_mean"]["difference"]["value"]
    assert d == pytest.approx(float(np.nanmean(per["adaptive"][:, 0] - per["fixed"][:, 0])))


def test_the_report_files(result, tmp_path):
    files = write_report(result, tmp_path)
    page = files["html"].read_text()
    assert 'id="adaptive-vs-fixed"' in page and "push_mean" in page
    rows = files["adaptive_vs_fixed"].read_text().splitlines()
    assert rows[0].startswith("figure,unit,fixed_value") and len(rows) == 1 + len(FIGURES)
    assert json.loads(files["json"].read_text())["figures"].keys() == result["figures"].keys()


def _cli(monkeypatch, capsys, tmp_path, *args) -> tuple[int, str]:
    monkeypatch.setenv("ACLAB_DATA_DIR", str(tmp_path))
    monkeypatch.delenv("DATABASE_URL", raising=False)
    try:
        code = main(["adaptive-study", *args])
    except SystemExit as exc:  # argparse's own refusals
        code = exc.code
    return code, capsys.readouterr().err


@pytest.mark.parametrize(
    "args, flag",
    [
        (["--subjects", "1"], "--subjects"),
        (["--train-subjects", "1"], "--train-subjects"),
        (["--sp", "1.5"], "--sp"),
        (["--sp", "0"], "--sp"),
        (["--policy", "none"], "--policy"),
        (["--model", "oracle"], "--model"),
        (["--model", "pboost:hand"], "--model"),
        (["--tasks", "0,99"], "--tasks"),
        (["--tasks", "a"], "--tasks"),
        (["--floor", "0"], "--floor"),
        (["--policy", "modulate", "--ramp", "0.2"], "--ramp"),
        (["--preset", "surgeon"], "--preset"),
        (["--boot", "0"], "--boot"),
    ],
)
def test_the_cli_refuses_bad_options(monkeypatch, capsys, tmp_path, args, flag):
    code, err = _cli(monkeypatch, capsys, tmp_path, *args)
    assert code == 2 and flag in err, err


def test_the_cli_runs_a_tiny_study_and_writes_the_report(monkeypatch, capsys, tmp_path):
    out = tmp_path / "report"
    args = ["--subjects", "2", "--train-subjects", "2", "--tasks", "5", "--boot", "100", "--out", str(out), "--json"]
    code, _ = _cli(monkeypatch, capsys, tmp_path, *args)
    assert code == 0
    saved = json.loads((out / "adaptive.json").read_text())
    assert saved["settings"]["subjects"] == 2 and saved["settings"]["tasks"] == ["path"]
    assert sorted(saved["orders"]) == sorted(ORDERS)
    assert (out / "csv" / "adaptive_subjects.csv").read_text().count("\n") == 1 + 2 * 2


@pytest.mark.slow  # 8 training trials before the refusal
def test_a_training_cohort_without_both_labels_is_refused_naming_the_option(monkeypatch, capsys, tmp_path):
    code, err = _cli(monkeypatch, capsys, tmp_path, "--subjects", "2", "--train-subjects", "4", "--tasks", "0,10")
    assert code == 2 and "--train-subjects" in err and "unintentional" in err


class ConstantScale:
    """An assist that always scales the constraint by s (a wall yielded from the start)."""

    def __init__(self, s):
        self.s = s

    def scale(self, t, element, penetration):
        return self.s

    def observe(self, sample):
        pass


def test_a_virtual_subject_pushes_less_hard_and_deeper_into_a_softer_wall():
    """The push is regulated towards a planned tip position (CorrectingHand): at 30 % stiffness the
    intentional push force falls and the tip goes deeper (the hand's displacement meets less resistance)."""
    subj = draw_subjects(1, 3, population("novice"))[0]
    rows = {
        s: simulate_trial(subj, SPECS[0], 3, 0, assist=None if s == 1.0 else ConstantScale(s))[0] for s in (1.0, 0.3)
    }
    f, pen = {}, {}
    for s, r in rows.items():
        push = (r[:, COL["intent"]] == 1) & (r[:, COL["penetration"]] > 0)
        assert push.sum() > 200
        f[s] = float(np.hypot(r[push, COL["fx"]], r[push, COL["fy"]]).mean())
        pen[s] = float(r[push, COL["penetration"]].max())
    # between a force-defined push (same force whatever the wall) and a displacement-defined one (30 %):
    # the effort k_effort·|plan − tip| falls as the tip gets closer to where the subject wants it
    assert 0.3 * f[1.0] < f[0.3] < 0.8 * f[1.0]
    assert pen[0.3] > pen[1.0]


@pytest.mark.slow  # a small study with the device-set prefix boosting
def test_a_device_set_recogniser_runs_in_the_adaptive_block_as_its_replay_does():
    """The adaptive block runs on the compiled engine, the recogniser fed between kernel calls with each row:
    its channels equal the offline replay of the recorded rows (scaled), so the live stream got the device
    signals of every row as the replay does."""
    from models.replay import replay

    study = run_adaptive_study(2, [DEFAULT_PROTOCOL[5]], model_name="pboost:device", sp=0.9, seed=3, n_train=2)
    rec = study.recognisers["path"]
    assert rec.model.name == "pboost" and rec.model.feature_set == "device"
    for tr in (t for t in study.trials if t.block == "adaptive"):
        from device.adaptation import make_policy

        again = replay(tr.samples, rec.model, make_policy("yield"), rec.gamma, scaled=True, task_kind="path")
        for k in ("segment", "score", "decision", "scale"):
            np.testing.assert_allclose(again[k], tr.channels[k], rtol=0, atol=1e-9, equal_nan=True)
        assert np.isfinite(tr.channels["score"]).any()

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
from models.adaptive_figures import ACCIDENTAL_MARGIN, FIGURES, compare, subject_figures
from models.adaptive_study import ORDERS, assign_orders, run_adaptive_study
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


@pytest.mark.xfail(
    strict=True,
    reason="finding: the force baseline (the simplest rule) is not safe to adapt on — its false yields on long "
    "accidental contacts (leaning on a helpful wall, the path's end) let the hand's displacement sink the tip "
    "deeper, beyond the +0.2 mm margin, at every Sp and training size tried (docs/adaptive/findings.md); "
    "the HMM recogniser below keeps the margin",
)
def test_accidental_penetration_does_not_grow_beyond_the_margin(result):
    assert result["figures"]["accidental_pen"]["difference"]["hi"] <= ACCIDENTAL_MARGIN


@pytest.mark.slow
def test_an_hmm_recogniser_lowers_the_push_force_and_keeps_accidental_contacts_within_the_margin():
    """Issue 17's experiment on a small cohort (8 study subjects) with the thesis's parallel HMMs, Γ at Sp 0.9
    taken on 12 validation subjects (a 24-subject training cohort): the paired interval of the mean
    intentional push force lies below 0 and accidental contacts get at most 0.2 mm deeper."""
    hmm = compare(run_adaptive_study(8, SPECS, model_name="hmm", policy="yield", sp=0.9, seed=1, n_train=24), 400)
    push, pen = (hmm["figures"][k]["difference"] for k in ("push_mean", "accidental_pen"))
    assert push["hi"] < 0.0, push
    assert pen["hi"] <= ACCIDENTAL_MARGIN, pen
    assert hmm["push_lowered"] is True and hmm["accidental_within_margin"] is True
    fy = hmm["figures"]["false_yields"]["adaptive"]["value"]
    assert fy < 0.25, fy  # far fewer false yields than the force baseline's ≈ 0.5 per trial


def test_the_margin_verdict_follows_the_interval(result):
    hi = result["figures"]["accidental_pen"]["difference"]["hi"]
    assert result["accidental_within_margin"] is (hi <= ACCIDENTAL_MARGIN)
    assert result["margin"] == ACCIDENTAL_MARGIN == 0.2e-3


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

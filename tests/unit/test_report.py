"""models/report on a small synthetic study: every section and table present, CSVs parse and carry the
thesis's reference columns, the PDF and ZIP open."""

from __future__ import annotations

import csv
import json
import re
import zipfile

import numpy as np
import pytest

from models import evaluation as ev
from models import thesis
from models.evaluation.summary import analyse_heldout
from models.report import ExampleTrial, ScoreTrace, Study, TaskStudy, library_versions, section_ids, write_report
from models.report.online import online_tables
from models.report.table import display
from models.report.tmin_tables import headline_table, thesis_table
from models.segments import Segment

NAMES = ("HMM", "StNN", "SpNN", "baseline", "contact time")


def synthetic_task(kind: str, seed: int, with_analysis: bool = True) -> TaskStudy:
    rng = np.random.default_rng(seed)
    times = ev.default_times(2.0)
    n_pos, n_neg = 30, 40
    labels = np.r_[np.ones(n_pos, int), -np.ones(n_neg, int)]
    pen = np.vstack([np.tile(1e-3 * np.minimum(times / 1.0, 1.0), (n_pos, 1)), np.zeros((n_neg, len(times)))])
    evals, traces, conf, all_scores = [], [], [], []
    for k, name in enumerate(NAMES):
        gain = 3.0 / (k + 1)
        scores = rng.normal(size=(n_pos + n_neg, len(times))) + gain * times * (labels[:, None] == 1)
        e = ev.evaluate_scores(name, scores, labels, times, penetration=pen, atp=1.1)
        evals.append(e)
        all_scores.append(scores)
        conf += ev.confusion_entries(e, scores, labels)
        traces += [ScoreTrace(name, 1, "seg 0", times, scores[0]), ScoreTrace(name, -1, "seg 40", times, scores[40])]
    t = np.arange(0, 3.0, 1e-3)
    geometry = (
        {
            "path": [[0, 0], [0.05, 0.01], [0.1, 0.0]],
            "tube_radius": 0.003,
            "obstacles": [[0.05, 0.01]],
            "obstacle_radius": 0.006,
        }
        if kind == "path"
        else {
            "centre": [0, 0],
            "targets": [[0.04, 0], [0, 0.04]],
            "walls": [
                {"a": [0.03, -0.01], "b": [0.03, 0.01], "helpful": False},
                {"a": [-0.01, 0.05], "b": [0.01, 0.05], "helpful": True},
            ],
        }
    )
    ex = ExampleTrial(
        7,
        t,
        0.1 * t / 3,
        0.002 * np.sin(t),
        np.clip(np.sin(3 * t), 0, None),
        [(0.0, 1.05, 1), (2.1, 3.0, -1)],
        geometry,
    )
    agreement = {"n": 68, "accuracy": 0.95, "kappa": 0.9, "confusion": [[38, 2], [1, 27]]}
    return TaskStudy(
        kind,
        {
            "id": seed,
            "split": "random",
            "seed": seed,
            "sizes": {
                "train": {"intentional": 31, "unintentional": 41},
                "validation": {"intentional": n_pos, "unintentional": n_neg},
            },
        },
        evals,
        1.0e-3,
        1.1,
        ex,
        traces,
        agreement,
        conf,
        {} if not with_analysis else analyse_heldout(list(NAMES), all_scores, _segments(labels, rng), times, n_boot=50),
    )


def _segments(labels: np.ndarray, rng) -> list[Segment]:
    """Validation segments of 6 subjects: intentional ones last 1.8 s (peak at 1 s), the others 0.1–0.7 s."""
    out = []
    for i, lab in enumerate(labels):
        n = 1800 if lab == 1 else int(rng.integers(100, 700))
        pen = 1e-3 * np.minimum(np.arange(n) / 1000, 1.0) if lab == 1 else np.zeros(n)
        out.append(Segment(i, f"S{i % 6}", "path", 0, n, 0.0, n / 1000, np.ones(n), pen, label=int(lab)))
    return out


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    study = Study(
        "synthetic study",
        [synthetic_task("path", 1), synthetic_task("target", 2, with_analysis=False)],
        {
            "seed": 5,
            "training_mode": "prefixes",
            "decision rule": "intentional iff score > Γ(t)",
            "versions": library_versions(),
            "datasets": [{"id": 1, "trial_ids": list(range(1, 241)), "filters": {"source": "virtual"}}],
        },
    )
    return study, write_report(study, tmp_path_factory.mktemp("report"))


def test_html_has_every_section_and_local_plotly(report):
    study, files = report
    page = files.html.read_text()
    for sid in section_ids(study):
        assert f'id="{sid}"' in page, sid
    for kind in ("path", "target"):
        for fig in ("example_trial", "score_traces", "roc", "auc", "sensitivity"):
            assert f'id="fig-{kind}_{fig}"' in page
        for name in NAMES:
            assert f'id="table-{kind}_tmin_{name.lower()}"' in page
    scripts = re.findall(r'<script src="([^"]+)"', page)
    assert scripts == ["plotly.min.js"]
    assert (files.folder / "plotly.min.js").stat().st_size > 1_000_000
    assert "cdn" not in page.lower()


def _read_csv(files, key):
    with open(files.folder / "csv" / f"{key}.csv", newline="") as fh:
        return list(csv.reader(fh))


def _numeric(cell: str) -> bool:
    if cell == "":
        return True
    float(cell)  # raises on formatted text ("0.350 (0.66)", "80 %", "0.875*")
    return True


def test_tmin_csv_has_this_run_and_thesis_columns(report):
    study, files = report
    for task in study.tasks:
        for e in task.evaluations:
            rows = _read_csv(files, f"{task.task_kind}_tmin_{e.name.lower()}")
            assert rows[0][:9] == [
                "task",
                "sp_level",
                "classifier",
                "source",
                "t_s",
                "penetration_mm",
                "se",
                "reached",
                "marked",
            ] and len(rows) == 1 + len(thesis.SP_LEVELS)
            for r, trow, level in zip(rows[1:], e.tmin, thesis.SP_LEVELS):
                assert float(r[1]) == level and float(r[4]) == pytest.approx(trow.t, abs=1e-4)
                assert float(r[5]) == pytest.approx(trow.penetration * 1e3, abs=1e-4)
                assert (r[7], r[8]) == (str(int(trow.reached)), str(int(trow.marked)))
                ref = thesis.reference_row(task.task_kind, e.name, level)
                assert r[10] == (f"{ref.t:g}" if ref else "")
                assert all(_numeric(c) for c in r[4:])
    # thesis Table 3.4's last row as the reference columns: 3.580 s, 0.11 mm, marked
    last = _read_csv(files, "path_tmin_spnn")[-1]
    assert (float(last[10]), float(last[11]), last[12]) == (3.58, 0.11, "1")
    app = _read_csv(files, "target_app_atp")
    assert app[1][0] == "APP_mm" and float(app[1][1]) == pytest.approx(study.tasks[1].app * 1e3)
    assert float(app[1][2]) == 0.75 and float(app[2][2]) == 2.03


def test_curve_csvs_hold_every_point(report):
    study, files = report
    task = study.tasks[0]
    auc_rows = _read_csv(files, "path_curve_auc")[1:]
    assert len(auc_rows) == sum(len(e.times) for e in task.evaluations)
    e = task.evaluations[0]
    mine = [float(r[2]) for r in auc_rows if r[0] == e.name]
    np.testing.assert_allclose(mine, e.auc, atol=1e-6)
    sens = _read_csv(files, "path_curve_sensitivity")[1:]
    assert len(sens) == sum(len(e.levels) * len(e.times) for e in task.evaluations)
    roc = _read_csv(files, "path_curve_roc")[1:]
    assert {r[1] for r in roc} == {"0.1", "0.25", "0.5", "1", "2"}
    sizes = _read_csv(files, "path_dataset")
    assert sizes[-1] == ["total", "61", "81", "142"]


def _pdf_text(files) -> tuple[list, str]:
    from pypdf import PdfReader

    reader = PdfReader(files.pdf)
    text = "\n".join(p.extract_text() for p in reader.pages)
    return reader.pages, " ".join(text.split())  # wrapped cells: line breaks become spaces


def test_pdf_pages_are_uniform_a4(report):
    study, files = report
    data = files.pdf.read_bytes()
    assert data.startswith(b"%PDF-1.") and data.rstrip().endswith(b"%%EOF")
    pages, _ = _pdf_text(files)
    sizes = {(round(float(p.mediabox.width), 2), round(float(p.mediabox.height), 2)) for p in pages}
    assert sizes == {(841.68, 595.44)}  # A4 landscape (297 × 210 mm) on every page
    # headline + reproducibility + per task: first tables, 5 figures, tmin/roc/confusion/findings tables;
    # with the conventions analysis (path) 2 more figures and conventions/trigger/active/comparisons tables;
    # long tables continue on further pages, so at least that many
    assert len(pages) == files.pdf_pages >= 2 + (1 + 7 + 8) + (1 + 5 + 4)


def test_pdf_text_holds_every_headline_cell_in_full(report):
    study, files = report
    _, text = _pdf_text(files)
    for head in (headline_table(study), thesis_table(study)):
        for row in head.rows:
            for c in row:
                assert " ".join(str(c).split()) in text, c
        for h in head.header:
            assert " ".join(h.split()) in text, h
    long_cells = [c for r in thesis_table(study).rows for c in r if len(str(c)) > 18]
    assert long_cells, "the synthetic study has long thesis cells (e.g. '1.575* (Se = 83.3 %) (1.00)')"
    # and the long tables too: every cell of the trigger table (20 columns), formatted as displayed
    trig = next(t for t in online_tables(study.tasks[0]) if t.key == "path_trigger")
    for row in trig.rows:
        for c in row:
            assert display(c) in text, c


def test_zip_opens_with_expected_members(report):
    study, files = report
    with zipfile.ZipFile(files.zip) as z:
        assert z.testzip() is None
        names = set(z.namelist())
        assert {"index.html", "plotly.min.js", "report.pdf", "study.json"} <= names
        assert {f"csv/{p.name}" for p in files.csv} <= names
        back = Study.from_dict(json.loads(z.read("study.json")))
    assert back.tasks[1].evaluations[2].tmin == study.tasks[1].evaluations[2].tmin
    assert {"csv/headline_trigger.csv", "csv/thesis_tmin.csv", "csv/target_curve_example_trial.csv"} <= names


def test_headline_table_is_the_trigger_convention_at_held_out_operating_points(report):
    """The report's headline: per task and Sp level, each classifier's median latency with its realised
    false-alarm share, from the held-out analysis (the task without one shows dashes), and its title says so."""
    study, files = report
    head = headline_table(study)
    assert "trigger convention" in head.title and "held-out" in head.title and head.key == "headline_trigger"
    assert len(head.rows) == 2 * len(thesis.SP_LEVELS) and head.header[2:] == [
        f"{n} median latency s (false alarms)" for n in NAMES
    ]
    rows = {(r["who"], r["figure"], r["level"]): r for r in study.tasks[0].analysis["heldout"]["labels"]["rows"]}
    med, fa = rows[("HMM", "latency_median", 0.9)]["value"], rows[("HMM", "false_alarm", 0.9)]["value"]
    path90 = next(r for r in head.rows if r[:2] == ["path", "90 %"])
    assert path90[2] == (f"{med:.3f}" if med < 4 else "≥ 4") + f" ({fa:.2f})"
    assert all(c == "—" for r in head.rows if r[0] == "target" for c in r[2:])
    csv_rows = _read_csv(files, "headline_trigger")
    assert csv_rows[0][:5] == ["task", "sp_level", "classifier", "against", "median_latency_s"]
    assert len(csv_rows) - 1 == len(thesis.SP_LEVELS) * len(NAMES)
    for r in csv_rows[1:]:
        assert r[0] == "path" and r[3] == "labels" and all(c == "" or _numeric(c) for c in (r[1], *r[4:]))


def test_thesis_table_rows(report):
    study, files = report
    head = thesis_table(study)
    assert head.title.startswith("Thesis convention") and head.key == "thesis_tmin"
    assert len(head.rows) == 2 * len(thesis.SP_LEVELS)
    assert head.rows[0][:2] == ["path", "80 %"] and head.rows[0][3] == "0.284 (0.48)"
    # HMM, StNN, SpNN with their thesis columns; the baseline has none
    assert head.header[2:] == [
        "HMM s (mm)",
        "HMM thesis s (mm)",
        "StNN s (mm)",
        "StNN thesis s (mm)",
        "SpNN s (mm)",
        "SpNN thesis s (mm)",
        "baseline s (mm)",
        "contact time s (mm)",
    ]
    # the CSV: one row per (task, Sp level, classifier, source) with numbers and 0/1 flags, never text
    rows = _read_csv(files, "thesis_tmin")
    assert rows[0] == ["task", "sp_level", "classifier", "source", "t_s", "penetration_mm", "se", "reached", "marked"]
    assert len(rows) - 1 == 2 * len(thesis.SP_LEVELS) * (len(NAMES) + 3)
    for r in rows[1:]:
        assert all(_numeric(c) for c in (r[1], *r[4:])) and r[7] in ("0", "1") and r[8] in ("0", "1")
    thesis_row = next(r for r in rows if r[:4] == ["path", "0.8", "HMM", "thesis"])
    assert (float(thesis_row[4]), float(thesis_row[5])) == (0.284, 0.48)
    e = study.tasks[1].evaluations[2]  # target SpNN, this run
    mine = next(r for r in rows if r[:4] == ["target", "0.99", e.name, "this run"])
    assert float(mine[4]) == pytest.approx(e.tmin[-1].t, abs=1e-4) and mine[8] == str(int(e.tmin[-1].marked))


def test_findings_table_checks_the_thesis_statements(report):
    study, files = report
    rows = _read_csv(files, "target_findings")[1:]  # without the conventions analysis: point values
    # synthetic scores: gain · t separates the classes more with time for every classifier
    grows = [r for r in rows if "AUC grows" in r[0]]
    assert len(grows) == len(NAMES) and all(r[2] == "yes" for r in grows)
    assert {r[2] for r in rows if "higher Sp" in r[0]} == {"by construction"}
    e = study.tasks[1].evaluations[0]
    a0, a1 = e.auc[np.argmin(abs(e.times - 0.1))], e.auc[np.argmin(abs(e.times - 1.0))]
    assert grows[0][1] == f"{a0:.3f} → {a1:.3f}"
    order = [r for r in rows if r[0].startswith("fastest")]
    assert len(order) == 1 and order[0][2] in ("yes", "no")


def test_conventions_sections_from_the_analysis(report):
    study, files = report
    page = files.html.read_text()
    for key in ("path_conventions", "path_trigger", "path_active_auc", "path_comparisons", "path_baseline_flags"):
        assert f'id="table-{key}"' in page, key
    assert 'id="fig-path_survival"' in page and 'id="fig-path_trigger"' in page
    conv = _read_csv(files, "path_conventions")
    assert [r[0] for r in conv[1:4]] == ["thesis", "active", "trigger"]
    trig = _read_csv(files, "path_trigger")
    assert trig[0][:5] == ["classifier", "Sp level", "nominal false alarms", "false alarms", "fa lo"]
    for r in trig[1:]:  # numeric columns: numbers or empty (never formatted text)
        assert all(c == "" or float(c) == float(c) for c in r[1:])
    rows = _read_csv(files, "path_findings")[1:]
    status = {r[0]: r[-1] for r in rows}
    assert all(v == "by construction" for k, v in status.items() if "higher Sp" in k)
    assert set(status.values()) <= {"holds", "fails", "undecided", "by construction"}
    grow = next(r for r in rows if r[0] == "HMM: AUC grows with time (active AUC 0.25 s − 0.1 s > 0)")
    act = next(a for a in study.tasks[0].analysis["active"] if a["name"] == "HMM")
    j = [int(np.argmin(np.abs(np.asarray(act["times"]) - t))) for t in (0.25, 0.1)]
    assert float(grow[1]) == pytest.approx(act["auc"][j[0]] - act["auc"][j[1]], abs=1e-6)  # rows keep 6 digits
    lo, hi = float(grow[2]), float(grow[3])
    assert grow[-1] == ("holds" if lo > 0 else "fails" if hi < 0 else "undecided")
    surv = _read_csv(files, "path_curve_survival")
    assert float(surv[1][1]) == 1.0 and float(surv[-1][1]) == 0.0  # intentional contacts last 1.8 s


def test_reproducibility_section_is_tables_with_a_raw_json_download(report):
    study, files = report
    page = files.html.read_text(encoding="utf-8")
    sec = page[page.index('<section id="reproducibility">') :]
    sec = sec[: sec.index("</section>")]
    assert "<pre" not in sec and sec.count("<table") >= 3  # settings, versions, datasets
    assert 'id="table-reproducibility_versions"' in sec and "<td>numpy</td>" in sec
    assert "\\u" not in sec and "Γ(t)" in sec  # no JSON escapes: Γ is itself
    assert "1–240 (240 ids)" in sec  # long id lists as ranges
    assert re.search(r'<a id="raw-json" href="reproducibility.json" download>', sec)
    raw = (files.folder / "reproducibility.json").read_text(encoding="utf-8")
    assert "\\u" not in raw and json.loads(raw) == study.reproducibility
    with zipfile.ZipFile(files.zip) as z:
        assert "reproducibility.json" in z.namelist()


def test_figure_captions_count_the_segments_in_contact(report):
    study, files = report
    page = files.html.read_text(encoding="utf-8")
    s = study.tasks[0].analysis["survival"]
    times = np.asarray(s["times"])
    j = [int(np.argmin(np.abs(times - t))) for t in (0.1, 0.25, 0.5, 1.0, 2.0)]
    counts = (
        f"intentional {' / '.join(str(s['n_intentional'][i]) for i in j)}; "
        f"unintentional {' / '.join(str(s['n_unintentional'][i]) for i in j)}"
    )
    assert s["n_unintentional"][j[-1]] == 0 < s["n_unintentional"][j[0]]  # the counts change over time
    for key in ("path_roc", "path_auc", "path_sensitivity", "path_survival", "path_trigger"):
        fig = page[page.index(f'id="fig-{key}"') :]
        assert counts in fig[: fig.index("</p>")], key
    _, text = _pdf_text(files)
    assert counts in text


def test_rebase_moves_relative_links_only():
    from models.report.html import rebase

    page = '<script src="plotly.min.js"></script><a href="csv/a.csv">a</a><a href="#x">x</a><a href="/abs">b</a>'
    assert rebase(page, "/api/reports/3/") == (
        '<script src="/api/reports/3/plotly.min.js"></script>'
        '<a href="/api/reports/3/csv/a.csv">a</a><a href="#x">x</a>'
        '<a href="/abs">b</a>'
    )

"""Report assembly: `write_report(study, folder)` writes

index.html        interactive plotly figures (plotly.min.js copied beside it — no CDN) and all tables
report.pdf        the same figures and tables on uniform A4 landscape pages (models.report.pdf)
csv/<key>.csv     every table (numeric columns) and every curve
study.json        the study data (rebuild the report with `Study.from_dict`)
reproducibility.json  the raw reproducibility record (the HTML shows it as tables)
report.zip        all of the above
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass
from pathlib import Path

from models.report.curves import curve_tables
from models.report.figures import all_figures
from models.report.html import render_html, section_ids
from models.report.online import online_figures, online_tables, survival_table
from models.report.repro import RAW_JSON, raw_json, repro_tables
from models.report.repro import SECTION as REPRO_SECTION
from models.report.study import ExampleTrial, ScoreTrace, Study, TaskStudy, library_versions
from models.report.table import Table
from models.report.tables import all_tables
from models.report.tmin_tables import headline_table

__all__ = [
    "write_report",
    "ReportFiles",
    "Study",
    "TaskStudy",
    "ExampleTrial",
    "ScoreTrace",
    "library_versions",
    "headline_table",
    "section_ids",
    "Table",
]

PLOTLY_JS = "plotly.min.js"


@dataclass
class ReportFiles:
    folder: Path
    html: Path
    pdf: Path
    zip: Path
    csv: list[Path]
    pdf_pages: int
    headline: Path | None = None  # headline.json, when the analysis replicated over cohorts

    def to_dict(self) -> dict:
        """The files for an API answer (not device.json_fields: paths as strings, the CSVs by name only,
        `headline` only when written; there is no reader)."""
        return {
            "folder": str(self.folder),
            "html": str(self.html),
            "pdf": str(self.pdf),
            "zip": str(self.zip),
            "csv": [p.name for p in self.csv],
            "pdf_pages": self.pdf_pages,
            **({"headline": str(self.headline)} if self.headline else {}),
        }


def _write_plotly_js(folder: Path) -> Path:
    from plotly.offline import get_plotlyjs

    path = folder / PLOTLY_JS
    path.write_text(get_plotlyjs(), encoding="utf-8")
    return path


def write_pdf(study: Study, tables: list[Table], figures, path: Path) -> int:
    """The PDF of the report (its page count); module-level, so a worker process can draw it."""
    from models.report.pdf import table_pages, write_pages
    from models.report.render import to_matplotlib

    by_section: dict[str, list[Table]] = {}
    for t in tables:
        by_section.setdefault(t.section, []).append(t)
    pages = table_pages(by_section.get("headline", []), study.title)
    for task in study.tasks:
        k = task.task_kind
        pages += table_pages(
            [t for s in ("dataset", "app", "labeller") for t in by_section.get(f"{k}-{s}", [])], task.title
        )
        pages += [to_matplotlib(f) for f in figures if f.section.startswith(k + "-")]
        for s in ("conventions", "trigger", "active", "tmin", "roc", "confusion", "comparisons", "findings"):
            if by_section.get(f"{k}-{s}"):
                pages += table_pages(by_section[f"{k}-{s}"], task.title)
    pages += table_pages(by_section.get(REPRO_SECTION, []), "Reproducibility")
    return write_pages(path, pages, study.title)


def write_report(study: Study, folder: str | Path, *, executor=None) -> ReportFiles:
    """Write the whole report (HTML, PDF, CSV, JSON, ZIP) into `folder` (created if needed).

    With an `executor` (a process pool), the PDF — most of the report's drawing — is drawn there while this
    process writes the CSVs, JSON and HTML; the files are the same either way."""
    folder = Path(folder)
    (folder / "csv").mkdir(parents=True, exist_ok=True)
    tables, curves, figures = all_tables(study), curve_tables(study), all_figures(study)
    for task in study.tasks:  # the three conventions with intervals, where the study has them
        tables += online_tables(task)
        figures += online_figures(task)
        if task.analysis:
            curves.append(survival_table(task))
    tables += repro_tables(study.reproducibility)
    pdf = folder / "report.pdf"
    drawing = None if executor is None else executor.submit(write_pdf, study, tables, figures, pdf)
    csv_paths = []
    for t in tables + curves:
        p = folder / "csv" / f"{t.key}.csv"
        p.write_text(t.to_csv(), encoding="utf-8")
        csv_paths.append(p)
    (folder / "study.json").write_text(json.dumps(study.to_dict(), ensure_ascii=False), encoding="utf-8")
    (folder / RAW_JSON).write_text(raw_json(study.reproducibility), encoding="utf-8")
    _write_plotly_js(folder)
    html_path = folder / "index.html"
    html_path.write_text(
        render_html(study, tables, curves, figures, files=["report.pdf", "report.zip", "study.json", RAW_JSON]),
        encoding="utf-8",
    )
    pages = write_pdf(study, tables, figures, pdf) if drawing is None else drawing.result()
    zpath = folder / "report.zip"
    with zipfile.ZipFile(zpath, "w", compression=zipfile.ZIP_DEFLATED) as z:
        for p in [html_path, folder / PLOTLY_JS, pdf, folder / "study.json", folder / RAW_JSON, *csv_paths]:
            z.write(p, p.relative_to(folder).as_posix())
    return ReportFiles(folder, html_path, pdf, zpath, csv_paths, pages)

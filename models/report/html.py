"""The HTML page of a report: sections per task kind, interactive plotly figures loaded from a local
`plotly.min.js` next to the page (no CDN), tables with links to their CSV files."""

from __future__ import annotations

import html
import json
import re

from models.report.figures import Figure
from models.report.render import plotly_template, to_plotly
from models.report.repro import RAW_JSON
from models.report.study import Study
from models.report.table import Table, display

TASK_SECTIONS = [
    ("conventions", "What the figures mean"),
    ("dataset", "Dataset sizes"),
    ("app", "Average penetration peak and time peak"),
    ("labeller", "Labeller against ground truth"),
    ("example", "Example trial"),
    ("scores", "Score traces"),
    ("roc", "ROC curves"),
    ("auc", "AUC over time"),
    ("sensitivity", "Sensitivity profiles (thesis convention)"),
    ("survival", "Survival curves and the active convention"),
    ("active", "Active convention: AUC"),
    ("trigger", "Online trigger (the headline convention)"),
    ("tmin", "Time–penetration tables"),
    ("confusion", "Confusion matrices"),
    ("comparisons", "Baselines and paired comparisons"),
    ("findings", "The thesis's findings on this run"),
]

CSS = """body{font-family:system-ui,sans-serif;margin:1.5em;max-width:1300px;color:#222}
table{border-collapse:collapse;margin:.5em 0 1.2em}td,th{border:1px solid #ccc;padding:3px 8px;font-size:13px}
th{background:#f2f2f2}h2{border-bottom:2px solid #333;margin-top:2em}.csv{font-size:12px}
.plot{width:100%;min-height:300px}nav a{margin-right:1em}.caption{font-size:13px;color:#444;margin:.2em 0 1em}"""


def rebase(page: str, prefix: str) -> str:
    """The page with its relative src/href links (plotly.min.js, csv/…, report.pdf…) under `prefix`
    (e.g. "/api/reports/3/"), leaving in-page anchors and absolute links alone."""
    return re.sub(r'\b(src|href)="(?!#|/|[a-z]+:)([^"]+)"', lambda m: f'{m[1]}="{prefix}{m[2]}"', page)


def section_ids(study: Study) -> list[str]:
    ids = ["headline"]
    for task in study.tasks:
        ids += [f"{task.task_kind}-{s}" for s, _ in TASK_SECTIONS]
    return ids + ["reproducibility", "downloads"]


def _table_html(t: Table) -> str:
    head = "".join(f"<th>{html.escape(str(h))}</th>" for h in t.header)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(display(c))}</td>" for c in r) + "</tr>" for r in t.rows)
    return (
        f'<h4>{html.escape(t.title)}</h4><table id="table-{t.key}"><thead><tr>{head}</tr></thead>'
        f'<tbody>{body}</tbody></table><a class="csv" href="csv/{t.key}.csv">{t.key}.csv</a>'
    )


def _script_json(x) -> str:
    """JSON for a <script type="application/json"> block: "</" cannot end the block early."""
    return json.dumps(x, ensure_ascii=False, allow_nan=False, separators=(",", ":")).replace("</", "<\\/")


def _figure_html(f: Figure) -> str:
    caption = f'<p class="caption">{html.escape(f.caption)}</p>' if f.caption else ""
    return (
        f'<div class="plot" id="fig-{f.key}"></div>'
        f'<script type="application/json" id="spec-{f.key}">{_script_json(to_plotly(f))}</script>{caption}'
    )


# Each figure is drawn when it comes near the view (its spec waits as inert JSON until then), so the page opens
# without drawing every figure first; the template is shared by all.  plotly.min.js is loaded at the end of the
# body (the sections above are parsed first); the observer starts on DOMContentLoaded, after it ran.  A drawn
# figure is marked data-drawn="done".
LAZY_PLOTS = """<script>document.addEventListener("DOMContentLoaded",function(){
var tpl=JSON.parse(document.getElementById("plotly-template").textContent);
function draw(el){if(el.dataset.drawn)return;el.dataset.drawn="1";
var s=JSON.parse(document.getElementById("spec-"+el.id.slice(4)).textContent);s.layout.template=tpl;
Plotly.newPlot(el,s.data,s.layout,{responsive:true}).then(function(){el.dataset.drawn="done";});}
var plots=document.querySelectorAll("div.plot");
if(!("IntersectionObserver" in window)){plots.forEach(draw);return;}
var io=new IntersectionObserver(function(es){es.forEach(function(e){if(e.isIntersecting){io.unobserve(e.target);
draw(e.target);}});},{rootMargin:"300px 0px"});
plots.forEach(function(el){io.observe(el);});
window.aclabDrawAll=function(){plots.forEach(draw);};});</script>"""


def render_html(
    study: Study, tables: list[Table], curves: list[Table], figures: list[Figure], *, files: list[str]
) -> str:
    by_section: dict[str, list[str]] = {}
    for t in tables:
        by_section.setdefault(t.section, []).append(_table_html(t))
    for f in figures:
        by_section.setdefault(f.section, []).append(_figure_html(f))
    for c in curves:
        by_section.setdefault(c.section, []).append(
            f'<a class="csv" href="csv/{c.key}.csv">{c.key}.csv ({len(c.rows)} rows)</a> '
        )
    parts = [
        f"<h1>{html.escape(study.title)}</h1>",
        "<nav>"
        + "".join(f'<a href="#{t.task_kind}-dataset">{html.escape(t.title)}</a>' for t in study.tasks)
        + '<a href="#reproducibility">Reproducibility</a><a href="#downloads">Downloads</a></nav>',
    ]
    parts.append('<section id="headline"><h2>Headline</h2>' + "".join(by_section.get("headline", [])) + "</section>")
    for task in study.tasks:
        parts.append(f"<h2>{html.escape(task.title)}</h2>")
        for key, title in TASK_SECTIONS:
            sid = f"{task.task_kind}-{key}"
            content = "".join(by_section.get(sid, [])) or "<p>(no data)</p>"
            parts.append(f'<section id="{sid}"><h3>{html.escape(title)}</h3>{content}</section>')
    parts.append(
        '<section id="reproducibility"><h2>Reproducibility</h2>'
        + "".join(by_section.get("reproducibility", []))
        + f'<p>The raw record: <a id="raw-json" href="{RAW_JSON}" download>{RAW_JSON}</a> '
        "(UTF-8 JSON).</p></section>"
    )
    links = "".join(f'<li><a href="{html.escape(n)}">{html.escape(n)}</a></li>' for n in files)
    parts.append(f'<section id="downloads"><h2>Downloads</h2><ul>{links}</ul></section>')
    return (
        '<!doctype html><html lang="en"><head><meta charset="utf-8">'
        f"<title>{html.escape(study.title)}</title><style>{CSS}</style>"
        "</head><body>"
        + "\n".join(parts)
        + f'<script type="application/json" id="plotly-template">{_script_json(plotly_template())}</script>'
        + '<script src="plotly.min.js"></script>'
        + LAZY_PLOTS
        + "</body></html>"
    )

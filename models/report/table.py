"""One table of the report as plain rows (one source for HTML, PDF and CSV), and the formatting of its cells.

`Table` holds the displayed rows (formatted text) and, when they differ, the CSV's own numeric rows;
`display` is a cell as the HTML and the PDF show it, `csv_num` a CSV number, `pct` a specificity level.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass

MM = 1e3


@dataclass
class Table:
    key: str  # file stem of its CSV, e.g. "path_tmin_hmm"
    title: str
    header: list[str]
    rows: list[list]
    section: str  # HTML section id it belongs to
    csv_header: list[str] | None = None  # the CSV's own numeric columns (value, flag …), when the display
    csv_rows: list[list] | None = None  # rows hold formatted text ("0.350* (0.66)", "80 %")

    def to_csv(self) -> str:
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(self.csv_header if self.csv_header is not None else self.header)
        w.writerows(
            ["" if c is None else c for c in r] for r in (self.csv_rows if self.csv_rows is not None else self.rows)
        )
        return buf.getvalue()


def display(c) -> str:
    """A cell as shown in the HTML and the PDF: floats to 4 significant digits, None empty."""
    if c is None:
        return ""
    if isinstance(c, float):
        return f"{c:.4g}"
    return str(c)


def csv_num(x, digits: int = 6):
    """A CSV number (rounded, no formatting) or None (empty) when missing / not finite."""
    if x is None:
        return None
    x = float(x)
    return round(x, digits) if x == x and abs(x) != float("inf") else None


def pct(x: float) -> str:
    return f"{100 * x:g} %"

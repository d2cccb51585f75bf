"""The thesis's published figures on human data (12 subjects, real Phantom Omni) as data: Tables 3.1–3.8.

Reports print them as reference columns ("thesis, human subjects") beside the figures of a run.  Times in s,
penetration in m (the thesis prints mm).  `marked` is the thesis's *; `se` the asymptotic Se where given.
"""

from __future__ import annotations

from dataclasses import dataclass

SP_LEVELS = (0.80, 0.90, 0.95, 0.975, 0.99)
CLASSIFIERS = ("HMM", "StNN", "SpNN")
_DISPLAY = {
    "hmm": "HMM",
    "stnn": "StNN",
    "spnn": "SpNN",
    "baseline": "baseline",
    "contact_time": "contact time",
    "pboost": "PBoost",
    "hmm_sprt": "HMM-SPRT",
    "teaser": "TEASER",
}


def display_name(name: str) -> str:
    """The thesis's spelling of a classifier name (registry names are lower case)."""
    return _DISPLAY.get(name.lower(), name)


@dataclass(frozen=True)
class ThesisRow:
    t: float
    penetration: float
    marked: bool = False
    se: float | None = None  # asymptotic Se when the row never exceeded 90 %

    def label(self) -> str:
        star = "*" if self.marked else ""
        extra = f" (Se = {100 * self.se:.1f} %)" if self.se is not None else ""
        return f"{self.t:.3f}{star}{extra}"


def _rows(*vals) -> dict[float, ThesisRow]:
    return dict(zip(SP_LEVELS, vals))


# APP (m), ATP (s): Table 3.1 (path-following) and Table 3.5 (target-reaching)
APP_ATP = {"path": (1.28e-3, 1.1), "target": (0.75e-3, 2.03)}

# t_min rows, Tables 3.2–3.4 (path) and 3.6–3.8 (target)
TMIN: dict[str, dict[str, dict[float, ThesisRow]]] = {
    "path": {
        "HMM": _rows(
            ThesisRow(0.284, 0.48e-3),
            ThesisRow(0.604, 0.94e-3),
            ThesisRow(0.747, 1.01e-3),
            ThesisRow(0.854, 1.18e-3),
            ThesisRow(0.924, 1.23e-3),
        ),
        "StNN": _rows(
            ThesisRow(0.172, 0.31e-3),
            ThesisRow(0.346, 0.57e-3),
            ThesisRow(0.599, 0.93e-3),
            ThesisRow(0.893, 1.21e-3),
            ThesisRow(1.197, 1.27e-3),
        ),
        "SpNN": _rows(
            ThesisRow(0.582, 0.91e-3),
            ThesisRow(0.895, 1.21e-3),
            ThesisRow(1.420, 1.194e-3, True),
            ThesisRow(2.049, 0.73e-3, True),
            ThesisRow(3.580, 0.11e-3, True, 0.866),
        ),
    },
    "target": {
        "HMM": _rows(
            ThesisRow(0.682, 0.47e-3),
            ThesisRow(0.968, 0.55e-3),
            ThesisRow(1.253, 0.62e-3),
            ThesisRow(1.788, 0.67e-3),
            ThesisRow(2.068, 0.71e-3, True, 0.862),
        ),
        "StNN": _rows(
            ThesisRow(0.699, 0.47e-3),
            ThesisRow(0.837, 0.52e-3),
            ThesisRow(0.946, 0.55e-3),
            ThesisRow(1.040, 0.57e-3),
            ThesisRow(1.778, 0.67e-3),
        ),
        "SpNN": _rows(
            ThesisRow(2.051, 0.68e-3, True),
            ThesisRow(2.426, 0.64e-3, True),
            ThesisRow(3.220, 0.40e-3, True, 0.89),
            ThesisRow(3.942, 0.14e-3, True, 0.75),
            ThesisRow(4.115, 0.10e-3, True, 0.53),
        ),
    },
}

TABLE_NUMBERS = {
    ("path", "HMM"): "3.2",
    ("path", "StNN"): "3.3",
    ("path", "SpNN"): "3.4",
    ("target", "HMM"): "3.6",
    ("target", "StNN"): "3.7",
    ("target", "SpNN"): "3.8",
}
APP_TABLES = {"path": "3.1", "target": "3.5"}


def reference_row(task_kind: str, classifier: str, sp_level: float) -> ThesisRow | None:
    """The thesis's row for (task kind, classifier name, Sp level), matched case-insensitively; None when the
    thesis has no such classifier (e.g. the force baseline)."""
    table = TMIN.get(task_kind, {})
    for name, rows in table.items():
        if name.lower() == classifier.lower():
            for level, row in rows.items():
                if abs(level - sp_level) < 1e-9:
                    return row
    return None

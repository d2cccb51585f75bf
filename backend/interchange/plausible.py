"""Unit changes an import can detect from the physics (docs/interchange.md "Checks").

Force against the task's stiffness: wherever the tip is past the constraint (penetration p > P_MIN), the
constraint law gives |f| = K·p + D·v·n (Eq. 2.16–2.19; scaled down by an adaptive policy, never up), so the
median of |f| / (K·p) over those samples is of order one.  A file whose ratio lies outside
[RATIO_MIN, RATIO_MAX] has forces in another unit (mN or kN: ×1000 or ×0.001) or penetrations in mm, and is
refused naming the force columns and the ratio.  Fewer than MIN_SAMPLES such samples: nothing to judge.
"""

from __future__ import annotations

import numpy as np

from backend.interchange.errors import InterchangeError
from device.contract import COL

P_MIN = 1e-4  # m: 0.1 mm past the constraint
MIN_SAMPLES = 20
RATIO_MIN, RATIO_MAX = 0.02, 50.0  # a factor 1000 either way is far outside; an adaptive floor of 0.1 inside


def force_ratio(samples: np.ndarray, stiffness: float) -> tuple[float | None, int]:
    """(median of |f| / (K·p) over samples with p > P_MIN, how many) — None when fewer than MIN_SAMPLES."""
    pen = samples[:, COL["penetration"]]
    f = np.hypot(samples[:, COL["fx"]], samples[:, COL["fy"]])
    m = np.isfinite(pen) & np.isfinite(f) & (pen > P_MIN)
    n = int(m.sum())
    if n < MIN_SAMPLES or not stiffness > 0:
        return None, n
    return float(np.median(f[m] / (stiffness * pen[m]))), n


def check_force_scale(samples: np.ndarray, snapshot: dict, file: str) -> None:
    stiffness = float(snapshot["spec"]["K"])
    ratio, n = force_ratio(samples, stiffness)
    if ratio is not None and not RATIO_MIN <= ratio <= RATIO_MAX:
        raise InterchangeError(
            file,
            f"force |f| is {ratio:.3g} × K·penetration (median over {n} samples past the constraint, "
            f"K = {stiffness:g} N/m; expected about 1): forces not in N or penetration not in m?",
            "fx",
        )

"""The one JSON-safe copy of a result (issue 28 §2: it had seven hand-written twins).

JSON has no NaN or ±Infinity (and PostgreSQL's JSON refuses them): a non-finite float becomes None (null).
numpy numbers become Python numbers, dicts are walked, lists, tuples and arrays become lists; anything else
is returned as it is (strings, None, objects the caller's encoder knows).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def json_safe(x: Any) -> Any:
    """JSON-ready copy of `x`: non-finite floats → None, numpy scalars → Python numbers, containers walked."""
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        v = float(x)
        return v if math.isfinite(v) else None
    if isinstance(x, dict):
        return {k: json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple, np.ndarray)):
        return [json_safe(v) for v in x]
    return x

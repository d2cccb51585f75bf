"""device/json_safe.py: the one NaN → None copy every JSON result goes through."""

import json
import math

import numpy as np

from device.json_safe import json_safe


def test_non_finite_become_null_numpy_becomes_python_and_the_rest_is_kept():
    x = {
        "a": [1.5, math.nan, math.inf, -math.inf],
        "b": np.array([0.25, np.nan]),
        "c": (np.int64(3), np.float32(0.5), np.bool_(True), True),
        "d": {"e": None, "f": "text", "g": np.float64(-np.inf)},
    }
    got = json_safe(x)
    assert got == {
        "a": [1.5, None, None, None],
        "b": [0.25, None],
        "c": [3, 0.5, True, True],
        "d": {"e": None, "f": "text", "g": None},
    }
    assert type(got["c"][0]) is int and type(got["c"][1]) is float and type(got["c"][2]) is bool
    assert json.loads(json.dumps(got, allow_nan=False)) == got  # strict JSON: no NaN / Infinity tokens


def test_finite_values_are_bit_identical():
    v = np.array([1e-300, 0.1 + 0.2, -5e-324, 1.7976931348623157e308])
    assert [float(a).hex() for a in v] == [float(a).hex() for a in json_safe(v)]

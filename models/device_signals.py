"""What a real Omni measures beside |f|, per sample: the tip's speed, its velocity along and across the
constraint normal, and the direction of the constraint force against that normal (issue 27 "device" set).

Every input is a recorded channel a real device has (device/contract.py): the tip velocity (vx, vy) is the
servo loop's FOAW estimate (docs/method.md §3), the force (fx, fy) is what the constraint commanded, the tip
(x, y) comes from the encoders and x_eq (xeq_x, xeq_y) is the constraint's closest point, computed by the
software from the tip and the task's own geometry.  Nothing of the hand (hx, hy) nor of the virtual
subject's intent is used.

Per sample, with d = x − x_eq and n̂ = d / |d| the outward normal (into the forbidden region: guidance
d points away from the path, regional d = depth · n) while the constraint acts (penetration > 0, |d| > 0,
|f| > 0):

    speed          |v|                                  m/s
    v_normal       v · n̂  (> 0: moving deeper)          m/s
    v_tangential   |v − (v · n̂) n̂|                     m/s
    force_cos      −f · n̂ / |f|  (1: purely restoring; lower: tilted by the damping of tangential motion)

and v_normal = v_tangential = force_cos = 0 while it does not (no force: no normal to speak of; e.g. the
zero samples a segment keeps across a short gap).  Under an adaptive assist the recorded force is s · f₀:
its direction, and so force_cos, is unchanged by the scale.

`signal_row` is the one implementation (numba): `signals_of_rows` loops it over a trial's rows for the
offline cutter, and the online stream (models.prefix_features) calls it on each live row, so both give the
same bits.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from device.contract import COL

DEVICE_SIGNALS = ("speed", "v_normal", "v_tangential", "force_cos")
ROW_CHANNELS = ("vx", "vy", "fx", "fy", "x", "y", "xeq_x", "xeq_y", "penetration")
ROW_COLUMNS = np.array([COL[c] for c in ROW_CHANNELS], dtype=np.int64)


@njit(cache=True)
def signal_row(vx, vy, fx, fy, x, y, qx, qy, pen, out):
    """Write (speed, v_normal, v_tangential, force_cos) of one sample into out[0:4] (see the module docstring).

    Parameters
    ----------
    vx, vy : float
        Tip velocity (FOAW), m/s.
    fx, fy : float
        Constraint force, N.
    x, y : float
        Tip position, m.
    qx, qy : float
        The constraint's closest point x_eq, m.
    pen : float
        Signed penetration, m.
    out : numpy.ndarray
        At least 4 float64 slots.
    """
    speed = math.sqrt(vx * vx + vy * vy)
    dx, dy = x - qx, y - qy
    d = math.sqrt(dx * dx + dy * dy)
    fm = math.sqrt(fx * fx + fy * fy)
    out[0] = speed
    if pen > 0.0 and d > 0.0 and fm > 0.0 and math.isfinite(speed + d + fm):
        nx, ny = dx / d, dy / d
        vn = vx * nx + vy * ny
        tx, ty = vx - vn * nx, vy - vn * ny
        out[1] = vn
        out[2] = math.sqrt(tx * tx + ty * ty)
        out[3] = -(fx * nx + fy * ny) / fm
    else:
        out[1] = 0.0
        out[2] = 0.0
        out[3] = 0.0
    if not math.isfinite(speed):
        out[0] = 0.0


@njit(cache=True)
def _signals(rows):
    n = rows.shape[0]
    out = np.empty((n, 4))
    for k in range(n):
        r = rows[k]
        signal_row(r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8], out[k])
    return out


def signals_of_rows(samples: np.ndarray) -> np.ndarray:
    """Return the device signals of a trial's rows.

    Parameters
    ----------
    samples : numpy.ndarray
        Shape (N, N_CHANNELS), the recorded rows (device/contract.py).

    Returns
    -------
    numpy.ndarray
        Shape (N, 4), DEVICE_SIGNALS order.
    """
    rows = np.ascontiguousarray(np.asarray(samples, dtype=np.float64)[:, ROW_COLUMNS])
    return _signals(rows)

"""The full channel set of a recording that brought only some channels (docs/interchange.md).

A channel present in the file is used as it is (bit for bit).  An absent one is:

  derived    t_cpu = t_sim; vx, vy = central finite differences of x, y over t_sim (np.gradient; the
             recorded FOAW velocity is not reconstructed); penetration, xeq_x, xeq_y and (target tasks)
             element from the task geometry with the constraint laws of device/constraints.py:
               path:   d − r to the path polyline, x_eq its exact closest point (Eq. 2.16–2.18), element −1;
               target: the wall with the largest depth is the element (Eq. 2.19 with it active), x_eq the
                       projection on it; without a recorded element this is aclab's best guess of the
                       active wall (the labels of target tasks read it).
  constant   intent = 0 (ground truth unknown), phase = 0 (no recorded task flow), saturated = 0.
  absent     everything else (q0–q2, z, vz, hx–hz, fz, fbx–fbz, tau_cmd0–2, tau0–2): NaN.
"""

from __future__ import annotations

import numpy as np

from device import contract
from device.tasks import PathTask, build_task, parse_spec
from device.workspace import Workspace

DERIVED = ("t_cpu", "vx", "vy", "penetration", "xeq_x", "xeq_y", "element")
CONSTANT = {"intent": 0.0, "phase": float(contract.Phase.NONE), "saturated": 0.0}


def _workspace(snapshot: dict) -> Workspace | None:
    ws = snapshot.get("workspace")
    if not isinstance(ws, dict):
        return None
    try:
        return Workspace.from_dict(ws)
    except (AttributeError, TypeError, ValueError, KeyError):
        return None


def _geometry(kind: str, spec: dict, snapshot: dict, x: np.ndarray, y: np.ndarray) -> dict[str, np.ndarray]:
    ws = _workspace(snapshot)
    built = parse_spec(kind, spec)
    task = build_task(built, ws) if ws is not None else build_task(built)
    if isinstance(task, PathTask):  # kind "path"
        q, _, d = task.path.closest_many(x, y)
        return {
            "penetration": d - task.tube_radius,
            "xeq_x": q[:, 0],
            "xeq_y": q[:, 1],
            "element": np.full(len(x), -1.0),
        }
    p = np.array([[w.px, w.py] for w in task.walls])
    nrm = np.array([[w.nx, w.ny] for w in task.walls])
    depth = (x[:, None] - p[None, :, 0]) * nrm[None, :, 0] + (y[:, None] - p[None, :, 1]) * nrm[None, :, 1]
    k = np.argmax(depth, axis=1)
    rows = np.arange(len(x))
    pen = depth[rows, k]
    return {"penetration": pen, "xeq_x": x - pen * nrm[k, 0], "xeq_y": y - pen * nrm[k, 1], "element": k.astype(float)}


def full_samples(cols: dict[str, np.ndarray], snapshot: dict) -> tuple[np.ndarray, list[str]]:
    """(N, C) samples in the contract's channel order, and the names of the channels filled in."""
    n = len(cols["t_sim"])
    out = np.full((n, contract.N_CHANNELS), np.nan)
    filled: list[str] = []
    t, x, y = cols["t_sim"], cols["x"], cols["y"]
    need_geometry = [c for c in ("penetration", "xeq_x", "xeq_y", "element") if c not in cols]
    geo = _geometry(snapshot["kind"], snapshot["spec"], snapshot, x, y) if need_geometry else {}
    derived = {"t_cpu": t, "vx": np.gradient(x, t), "vy": np.gradient(y, t), **geo}
    for name, i in contract.COL.items():
        if name in cols:
            out[:, i] = cols[name]
        elif name in derived:
            out[:, i] = derived[name]
            filled.append(name)
        elif name in CONSTANT:
            out[:, i] = CONSTANT[name]
            filled.append(name)
    return out, filled

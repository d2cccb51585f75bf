"""The subject's fixed camera and the screen ↔ task-plane mapping.

The camera looks head-on at the task plane (the x–y plane of the device frame at z = z_plane): it sits on
the +z side at `distance` from the plane, looks at the workspace centre with +y up, and its vertical
field of view is chosen so the whole workspace (plus a margin) fills the view.  Because the image plane is
parallel to the task plane, a pinhole camera maps the task plane to the screen *linearly*:

    half_h = distance · tan(fov_y / 2),  half_w = half_h · aspect
    x = cx + (2u/W − 1) · half_w,        y = cy + (1 − 2v/H) · half_h      (u, v pixels, origin top-left)

The page does the mapping itself (frontend/static/subject.js `fitCamera`, `screenToPlane`: the pointer
events are there) with the constants above, which it reads from GET /api/contract (backend/api/contract.py)
— one source of truth; tests check both against a full view × projection matrix (three.js conventions)
and against each other.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from device.workspace import Workspace

CAMERA_DISTANCE = 0.5  # m from the task plane (any value works: fov scales with it)
VIEW_MARGIN = 0.08  # fraction of the workspace half-extent added on each side
START_PICK_RADIUS = 0.010  # m: a click this close to a path end starts the trial there (the subject page)


@dataclass(frozen=True)
class CameraSpec:
    """A head-on camera over the task plane; all lengths in m, fov_y in rad (viser's convention)."""

    cx: float
    cy: float
    z_plane: float
    distance: float
    fov_y: float
    aspect: float

    @property
    def position(self) -> tuple[float, float, float]:
        return (self.cx, self.cy, self.z_plane + self.distance)

    @property
    def look_at(self) -> tuple[float, float, float]:
        return (self.cx, self.cy, self.z_plane)

    @property
    def up(self) -> tuple[float, float, float]:
        return (0.0, 1.0, 0.0)

    @property
    def half_height(self) -> float:
        return self.distance * math.tan(0.5 * self.fov_y)

    def to_dict(self) -> dict:
        d = asdict(self)
        d.update(position=list(self.position), look_at=list(self.look_at), up=list(self.up))
        return d


def fit_camera(
    ws: Workspace, aspect: float, distance: float = CAMERA_DISTANCE, margin: float = VIEW_MARGIN
) -> CameraSpec:
    """Camera whose view just contains the workspace rectangle (plus margin) for a viewport of `aspect`."""
    if not (aspect > 0 and math.isfinite(aspect)):
        raise ValueError(f"aspect: must be a positive finite width/height ratio, got {aspect!r}")
    hw = 0.5 * (ws.x_max - ws.x_min) * (1 + margin)
    hh = 0.5 * (ws.y_max - ws.y_min) * (1 + margin)
    half_h = max(hh, hw / aspect)
    fov = 2.0 * math.atan(half_h / distance)
    return CameraSpec(
        0.5 * (ws.x_min + ws.x_max), 0.5 * (ws.y_min + ws.y_max), ws.z_plane, distance, fov, float(aspect)
    )


def screen_to_plane(u: float, v: float, width: float, height: float, *, cam: CameraSpec) -> tuple[float, float]:
    """Pixel (u, v) of a width × height view (origin top-left, v down) → task-plane point (x, y) in m."""
    ndc_x = 2.0 * u / width - 1.0
    ndc_y = 1.0 - 2.0 * v / height
    half_h = cam.half_height
    return cam.cx + ndc_x * half_h * (width / height), cam.cy + ndc_y * half_h


def plane_to_screen(x: float, y: float, width: float, height: float, *, cam: CameraSpec) -> tuple[float, float]:
    """Inverse of `screen_to_plane`: task-plane point (m) → pixel (u, v)."""
    half_h = cam.half_height
    ndc_x = (x - cam.cx) / (half_h * width / height)
    ndc_y = (y - cam.cy) / half_h
    return 0.5 * (ndc_x + 1.0) * width, 0.5 * (1.0 - ndc_y) * height

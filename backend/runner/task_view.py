"""The subject's task view: a viser scene of the task plane with a server-fixed camera.

One `ViserServer` per live session, bound to 127.0.0.1 on an ephemeral port and reached by the subject only
through FastAPI (viser_proxy.py), so the subject needs one URL on one port.  The scene is drawn from the
same geometry objects the controller uses: the dense polyline is sent as line segments (viser's spline
primitive re-samples coarsely); the tube is a light-blue band (a mesh between the polyline offset by ±r
along its normals) with its edges drawn; obstacles are filled brown discs with an outline; targets are
spheres (all red: which one is active is drawn by the page).  Everything that moves during a trial — the tip,
the hand marker, the force cue, the active target and its wall, the start pose to reach — is drawn by the
subject page itself (frontend/static/subject.js) on one canvas from one state message, so they can never
disagree (under load this view lagged seconds behind the page's own drawing).  This view holds the static
scene only, changed at trial boundaries (a new task, the chosen start end).

Camera: on every client camera message the server re-imposes the head-on camera of projection.fit_camera
for that client's aspect (position on +z, look-at the workspace centre, +y up, min = max orbit distance);
in the subject page the viser iframe also gets no pointer or keyboard input at all (an overlay captures the
pointer), so the subject cannot orbit, zoom or fly.
"""

from __future__ import annotations

import math
import threading
from typing import Any

import numpy as np

from backend.runner.projection import fit_camera
from device.workspace import Workspace

BLUE, RED, GREEN, GREY = (40, 90, 220), (215, 40, 40), (30, 170, 60), (150, 150, 150)
PATH, TUBE, OBST, OBST_EDGE = (30, 30, 30), (120, 160, 220), (150, 95, 50), (100, 60, 30)
TUBE_OPACITY = 0.35


def polyline_segments(points: np.ndarray, z: float) -> np.ndarray:
    """(M, 2) polyline → (M−1, 2, 3) segment array for viser's add_line_segments."""
    p = np.column_stack([points, np.full(len(points), z)])
    return np.stack([p[:-1], p[1:]], axis=1)


def offset_polyline(points: np.ndarray, r: float) -> tuple[np.ndarray, np.ndarray]:
    """Both tube edges: the polyline shifted by ±r along its (vertex-averaged) unit normals (display only)."""
    d = np.gradient(points, axis=0)
    d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
    n = np.column_stack([-d[:, 1], d[:, 0]])
    return points + r * n, points - r * n


def band_mesh(left: np.ndarray, right: np.ndarray, z: float) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (2M, 3) and triangles (2(M−1), 3) of the strip between two (M, 2) edges."""
    m = len(left)
    verts = np.column_stack([np.vstack([left, right]), np.full(2 * m, z)])
    i = np.arange(m - 1)
    faces = np.concatenate([np.column_stack([i, i + 1, m + i]), np.column_stack([i + 1, m + i + 1, m + i])])
    return verts.astype(np.float32), faces.astype(np.uint32)


def disc_mesh(cx: float, cy: float, radius: float, z: float, *, n: int = 48) -> tuple[np.ndarray, np.ndarray]:
    """A filled disc: a centre vertex and n rim vertices, n triangles."""
    a = np.linspace(0.0, 2 * math.pi, n, endpoint=False)
    verts = np.vstack([[cx, cy, z], np.column_stack([cx + radius * np.cos(a), cy + radius * np.sin(a), np.full(n, z)])])
    i = np.arange(n)
    faces = np.column_stack([np.zeros(n, dtype=int), 1 + i, 1 + (i + 1) % n])
    return verts.astype(np.float32), faces.astype(np.uint32)


def circle_points(cx: float, cy: float, radius: float, n: int = 64) -> np.ndarray:
    a = np.linspace(0.0, 2 * math.pi, n + 1)
    return np.column_stack([cx + radius * np.cos(a), cy + radius * np.sin(a)])


class TaskView:
    """A viser server showing one session's current task (the static scene)."""

    def __init__(self, workspace: Workspace):
        import viser  # lazy on purpose: viser (a web server of its own) loads only when a session shows a view

        self.ws = workspace
        self.z = workspace.z_plane
        self.server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
        self.port = self.server.get_port()
        self.server.scene.set_up_direction("+y")
        # floating (over the canvas, so the canvas fills the iframe exactly like the pointer overlay), minimised
        self.server.gui.configure_theme(show_logo=False, show_share_button=False)
        self.server.gui.main_panel.minimize()
        self.server.scene.configure_default_lights(cast_shadow=False)  # a flat 2-D scene: no shadow passes
        self._lock = threading.Lock()
        self._handles: dict[str, Any] = {}  # viser scene handles (each has .remove())
        self.server.on_client_connect(self._on_connect)
        self._draw_workspace()

    # camera ---------------------------------------------------------------------------------------
    def _on_connect(self, client) -> None:
        self._fix_camera(client.camera)
        client.camera.on_update(self._fix_camera)

    def _fix_camera(self, camera) -> None:
        aspect = camera.aspect if camera.aspect and camera.aspect > 0 else 1.0
        cam = fit_camera(self.ws, aspect)
        if (
            np.allclose(camera.position, cam.position, atol=1e-6)
            and np.allclose(camera.look_at, cam.look_at, atol=1e-6)
            and abs(camera.fov - cam.fov_y) < 1e-6
        ):
            return
        camera.up_direction = cam.up
        camera.min_orbit_distance = cam.distance
        camera.max_orbit_distance = cam.distance
        camera.look_at = cam.look_at
        camera.position = cam.position
        camera.fov = cam.fov_y

    # scene ----------------------------------------------------------------------------------------
    def _add(self, name: str, handle) -> None:
        old = self._handles.pop(name, None)
        if old is not None:
            old.remove()
        self._handles[name] = handle

    def _sphere(self, name: str, radius: float, color, position, **kw):
        return self.server.scene.add_icosphere(
            name,
            radius=radius,
            color=color,
            position=position,
            subdivisions=2,
            cast_shadow=False,
            receive_shadow=False,
            **kw,
        )

    def _lines(self, name: str, pts: np.ndarray, color, width: float = 2.0) -> None:
        self._add(
            name,
            self.server.scene.add_line_segments(
                name, polyline_segments(pts, self.z), colors=color, thickness=width, thickness_units="screen"
            ),
        )

    def _mesh(self, name: str, verts: np.ndarray, faces: np.ndarray, color, opacity: float | None = None) -> None:
        self._add(
            name,
            self.server.scene.add_mesh_simple(
                name,
                verts,
                faces,
                color=color,
                opacity=opacity,
                side="double",
                flat_shading=True,
                cast_shadow=False,
                receive_shadow=False,
            ),
        )

    def _draw_workspace(self) -> None:
        ws = self.ws
        box = np.array(
            [
                [ws.x_min, ws.y_min],
                [ws.x_max, ws.y_min],
                [ws.x_max, ws.y_max],
                [ws.x_min, ws.y_max],
                [ws.x_min, ws.y_min],
            ]
        )
        self._lines("/workspace", box, GREY, 1.0)

    def clear_task(self) -> None:
        with self._lock:
            for name in [n for n in self._handles if n.startswith("/task")]:
                self._handles.pop(name).remove()

    def show_path_task(self, task, chosen_start: int | None = None) -> None:
        """Path, tube edges, obstacles, start and end markers (the chosen start ringed)."""
        self.clear_task()
        with self._lock:
            pts = np.asarray(task.path.points, dtype=float)
            self._lines("/task/path", pts, PATH, 2.0)
            left, right = offset_polyline(pts, float(task.tube_radius))
            self._mesh("/task/tube", *band_mesh(left, right, self.z - 0.0005), TUBE, TUBE_OPACITY)
            self._lines("/task/tube_l", left, TUBE, 1.5)
            self._lines("/task/tube_r", right, TUBE, 1.5)
            for i, (ox, oy) in enumerate(np.asarray(task.obstacles, dtype=float).reshape(-1, 2)):
                r_o = float(task.obstacle_radius)
                self._mesh(f"/task/obstacle{i}_disc", *disc_mesh(ox, oy, r_o, self.z - 0.0003), OBST)
                self._lines(f"/task/obstacle{i}", circle_points(ox, oy, r_o), OBST_EDGE, 2.5)
            for k, (px, py) in enumerate((pts[0], pts[-1])):
                color = GREEN if chosen_start == k else (BLUE if chosen_start is None else RED)
                self._add(f"/task/end{k}", self._sphere(f"/task/end{k}", 0.003, color, (float(px), float(py), self.z)))

    def show_target_task(self, task) -> None:
        """Centre (blue) and targets (red); the page marks the active one and draws its wall."""
        self.clear_task()
        with self._lock:
            cx, cy = (float(v) for v in task.centre)
            self._add("/task/centre", self._sphere("/task/centre", 0.003, BLUE, (cx, cy, self.z)))
            for i, (tx, ty) in enumerate(np.asarray(task.targets, dtype=float)):
                self._add(
                    f"/task/target{i}", self._sphere(f"/task/target{i}", 0.003, RED, (float(tx), float(ty), self.z))
                )

    def close(self) -> None:
        self.server.stop()

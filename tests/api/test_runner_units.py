"""Runner pieces without a server: the camera/projection maths, the pointer hand (the writer thread: tests/unit/test_chunk_writer.py)."""

import math

import numpy as np
import pytest

from backend.runner.pointer_hand import EPOCH_SPAN, PointerHand, split_ack
from backend.runner.projection import fit_camera, plane_to_screen, screen_to_plane
from device.workspace import DEFAULT_WORKSPACE, Workspace


def look_at_view(eye, target, up):
    """World → camera matrix (three.js / OpenGL: camera looks down −z)."""
    eye, target, up = map(np.asarray, (eye, target, up))
    zc = eye - target
    zc = zc / np.linalg.norm(zc)
    xc = np.cross(up, zc)
    xc /= np.linalg.norm(xc)
    yc = np.cross(zc, xc)
    R = np.stack([xc, yc, zc])
    V = np.eye(4)
    V[:3, :3] = R
    V[:3, 3] = -R @ eye
    return V


def perspective(fov_y, aspect, near=0.01, far=10.0):
    f = 1.0 / math.tan(fov_y / 2)
    return np.array(
        [
            [f / aspect, 0, 0, 0],
            [0, f, 0, 0],
            [0, 0, (far + near) / (near - far), 2 * far * near / (near - far)],
            [0, 0, -1, 0],
        ]
    )


@pytest.mark.parametrize("w,h", [(1280, 900), (800, 800), (600, 1000)])
def test_screen_to_plane_inverts_a_full_pinhole_projection(w, h):
    cam = fit_camera(DEFAULT_WORKSPACE, w / h)
    P = perspective(cam.fov_y, w / h) @ look_at_view(cam.position, cam.look_at, cam.up)
    rng = np.random.default_rng(1)
    for x, y in rng.uniform([-0.09, -0.07], [0.09, 0.005], size=(50, 2)):
        clip = P @ np.array([x, y, cam.z_plane, 1.0])
        ndc = clip[:3] / clip[3]
        u, v = (ndc[0] + 1) / 2 * w, (1 - ndc[1]) / 2 * h
        assert screen_to_plane(u, v, w, h, cam=cam) == pytest.approx((x, y), abs=1e-12)
        assert plane_to_screen(x, y, w, h, cam=cam) == pytest.approx((u, v), abs=1e-7)


@pytest.mark.parametrize("aspect", [0.5, 1.0, 1.6, 2.4, 4.0])
def test_fitted_camera_shows_the_whole_workspace_with_the_margin_tight_on_one_axis(aspect):
    ws = DEFAULT_WORKSPACE
    cam = fit_camera(ws, aspect)
    w, h = 1000 * aspect, 1000
    corners = [plane_to_screen(x, y, w, h, cam=cam) for x in (ws.x_min, ws.x_max) for y in (ws.y_min, ws.y_max)]
    us, vs = [c[0] for c in corners], [c[1] for c in corners]
    assert min(us) > 0 and max(us) < w and min(vs) > 0 and max(vs) < h
    # the binding axis leaves exactly the margin: the workspace spans 1/(1+margin) of the view on it
    span = max((max(us) - min(us)) / w, (max(vs) - min(vs)) / h)
    assert span == pytest.approx(1 / 1.08, rel=1e-9)
    assert cam.position[2] - cam.look_at[2] == pytest.approx(0.5) and cam.up == (0.0, 1.0, 0.0)


def test_fit_camera_refuses_a_bad_aspect():
    with pytest.raises(ValueError, match="aspect"):
        fit_camera(DEFAULT_WORKSPACE, 0.0)


def test_pointer_hand_holds_latest_sample_clamps_and_drops_bad_input():
    ws = Workspace()
    hand = PointerHand(ws, start=(0.0, -0.03))
    assert hand.hand(0.0) == (0.0, -0.03, 0)
    kept = hand.push(
        [
            [0, 1.0, 0.01, -0.02],
            [1, 2.0, 0.02, -0.025],
            [1, 3.0, 0.5, 0.5],  # repeated seq
            [2, 4.0, float("nan"), 0.0],
            ["x"],
            [3, 5.0, 1.0, -1.0],
        ]
    )
    assert kept == 3 and hand.dropped == 3
    assert hand.hand(0.001) == (ws.x_max, ws.y_min, 0)  # clamped to the workspace box
    assert hand.applied_seq == 3 and hand.applied_client_t == 5.0


def test_a_new_epoch_restarts_the_sequence_and_drops_the_old_connections_samples():
    hand = PointerHand(Workspace(), start=(0.0, -0.03))
    acks = []
    hand.attach(lambda x, y, ack, tc: acks.append((x, y, ack)))
    e1 = hand.new_epoch()
    assert hand.push([[i, float(i), 0.001 * i, -0.03] for i in range(1000)], e1) == 1000
    e2 = hand.new_epoch()  # the page reloaded: it counts from 0 again
    assert e2 == e1 + 1 and hand.reconnects == 1
    assert hand.push([[0, 0.0, 0.02, -0.02]], e2) == 1  # seq 0 < 999 of the old epoch: taken
    assert hand.position() == pytest.approx((0.02, -0.02))
    assert hand.push([[1000, 1.0, -0.05, -0.05]], e1) == 0  # a late frame of the old connection: dropped
    assert hand.position() == pytest.approx((0.02, -0.02))
    assert split_ack(acks[-1][2]) == (e2, 0) and acks[-1][2] == e2 * EPOCH_SPAN
    assert hand.push([[EPOCH_SPAN, 2.0, 0.0, -0.03], [-5, 2.0, 0.0, -0.03]], e2) == 0  # out-of-range seq
    assert split_ack(-1.0) == (-1, -1)


def test_pointer_hand_rate_counts_samples_in_the_window():
    hand = PointerHand(Workspace())
    hand.push([[i, float(i), 0.0, -0.03] for i in range(120)])
    assert hand.rate_hz(1.0) == pytest.approx(120)

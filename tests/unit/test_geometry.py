"""Exact closest point on a polyline (Eq. 2.14–2.15) against exhaustive projection and closed forms; walls."""

import math

import numpy as np
import pytest

from device.geometry import Polyline, Wall


def exhaustive(points, x, y):
    """Independent reference: project (x, y) on every segment with numpy, keep the nearest."""
    a, b = points[:-1], points[1:]
    d = b - a
    l2 = np.einsum("ij,ij->i", d, d)
    t = np.clip(np.einsum("ij,ij->i", np.array([x, y]) - a, d) / np.where(l2 > 0, l2, 1.0), 0.0, 1.0)
    q = a + t[:, None] * d
    dist = np.hypot(q[:, 0] - x, q[:, 1] - y)
    i = int(np.argmin(dist))
    return q[i], dist[i]


def wiggly_path(M, rng):
    s = np.linspace(0.0, 1.0, M)
    r = 0.03 + 0.02 * s + 0.003 * np.sin(40 * s)
    pts = np.column_stack([r * np.cos(5 * np.pi * s), 0.8 * r * np.sin(5 * np.pi * s)])
    return pts + rng.normal(0, 2e-4, pts.shape)  # irregular segment directions and lengths


def check_against_exhaustive(poly, qs):
    for x, y in qs.tolist():
        qx, qy, seg, dist = poly.closest(x, y)
        q_ref, d_ref = exhaustive(poly.points, x, y)
        assert abs(dist - d_ref) <= 1e-12
        assert math.hypot(qx - q_ref[0], qy - q_ref[1]) <= 1e-12
        a, b = poly.points[seg], poly.points[seg + 1]  # the reported segment really holds the point
        cross = (b[0] - a[0]) * (qy - a[1]) - (b[1] - a[1]) * (qx - a[0])
        assert abs(cross) <= 1e-15 and min(a[0], b[0]) - 1e-15 <= qx <= max(a[0], b[0]) + 1e-15
        assert math.hypot(qx - x, qy - y) == pytest.approx(dist, abs=1e-15)


def test_random_points_inside_and_far_outside_match_exhaustive_projection():
    rng = np.random.default_rng(0)
    poly = Polyline(wiggly_path(3000, rng))
    inside = rng.uniform([-0.05, -0.04], [0.05, 0.04], (2000, 2))
    outside = rng.uniform(-1.0, 1.0, (600, 2))
    check_against_exhaustive(poly, inside)
    check_against_exhaustive(poly, outside)


def test_tracking_sequence_with_warm_start_matches_exhaustive():
    rng = np.random.default_rng(1)
    pts = wiggly_path(2000, rng)
    poly = Polyline(pts)
    k = np.linspace(0, 1999, 2500).astype(int)
    track = pts[k] + np.cumsum(rng.normal(0, 1e-4, (k.size, 2)), axis=0) * 0.3  # drifts off and back
    check_against_exhaustive(poly, track)


def test_hairpin_warm_start_switches_to_the_closer_arm():
    """Arms 2 mm apart: the previous answer's arm stops being the closest as the tip crosses over."""
    x = np.linspace(0.0, 0.05, 500)
    turn = 0.001 * np.column_stack([np.sin(np.linspace(0, np.pi, 40)), 1 - np.cos(np.linspace(0, np.pi, 40))])
    pts = np.vstack(
        [
            np.column_stack([x, np.zeros_like(x)]),
            [0.05, 0.0] + turn[1:-1],
            np.column_stack([x[::-1], np.full_like(x, 0.002)]),
        ]
    )
    poly = Polyline(pts)
    t = np.linspace(0.0, 1.0, 1500)
    cross = np.column_stack([0.01 + 0.035 * t, -0.001 + 0.004 * np.sin(np.pi * t * 3) ** 2])  # over and back
    check_against_exhaustive(poly, cross)
    check_against_exhaustive(poly, np.column_stack([np.full(200, 0.051), np.linspace(-0.002, 0.004, 200)]))


def test_large_polyline_exact_on_a_sample():
    rng = np.random.default_rng(2)
    poly = Polyline(wiggly_path(100_000, rng))
    check_against_exhaustive(poly, rng.uniform(-0.08, 0.08, (150, 2)))


def test_straight_line_closed_form():
    poly = Polyline(np.column_stack([np.linspace(0.0, 0.1, 101), np.zeros(101)]))
    rng = np.random.default_rng(3)
    for x, y in rng.uniform([-0.05, -0.05], [0.15, 0.05], (500, 2)).tolist():
        qx, qy, seg, dist = poly.closest(x, y)
        ex = min(max(x, 0.0), 0.1)
        assert qx == pytest.approx(ex, abs=1e-15) and qy == 0.0
        assert dist == pytest.approx(math.hypot(x - ex, y), abs=1e-15)
        assert poly.points[seg, 0] - 1e-15 <= qx <= poly.points[seg + 1, 0] + 1e-15


def test_circle_polygon_closed_form():
    N, R = 360, 0.04
    ang = np.linspace(0, 2 * np.pi, N + 1)
    poly = Polyline(R * np.column_stack([np.cos(ang), np.sin(ang)]))
    apothem = R * math.cos(math.pi / N)
    rng = np.random.default_rng(4)
    for _ in range(300):
        k = int(rng.integers(N))
        rho = rng.uniform(0.6 * R, 1.5 * R)
        mid = (k + 0.5) * 2 * math.pi / N  # chord mid-angle: foot = chord midpoint
        qx, qy, seg, dist = poly.closest(rho * math.cos(mid), rho * math.sin(mid))
        assert seg == k
        assert dist == pytest.approx(abs(rho - apothem), abs=1e-13)
        assert (qx, qy) == pytest.approx((apothem * math.cos(mid), apothem * math.sin(mid)), abs=1e-13)
        vert = k * 2 * math.pi / N  # outside at a vertex angle: foot = the vertex
        rho_out = rng.uniform(1.01 * R, 1.5 * R)
        qx, qy, seg, dist = poly.closest(rho_out * math.cos(vert), rho_out * math.sin(vert))
        assert (qx, qy) == pytest.approx((R * math.cos(vert), R * math.sin(vert)), abs=1e-13)
        assert dist == pytest.approx(rho_out - R, abs=1e-13)


def test_projection_beats_nearest_sample_and_bruteforce_is_nearest_sample():
    pts = np.array([[0.0, 0.0], [0.01, 0.0], [0.02, 0.0]])
    poly = Polyline(pts)
    assert poly.closest(0.004, 0.001)[3] == pytest.approx(0.001)
    px, py, i, d = poly.closest_bruteforce(0.004, 0.001)
    assert (px, py, i) == (0.0, 0.0, 0) and d == pytest.approx(math.hypot(0.004, 0.001))


def test_closest_many_equals_closest_and_repeated_points_are_fine():
    rng = np.random.default_rng(5)
    pts = wiggly_path(500, rng)
    pts = np.insert(pts, [10, 10, 200], pts[[10, 10, 200]], axis=0)  # zero-length segments
    poly = Polyline(pts)
    qs = rng.uniform(-0.06, 0.06, (300, 2))
    q, seg, d = poly.closest_many(qs[:, 0], qs[:, 1])
    for k, (x, y) in enumerate(qs.tolist()):
        qx, qy, _, dist = poly.closest(x, y)
        assert (qx, qy, dist) == pytest.approx((q[k, 0], q[k, 1], d[k]), abs=1e-15)
    check_against_exhaustive(poly, qs[:50])


def test_non_finite_query_and_bad_points():
    poly = Polyline(np.array([[0.0, 0.0], [1.0, 0.0]]))
    qx, qy, seg, dist = poly.closest(math.nan, 0.0)
    assert seg == -1 and math.isnan(dist) and math.isnan(qx)
    assert poly.closest(0.5, 1.0)[3] == 1.0  # a NaN query leaves the index usable
    for bad in (np.zeros((1, 2)), np.zeros((5, 3)), np.array([[0.0, 0.0], [np.inf, 1.0]])):
        with pytest.raises(ValueError, match="^points:"):
            Polyline(bad)


def test_wall_depth_and_projection():
    w = Wall(0.01, 0.02, 3.0, 4.0)  # normal normalised to (0.6, 0.8)
    assert (w.nx, w.ny) == pytest.approx((0.6, 0.8))
    assert w.depth(0.01 + 0.6 * 0.005, 0.02 + 0.8 * 0.005) == pytest.approx(0.005)
    assert w.depth(0.01 - 0.6 * 0.002, 0.02 - 0.8 * 0.002) == pytest.approx(-0.002)
    rng = np.random.default_rng(6)
    for x, y in rng.uniform(-0.1, 0.1, (100, 2)).tolist():
        px, py = w.project(x, y)
        assert w.depth(px, py) == pytest.approx(0.0, abs=1e-16)
        assert math.hypot(x - px, y - py) == pytest.approx(abs(w.depth(x, y)), abs=1e-16)
    with pytest.raises(ValueError, match="normal"):
        Wall(0.0, 0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="^px:"):
        Wall(math.nan, 0.0, 1.0, 0.0)

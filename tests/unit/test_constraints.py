"""Constraint force laws (Eq. 2.16–2.19): zero inside, the formula outside, always restoring, NaN-safe."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from device.constraints import ConstraintOutput, GuidanceConstraint, NoConstraint, RegionalConstraint
from device.geometry import Polyline, Wall

K, D, R = 800.0, 2.0, 1e-3
ang = np.linspace(0.0, np.pi, 401)  # a vertex exactly at 90°
ARC = Polyline(0.04 * np.column_stack([np.cos(ang), np.sin(ang)]))  # half circle, radius 40 mm
coord = st.floats(-0.08, 0.08, allow_nan=False)
vel = st.floats(-0.5, 0.5, allow_nan=False)


def guidance():
    return GuidanceConstraint(ARC, R, K, D)


@settings(max_examples=300, deadline=None)
@given(coord, coord, vel, vel)
def test_guidance_matches_eq_2_16_with_exact_closest_point(x, y, vx, vy):
    out = guidance().force(x, y, vx, vy)
    qx, qy, _, d = ARC.closest(x, y)
    assert (out.qx, out.qy) == (qx, qy)
    assert out.penetration == pytest.approx(d - R, abs=1e-15)
    if d <= R:
        assert (out.fx, out.fy) == (0.0, 0.0)
    else:
        pix, piy = (x - qx) / d, (y - qy) / d
        fx = -K * (x - qx - R * pix) - D * vx
        fy = -K * (y - qy - R * piy) - D * vy
        assert (out.fx, out.fy) == pytest.approx((fx, fy), rel=1e-12, abs=1e-12)


@settings(max_examples=300, deadline=None)
@given(coord, coord)
def test_guidance_restores_toward_the_tube_when_at_rest(x, y):
    out = guidance().force(x, y, 0.0, 0.0)
    qx, qy, _, d = ARC.closest(x, y)
    if d > R * (1 + 1e-9):
        outward = ((x - qx) / d, (y - qy) / d)
        assert out.fx * outward[0] + out.fy * outward[1] < 0.0
        assert math.hypot(out.fx, out.fy) == pytest.approx(K * (d - R), rel=1e-12)


def test_guidance_closed_form_on_the_arc():
    c = guidance()
    # tip 5 mm outside the arc at 90°: closest point is the polygon's apex vertex (0, 40 mm)
    apex = ARC.points[np.argmax(ARC.points[:, 1])]
    out = c.force(float(apex[0]), 0.045, 0.0, 0.1)
    assert out.penetration == pytest.approx(0.005 - R, abs=1e-12)
    assert out.fy == pytest.approx(-K * (0.005 - R) - D * 0.1, rel=1e-12)
    assert out.fx == pytest.approx(0.0, abs=1e-12)
    inside = c.force(float(apex[0]), 0.0405, 5.0, 5.0)  # within the tube: no damping either
    assert (inside.fx, inside.fy) == (0.0, 0.0) and inside.penetration < 0


def walls():
    return [Wall(0.0, 0.0, 1.0, 0.0), Wall(0.01, 0.01, 0.0, -1.0)]


@settings(max_examples=300, deadline=None)
@given(coord, coord, vel, vel, st.integers(-1, 1))
def test_regional_matches_eq_2_19_on_the_active_wall_only(x, y, vx, vy, active):
    c = RegionalConstraint(walls(), K, D)
    c.active = active
    out = c.force(x, y, vx, vy)
    if active < 0:
        assert (out.fx, out.fy, out.penetration, out.element) == (0.0, 0.0, 0.0, -1)
        return
    w = walls()[active]
    depth = (x - w.px) * w.nx + (y - w.py) * w.ny
    assert out.element == active and out.penetration == pytest.approx(depth, abs=1e-15)
    assert (out.qx, out.qy) == pytest.approx(w.project(x, y), abs=1e-15)
    if depth <= 0:
        assert (out.fx, out.fy) == (0.0, 0.0)
    else:
        fx = -K * (x - out.qx) - D * vx
        fy = -K * (y - out.qy) - D * vy
        assert (out.fx, out.fy) == pytest.approx((fx, fy), rel=1e-12, abs=1e-12)
        rest = c.force(x, y, 0.0, 0.0)
        assert rest.fx * w.nx + rest.fy * w.ny == pytest.approx(-K * depth, rel=1e-12)  # pushes back out
        assert rest.fx * w.nx + rest.fy * w.ny < 0


@pytest.mark.parametrize(
    "bad",
    [(math.nan, 0.0, 0.0, 0.0), (0.0, math.inf, 0.0, 0.0), (0.05, 0.05, math.nan, 0.0), (0.05, 0.05, 0.0, -math.inf)],
)
def test_non_finite_input_gives_zero_force(bad):
    g = guidance()
    g.force(0.0, 0.05, 0.0, 0.0)
    out = g.force(*bad)
    assert (out.fx, out.fy, out.penetration) == (0.0, 0.0, 0.0)
    assert math.isfinite(out.qx) and math.isfinite(out.qy)
    r = RegionalConstraint(walls(), K, D)
    r.active = 0
    out = r.force(*bad)
    assert (out.fx, out.fy, out.penetration) == (0.0, 0.0, 0.0)


def test_no_constraint_and_output_type():
    out = NoConstraint().force(0.01, 0.02, 1.0, 1.0)
    assert isinstance(out, ConstraintOutput)
    assert (out.fx, out.fy, out.qx, out.qy, out.penetration, out.element) == (0.0, 0.0, 0.01, 0.02, 0.0, -1)


def test_guidance_element_is_set_by_the_caller():
    g = guidance()
    assert g.force(0.0, 0.0, 0.0, 0.0).element == -1
    g.element = 3
    assert g.force(0.0, 0.0, 0.0, 0.0).element == 3


@pytest.mark.parametrize("field, args", [("r", (-1e-3, K, D)), ("K", (R, math.nan, D)), ("D", (R, K, -1.0))])
def test_bad_gains_name_the_field(field, args):
    with pytest.raises(ValueError, match=f"^{field}:"):
        GuidanceConstraint(ARC, *args)

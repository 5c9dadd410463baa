import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tasnsc import CurbsideFrame

angles = st.floats(min_value=12.0, max_value=168.0)
headings = st.floats(min_value=-180.0, max_value=180.0)
coords = st.floats(min_value=-200.0, max_value=200.0)


def frame(theta_deg, alpha_deg, cx=0.0, cy=0.0):
    t, a = np.radians(theta_deg), np.radians(theta_deg + alpha_deg)
    return CurbsideFrame.from_curbs((cx, cy), (np.cos(t), np.sin(t)), (np.cos(a), np.sin(a)))


@settings(max_examples=200, deadline=None)
@given(headings, angles, coords, coords, st.lists(st.tuples(coords, coords), min_size=1, max_size=20))
def test_round_trip(theta, alpha, cx, cy, pts):
    f = frame(theta, alpha, cx, cy)
    p = np.array(pts)
    assert np.allclose(f.to_world(f.to_curb(p)), p, atol=1e-9, rtol=0)
    v = np.array(pts) * 0.01
    assert np.allclose(f.velocity_to_world(f.velocity_to_curb(v)), v, atol=1e-12, rtol=0)


@settings(max_examples=100, deadline=None)
@given(headings, coords, coords, st.lists(st.tuples(coords, coords), min_size=2, max_size=10))
def test_rigid_at_90_degrees(theta, cx, cy, pts):
    f = frame(theta, 90.0, cx, cy)
    p = np.array(pts)
    q = f.to_curb(p)
    d_world = np.linalg.norm(p[:, None] - p[None], axis=-1)
    d_curb = np.linalg.norm(q[:, None] - q[None], axis=-1)
    assert np.allclose(d_world, d_curb, atol=1e-9)
    assert np.isclose(abs(np.linalg.det(f.linear)), 1.0)


@settings(max_examples=200, deadline=None)
@given(headings, angles, coords, coords, st.tuples(coords, coords), st.tuples(coords, coords),
       st.floats(min_value=-3, max_value=3))
def test_affine_keeps_collinearity_and_midpoints(theta, alpha, cx, cy, a, b, s):
    f = frame(theta, alpha, cx, cy)
    a, b = np.array(a), np.array(b)
    qa, qb = f.to_curb(a), f.to_curb(b)
    # midpoint stays the midpoint, and any point a + s (b - a) maps to qa + s (qb - qa)
    assert np.allclose(f.to_curb(0.5 * (a + b)), 0.5 * (qa + qb), atol=1e-8)
    assert np.allclose(f.to_curb(a + s * (b - a)), qa + s * (qb - qa), atol=1e-7)


@settings(max_examples=200, deadline=None)
@given(headings, angles, coords, coords, coords, coords)
def test_contravariant_components_reconstruct_the_point(theta, alpha, cx, cy, x, y):
    f = frame(theta, alpha, cx, cy)
    q = f.to_curb([x, y])
    rebuilt = np.array(f.point) + q[0] * np.array(f.curb1) + q[1] * np.array(f.curb2)
    assert np.allclose(rebuilt, [x, y], atol=1e-8)
    # and they match the paper's formulas x' = x* - y*/tan(a), y' = y*/sin(a)
    t = np.radians(theta)
    rot = np.array([[np.cos(t), np.sin(t)], [-np.sin(t), np.cos(t)]])
    xs, ys = rot @ (np.array([x, y]) - np.array([cx, cy]))
    al = f.alpha
    assert np.allclose(q, [xs - ys / np.tan(al), ys / np.sin(al)], atol=1e-7)


def test_handedness_rule_orders_the_curbs():
    a = CurbsideFrame.from_curbs((1, 2), (1, 0), (0, 3))
    b = CurbsideFrame.from_curbs((1, 2), (0, 3), (1, 0))
    assert a == b
    assert a.curb1 == (1.0, 0.0) and a.curb2 == (0.0, 1.0)
    assert np.isclose(a.angle_deg, 90.0)
    # the block quadrant of a mirrored corner is still x', y' > 0
    m = CurbsideFrame.from_curbs((0, 0), (-1, 0), (0, 1))
    assert np.all(m.to_curb([-1.0, 1.0]) > 0)


def test_matrix_is_the_affine_map():
    f = frame(30.0, 60.0, 5.0, -2.0)
    p = np.array([3.0, 4.0])
    assert np.allclose((f.matrix @ np.r_[p, 1.0])[:2], f.to_curb(p))
    al = np.radians(60.0)
    M = np.array([[1, -1 / np.tan(al)], [0, 1 / np.sin(al)]])
    t = np.radians(30.0)
    R = np.array([[np.cos(t), np.sin(t)], [-np.sin(t), np.cos(t)]])
    assert np.allclose(f.linear, M @ R)


def test_curb_distances_are_perpendicular_distances():
    f = frame(0.0, 60.0)
    p = np.array([3.0, 2.0])
    d = f.curb_distances(f.to_curb(p))
    u2 = np.array(f.curb2)
    assert np.isclose(d[0], 2.0)  # curb 1 is the x axis
    assert np.isclose(d[1], abs(p[0] * u2[1] - p[1] * u2[0]))


@pytest.mark.parametrize("c1,c2,msg", [
    ((1, 0), (1, 0.01), "parallel"),
    ((1, 0), (-1, 0.05), "parallel"),
    ((0, 0), (0, 1), "zero length"),
    ((1, 0), (np.nan, 1), "finite"),
])
def test_bad_curbs_are_rejected(c1, c2, msg):
    with pytest.raises(ValueError, match=msg):
        CurbsideFrame.from_curbs((0, 0), c1, c2, name="corner 'ne'")


@settings(max_examples=100, deadline=None)
@given(st.lists(st.tuples(headings, angles, coords, coords), min_size=1, max_size=4),
       st.lists(st.tuples(coords, coords), min_size=1, max_size=6), st.integers(0, 2**31 - 1))
def test_frame_stack_maps_each_row_with_its_own_frame(frames, pts, seed):
    from tasnsc.curbside.frame import FrameStack

    fs = [frame(*f) for f in frames]
    stack = FrameStack.of(fs)
    rng = np.random.default_rng(seed)
    owner = rng.integers(len(fs), size=3)
    p = np.broadcast_to(np.array(pts), (3, len(pts), 2)) + rng.normal(size=(3, len(pts), 2))
    q = stack.to_curb(p, owner)
    for i, k in enumerate(owner):
        assert np.array_equal(q[i], fs[k].to_curb(p[i]))  # bit for bit: callers can switch freely
        assert np.allclose(stack.curb_distances(q, owner)[i], fs[k].curb_distances(q[i]), atol=1e-12, rtol=0)
    assert np.allclose(stack.to_world(q, owner), p, atol=1e-8, rtol=0)


def test_curb_distances_are_perpendicular_distances_to_the_curb_lines():
    from tasnsc.curbside.frame import curb_distances

    f = frame(20.0, 60.0, 3.0, -2.0)
    p = np.array([[10.0, 4.0], [-3.0, 7.0]])
    u1, u2, c = np.array(f.curb1), np.array(f.curb2), np.array(f.point)
    perp = lambda u: np.abs((p - c) @ np.array([-u[1], u[0]]))  # noqa: E731
    want = np.stack([perp(u1), perp(u2)], axis=-1)
    assert np.allclose(f.curb_distances(f.to_curb(p)), want)
    assert np.allclose(curb_distances(f.to_curb(p), np.full(2, f.sin_alpha)), want)


def test_frame_stack_takes_one_point_per_row_and_names_bad_shapes():
    from tasnsc.curbside.frame import FrameStack

    fs = [frame(0.0, 90.0, 1.0, 1.0), frame(30.0, 60.0)]
    stack = FrameStack.of(fs)
    p = np.array([[3.0, 4.0], [5.0, -1.0], [0.5, 2.0]])
    owner = np.array([1, 0, 1])
    q = stack.to_curb(p, owner)
    assert q.shape == (3, 2) and np.allclose(q[1], [4.0, -2.0])
    assert np.allclose(stack.to_world(q, owner), p)
    assert np.allclose(stack.curb_distances(q, owner)[1], [2.0, 4.0])
    with pytest.raises(ValueError, match=r"expected positions \(m, ..., 2\) and m owners, got \(3, 2\) and 2"):
        stack.to_curb(p, [0, 1])

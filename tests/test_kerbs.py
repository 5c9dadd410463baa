"""Corners from kerb chains: fillets, skewed corners, kerbs split over many ways, checks; the real
SinD maps against their own straight kerbs and lane markings when the samples are there."""

import warnings
from pathlib import Path

import numpy as np
import pytest

from tasnsc import SceneError
from tasnsc.curbside.geometry import fit_line
from tasnsc.data.adapters.kerbs import axial_diff, curvature, resample, straight_runs
from tasnsc.data.adapters.lanelet import CornerWarning, corners_from_curbs, kerb_polylines, read_map

SIND = Path(__file__).resolve().parents[2] / "shared" / "data" / "sind"


def unit(deg):
    return np.array([np.cos(np.radians(deg)), np.sin(np.radians(deg))])


def kerb(angle, radius, stub, *, fillet_step=0.4, origin=(0.0, 0.0), rot=0.0):
    """A kerb chain around a corner at ``origin`` with curbs along ``rot`` and ``rot + angle`` deg:
    a straight stub of ``stub`` m, a circular fillet of ``radius`` m (dense nodes), another stub."""
    u1, u2 = unit(rot), unit(rot + angle)
    half = np.radians(angle) / 2
    t = radius / np.tan(half)  # tangent length
    centre = (radius / np.sin(half)) * unit(rot + angle / 2)
    a1 = np.arctan2(*(t * u1 - centre)[::-1])
    a2 = np.arctan2(*(t * u2 - centre)[::-1])
    if a2 - a1 > np.pi:
        a2 -= 2 * np.pi
    elif a1 - a2 > np.pi:
        a2 += 2 * np.pi
    n = max(3, int(abs(a2 - a1) * radius / fillet_step))
    arc = centre + radius * np.column_stack([np.cos(np.linspace(a1, a2, n)), np.sin(np.linspace(a1, a2, n))])
    pts = np.vstack([(t + stub) * u1, (t + stub / 2) * u1, arc, (t + stub / 2) * u2, (t + stub) * u2])
    return pts + np.asarray(origin), t


def lanes(angle, t, stub, rot=0.0, origin=(0.0, 0.0)):
    """Lane lines of the two roads beside the curbs, 3.5 and 7 m out into each road."""
    out = []
    for d, side in ((unit(rot), -1), (unit(rot + angle), 1)):
        n = side * np.array([-d[1], d[0]])
        for off in (3.5, 7.0):
            out.append(np.array([s * d + off * n for s in (t, t + stub + 10)]) + np.asarray(origin))
    return out


def as_map(chain_pieces, lane_lines=()):
    """nodes and ways of a map: each piece a curbstone way (consecutive pieces share end nodes)."""
    nodes, ways, ids = {}, [], {}

    def nid(p):
        key = (round(float(p[0]), 6), round(float(p[1]), 6))
        if key not in ids:
            ids[key] = str(len(ids))
            nodes[ids[key]] = (float(p[0]), float(p[1]))
        return ids[key]

    for k, piece in enumerate(chain_pieces):
        ways.append({"id": f"k{k}", "nodes": [nid(p) for p in piece], "tags": {"type": "curbstone"}})
    for k, line in enumerate(lane_lines):
        ways.append({"id": f"l{k}", "nodes": [nid(p) for p in line], "tags": {"type": "line_thin"}})
    return nodes, ways


def corner_of(nodes, ways):
    with warnings.catch_warnings():
        warnings.simplefilter("error", CornerWarning)  # a clean fixture passes every check
        corners, report = corners_from_curbs(nodes, ways, "fixture")
    assert len(corners) == 1
    return corners[0], report["c0"]


def assert_corner(c, angle, rot=0.0, origin=(0.0, 0.0), tol_deg=0.3, tol_m=0.15):
    assert np.allclose(c.point, origin, atol=tol_m), c.point
    assert abs(c.frame.angle_deg - angle) < tol_deg
    dirs = sorted(np.degrees(np.arctan2(u[1], u[0])) % 360 for u in (c.curb1, c.curb2))
    want = sorted(v % 360 for v in (rot, rot + angle))
    for a, b in zip(dirs, want):
        assert abs((a - b + 180) % 360 - 180) < tol_deg


def test_curvature_of_a_circle_and_a_line():
    th = np.linspace(0, np.pi / 2, 200)
    s, q = resample(20.0 * np.column_stack([np.cos(th), np.sin(th)]), 0.5)
    k = curvature(q, 0.5, 3.0)
    assert np.allclose(k[8:-8], np.degrees(1 / 20.0), rtol=0.02)  # 2.86 deg/m
    s, q = resample(np.array([[0.0, 0.0], [7.0, 0.0], [30.0, 0.0]]), 0.5)
    assert curvature(q, 0.5, 3.0).max() < 1e-9


def test_long_fillet_corner():
    pts, t = kerb(90, radius=25.0, stub=20.0)  # 39 m of fillet between 20 m stubs
    c, rep = corner_of(*as_map([pts], lanes(90, t, 20.0)))
    assert_corner(c, 90)
    assert rep["fillet_ends_m"][0] == pytest.approx(t, abs=3.0)  # the runs stop where the fillet starts
    assert rep["distance_from_kerb_m"] == pytest.approx(25.0 * (np.sqrt(2) - 1), abs=0.3)
    assert rep["curb_vs_arm_deg"] == [pytest.approx(0, abs=0.3)] * 2


def test_fillet_longer_than_the_straight_stub_in_one_way():
    # a 120-degree corner: the fillet way turns only 60 degrees, so its chord is 0.955 of its length
    # (a chord-ratio test calls it straight) and at 31 m it is longer than the 12 m stubs
    pts, t = kerb(120, radius=30.0, stub=12.0)
    pieces = [pts[:3], pts[2:-2], pts[-3:]]  # stub (12 m), fillet (31 m), stub
    fil = pieces[1]
    L = np.linalg.norm(np.diff(fil, axis=0), axis=1).sum()
    assert np.linalg.norm(fil[-1] - fil[0]) >= 0.9 * L and L > 2 * 12.0
    c, _ = corner_of(*as_map(pieces, lanes(120, t, 12.0)))
    assert_corner(c, 120)


@pytest.mark.parametrize("angle", [60.0, 120.0])
def test_skewed_corners(angle):
    pts, t = kerb(angle, radius=12.0, stub=15.0, rot=25.0, origin=(40.0, -7.0))
    c, rep = corner_of(*as_map([pts], lanes(angle, t, 15.0, rot=25.0, origin=(40.0, -7.0))))
    assert_corner(c, angle, rot=25.0, origin=(40.0, -7.0))
    assert rep["angle_deg"] == pytest.approx(angle, abs=0.3)


def test_kerb_split_over_many_ways_some_reversed():
    pts, t = kerb(90, radius=15.0, stub=18.0, fillet_step=0.3)
    # resample so that the chain has many nodes, then cut it into 3-node ways, every other reversed
    _, q = resample(pts, 1.0)
    pieces = [q[i:i + 3] for i in range(0, len(q) - 2, 2)]
    pieces = [p[::-1] if k % 2 else p for k, p in enumerate(pieces)]
    rng = np.random.default_rng(0)
    order = rng.permutation(len(pieces))
    nodes, ways = as_map([pieces[i] for i in order], lanes(90, t, 18.0))
    assert len([w for w in ways if w["tags"]["type"] == "curbstone"]) > 15
    assert len(kerb_polylines(nodes, [w for w in ways if w["tags"]["type"] == "curbstone"])) == 1
    c, _ = corner_of(nodes, ways)
    assert_corner(c, 90)


def test_ways_split_without_a_shared_node_are_joined():
    pts, t = kerb(90, radius=10.0, stub=15.0)
    mid = len(pts) // 2
    a, b = pts[: mid + 1], pts[mid:].copy()
    b[0] += 0.05  # a separate node 5 cm from the other way's end
    c, _ = corner_of(*as_map([a, b], lanes(90, t, 15.0)))
    assert_corner(c, 90)


def test_noisy_kerb_and_a_spike_at_the_map_edge():
    rng = np.random.default_rng(1)
    pts, t = kerb(90, radius=18.0, stub=30.0, fillet_step=0.5)
    _, q = resample(pts, 2.0)
    q = q + rng.normal(0, 0.03, q.shape)
    spike = np.vstack([q[:1] + [0.0, -0.3], q[:1] + [-14.0, -0.3]])[::-1]  # the map edge folds back
    c, _ = corner_of(*as_map([np.vstack([spike, q])], lanes(90, t, 30.0)))
    assert_corner(c, 90, tol_deg=0.5, tol_m=0.3)


def test_curb_off_the_lane_markings_is_refused_with_the_corner_named():
    pts, t = kerb(90, radius=10.0, stub=20.0)
    rot = np.array([[np.cos(0.3), np.sin(0.3)], [-np.sin(0.3), np.cos(0.3)]])
    bad = [line @ rot for line in lanes(90, t, 20.0)[:2]]
    nodes, ways = as_map([pts], bad + lanes(90, t, 20.0)[2:])
    with pytest.raises(SceneError, match=r"fixture: corner c0 at \(0\.0, 0\.0\).*curb \d .* deg off the lane markings"):
        corners_from_curbs(nodes, ways, "fixture")


def test_missing_lane_markings_warn():
    pts, _ = kerb(90, radius=10.0, stub=20.0)
    with pytest.warns(CornerWarning, match=r"corner c0 .* no lane markings"):
        corners_from_curbs(*as_map([pts]), "fixture")


def test_straight_kerb_is_no_corner():
    nodes, ways = as_map([np.array([[0.0, 0.0], [20.0, 0.0], [40.0, 0.1]])])
    with pytest.raises(SceneError, match="form no corner"):
        corners_from_curbs(nodes, ways, "fixture")


def test_straight_runs_ignore_gentle_curves():
    th = np.linspace(0, np.radians(40), 100)  # 40 degrees of a 50 m radius: 1.15 deg/m
    arc = 50.0 * np.column_stack([np.sin(th), 1 - np.cos(th)])
    assert straight_runs(arc) == []


@pytest.mark.skipif(not (SIND / "changchun" / "map.osm").exists(),
                    reason=f"SinD samples not found at {SIND} (shared/data/sind beside the project)")
@pytest.mark.parametrize("city", ["changchun", "chongqing"])
def test_real_corners_match_their_own_straight_kerbs(city):
    """Each curb within 2 deg of a line through the map's own kerb nodes more than 26 m from the
    junction centre (away from every fillet), and within 3 deg of the lane markings beside it."""
    nodes, ways = read_map(SIND / city / "map.osm")
    with warnings.catch_warnings():
        warnings.simplefilter("error", CornerWarning)
        corners, report = corners_from_curbs(nodes, ways, city)
    assert len(corners) == 4
    centre = np.mean([c.point for c in corners], axis=0)
    chains = {tuple(w): p for w, p in kerb_polylines(nodes, [w for w in ways if w["tags"].get("type") == "curbstone"])}
    for c in corners:
        pts = chains[tuple(report[c.id]["ways"])]
        assert 85 < c.frame.angle_deg < 95
        for u in (np.asarray(c.curb1), np.asarray(c.curb2)):
            rel = pts - np.asarray(c.point)
            along, perp = rel @ u, np.abs(rel @ np.array([-u[1], u[0]]))
            far = (along > 0) & (perp < 0.2 * along) & (np.linalg.norm(pts - centre, axis=1) > 26.0)
            assert far.sum() >= 2 and np.ptp(along[far]) > 15
            _, d = fit_line(pts[far])
            assert axial_diff(np.degrees(np.arctan2(u[1], u[0])), np.degrees(np.arctan2(d[1], d[0]))) < 2.0
        assert all(v < 3.0 for v in report[c.id]["curb_vs_arm_deg"])

"""The network reader (sumolib) measures the same corners as the hand-written XML parser it replaced."""

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from scenarios.spec import load_spec
from sim.network import build

pytestmark = pytest.mark.sumo

# corners measured by the XML parser before sumolib (netconvert of the sumo wheel in pyproject; orthogonal:
# zone 8.5 m since its crosswalks are 6 m wide):
# id -> (point, curb1, curb2, zone, crossing1, crossing2)
BEFORE = {
    "orthogonal": {
        "c0": ((6.4, 6.4), (1.0, 0.0), (0.0, 1.0), 9.5, ":C_c1_0", ":C_c0_0"),
        "c1": ((-6.4, 6.4), (0.0, 1.0), (-1.0, 0.0), 9.5, ":C_c0_0", ":C_c3_0"),
        "c2": ((-6.4, -6.4), (-1.0, 0.0), (0.0, -1.0), 9.5, ":C_c3_0", ":C_c2_0"),
        "c3": ((6.4, -6.4), (0.0, -1.0), (1.0, 0.0), 9.5, ":C_c2_0", ":C_c1_0"),
    },
    "skew60": {
        "c0": ((11.085963308087734, 6.4), (1.0, 0.0), (0.4999420980309897, 0.866058830921071), 9.5, ":C_c1_0",
               ":C_c0_0"),
        "c1": ((-3.691357242863649, 6.4), (0.49998396455011634, 0.8660346616578045), (-1.0, 0.0), 17.0, ":C_c0_0",
               ":C_c3_0"),
        "c2": ((-11.085963308087734, -6.4), (-1.0, 0.0), (-0.4999420980309897, -0.866058830921071), 9.5, ":C_c3_0",
               ":C_c2_0"),
        "c3": ((3.691357242863649, -6.4), (-0.49998396455011634, -0.8660346616578045), (1.0, 0.0), 17.0, ":C_c2_0",
               ":C_c1_0"),
    },
}


def _xml_lanes(net_file):
    """Lane shapes and widths parsed straight from the XML, as the old reader did."""
    out = {}
    for e in ET.parse(net_file).getroot().iter("edge"):
        for ln in e.iter("lane"):
            shape = np.array([[float(v) for v in pt.split(",")[:2]] for pt in ln.get("shape").split()])
            out[ln.get("id")] = (shape, float(ln.get("width", 3.2)))
    return out


@pytest.mark.parametrize("preset", sorted(BEFORE))
def test_measured_corners_match_the_xml_parser(preset, tmp_path):
    net = build(load_spec(preset), tmp_path)
    assert [c.id for c in net.corners] == sorted(BEFORE[preset])
    for c in net.corners:
        point, curb1, curb2, zone, x1, x2 = BEFORE[preset][c.id]
        np.testing.assert_allclose(c.point, point, atol=1e-6)
        np.testing.assert_allclose(c.curb1, curb1, atol=1e-6)
        np.testing.assert_allclose(c.curb2, curb2, atol=1e-6)
        ref_angle = np.degrees(np.arccos(np.clip(np.dot(curb1, curb2), -1, 1)))
        assert c.frame.angle_deg == pytest.approx(ref_angle, abs=1e-6)
        assert (c.zone, c.crossing1, c.crossing2) == (zone, x1, x2)
    xml = _xml_lanes(net.net_file)
    assert list(net.lanes) == list(xml)
    for k, (shape, width) in xml.items():
        assert np.array_equal(net.lanes[k][0], shape) and net.lanes[k][1] == width
    assert sorted(net.crossing_arm) == sorted(x.id for x in net.crossings) and len(net.crossings) == 4


@pytest.mark.parametrize("angle", [30.0, 150.0])
def test_wide_sidewalks_at_a_sharp_angle_still_give_every_corner_its_crosswalks(angle, tmp_path):
    """At 30 degrees with 5 m sidewalks the obtuse corners' crosswalks end 42-47 m from their corner
    point (beyond the 40 m the recorded-map assigner allows): each corner still gets both."""
    from dataclasses import replace

    spec = replace(load_spec("orthogonal"), angle_deg=angle, sidewalk_width=5.0).validate()
    net = build(spec, tmp_path)
    assert all(c.crossing1 is not None and c.crossing2 is not None for c in net.corners)
    assert len({(c.crossing1, c.crossing2) for c in net.corners}) == 4

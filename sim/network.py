"""Network building: plain XML -> netconvert -> ``.net.xml``, and corner geometry measured from it.

Layout: junction ``C`` at the origin; arm ``k`` leaves at heading ``headings[k]`` (CCW order).
Each arm has an incoming edge ``in{k}`` and an outgoing edge ``out{k}`` with their own dead-end
nodes, so walkers cannot cross the road at the far end of an arm. Lane 0 of every edge is a
sidewalk; netconvert guesses the crossings and walking areas, and the junction is a traffic
light whose crossings are tied to the pedestrian signals.

Corner ``k`` is the block between arm ``k`` and arm ``k + 1``: its curbs are the road-side
edges of the sidewalks of ``in{k}`` and ``out{k+1}``; its point is where those curb lines meet.
"""

from __future__ import annotations

import subprocess
import xml.etree.ElementTree as ET
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from scenarios.spec import ScenarioSpec
from tasnsc.curbside.geometry import assign_crossings, left_normal, line_intersection, strip_polygon, unit
from tasnsc.data.scene import Corner, Crossing

from .sumo import binary

ANGLE_TOLERANCE_DEG = 0.5
# a corner's crosswalks may end this far from its corner point: the wide junction of a 30-degree
# crossing puts its 150-degree corners' crosswalks 42-47 m away (tasnsc's default, 40 m, is for
# recorded maps; here the network is known to have a crosswalk at every kerb)
MAX_CROSSING_DIST_M = 80.0


class NetworkError(RuntimeError):
    pass


@dataclass
class Network:
    net_file: Path
    corners: list[Corner]
    crossings: list[Crossing]
    crossing_arm: dict[str, int]  # crossing lane id -> arm it crosses
    outline: list[list[tuple[float, float]]]  # road-side curb polylines, for plots
    lanes: dict | None = None  # lane id -> (shape (n, 2), width m), as netconvert built them

    def lane_length(self, lane_id: str) -> float:
        shape = self.lanes[lane_id][0]
        return float(np.linalg.norm(np.diff(shape, axis=0), axis=1).sum())


def _edge_xml(spec: ScenarioSpec, k: int, frm: str, to: str, eid: str) -> ET.Element:
    n = spec.arm_lanes(k)
    e = ET.Element("edge", id=eid, attrib={"from": frm, "to": to, "numLanes": str(n + 1),
                                           "speed": f"{spec.speed_limit:.2f}"})
    ET.SubElement(e, "lane", index="0", allow="pedestrian", width=f"{spec.sidewalk_width:.2f}")
    for i in range(1, n + 1):
        ET.SubElement(e, "lane", index=str(i), disallow="pedestrian", width=f"{spec.arm_lane_width(k):.2f}")
    return e


def write_plain(spec: ScenarioSpec, folder: Path) -> tuple[Path, Path]:
    nodes = ET.Element("nodes")
    ET.SubElement(nodes, "node", id="C", x="0.00", y="0.00", type="traffic_light",
                  radius=f"{spec.curb_radius:.2f}")
    edges = ET.Element("edges")
    for k, h in enumerate(spec.headings()):
        d = np.array([np.cos(np.radians(h)), np.sin(np.radians(h))])
        p_in, p_out = spec.arm_length * d, (spec.arm_length + 1.0) * d
        ET.SubElement(nodes, "node", id=f"a{k}_in", x=f"{p_in[0]:.4f}", y=f"{p_in[1]:.4f}", type="dead_end")
        ET.SubElement(nodes, "node", id=f"a{k}_out", x=f"{p_out[0]:.4f}", y=f"{p_out[1]:.4f}", type="dead_end")
        edges.append(_edge_xml(spec, k, f"a{k}_in", "C", f"in{k}"))
        edges.append(_edge_xml(spec, k, "C", f"a{k}_out", f"out{k}"))
    nod, edg = folder / "plain.nod.xml", folder / "plain.edg.xml"
    ET.ElementTree(nodes).write(nod, encoding="unicode")
    ET.ElementTree(edges).write(edg, encoding="unicode")
    return nod, edg


def netconvert(spec: ScenarioSpec, folder: Path) -> Path:
    """Build ``folder/net.net.xml``; a netconvert failure raises with its stderr."""
    folder.mkdir(parents=True, exist_ok=True)
    nod, edg = write_plain(spec, folder)
    out = folder / "net.net.xml"
    cmd = [binary("netconvert"), "--node-files", str(nod), "--edge-files", str(edg), "--output-file", str(out),
           "--crossings.guess", "true", "--walkingareas", "true",
           "--default.crossing-width", f"{spec.crossing_width:.2f}",
           "--default.junctions.radius", f"{spec.curb_radius:.2f}", "--junctions.corner-detail", "5",
           "--no-turnarounds", "true", "--offset.disable-normalization", "true",
           "--tls.default-type", "static", "--no-warnings", "true", "--xml-validation", "never"]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0 or not out.exists():
        raise NetworkError(f"netconvert failed (exit {res.returncode}) for scenario {spec.name!r}:\n"
                           f"{res.stderr.strip()}")
    return out


def read_net(net_file: Path):
    """The built network as a :class:`sumolib.net.Net`, with the junction's internal lanes,
    crossings and walking areas."""
    import sumolib

    return sumolib.net.readNet(str(net_file), withInternal=True)


def _curb_line(shape: np.ndarray, width: float, towards_c: bool):
    """Curb line of a sidewalk lane: its shape shifted half the lane width to its left (the road).

    Returns a point on the line and the unit direction pointing away from the junction."""
    a, b = shape[0], shape[-1]
    d = unit(b - a)
    left = left_normal(d)
    p = a + 0.5 * width * left
    return p, (-d if towards_c else d), (b if towards_c else a) + 0.5 * width * left


def measure(spec: ScenarioSpec, net_file: Path) -> Network:
    """Corners, crossings and outline measured from a built network; checks the corner angles."""
    net = read_net(net_file)
    lanes = {}
    crossing_edges = {}
    for e in net.getEdges(withInternal=True):
        for ln in e.getLanes():
            lanes[ln.getID()] = (np.array(ln.getShape(), dtype=float).reshape(-1, 2), float(ln.getWidth()))
        if e.getFunction() == "crossing":
            crossing_edges[e.getLane(0).getID()] = [x.getID() for x in e.getCrossingEdges()]
    heads = spec.headings()
    n = len(heads)
    corners, outline, reach = [], [], {}
    for k in range(n):
        j = (k + 1) % n
        s_in, w_in = lanes[f"in{k}_0"]
        s_out, w_out = lanes[f"out{j}_0"]
        p1, d1, end1 = _curb_line(s_in, w_in, True)
        p2, d2, end2 = _curb_line(s_out, w_out, False)
        pt = line_intersection(p1, d1, p2, d2)
        measured = float(np.degrees(np.arccos(np.clip(d1 @ d2, -1, 1))))
        expected = (heads[j] - heads[k]) % 360.0
        if abs(measured - expected) > ANGLE_TOLERANCE_DEG:
            raise NetworkError(f"corner c{k} of scenario {spec.name!r}: measured curb angle {measured:.3f} deg "
                               f"differs from the spec's {expected:.3f} deg by more than {ANGLE_TOLERANCE_DEG} deg")
        corners.append(Corner.from_curbs(f"c{k}", pt, d1, d2, zone=4.0))
        reach[k] = max(np.linalg.norm(end1 - pt), np.linalg.norm(end2 - pt))
        outline.append([tuple(pt + 60 * d1), tuple(pt), tuple(pt + 60 * d2)])
    crossings, crossing_arm = [], {}
    for lane_id, edges in sorted(crossing_edges.items()):
        arms = {int(e[2:]) if e.startswith("in") else int(e[3:]) for e in edges}
        if len(arms) != 1:
            raise NetworkError(f"crossing {lane_id} spans arms {sorted(arms)}; expected one arm")
        arm = arms.pop()
        shape, width = lanes[lane_id]
        crossing_arm[lane_id] = arm
        poly = strip_polygon(shape[0], shape[-1], width / 2)
        crossings.append(Crossing(lane_id, tuple(map(tuple, shape.tolist())), f"ped_{lane_id}",
                                  tuple(tuple(p) for p in np.round(poly, 4).tolist())))
    corners = assign_crossings(corners, crossings, max_dist=MAX_CROSSING_DIST_M)
    for k, c in enumerate(corners):
        if c.crossing1 is None or c.crossing2 is None:
            raise NetworkError(f"corner c{k} of scenario {spec.name!r} (angle_deg {spec.angle_deg}, sidewalk_width "
                               f"{spec.sidewalk_width}, curb_radius {spec.curb_radius}): no crosswalk found at its "
                               f"curb {1 if c.crossing1 is None else 2} within {MAX_CROSSING_DIST_M:.0f} m of the "
                               "corner point; expected one at each kerb")
    corners = [_with_zone(c, crossings, reach[k], spec.crossing_width) for k, c in enumerate(corners)]
    return Network(net_file, corners, crossings, crossing_arm, outline, lanes)


def _with_zone(c: Corner, crossings: list[Crossing], reach: float, width: float) -> Corner:
    """The corner zone reaches to the far side of the corner's crosswalks, where a walker on the
    sidewalk still has to choose (SUMO's walkers start to turn right after), at least 4 m;
    without crosswalks, to the end of the sidewalks."""
    by_id = {x.id: x for x in crossings}
    near = []
    for k, cid in ((0, c.crossing1), (1, c.crossing2)):
        if cid is not None:
            q = c.frame.to_curb(np.asarray(by_id[cid].centreline)[[0, -1]])
            kerb_end = q[int(np.argmax(q[:, 1 - k]))]  # the end on the block's side
            near.append(float(kerb_end[k]))
    r = (max(near) + 0.5 * width) if near else reach
    return replace(c, zone=float(max(4.0, np.ceil(2 * r) / 2)))


def build(spec: ScenarioSpec, folder: Path) -> Network:
    spec.validate()
    return measure(spec, netconvert(spec, Path(folder)))

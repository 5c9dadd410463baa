"""Demand: walkers drawn from a scenario spec's seed, written as a SUMO route file.

Each walker approaches one corner along curb 1 (the sidewalk of ``in{k}``) or curb 2 (that of
``out{k+1}``), takes one route of ``scenarios.spec.ROUTES`` and walks in stages: the first ends at
its decision waypoint (before the corner zone for walkers who show their intent, inside it for
the others), the rest follow the route. Vehicles are Poisson flows from every arm.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from scenarios.spec import ScenarioSpec

from .network import Network

LATERAL_MARGIN_M = 0.35  # walkers' lateral offsets stay this far inside their sidewalk's edges
HIDDEN_WAYPOINT_RADIUS_M = 0.1  # a walker who hides its route reaches its decision waypoint this closely




@dataclass
class Walker:
    """One walker's plan, drawn from the spec's seed. Corner ``corner`` is approached along
    ``approach`` ("curb1": the sidewalk of ``in{k}``, "curb2": that of ``out{k+1}``)."""

    id: str
    depart: float
    corner: int
    approach: str
    route: str  # one of scenarios.spec.ROUTES
    first: str  # the protocol label of its first move at the corner: cross1, cross2 or none
    speed: float  # m/s
    lateral: float  # departPosLat, m from the sidewalk's centre line
    violator: bool
    depart_pos: float  # m along the approach sidewalk from its far end
    reveals: bool  # heads for its crosswalk before the corner zone (drawn with probability intent_cue)
    decision_pos: float  # lane position (m) of the waypoint after which it heads for its crosswalk
    waypoint_radius: float  # m, JuPedSim: how close to that waypoint counts as reached
    then: tuple  # the two choices that finish the route (continuations after each crossing)


def _sidewalk(k: int, side: int) -> str:
    """Sidewalk lane of corner ``k`` (mod 4) along curb ``side`` (1: ``in{k}``, 2: ``out{k+1}``)."""
    return f"in{k % 4}_0" if side == 1 else f"out{(k + 1) % 4}_0"


def lateral_half_width(spec: ScenarioSpec) -> float:
    """Walkers' lateral offsets (``Walker.lateral``) are drawn uniform within this, m."""
    return max(0.0, spec.sidewalk_width / 2 - LATERAL_MARGIN_M)


def _decision_positions(spec: ScenarioSpec, net: Network, k: int, side: int) -> tuple[float, float, float]:
    """(lane length, lane position of the corner-zone entry, sign of the walking direction) for a
    walker approaching corner ``k`` along curb ``side``; lane positions of ``out`` edges run away
    from the junction, so those walkers walk toward decreasing positions."""
    lane = _sidewalk(k, side)
    shape, _ = net.lanes[lane]
    length = net.lane_length(lane)
    c = net.corners[k]
    u = c.frame.to_curb(shape[[0, -1]])[:, side - 1]  # coordinate along the approach curb
    pos_entry = (c.zone - u[0]) / (u[1] - u[0]) * length
    return length, float(pos_entry), (1.0 if side == 1 else -1.0)


PLATOON_SEED_OFFSET = 104_729  # the platoons' generator: seed + this (not the behaviour draws' stream)
KERB_AFTER_ZONE_S = 5.0  # from the corner zone's edge to stepping onto the crosswalk, s (measured on orthogonal)


def draw_walkers(spec: ScenarioSpec, rng: np.random.Generator, net: Network) -> list[Walker]:
    """Poisson arrivals; each walker picks a corner, an approach sidewalk (``curb2_share``), a route
    (``route_mix``; with ``straight_share``, its first road ahead of it or beside it), a speed, a
    lateral offset, and whether it shows its route before the corner zone
    (``intent_cue``): one who does heads for its crosswalk from a personal point ``decision_m`` before
    the zone; one who does not keeps to the sidewalk's centre until inside the zone."""
    d = spec.demand
    rate = d.peds_per_hour / 3600.0
    names = list(d.route_mix)
    probs = np.array([d.route_mix[k] for k in names], float)
    half = lateral_half_width(spec)
    geo = {(k, side): _decision_positions(spec, net, k, side) for k in range(4) for side in (1, 2)}
    r_lo, r_hi = spec.pedestrians.waypoint_radius_m
    out, t, n = [], 0.0, 0
    while True:
        t += rng.exponential(1.0 / rate)
        if t >= spec.duration_s:
            return out
        k = int(rng.integers(4))
        side = 2 if rng.random() < d.curb2_share else 1
        route = names[rng.choice(len(names), p=probs / probs.sum())]
        first = {"walk_on": "none", "turn_back": "none", "cross1": "cross1", "cross2": "cross2"}.get(route)
        if d.straight_share is not None and route in ("cross1", "cross2", "cross_both"):
            # the road ahead (beside the other curb) or the one beside the approach curb
            ahead = rng.random() < d.straight_share
            first = f"cross{3 - side}" if ahead else f"cross{side}"
            route = route if route == "cross_both" else first
        elif first is None:  # cross_both: either road first
            first = "cross1" if rng.random() < 0.5 else "cross2"
        speed = float(np.clip(rng.normal(d.speed_mean, d.speed_sd), d.speed_min, d.speed_max))
        lateral = float(rng.uniform(-half, half))
        violator = bool(rng.random() < d.violators)
        depart_pos = float(rng.uniform(1.0, 8.0))
        reveals = bool(rng.random() < d.intent_cue)
        length, pos_entry, sgn = geo[(k, side)]
        if reveals:
            pos = pos_entry - sgn * rng.uniform(*d.decision_m)
            radius = rng.uniform(r_lo, r_hi)
        else:  # inside the zone: the lane's end at the junction (or the zone entry, if further in),
            # reached closely (JuPedSim switches targets within radius + half a step's walk of it)
            inside = pos_entry + sgn * 0.5
            pos = min(length - 0.05, inside) if sgn > 0 else max(0.05, inside)
            radius = HIDDEN_WAYPOINT_RADIUS_M
        start = depart_pos + 2.0 if sgn > 0 else length - depart_pos - 2.0
        pos = max(pos, start) if sgn > 0 else min(pos, start)
        then = (int(rng.integers(2)), int(rng.integers(2)))
        out.append(Walker(f"p{n:05d}", round(t, 1), k, f"curb{side}", route, first, round(speed, 3),
                          round(lateral, 3), violator, round(depart_pos, 2), reveals, round(float(pos), 2),
                          round(float(radius), 2), then))
        n += 1


def first_kerb(spec: ScenarioSpec, net: Network, w: Walker, geo: dict | None = None) -> tuple[float, int]:
    """When walker ``w`` (who crosses) reaches its first kerb, estimated (its straight walk from
    where it starts to the corner zone at its own speed, and ``KERB_AFTER_ZONE_S`` on), and the road
    (0: A, 1: B) it crosses there; ``geo`` caches the sidewalks' positions by (corner, curb)."""
    side = 1 if w.approach == "curb1" else 2
    geo = {} if geo is None else geo
    if (w.corner, side) not in geo:
        geo[(w.corner, side)] = _decision_positions(spec, net, w.corner, side)
    length, pos_entry, sgn = geo[(w.corner, side)]
    start = w.depart_pos if sgn > 0 else length - w.depart_pos
    c = net.corners[w.corner]
    road = net.crossing_arm[c.crossing1 if w.first == "cross1" else c.crossing2] % 2
    return w.depart + abs(pos_entry - start) / max(w.speed, 0.3) + KERB_AFTER_ZONE_S, road


def with_platoons(spec: ScenarioSpec, net: Network, walkers: list[Walker]) -> list[Walker]:
    """``walkers`` (their speeds final) with arrivals at their first kerb in platoons
    (``demand.platoon_ratio`` > 1), sorted by departure; unchanged when it is 1.

    A walker who would reach its first kerb (its straight walk from where it starts to the corner
    zone at its own speed, and ``KERB_AFTER_ZONE_S`` on) at don't-walk leaves later, with probability ``q``, so as to
    reach it during the next walk (uniformly over 10-60% of it); one who would then
    leave after the run's end is dropped. ``q`` makes the share of arrivals during walk
    ``platoon_ratio`` times the walk's share ``g/C`` of the cycle (the Highway Capacity Manual's
    platoon ratio, capped at all arrivals): ``q = (g/C) (R - 1) / (1 - g/C)``. Draws come from
    their own generator (``seed + PLATOON_SEED_OFFSET``), so the walkers' other draws do not move."""
    from .signals import time_to_walk

    d, plan = spec.demand, spec.signal
    if d.platoon_ratio <= 1.0:
        return walkers
    rng = np.random.default_rng(spec.seed + PLATOON_SEED_OFFSET)
    g = plan.walk_s / plan.cycle_s
    q = min(1.0, g * (d.platoon_ratio - 1.0) / (1.0 - g))
    geo: dict = {}
    out = []
    for w in walkers:
        u, within = rng.random(), rng.uniform(0.1 * plan.walk_s, 0.6 * plan.walk_s)
        if w.first == "none":
            out.append(w)
            continue
        t_kerb, road = first_kerb(spec, net, w, geo)
        wait = time_to_walk(plan, road, t_kerb)
        if wait > 0 and u < q:
            w = replace(w, depart=round(w.depart + wait + within, 1))
        if w.depart < spec.duration_s:
            out.append(w)
    return sorted(out, key=lambda w: w.depart)


def _far(edge: str, length: float) -> str:
    """arrivalPos near the far end of an arm's sidewalk (``in`` edges start there, ``out`` edges end there)."""
    return "5.0" if edge.startswith("in") else f"{length - 5.0:.1f}"


def _near(edge: str, length: float) -> str:
    """arrivalPos at the junction end of an arm's sidewalk."""
    return f"{length - 1.0:.1f}" if edge.startswith("in") else "1.0"


def _walk_stages(w: Walker, spec: ScenarioSpec, net: Network) -> list[dict]:
    """Walking stages (edges, arrivalPos) of a walker. Corner ``m``'s sidewalks are ``in{m}`` (curb 1,
    along arm m) and ``out{m+1}`` (curb 2, along arm m+1); the crosswalk over arm ``a`` joins corner
    ``a`` to corner ``a - 1``. The first stage ends at the walker's decision waypoint."""
    k, side = w.corner, 1 if w.approach == "curb1" else 2
    here = _sidewalk(k, side)[:-2]
    other = _sidewalk(k, 3 - side)[:-2]
    L = {e: net.lane_length(f"{e}_0") for e in {f"in{m}" for m in range(4)} | {f"out{m}" for m in range(4)}}
    stages = [{"edges": here, "arrivalPos": f"{w.decision_pos:.2f}", "_radius": w.waypoint_radius}]

    def beyond(corner: int, came_over_curb: int, choice: int) -> str:
        """A sidewalk leading away from ``corner``, reached over its curb ``came_over_curb``."""
        cands = [_sidewalk(corner, came_over_curb)[:-2], _sidewalk(corner, 3 - came_over_curb)[:-2]]
        return cands[choice]

    if w.route == "walk_on":
        stages.append({"edges": f"{here} {other}", "arrivalPos": _far(other, L[other])})
    elif w.route == "turn_back":
        stages.append({"edges": here, "arrivalPos": _far(here, L[here])})
    else:
        # over arm k (cross1) lands at corner k-1 on its curb 2; over arm k+1 (cross2) at corner k+1 on its curb 1
        c1, land1 = (k - 1, 2) if w.first == "cross1" else (k + 1, 1)
        if w.route != "cross_both":
            dest = beyond(c1, land1, w.then[0])
            stages.append({"edges": f"{here} {dest}", "arrivalPos": _far(dest, L[dest])})
        else:
            mid = _sidewalk(c1, 3 - land1)[:-2]  # the corner's other sidewalk, beside the second road
            stages.append({"edges": f"{here} {mid}", "arrivalPos": _near(mid, L[mid])})
            # over the other road (beside curb 3 - land1 of c1), not back over the first
            c2, land2 = (c1 + 1, 1) if land1 == 1 else (c1 - 1, 2)
            dest = beyond(c2, land2, w.then[1])
            stages.append({"edges": f"{mid} {dest}", "arrivalPos": _far(dest, L[dest])})
    return stages


def write_routes(spec: ScenarioSpec, walkers: list[Walker], path: Path, rng: np.random.Generator,
                 net: Network, *, persons: bool = True) -> None:
    """The route file: vehicle flows, and (``persons``) the walkers as SUMO persons."""
    root = ET.Element("routes")
    ET.SubElement(root, "vType", id="ped", vClass="pedestrian", maxSpeed=f"{spec.demand.speed_max:.3f}")
    ET.SubElement(root, "vType", id="ped_violator", vClass="pedestrian", jmDriveAfterRedTime="600",
                  maxSpeed=f"{spec.demand.speed_max:.3f}")
    ET.SubElement(root, "vType", id="car", vClass="passenger", sigma="0.5")
    # vehicles: Poisson flows from every arm, 60% straight, 20% left, 20% right
    vph = spec.demand.vehicles_per_hour
    if vph > 0:
        for k in range(4):
            for turn, share in ((2, 0.6), (1, 0.2), (3, 0.2)):
                rate = vph / 4 * share / 3600.0
                ET.SubElement(root, "flow", id=f"veh{k}_{turn}", type="car", begin="0",
                              end=f"{spec.duration_s:.1f}", period=f"exp({rate:.6f})",
                              attrib={"from": f"in{k}", "to": f"out{(k + turn) % 4}",
                                      "departLane": "best", "departSpeed": "max"})
    for w in walkers if persons else ():
        side = 1 if w.approach == "curb1" else 2
        edge = _sidewalk(w.corner, side)
        pos = w.depart_pos if side == 1 else net.lane_length(edge) - w.depart_pos
        # speedFactor: JuPedSim takes the walker's speed from its type's maxSpeed times this factor
        p = ET.SubElement(root, "person", id=w.id, depart=f"{w.depart:.1f}",
                          type="ped_violator" if w.violator else "ped", departPos=f"{pos:.2f}",
                          departPosLat=f"{w.lateral:.3f}", speedFactor=f"{w.speed / spec.demand.speed_max:.4f}")
        for st in _walk_stages(w, spec, net):
            radius = st.pop("_radius", None)
            el = ET.SubElement(p, "walk", speed=f"{w.speed:.3f}", **st)
            if radius is not None:
                ET.SubElement(el, "param", key="jupedsim.waypoint.radius", value=f"{radius:.2f}")
    # SUMO needs flows and persons sorted by departure
    items = sorted(list(root), key=lambda e: (e.tag != "vType", float(e.get("depart", e.get("begin", 0)))))
    root[:] = items
    ET.ElementTree(root).write(path, encoding="unicode")

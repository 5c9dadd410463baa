"""The walkers' JuPedSim journeys for :mod:`sim.crowd`: the kerbs' waiting sets, each walker's
decision waypoint, kerb waypoints, points past the far kerb and exit, and its desired speed."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from tasnsc.curbside.geometry import unit

from .demand import Walker, _sidewalk, lateral_half_width
from .walkable import CrowdError, _Kerb, lane_columns, waiting_slots

LAND_PAST_M = 1.0  # the personal waypoint past the far kerb, m onto the far sidewalk
APPROACH_M = 1.2  # a walker's kerb waypoint: this far before the crosswalk, on its own side
KERB_RADIUS_M = 0.6  # the kerb waypoint is passed within this distance
# a walker's own line on its last sidewalk: it reaches its lateral offset this far from the junction
# (uniform, m) and keeps it to the exit (the exit stage alone draws everyone to the sidewalk's centre)
LINE_FROM_JUNCTION_M = (4.0, 10.0)
LINE_BEFORE_EXIT_M = 4.5  # its second waypoint on that line: this far from the sidewalk's far end


@dataclass
class _Plan:
    """One walker in JuPedSim: its journeys (one, or two for a diagonal walker's two orders)."""

    walker: Walker
    journeys: list  # [(journey id, [stage ids], [kerbs or None per stage])], made when it first spawns
    choice: int = 0
    agent: int | None = None
    decided: bool = False
    impatient: dict = field(default_factory=dict)  # kerb stage -> crosses it against the signal
    waits: tuple = ()  # a diagonal walker's seconds to walk at its two crosswalks, when it chose
    on_arrival: bool = False
    on_flash: bool = False  # starts across at flashing don't-walk
    endurance_q: float = 0.5  # quantile of the endurance law (drawn once)
    arrived: dict = field(default_factory=dict)  # kerb stage -> arrival time
    go_at: dict = field(default_factory=dict)  # kerb stage -> time it crosses against the signal
    red_starts: list = field(default_factory=list)  # crossings it started on don't-walk (stage ids)
    started: set = field(default_factory=set)  # kerb stages it has left
    # until then, what they will be: [([stage id, or (waypoint xy, radius) to add], [kerbs or None])]
    recipe: list = field(default_factory=list)

class Journeys:
    """The journey-building half of :class:`sim.crowd.Crowd` (which sets ``sim``, ``jps``, ``net``,
    ``spec``, ``kerbs``, ``exits``, ``_clear`` and ``lateral_max`` before calling these)."""

    # -- geometry -------------------------------------------------------------------------------
    def _kerbs(self) -> dict[tuple[str, int], _Kerb]:
        """Two waiting sets at each end of each crosswalk, keyed by (crossing lane, corner index)."""

        out = {}
        for k, c in enumerate(self.net.corners):
            for cid in (c.crossing1, c.crossing2):
                if cid is None:
                    continue
                shape, width = self.net.lanes[cid]
                a, b = shape[0], shape[-1]
                near, far = (a, b) if np.linalg.norm(a - c.point) <= np.linalg.norm(b - c.point) else (b, a)
                u = unit(far - near)
                n = np.array([-u[1], u[0]])
                kerb = _Kerb(cid, k, near, far, n, width / 2)
                kerb.columns = lane_columns(kerb)
                for side in (1, -1):  # waiting sets each side of the centre line: walkers keep to theirs
                    for j, o in enumerate(kerb.columns):  # and one per column, for walkers on that line
                        slots = waiting_slots(kerb, side, self._clear, lane=o)
                        if not slots:
                            raise CrowdError(f"{self.net.net_file}: no room to wait at the kerb of crossing {cid} "
                                             f"by corner c{k}")
                        kerb.slots[(side, j)] = slots
                        kerb.stages[(side, j)] = self.sim.add_waiting_set_stage(slots)
                out[(cid, k)] = kerb
        return out

    def _landing(self, kerb: _Kerb, off: float, *, at_near: bool = False) -> tuple[float, float]:
        """A point just past ``kerb``'s far end (``at_near``: just before its near end), ``off`` m
        across; pulled toward the centre line (and the kerb) until it is walkable (a crosswalk wider
        than the sidewalk it lands on)."""
        from shapely import contains_xy

        u = unit(kerb.far - kerb.near)
        end, step, dists = ((kerb.near, -u, (APPROACH_M, 0.8, 0.4)) if at_near
                            else (kerb.far, u, (LAND_PAST_M, 0.5, 0.0)))
        for past in dists:
            for f in (1.0, 0.75, 0.5, 0.25, 0.0):
                q = end + step * past + kerb.across * off * f
                if contains_xy(self._clear, *q):
                    return float(q[0]), float(q[1])
        q = kerb.far - u * 0.3
        return float(q[0]), float(q[1])

    def _on_sidewalk(self, lane: str, from_far: float, lateral: float) -> tuple[float, float]:
        """The point ``from_far`` m from the far end of sidewalk ``lane``, ``lateral`` m to the left of
        its direction of travel toward the junction for ``in`` lanes (departPosLat's convention)."""
        shape, _ = self.net.lanes[lane]
        start, end = (shape[0], shape[-1])
        d = unit(end - start)
        pos = from_far if lane.startswith("in") else np.linalg.norm(end - start) - from_far
        q = start + d * pos + np.array([-d[1], d[0]]) * lateral
        return float(q[0]), float(q[1])

    def _own_line(self, lane: str, rng, *, from_junction: bool = True) -> list[tuple[float, float]]:
        """Waypoints of a walker's own line on its last sidewalk ``lane``: at a lateral offset drawn
        across the sidewalk, :data:`LINE_FROM_JUNCTION_M` from the junction (``from_junction``; not
        for a walker turning back, who would walk toward the junction first) and
        :data:`LINE_BEFORE_EXIT_M` before the exit; each pulled toward the centre line until walkable."""
        from shapely import contains_xy

        length = self.net.lane_length(lane)
        lat = float(rng.uniform(-self.lateral_max, self.lateral_max))
        near = min(float(rng.uniform(*LINE_FROM_JUNCTION_M)), length / 2)
        out = []
        for x in ((near,) if from_junction else ()) + (max(near, length - LINE_BEFORE_EXIT_M),):
            for f in (1.0, 0.5, 0.0):
                q = self._on_sidewalk(lane, length - x, lat * f)
                if contains_xy(self._clear, *q):
                    out.append(q)
                    break
        return out

    def _lateral(self, w: Walker) -> float:
        """``w``'s lateral offset (m) scaled from the drawn one to the walkable width (:attr:`lateral_max`)."""
        half = lateral_half_width(self.spec)
        return float(np.clip(w.lateral * self.lateral_max / half, -self.lateral_max, self.lateral_max)) if half else 0.0

    # -- walkers --------------------------------------------------------------------------------
    def _with_speed(self, w: Walker, rng) -> Walker:
        p = self.spec.pedestrians
        law = p.speed_over_65 if rng.random() < p.share_over_65 else p.speed_under_65
        d = self.spec.demand
        return replace(w, speed=round(float(np.clip(rng.normal(*law), d.speed_min, d.speed_max)), 3))

    def _plan(self, w: Walker, rng) -> _Plan:
        p = self.spec.pedestrians
        side = 1 if w.approach == "curb1" else 2
        here = _sidewalk(w.corner, side)
        length = self.net.lane_length(here)
        from_far = w.decision_pos if here.startswith("in") else length - w.decision_pos
        lat = self._lateral(w)
        decision_xy = self._on_sidewalk(here, from_far, lat)
        decision = (decision_xy, max(0.3, w.waypoint_radius))  # a waypoint, added by _journeys()
        n = len(self.net.corners)
        orders = []
        if w.route == "walk_on":
            orders.append([("exit", _sidewalk(w.corner, 3 - side))])
        elif w.route == "turn_back":
            orders.append([("exit", here)])
        else:
            firsts = [w.first] if w.route != "cross_both" else ["cross1", "cross2"]
            if w.route == "cross_both" and w.first == "cross2":
                firsts.reverse()
            if w.route != "cross_both" and p.either_road > 0 and rng.random() < p.either_road:
                firsts.append("cross2" if w.first == "cross1" else "cross1")  # either road: green first
            for first in firsts:
                steps, corner, landing = [], w.corner, None
                for i, lab in enumerate([first] if w.route != "cross_both" else
                                        [first, "cross2" if first == "cross1" else "cross1"]):
                    # cross1: over arm `corner` to corner-1 (landing on its curb 2); cross2: over arm
                    # corner+1 to corner+1 (landing on its curb 1)
                    if i == 1:  # the second crosswalk, from the corner the first landed on: over the
                        # other road (the one beside the curb it did not land on), not back over the first
                        lab = "cross2" if landing == 1 else "cross1"
                    c = self.net.corners[corner]
                    cid = c.crossing1 if lab == "cross1" else c.crossing2
                    steps.append(("kerb", (cid, corner)))
                    corner, landing = ((corner - 1) % n, 2) if lab == "cross1" else ((corner + 1) % n, 1)
                choice = w.then[len(steps) - 1]
                dest = [_sidewalk(corner, landing), _sidewalk(corner, 3 - landing)][choice]
                orders.append([*steps, ("exit", dest)])
        recipe = []
        for order in orders:
            stages, kerbs = [decision], [None]
            came_from = decision_xy
            for kind, what in order:
                if kind == "kerb":  # its kerb waypoint, the waiting set, its point past the far kerb
                    kerb = self.kerbs[what]
                    # a walker's line anywhere across the crosswalk (crosswalk_lines: + on the side it comes from)
                    side = 1.0 if float((np.asarray(came_from) - kerb.near) @ kerb.across) >= 0 else -1.0
                    off = side * float(rng.uniform(*p.crosswalk_lines)) * kerb.half_width
                    came_from = self._landing(kerb, off)
                    stages += [(self._landing(kerb, off, at_near=True), KERB_RADIUS_M), kerb.stage_for(off),
                               (came_from, 0.8)]
                    kerbs += [None, kerb, None]
                else:
                    for q in self._own_line(what, rng, from_junction=w.route != "turn_back"):
                        stages.append((q, 1.0))
                        kerbs.append(None)
                    stages.append(self.exits[what])
                    kerbs.append(None)
            recipe.append((stages, kerbs))
        return _Plan(w, [], on_arrival=bool(rng.random() < p.cross_on_arrival),
                     endurance_q=float(rng.random()), on_flash=bool(rng.random() < p.start_on_flash), recipe=recipe)

    def _journeys(self, pl: _Plan) -> list:
        """Add ``pl``'s waypoints and journeys to the simulation (when it first spawns: JuPedSim visits
        every stage it holds each iteration, finished walkers' too, so that adding all of them up front
        would slow every step of a long run)."""
        jps, added = self.jps, {}
        journeys = []
        for recipe, kerbs in pl.recipe:
            stages = []
            for st in recipe:
                if isinstance(st, tuple):  # a waypoint (the decision one is shared by both orders)
                    if id(st) not in added:
                        added[id(st)] = self.sim.add_waypoint_stage(*st)
                    st = added[id(st)]
                stages.append(st)
            desc = jps.JourneyDescription(stages)
            for a, b in zip(stages[:-1], stages[1:]):
                desc.set_transition_for_stage(a, jps.Transition.create_fixed_transition(b))
            journeys.append((self.sim.add_journey(desc), stages, kerbs))
        pl.journeys, pl.recipe = journeys, []
        return journeys

"""Vehicles yield to walkers SUMO does not know: in-process JuPedSim walkers on its crosswalks.

SUMO's vehicles yield to SUMO's own persons only. With the walkers in JuPedSim
(:mod:`sim.crowd`), :class:`VehicleGuard` holds any vehicle (but the exempt ones, the env's
``ego``) whose path reaches a claimed crosswalk (a walker on it, or stepping onto it) to the
speed from which it stops before it at a comfortable deceleration (``vehicle.setSpeed``), and
hands it back to SUMO once the crosswalk is clear. It tells walkers when a vehicle could not
yield (:meth:`committed`), and a walker who would cross against the signal whether the road is
clear (:meth:`road_clear`). Nor does it let a vehicle onto a crosswalk behind a leader that will
stop (held, or slow) on or past it, unless its whole body would be past the crosswalk there:
don't block the box (:meth:`_keep_clear`).

Paths are lane chains read from the network once: a vehicle's lane, then the junction's
internal lanes toward the next edge of its route, then that edge's lane; each lane knows where
(arc length) its corridor (a vehicle wide) meets each crosswalk's zone (the polygon widened by
:data:`CLEARANCE_M`): on a skewed corner a vehicle's front corner meets the zone before the
centre of its bumper. One context subscription on the junction reads every nearby vehicle's
lane, position and speed per step.
"""

from __future__ import annotations

import math

import numpy as np

from .network import Network

REACH_M = 80.0  # vehicles within this of the junction are watched
CLEARANCE_M = 1.5  # a crosswalk's zone: its polygon widened by this, met by a vehicle's corridor
HALF_WIDTH_M = 1.0  # half a vehicle's corridor (SUMO's passenger cars are 1.8 m wide)
STEPPING_ON_M = 1.0  # a walker this close to a crosswalk (and not waiting) claims it
REACTION_S = 1.0  # walkers: the reaction time they grant a vehicle before it must brake
COMFORT_DECEL = 3.0  # m/s^2, the deceleration the hold distance assumes
STOP_SPARE_M = 1.0  # held vehicles aim to stop this far before a crosswalk's zone
STOP_LINE_M = -0.4  # a vehicle's front corners may stop this far into a crosswalk's zone (1.1 m short)
HELD_LINE_M = -(CLEARANCE_M - 0.1)  # a held vehicle that overshot its aim stays held to 0.1 m short of the crosswalk
VEHICLE_LENGTH_M = 5.0
MIN_GAP_M = 2.5  # SUMO's standing gap between queued vehicles (its passenger type's minGap)
QUEUE_SPEED = 3.0  # m/s: a leader slower than this (or held) may stop; a follower waits for room behind it
LEADER_DECEL = 4.5  # m/s^2: where a slow leader would stop, braking now
BOX_REACH_M = 40.0  # followers this close to their next crosswalk are kept out of the box when there is no room


def _stop_speed(d: float) -> float:
    """The speed from which :data:`COMFORT_DECEL` stops a vehicle :data:`STOP_SPARE_M` short of a
    zone ``d`` m ahead."""
    return math.sqrt(2.0 * COMFORT_DECEL * max(d - STOP_SPARE_M, 0.0))


def _past_stop_line(lane: str) -> bool:
    """Whether ``lane`` is inside the junction (an internal lane) or leaves it."""
    return lane.startswith((":", "out"))


class VehicleGuard:
    """Holds SUMO's vehicles (``ls``: the libsumo module) before crosswalks walkers claim."""

    def __init__(self, ls, net: Network, *, exempt=("ego",), junction: str = "C"):
        import shapely
        from shapely import LineString, Point, Polygon

        self.ls, self.exempt, self.junction = ls, set(exempt), junction
        self.polys = {x.id: Polygon(x.polygon) for x in net.crossings if x.polygon is not None}
        self._zone_ids = list(self.polys)
        self._zones = [p.buffer(STEPPING_ON_M) for p in self.polys.values()]  # where a walker claims the crosswalk
        for z in self._zones:
            shapely.prepare(z)
        # the zones' common bounding box (minx, miny, maxx, maxy): walkers outside it claim nothing
        self._box = tuple(shapely.total_bounds(self._zones)) if self._zones else None
        self.meets: dict[str, list[tuple[str, float, float]]] = {}
        self.length: dict[str, float] = {}
        for lane, (shape, _) in net.lanes.items():
            if lane.startswith((":C_c", ":C_w")) or lane.endswith("_0") and not lane.startswith(":"):
                continue  # crossings, walking areas, sidewalks
            line = LineString(shape)
            self.length[lane] = float(line.length)
            corridor = line.buffer(HALF_WIDTH_M, cap_style="flat")  # what a vehicle's body sweeps
            hits = []
            for cid, p in self.polys.items():
                inter = corridor.intersection(p.buffer(CLEARANCE_M))
                if inter.is_empty:
                    continue
                s = [line.project(Point(c)) for g in getattr(inter, "geoms", [inter]) for c in g.exterior.coords]
                hits.append((cid, float(min(s)), float(max(s))))
            self.meets[lane] = hits
        self._chains: dict[tuple[str, str], list[tuple[str, float]]] = {}
        self._routes: dict[str, str | None] = {}
        self._seen: dict[str, dict[str, tuple[float, float]]] = {}  # vehicle -> crosswalk -> zone by odometer
        self._lane_of: dict[str, str] = {}  # vehicle -> its lane at the last update
        self._merged: dict[tuple[str, str], list[tuple[str, float, float]]] = {}
        self.held: dict[str, float] = {}  # vehicle held -> its speed allowed, at the last hold
        self.vars = (ls.VAR_LANE_ID, ls.VAR_LANEPOSITION, ls.VAR_SPEED, ls.VAR_DISTANCE)  # libsumo's own constants
        ls.junction.subscribeContext(junction, ls.CMD_GET_VEHICLE_VARIABLE, REACH_M, list(self.vars))
        # crossing -> [(vehicle, distance, speed, whether it can still yield)]
        self.approach: dict[str, list[tuple[str, float, float, bool]]] = {}
        self._holds: list[tuple[str, str, float]] = []
        self._present: dict = {}
        self._by_vehicle: dict[str, tuple] = {}  # vehicle -> (reading, rows, holds, next crosswalk) at the last read
        self._first: dict[str, str] = {}  # vehicle -> the first crosswalk on its path, at the last read
        self._box_holds: dict[str, float] = {}  # vehicle -> speed allowed, kept out of a blocked box

    def _chain(self, lane: str, next_edge: str | None) -> list[tuple[str, float]]:
        """(lane, offset of its start from ``lane``'s start) along the path from ``lane`` to ``next_edge``."""
        key = (lane, next_edge or "")
        if key in self._chains:
            return self._chains[key]
        chain, off, cur = [(lane, 0.0)], 0.0, lane
        for _ in range(4):
            links = self.ls.lane.getLinks(cur)
            if not links:
                break
            pick = None
            for lk in links:
                to, via = lk[0], lk[4]
                if next_edge is None or to.rsplit("_", 1)[0] == next_edge or cur.startswith(":"):
                    pick = via if via and via != cur and via in self.length else to
                    break
            if pick is None or pick not in self.length:
                break
            off += self.length.get(cur, 0.0)
            chain.append((pick, off))
            if not pick.startswith(":"):
                break
            cur = pick
        self._chains[key] = chain
        return chain

    def _next_edge(self, vid: str, lane: str) -> str | None:
        if vid not in self._routes:
            route = self.ls.vehicle.getRoute(vid)
            self._routes[vid] = route[1] if len(route) > 1 else None
        return self._routes[vid] if not _past_stop_line(lane) else None

    def _lane_meets(self, lane: str, next_edge: str | None) -> list[tuple[str, float, float]]:
        """(crosswalk, start, end of its zone) in m from ``lane``'s start along the chain toward
        ``next_edge``, merged per crosswalk (a turn's internal lane and the next edge can both meet
        one)."""
        key = (lane, next_edge or "")
        if key not in self._merged:
            out: dict[str, tuple[float, float]] = {}
            for ln, off in self._chain(lane, next_edge):
                for cid, s_in, s_out in self.meets.get(ln, ()):
                    a, b = off + s_in, off + s_out
                    out[cid] = (min(a, out[cid][0]), max(b, out[cid][1])) if cid in out else (a, b)
            self._merged[key] = [(cid, a, b) for cid, (a, b) in out.items()]
        return self._merged[key]

    def _reach(self, vid: str, lane: str, pos: float, odo: float) -> list[tuple[str, float, float]]:
        """The crosswalks on the vehicle's path, nearest first: (crosswalk, distance from its front
        to the zone, to the zone's far side), kept by the vehicle's odometer ``odo`` after its front
        has left the lane that meets them, until the whole vehicle is past."""
        seen = self._seen.setdefault(vid, {})
        if self._lane_of.get(vid) != lane:  # along one lane, odometer minus lane position is constant
            self._lane_of[vid] = lane
            base = odo - pos
            for cid, a, b in self._lane_meets(lane, self._next_edge(vid, lane)):
                a, b = base + a, base + b
                seen[cid] = (min(a, seen[cid][0]), max(b, seen[cid][1])) if cid in seen else (a, b)
        for cid in [c for c, (_a, b) in seen.items() if b - odo + VEHICLE_LENGTH_M < 0]:
            del seen[cid]
        if len(seen) < 2:
            return [(cid, a - odo, b - odo) for cid, (a, b) in seen.items()]
        return sorted(((cid, a - odo, b - odo) for cid, (a, b) in seen.items()), key=lambda r: r[1])

    @staticmethod
    def can_stop(d: float, v: float, hard: bool = False, line: float = STOP_LINE_M) -> bool:
        """Whether a vehicle at speed ``v`` can stop (4.5 m/s^2) with its front at most ``line``
        into a zone ``d`` m ahead: after half a reaction and with 1 m to spare, or, ``hard``
        (braking now, for a walker on the crosswalk), at all."""
        if hard:
            return d - line >= v * v / (2 * 4.5)
        return d - line >= 0.5 * v * REACTION_S + v * v / (2 * 4.5) + 1.0

    def read(self) -> None:
        """Read the vehicles near the junction: which crosswalks each is bound for (:attr:`approach`),
        and where it would stop for each, should a walker claim it.

        A vehicle is slowed to the speed from which :data:`COMFORT_DECEL` stops it at the edge of
        the claimed crosswalk's zone (widened by :data:`CLEARANCE_M`), when it can still stop
        and, stopped there, its body is clear of the crosswalk before (the two crosswalks of a right
        turn leave no room between them). Otherwise it is stopped before that earlier crosswalk,
        outside the junction, if it can be; one that can do neither drives on (walkers wait for
        it: :meth:`committed`).
        """
        ls = self.ls
        res = ls.junction.getContextSubscriptionResults(self.junction) or {}
        lane_v, pos_v, speed_v, odo_v = self.vars
        approach: dict[str, list[tuple[str, float, float, bool]]] = {}
        holds: list[tuple[str, str, float]] = []  # (crosswalk, vehicle, speed allowed), were it claimed
        first: dict[str, str] = {}  # vehicle -> the first crosswalk on its path
        box: list[tuple[str, str, float, tuple[float, float, float]]] = []  # followers that could be kept out
        meets, exempt, held_before = self.meets, self.exempt, self.held
        cache = self._by_vehicle
        for vid, r in res.items():
            lane = r[lane_v]
            if lane not in meets or vid in exempt:
                continue
            held = vid in held_before
            key = (lane, r[pos_v], r[speed_v], r[odo_v], held)
            last = cache.get(vid)
            if last is not None and last[0] == key:  # not moved (waiting at a light, held): as last step
                rows, mine, near = last[1], last[2], last[3]
            else:
                rows, mine, near = self._vehicle(vid, *key)
                cache[vid] = (key, rows, mine, near)
            if near is not None:
                box.append((vid, lane, r[pos_v], near))
            for cid, row in rows:
                got = approach.get(cid)
                if got is None:
                    approach[cid] = [row]
                else:
                    got.append(row)
            if mine:
                holds += mine
            if rows:
                first[vid] = rows[0][0]
        self.approach, self._first = approach, first
        self._holds = holds
        self._present = res
        self._box_holds = self._keep_clear(res, box) if box else {}
        for vid in [v for v in cache if v not in res]:  # vehicles gone: forget them
            for memo in (self._routes, self._seen, self._lane_of, cache):
                memo.pop(vid, None)

    def _vehicle(self, vid: str, lane: str, pos: float, v: float, odo: float, held: bool):
        """One vehicle's (crosswalk, approach row) per crosswalk on its path, (crosswalk, vehicle,
        speed allowed) per crosswalk whose claim would hold it (see :meth:`read`), and its next
        crosswalk for :meth:`_keep_clear` (distance to its zone, to its far side, the speed that
        stops it before it), None when it is too far, on it, or cannot stop before it."""
        rows, holds = [], []
        path = self._reach(vid, lane, pos, odo)
        if not path:
            return rows, holds, None
        # a vehicle standing still (held for walkers a little past its aim, or queued at its stop line
        # with its nose in the zone) can be held where it is (it is not on the crosswalk itself); a
        # moving one must stop short of STOP_LINE_M
        line = HELD_LINE_M if v < 0.5 else STOP_LINE_M
        # can_stop() inlined (the same arithmetic): the soft margin (a reaction, 1 m), the hard one (braking now)
        soft = 0.5 * v * REACTION_S + v * v / (2 * 4.5) + 1.0
        hard = v * v / (2 * 4.5)
        prev = None
        for cid, d, out in path:
            # where it stops for a walker: before this crosswalk, or before the one it would stand on
            if prev is None:
                stops = (d,) if d > line else ()
            else:
                room = d - VEHICLE_LENGTH_M >= prev[2]
                stops = tuple(x for x in ((d if room else None), prev[1]) if x is not None and x > line)
            prev = (cid, d, out)
            # walkers grant a reaction and a margin; braking for a walker already there uses all it has
            yields = False
            for x in stops:
                if x - line >= soft:
                    yields = True
                    break
            rows.append((cid, (vid, d, v, yields)))
            for x in stops:
                if x - line >= hard:
                    allowed = _stop_speed(x)
                    if allowed < v + 0.5 or held:
                        holds.append((cid, vid, allowed))
                    break
        near = None  # (distance to the next crosswalk's zone, to its far side, speed to stop before it)
        d, out = path[0][1], path[0][2]
        if line < d < BOX_REACH_M and d - line >= hard:
            near = (d, out, _stop_speed(d))
        return rows, holds, near

    def _keep_clear(self, res, box) -> dict[str, float]:
        """Don't block the box: vehicle -> speed allowed, for the followers (``box``: vehicle, lane,
        position, its next crosswalk as :meth:`_vehicle` reads it) whose leader will stop on or
        past that crosswalk with too little room behind it for the follower's body to clear the
        crosswalk (its polygon): a held leader where its speed cap runs out (braking comfortably),
        a slow one (under :data:`QUEUE_SPEED`) where braking now stops it. Such a follower stops
        before the crosswalk, not on it, and walkers at walk are not held by a car that stands on
        their crosswalk through a turn's wait."""
        lane_v, pos_v, speed_v = self.vars[0], self.vars[1], self.vars[2]
        caps, on = self.held, {}
        for vid, r in res.items():  # the vehicles in the junction or past it that will stop
            lane, v = r[lane_v], r[speed_v]
            if (v < QUEUE_SPEED or vid in caps) and _past_stop_line(lane):
                on.setdefault(lane, []).append((r[pos_v], v, vid))
        if not on:
            return {}
        out_caps = {}
        for vid, lane, pos, (d, out, allowed) in box:
            lead = None  # the nearest stopping leader: (its tail, m ahead of this vehicle's front; speed; id)
            for ln, off in self._chain(lane, self._next_edge(vid, lane)):
                for p, v, other in on.get(ln, ()):
                    ahead = off + p - pos - VEHICLE_LENGTH_M
                    if other != vid and off + p > pos and (lead is None or ahead < lead[0]):
                        lead = (ahead, v, other)
                if lead is not None:
                    break
            if lead is None:
                continue
            ahead, v, other = lead
            cap = caps.get(other)
            stop = ahead + (min(v, cap) ** 2 / (2 * COMFORT_DECEL) if cap is not None else v * v / (2 * LEADER_DECEL))
            if stop > d and stop - MIN_GAP_M - VEHICLE_LENGTH_M < out - CLEARANCE_M:
                out_caps[vid] = allowed
        return out_caps

    def hold(self, claimed: set[str]) -> None:
        """Slow the vehicles (as last :meth:`read`) bound for a ``claimed`` crosswalk so that they stop
        before it; hand the others held so far back to SUMO."""
        cap: dict[str, float] = dict(self._box_holds)
        for cid, vid, allowed in self._holds:
            if cid in claimed:
                cap[vid] = min(cap.get(vid, math.inf), allowed)
        set_speed, present = self.ls.vehicle.setSpeed, self._present
        for vid, c in cap.items():
            set_speed(vid, c if c > 0.1 else 0.0)
        for vid in self.held:
            if vid not in cap and vid in present:
                set_speed(vid, -1.0)
        self.held = cap

    def holdable(self) -> set[str]:
        """The crosswalks whose claim would hold a vehicle, as last :meth:`read`."""
        return {h[0] for h in self._holds}

    def claimed(self, positions: np.ndarray, free: np.ndarray, among=None) -> set[str]:
        """Crosswalks (``among`` these, default all) with a walker (rows of ``positions`` where
        ``free``: not waiting) on or at them."""
        from shapely import contains_xy

        if self._box is None or not len(positions) or not free.any():
            return set()
        x0, y0, x1, y1 = self._box
        xy = positions[free]
        x, y = xy[:, 0], xy[:, 1]
        near = np.flatnonzero((x >= x0) & (x <= x1) & (y >= y0) & (y <= y1))
        if not len(near):
            return set()
        x, y = x[near], y[near]  # most walkers are on the arms' sidewalks, away from every crosswalk
        return {cid for cid, z in zip(self._zone_ids, self._zones)
                if (among is None or cid in among) and contains_xy(z, x, y).any()}

    def committed(self, crossing: str) -> bool:
        """A vehicle bound for ``crossing`` could not yield on it: it is on it, too close to stop
        (:meth:`can_stop`), or it would stop with its body on the crosswalk before; walkers wait.
        A vehicle held (and stopped) before it for walkers does not count: it waits for them, they
        go; one held for the next crosswalk with its tail over this one does. Nor does one that
        stops at its red light before this, the first crosswalk on its path: that red lasts through
        this crosswalk's walk (not through the walk of those beyond it)."""
        for vid, d, v, yields in self.approach.get(crossing, ()):
            if vid in self.held and v < 0.5 and d > HELD_LINE_M:  # stopped short of it (not with its tail over it)
                continue
            if not yields and not (self._first.get(vid) == crossing and self._stops_at_red(vid, v)):
                return True
        return False

    def _stops_at_red(self, vid: str, v: float) -> bool:
        """Whether vehicle ``vid`` (at speed ``v``, as read) is still before the junction, its signal
        shows red and it can still stop at the stop line (4.5 m/s^2, 1 m to spare): SUMO stops it
        there, before the crosswalk, and walkers at walk need not wait for it."""
        lane = self._lane_of.get(vid)
        if lane is None or lane.startswith(":"):
            return False
        tls = self.ls.vehicle.getNextTLS(vid)
        return bool(tls) and tls[0][3] in "rR" and self.can_stop(tls[0][2] - 1.0, v, hard=True, line=0.0)

    def road_clear(self, crossing: str, clear_s: float) -> bool:
        """No vehicle bound for ``crossing`` reaches it within ``clear_s`` s (or is within 3 m of it,
        or on it); stopped vehicles further off do not count."""
        for _vid, d, v, _yields in self.approach.get(crossing, ()):
            if d < 3.0:
                return False
            if v > 0.5 and d / v < clear_s:
                return False
        return True

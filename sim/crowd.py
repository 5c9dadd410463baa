"""Walkers in JuPedSim's Python API, in-process, stepped in lockstep with libsumo.

``[pedestrians] model = "jupedsim"`` walks the spec's walkers here instead of in SUMO: SUMO keeps
the vehicles and the signals, this module the people. The walkable area is the SUMO network's
sidewalks, walking areas and crossings (:func:`walkable_area`). Each walker follows a JuPedSim
journey of waypoint, waiting-set and exit stages:

1. its **decision waypoint** on the approach sidewalk. A walker who shows its intent
   (``demand.intent_cue``) has it 3-10 m (``demand.decision_m``) before the corner zone and
   drifts from there straight toward its crosswalk; the others have it inside the zone;
2. for each crosswalk it takes, the **waiting set** at that crosswalk's kerb (slots in rows
   behind the kerb, across the crosswalk's width), active while its signal shows don't-walk
   (flashing included: ``start_on_flash`` of those who reach it then still go), then a
   **waypoint** at a personal point just past the far kerb;
3. an **exit** at the far end of its last sidewalk.

Behaviour (all :class:`scenarios.spec.Pedestrians` parameters; sources in the README):

- **Patience.** ``red_crossing`` is the share of crossings that start on don't-walk. A walker
  who reaches a kerb at don't-walk is made impatient when that keeps the share of crossings
  started (or committed to start) on don't-walk at or below ``red_crossing`` (error diffusion on
  the run's own counts, so the share holds whatever the demand, the plan and the arrivals at each
  kerb are); an impatient walker goes on arrival (share ``cross_on_arrival``) or after its
  endurance (lognormal, median and 95th percentile ``endurance_s``, from a survival study of
  walkers at signalised crossings), drawn within the time left to the walk signal, and only when
  the road is clear (no vehicle within ``clear_s`` of the crosswalk). The others wait for the walk
  signal. This gives a U-shaped waiting-time distribution, and some walkers starting just
  before green.
- **Green first.** A two-crossing (diagonal) walker picks, at its decision waypoint, whichever
  of its two crosswalks shows walk, or else turns to walk first; so does a share ``either_road``
  of the one-crossing walkers (its own road when both walk as soon), who take the other road
  rather than wait.
- **Platoons.** With ``demand.platoon_ratio`` above 1, more walkers reach their first kerb during
  walk than chance would bring (:func:`sim.demand.with_platoons`).
- **Speed mix.** Desired speeds from two normal laws (``speed_under_65``, ``speed_over_65``,
  mean and sd) mixed by ``share_over_65``.

Vehicles yield: while a walker is on a crosswalk or stepping onto it, any SUMO vehicle (but
``ego``, which the planner drives) whose path reaches that crosswalk within its stopping
distance is held at speed 0, and released when the crosswalk clears (:class:`VehicleGuard`).

Same spec and seed -> the same walkers, choices and byte-identical tracks: every draw comes from
``numpy.random.default_rng(seed + BEHAVIOUR_SEED_OFFSET)`` and JuPedSim's models are deterministic.
"""

from __future__ import annotations

from dataclasses import replace
from itertools import chain
from operator import attrgetter

import numpy as np

from scenarios.spec import ScenarioSpec

from .demand import Walker, _sidewalk, with_platoons
from .journeys import APPROACH_M, LAND_PAST_M, Journeys, _Plan  # noqa: F401 (APPROACH_M, LAND_PAST_M: re-exported)
from .network import Network
from .signals import time_to_walk
from .walkable import CrowdError, exit_polygons, walkable_area

BEHAVIOUR_SEED_OFFSET = 7919  # the behaviour draws' stream: spec.seed + this
CLEARANCE_M = 0.5  # waypoints and waiting slots at least this far from a wall (agents crowd and stall there)
# JuPedSim's wall repulsion range (CollisionFreeSpeed's range_geometry_repulsion), m: walls push a
# walker within about its radius plus a few times this. At 0.25 the push reached 1 m and squeezed
# every walker toward its sidewalk's centre line; real walkers use the whole sidewalk (SinD).
WALL_RANGE_M = 0.1
AGENT_RADIUS_M = 0.2
CHECK_ORDER = False  # read every agent's id each step, to check the order kept (tests)
_ID, _STAGE, _POSITION = attrgetter("id"), attrgetter("stage_id"), attrgetter("position")  # native agents' fields


class Crowd(Journeys):
    """The spec's walkers as JuPedSim agents on ``net``'s walkable area.

    ``step(t, ped_state)`` advances 0.1 s (``ped_state``: crossing lane id -> green / yellow /
    red); afterwards :attr:`ids` and :attr:`positions` hold the walkers present."""

    def __init__(self, spec: ScenarioSpec, net: Network, walkers: list[Walker], dt: float = 0.1):
        import jupedsim as jps

        self.jps, self.spec, self.net, self.dt = jps, spec, net, dt
        p = spec.pedestrians
        self.area = walkable_area(net)
        self._clear = self.area.buffer(-CLEARANCE_M)  # where waypoints and slots may lie
        self.lateral_max = max(0.0, spec.sidewalk_width / 2 - CLEARANCE_M)  # |offset| of a walker's line, m
        model = jps.CollisionFreeSpeedModel(range_geometry_repulsion=WALL_RANGE_M)
        self.sim = jps.Simulation(model=model, geometry=self.area, dt=p.step_s)
        self.substeps = max(1, int(round(dt / p.step_s)))
        rng = np.random.default_rng(spec.seed + BEHAVIOUR_SEED_OFFSET)
        self.kerbs = self._kerbs()
        self.exits = {lane: self.sim.add_exit_stage(poly) for lane, poly in exit_polygons(self.net, self.area).items()}
        self.walkers = with_platoons(spec, net, [self._with_speed(w, rng) for w in walkers])  # speeds, then platoons
        self.n_started = 0  # crossings started, and of those on don't-walk ("red")
        self.n_red = 0
        self._committed = 0  # impatient walkers waiting to cross against the signal
        self._patient = 0  # patient walkers waiting for the walk signal
        self.pending = [self._plan(w, rng) for w in self.walkers]
        self.pending.sort(key=lambda pl: pl.walker.depart)
        self.active: dict[int, _Plan] = {}
        self.done: list[_Plan] = []
        self.ids: tuple[str, ...] = ()
        self.positions: list[tuple[float, float]] = []
        self._at_kerb: list[bool] = []  # per present walker: at a kerb's waiting set (see free)
        self._xy = self._free = None
        self._kerb_by_stage = {st: k for k in self.kerbs.values() for st in k.stages.values()}
        self._ws_free: dict[int, bool] = {}  # waiting set -> inactive (walk) as last set
        self._stage: dict[int, int] = {}  # agent -> its stage after the last iterate
        self._watch: set[int] = set()  # agents whose choice or kerb to look at next step (undecided or at a kerb)
        self._undecided: dict[int, int] = {}  # agent -> its decision stage, until it passes it
        self._parked: dict[int, tuple[str, int]] = {}  # agent -> (crossing, waiting set): nothing to do till it changes
        self._cross_key: dict[str, tuple] = {}  # crossing -> (signal, held by a vehicle) at the last step
        self._names: dict[int, str] = {}  # agent -> walker id
        self._order: list[int] = []  # the agents in JuPedSim's order (that of agents())
        self._order_changed = False  # since ids was last set
        self._kerb_crossings = sorted({cid for cid, _ in self.kerbs})
        self._ws_last: dict[str, bool] | None = None  # crossing -> its waiting sets inactive, as last set
        self._endurance_law = None  # scipy's frozen lognormal, made on first use

    # -- the step -------------------------------------------------------------------------------
    def _spawn(self, t: float) -> None:
        """Add the walkers due by ``t`` (``pending`` is sorted by departure; a walker whose spot is
        taken tries again next step, before the later ones)."""
        jps = self.jps
        n_due = 0
        while n_due < len(self.pending) and self.pending[n_due].walker.depart <= t + 1e-9:
            n_due += 1
        if not n_due:
            return
        keep = []
        for pl in self.pending[:n_due]:
            w = pl.walker
            side = 1 if w.approach == "curb1" else 2
            pos = self._on_sidewalk(_sidewalk(w.corner, side), w.depart_pos, self._lateral(w))
            jid, stages, _ = (pl.journeys or self._journeys(pl))[0]
            try:
                pl.agent = self.sim.add_agent(jps.CollisionFreeSpeedModelAgentParameters(
                    position=pos, journey_id=jid, stage_id=stages[0], desired_speed=w.speed,
                    radius=AGENT_RADIUS_M, time_gap=1.0))
            except Exception:  # noqa: BLE001 - the spot is taken: try again next step
                keep.append(pl)
                continue
            self.active[pl.agent] = pl
            self._names[pl.agent] = w.id
            self._order.append(pl.agent)
            self._order_changed = True
            self._undecided[pl.agent] = stages[0]
            self._watch.add(pl.agent)
        self.pending = keep + self.pending[n_due:]

    def time_to_walk(self, t: float, crossing: str) -> float:
        """Seconds until ``crossing`` next shows walk (0 while it does)."""
        return time_to_walk(self.spec.signal, self.net.crossing_arm[crossing] % 2, t)

    def _endurance(self, q: float, upto: float) -> float:
        """The ``q`` quantile of the endurance law truncated to ``[0, upto]`` s."""
        law = self._endurance_law
        if law is None:
            from scipy.stats import lognorm

            med, p95 = self.spec.pedestrians.endurance_s
            law = self._endurance_law = lognorm(s=np.log(p95 / med) / 1.6448536, scale=med)
        return float(law.ppf(q * law.cdf(max(upto, 1e-6))))

    def _commit_red(self, t: float) -> bool:
        """Whether a walker now waiting at don't-walk will cross against it: yes while the crossings
        started or committed on don't-walk stay within ``red_crossing`` of all crossings started or
        waiting (rounded to the nearest crossing)."""
        # an impatient walker who is due but held by traffic counts as waiting, not as a red start
        due = sum(1 for pl in self.active.values() for sid, go in pl.impatient.items()
                  if go and sid in pl.go_at and pl.go_at[sid] <= t and sid not in pl.red_starts
                  and sid not in pl.started)
        total = self.n_started + self._committed + self._patient + 1
        # (a walker held by traffic may still find a gap before the walk signal: counted as half a red start)
        ok = self.n_red + self._committed - 0.5 * due + 1 <= self.spec.pedestrians.red_crossing * total + 0.5
        if ok:
            self._committed += 1
        else:
            self._patient += 1
        return ok

    def step(self, t: float, ped_state: dict[str, str], road_clear=None, blocked=None) -> None:
        """Advance ``dt`` from time ``t``. ``road_clear(crossing, t)`` says whether a walker may step
        onto ``crossing`` against the signal (no vehicle close); ``blocked(crossing)`` whether a
        vehicle is on it or cannot stop before it, so that nobody steps on; None: always clear."""
        held = {cid for cid in self.net.crossing_arm if blocked(cid)} if blocked is not None else set()
        self._set_waiting_sets(ped_state, held)
        self._unpark(ped_state, held)
        self._spawn(t)
        for aid in sorted(self._watch):  # in spawn order (ids go on across runs)
            self._decide(aid, t, ped_state, held, road_clear)
        self.sim.iterate(self.substeps)
        self._read()

    def _unpark(self, ped_state: dict[str, str], held: set[str]) -> None:
        """Watch again the walkers parked at a crosswalk whose signal or vehicle hold changed."""
        key = {cid: (ped_state.get(cid), cid in held) for cid in self._kerb_crossings}
        changed = {cid for cid, k in key.items() if self._cross_key.get(cid) != k}
        self._cross_key = key
        if changed and self._parked:
            for aid in [a for a, (cid, _) in self._parked.items() if cid in changed]:
                del self._parked[aid]
                self._watch.add(aid)

    def _set_waiting_sets(self, ped_state: dict[str, str], held: set[str]) -> None:
        """A kerb's waiting sets hold walkers unless its crosswalk walks and no vehicle is committed to it."""
        free = {cid: ped_state.get(cid) == "green" and cid not in held for cid in self._kerb_crossings}
        if free == self._ws_last:
            return
        self._ws_last = free
        ws = self.jps.WaitingSetState
        for (cid, _), kerb in self.kerbs.items():
            f = free[cid]
            for stage in kerb.stages.values():
                if self._ws_free.get(stage) != f:
                    self._ws_free[stage] = f
                    self.sim.get_stage(stage).state = ws.INACTIVE if f else ws.ACTIVE

    def _decide(self, aid: int, t: float, ped_state: dict[str, str], held: set[str], road_clear) -> None:
        """One watched walker (it just passed its decision waypoint, or it is at a kerb): its choice of
        crosswalk, and whether it starts across now."""
        pl = self.active[aid]
        # stages change only in iterate(): last step's reading holds (new walkers: their first stage)
        sid = self._stage.get(aid, pl.journeys[0][1][0])
        jid, stages, kerbs = pl.journeys[pl.choice]
        if not pl.decided:
            if sid == stages[0]:
                return
            pl.decided = True
            del self._undecided[aid]
            if len(pl.journeys) == 2:  # a diagonal walker: the crosswalk that walks first
                waits = [self.time_to_walk(t, j[2][2].crossing) for j in pl.journeys]
                pl.choice, pl.waits = int(np.argmin(waits)), tuple(waits)
                if pl.choice != 0:
                    jid, stages, kerbs = pl.journeys[pl.choice]
                    self.sim.switch_agent_journey(aid, jid, stages[1])
                    sid = stages[1]
                first = "cross1" if kerbs[2].crossing == self.net.corners[pl.walker.corner].crossing1 else "cross2"
                pl.walker = replace(pl.walker, first=first,
                                    route=pl.walker.route if pl.walker.route == "cross_both" else first)
        kerb = self._kerb_by_stage.get(sid)
        if kerb is None:
            return
        state = ped_state.get(kerb.crossing)
        # the common cases where nothing changes until the crosswalk's signal or hold does (the walker
        # is parked till then): waiting patiently, or held by a vehicle
        if ((state == "red" and pl.impatient.get(sid) is False) or (state == "yellow" and sid in pl.arrived)
                or (state == "green" and kerb.crossing in held)):
            self._parked[aid] = (kerb.crossing, sid)
            return
        go = state == "green" or (state == "yellow" and pl.on_flash and sid not in pl.arrived)
        red = False
        if not go:
            if sid not in pl.arrived:  # at the kerb (its kerb waypoint passed) at don't-walk
                pl.arrived[sid] = t
            if state == "red":
                if sid not in pl.impatient:
                    pl.impatient[sid] = self._commit_red(t)
                if pl.impatient[sid]:
                    if sid not in pl.go_at:
                        left = self.time_to_walk(t, kerb.crossing)
                        wait = 0.0 if pl.on_arrival else self._endurance(pl.endurance_q, max(0.0, left - 1.0))
                        pl.go_at[sid] = t + wait
                    go = red = t >= pl.go_at[sid] and (road_clear is None or road_clear(kerb.crossing, t))
        if go and kerb.crossing in held:  # a vehicle is on the crosswalk or cannot stop: wait
            return
        if go:
            pl.started.add(sid)
            self.n_started += 1
            if red:
                pl.red_starts.append(sid)
                self.n_red += 1
            decided = pl.impatient.get(sid)
            if decided is True:  # crossed against the signal, or was blocked until it showed walk
                self._committed -= 1
            elif decided is False:
                self._patient -= 1
            self.sim.switch_agent_journey(aid, jid, stages[stages.index(sid) + 1])

    def _read(self) -> None:
        """The walkers present after an iterate: ids, positions, stages; the finished ones retired."""
        agents = list(self.sim._obj.agents())  # the native agents: jupedsim.Agent wraps each in Python per call
        stage_list = list(map(_STAGE, agents))
        self.positions = list(map(_POSITION, agents))
        ids = self._order
        # JuPedSim keeps its agents in the order they were added and removes them only at their exit:
        # with as many as expected, they are the same ones (CHECK_ORDER: verify that, for the tests)
        if len(agents) != len(ids) or CHECK_ORDER:
            read = list(map(_ID, agents))
            kept = set(read)
            if [a for a in ids if a in kept] != read:
                raise CrowdError("JuPedSim reordered its agents; the crowd's bookkeeping assumes it does not")
            ids = self._order = read
            self._order_changed = True
        stages_now = dict(zip(ids, stage_list))
        active, names = self.active, self._names
        if len(active) > len(ids):
            for aid in [a for a in active if a not in stages_now]:  # reached their exit
                self.done.append(active.pop(aid))
                del names[aid]
                self._undecided.pop(aid, None)
        self._stage = stages_now
        kerb_stages = self._kerb_by_stage
        at_kerb = [s in kerb_stages for s in stage_list]
        # watched next step: walkers at a kerb, and those past their decision waypoint but undecided
        watch = {a for a, k in zip(ids, at_kerb) if k}
        parked = self._parked
        if parked:  # parked walkers stay at their waiting set (it holds them): not watched, unless they left it
            for a in [a for a, (_, sid) in parked.items() if stages_now.get(a) != sid]:
                del parked[a]
            watch.difference_update(parked)
        watch.update(a for a, first in self._undecided.items() if stages_now[a] != first)
        self._watch = watch
        if self._order_changed:
            self.ids = tuple(map(names.__getitem__, ids))
            self._order_changed = False
        self._at_kerb = at_kerb
        self._xy = self._free = None

    @property
    def xy(self) -> np.ndarray:
        """:attr:`positions` as an (n, 2) array (made on first use after each step)."""
        if self._xy is None:
            self._xy = np.fromiter(chain.from_iterable(self.positions), float, 2 * len(self.positions)).reshape(-1, 2)
        return self._xy

    @property
    def free(self) -> np.ndarray:
        """Per present walker: not waiting at (or heading for) a kerb."""
        if self._free is None:
            self._free = ~np.array(self._at_kerb, bool)
        return self._free

    def waiting_for_walk(self, ped_state: dict[str, str]) -> set[str]:
        """Crosswalks showing walk with a walker waiting at their kerb (after the last step): the
        vehicles bound for them yield as for walkers on them, so that they can start."""
        kerbs = self._kerb_by_stage
        return {kerbs[sid].crossing for sid in self._stage.values()
                if sid in kerbs and ped_state.get(kerbs[sid].crossing) == "green"}

    def plans(self) -> list[_Plan]:
        """Every walker's plan and what it did (finished, present, not yet departed)."""
        return [*self.done, *self.active.values(), *self.pending]

"""One simulated intersection and its step, shared by the scene recorder and the gymnasium env.

A :class:`World` draws the walkers (and with them the intent cue: who heads for its crosswalk
from a decision waypoint before the corner zone) and the vehicle flows from the spec's seed,
writes them as a SUMO route file, and, once attached to a running :class:`~sim.session.SumoSession`,
advances it one :data:`DT` at a time: the fixed-time signal plan is set, SUMO steps, and every
walker's position is read. Same spec and seed -> the same walkers with the same cue, whether the
recorder or the environment runs them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from scenarios.spec import Pedestrians, ScenarioSpec

from . import sumo as S
from .crowd import Crowd
from .demand import Walker, draw_walkers, with_platoons, write_routes
from .guard import VehicleGuard
from .network import Network
from .signals import SignalController

DT = 0.1  # s, one SUMO step


class SimulationError(RuntimeError):
    """SUMO (or its pedestrian model) failed on a scenario; the message names the model and geometry."""


def where(spec: ScenarioSpec) -> str:
    """The scenario, its arms and its pedestrian model, for error messages."""
    h = ", ".join(f"{x:g}" for x in spec.headings())
    p = spec.pedestrians
    sub = f" ({p.jupedsim_model}, step {p.step_s:g} s)" if p.model in ("jupedsim", "sumo-jupedsim") else ""
    return f"scenario {spec.name!r} (arms at {h} deg) with pedestrians.model = {p.model!r}{sub}"


def sumo_args(net_file: Path, routes: Path, seed: int, extra=(), pedestrians: Pedestrians | None = None) -> list[str]:
    """SUMO's command line (binary by path first) for a network, a route file and a seed."""
    peds = pedestrians if pedestrians is not None else Pedestrians()
    return [S.binary("sumo"), "-n", str(net_file), "-r", str(routes), "--step-length", f"{DT}",
            "--seed", str(seed), "--no-step-log", "true", "--no-warnings", "true", *peds.sumo_options(),
            "--collision.check-junctions", "true", "--collision.action", "warn",
            "--time-to-teleport", "-1", "--ignore-route-errors", "true", *extra]


class World:
    """The walkers and vehicles of ``spec`` (drawn from ``spec.seed``) on ``net``, routes written to
    ``folder/routes.rou.xml``. ``record=True`` keeps every step's walker positions for
    :meth:`recorded`; the signal changes are always kept in :attr:`signal_rows`.

    State after each :meth:`step`: :attr:`t` (s), :attr:`ids` and :attr:`positions` (the walkers
    present and their ``(x, y)`` in m), :attr:`signals` (recorded state per pedestrian signal)."""

    def __init__(self, spec: ScenarioSpec, net: Network, folder: Path, *, record: bool = False):
        self.spec, self.net, self.record = spec, net, record
        rng = np.random.default_rng(spec.seed)
        self.walkers: list[Walker] = draw_walkers(spec, rng, net)
        self.in_process = spec.pedestrians.model == "jupedsim"
        self.crowd: Crowd | None = None
        self.guard: VehicleGuard | None = None
        if self.in_process:  # JuPedSim walks them here; SUMO gets the vehicles only
            self.crowd = Crowd(spec, net, self.walkers, DT)
            self.walkers = self.crowd.walkers
        else:
            self.walkers = with_platoons(spec, net, self.walkers)
        self.routes = Path(folder) / "routes.rou.xml"
        write_routes(spec, self.walkers, self.routes, rng, net, persons=not self.in_process)
        self.ls = None
        self.controller: SignalController | None = None
        self.t = 0.0
        self.ids: tuple[str, ...] = ()
        self.positions: list[tuple[float, float]] = []
        self.signals: dict[str, str] = {}
        self.signal_rows: list[tuple[float, str, str]] = []
        self._rec_ids: list[tuple[str, ...]] = []
        self._rec_pos: list[list[tuple[float, float]]] = []
        self._rec_t: list[float] = []

    def sumo_args(self, extra=()) -> list[str]:
        return sumo_args(self.net.net_file, self.routes, self.spec.seed, extra=extra, pedestrians=self.spec.pedestrians)

    def attach(self, session) -> World:
        """Drive the (started) ``session``'s simulation from now on, at ``t = 0``."""
        if not session.is_open:
            raise SimulationError(f"{where(self.spec)}: attach() needs a started SumoSession")
        self.ls = session.ls
        self.controller = SignalController(self.spec, self.ls, self.net)
        if self.in_process:
            self.guard = VehicleGuard(self.ls, self.net)
        return self

    def step(self) -> None:
        """Signals for the current time, one SUMO step, then read every walker's position."""
        if self.ls is None:
            raise SimulationError(f"{where(self.spec)}: step() before attach(session)")
        t = self.t
        changed = self.controller.apply(t)
        if changed:
            self.signals = changed
            self.signal_rows += [(t, sid, st) for sid, st in sorted(changed.items())]
        try:
            self.ls.simulationStep()
        except Exception as e:  # noqa: BLE001 - libsumo raises its own types; say which model and geometry
            raise SimulationError(f"SUMO failed at t = {t:g} s on {where(self.spec)}: {e}") from None
        self.t = round(t + DT, 1)
        if self.crowd is not None:
            self._step_crowd(t)
        else:
            get_pos = self.ls.person.getPosition
            self.ids = self.ls.person.getIDList()
            self.positions = [get_pos(p) for p in self.ids]
        if self.record:
            self._rec_ids.append(self.ids)
            self._rec_pos.append(self.positions)
            self._rec_t.append(self.t)

    def _step_crowd(self, t: float) -> None:
        """The in-process walkers: vehicles held before claimed crosswalks, then one JuPedSim step."""
        crowd, guard = self.crowd, self.guard
        guard.read()
        bound = guard.holdable()  # only these crosswalks' claims can hold a vehicle now
        claims: set[str] = set()
        if bound:  # crosswalks with walkers on them, and those showing walk with walkers waiting to start
            claims = guard.claimed(crowd.xy, crowd.free, bound)
            claims |= crowd.waiting_for_walk(self.controller.pedestrian_state) & bound
        guard.hold(claims)
        clear_s = self.spec.pedestrians.clear_s
        try:
            crowd.step(t, self.controller.pedestrian_state, road_clear=lambda cid, _t: guard.road_clear(cid, clear_s),
                       blocked=guard.committed)
        except Exception as e:  # noqa: BLE001 - JuPedSim raises its own types; say which model and geometry
            raise SimulationError(f"JuPedSim failed at t = {t:g} s on {where(self.spec)}: {e}") from None
        self.ids, self.positions = crowd.ids, crowd.positions

    def recorded(self):
        """Per-step records ``(ids, positions, t)`` of a ``record=True`` world."""
        return self._rec_ids, self._rec_pos, self._rec_t

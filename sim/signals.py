"""Signal control: the scenario's fixed-time plan, set in SUMO every step.

Road A (arms 0, 2) has green first, then road B (arms 1, 3). Crossings over road B walk while
road A's vehicles have green, and vice versa. SUMO shows crossings green during the walk and
red otherwise; the recorded pedestrian state adds the flashing phase as yellow (walk ``green``,
flashing don't-walk ``yellow``, don't-walk ``red``, as in the dataset format).
"""

from __future__ import annotations

from scenarios.spec import ScenarioSpec, SignalPlan

from .network import Network


def plan_phase(plan: SignalPlan, t: float) -> tuple[list[str], list[str]]:
    """(vehicle state per road, pedestrian state per road crossed) at time ``t`` (s) of ``plan``.

    Vehicle states are SUMO's characters (``G``, ``y``, ``r``); pedestrian states are
    ``green`` / ``yellow`` / ``red``. Index 0 is road A (arms 0, 2), 1 is road B (arms 1, 3)."""
    half = plan.cycle_s / 2
    tc = t % plan.cycle_s
    active = 0 if tc < half else 1  # road whose vehicles move
    tp = tc - active * half
    green_end = half - plan.yellow_s - plan.all_red_s
    veh = ["r", "r"]
    veh[active] = "G" if tp < green_end else ("y" if tp < green_end + plan.yellow_s else "r")
    ped = ["red", "red"]  # index: road crossed
    other = 1 - active
    ped[other] = "green" if tp < plan.walk_s else ("yellow" if tp < plan.walk_s + plan.flash_s else "red")
    return veh, ped


def time_to_walk(plan: SignalPlan, road: int, t: float) -> float:
    """Seconds from ``t`` until the crossings over ``road`` (0: A, 1: B) next show walk (0 while they do)."""
    start = 0
    if plan.walk_s >= 0.5 and plan_phase(plan, t)[1][road] != "green":
        # the next walk starts (1 - road) half cycles into a cycle: the search begins two steps before
        # it (the same answer as searching from t, since no walk comes sooner; walks this wide are not
        # stepped over)
        until = ((1 - road) * plan.cycle_s / 2 - t % plan.cycle_s) % plan.cycle_s
        start = max(0, int(until * 10) - 2)
    for k in range(start, int(plan.cycle_s * 10) + 1):
        if plan_phase(plan, t + 0.1 * k)[1][road] == "green":
            return 0.1 * k
    return float("inf")


class SignalController:
    """Sets the traffic light ``tls_id`` of a running simulation (``ls``: the libsumo module) to
    ``spec.signal``'s plan; the link indices are read from SUMO at run time (they move with
    netconvert options)."""

    def __init__(self, spec: ScenarioSpec, ls, net: Network, tls_id: str = "C"):
        self.spec, self.ls, self.tls = spec, ls, tls_id
        links = ls.trafficlight.getControlledLinks(tls_id)
        self.n = len(links)
        self.kind = []  # per link index: ("veh", road, straight) or ("ped", road_crossed, crossing_lane)
        for group in links:
            inc, out, _via = group[0]
            if inc in net.crossing_arm or out in net.crossing_arm:
                lane = out if out in net.crossing_arm else inc
                arm = net.crossing_arm[lane]
                self.kind.append(("ped", arm % 2, lane))
            else:
                arm = int(inc.split("_")[0][2:])
                direction = "s"
                for lk in ls.lane.getLinks(inc):
                    if lk[0] == out:
                        direction = lk[6]
                self.kind.append(("veh", arm % 2, direction == "s"))
        self.crossing_lanes = sorted({k[2] for k in self.kind if k[0] == "ped"})
        self._last = None
        self._key: tuple | None = None  # the phase last applied, its state string and records
        self._state, self._rec = "", {}
        self.pedestrian_state: dict[str, str] = {}  # crossing lane -> green / yellow / red, as last applied

    def phase(self, t: float):
        """(vehicle state per road, pedestrian state per road crossed) at time ``t``; see :func:`plan_phase`."""
        return plan_phase(self.spec.signal, t)

    def apply(self, t: float) -> dict[str, str] | None:
        """Set SUMO's state for time ``t``; returns the crossings' recorded states when they change."""
        veh, ped = self.phase(t)
        key = (*veh, *ped)
        if key != self._key:  # a new phase: its state string and pedestrian states (else as last step)
            self._key = key
            chars = []
            for kind in self.kind:
                if kind[0] == "veh":
                    c = veh[kind[1]]
                    chars.append("g" if c == "G" and not kind[2] else c)
                else:
                    chars.append("G" if ped[kind[1]] == "green" else "r")
            self._state = "".join(chars)
            self.pedestrian_state = {lane: ped[k[1]] for lane, k in ((k[2], k) for k in self.kind if k[0] == "ped")}
            self._rec = {f"ped_{lane}": st for lane, st in self.pedestrian_state.items()}
        self.ls.trafficlight.setRedYellowGreenState(self.tls, self._state)  # every step (as always)
        rec = self._rec
        if rec != self._last:
            self._last = rec
            return rec
        return None

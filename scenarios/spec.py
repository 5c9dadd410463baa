"""Scenario specs: typed, validated descriptions of a signalised four-arm intersection.

A spec is read from TOML (``load_spec``) or named by a built-in preset (``*.toml`` beside this
module). Every field is checked before SUMO starts; an error names the field, the expected
range and the value received.
"""

from __future__ import annotations

import tomllib
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import cast

from tasnsc.data.manoeuvres import ROUTES, Route, route_mix_from_file

PRESET_DIR = Path(__file__).resolve().parent
# What a walker does at the corner it approaches (:class:`tasnsc.data.manoeuvres.Route`), named as the
# protocol labels the first move: ``walk_on`` (stays on the block: label "none"), ``cross1`` /
# ``cross2`` (over the road beside curb 1 / curb 2 of that corner), ``cross_both`` (over one road,
# then the other: to the opposite corner), ``turn_back`` (up to the corner, then back the way it
# came). Specs of earlier versions with ``continue`` / ``cross_one`` still load (see
# ``tasnsc.data.manoeuvres.LEGACY_ROUTES``). ``ROUTES`` (imported above) lists them.
PEDESTRIAN_MODELS = ("jupedsim", "sumo-jupedsim", "striping")
JUPEDSIM_MODELS = ("CollisionFreeSpeed", "CollisionFreeSpeedV2", "GeneralizedCentrifugalForce", "SocialForce")


class SpecError(ValueError):
    """A scenario spec field is missing, of the wrong type or out of range."""


#: ceilings that bound a run's memory and time (36000 walkers per hour: 10 a second, over 5x the
#: crowd of 'tasnsc bench sim'; a day of simulated time)
MAX_PEDS_PER_HOUR = 36_000.0
MAX_VEHICLES_PER_HOUR = 20_000.0
MAX_DURATION_S = 86_400.0
#: sidewalk each arm needs beyond its crosswalk, m (less, and walkers never reach a corner zone)
MIN_ARM_SIDEWALK_M = 5.0


def _num(v) -> bool:
    import math

    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _check(cond: bool, name: str, expected: str, value) -> None:
    if not cond:
        raise SpecError(f"{name}: expected {expected}, got {value!r}")


@dataclass(frozen=True)
class SignalPlan:
    """Fixed-time plan, s. Road A's vehicles move first; crossings over road B walk with them."""

    cycle_s: float = 75.0  # the SinD sites: 80 s (Changchun), 70 s (Chongqing)
    yellow_s: float = 3.0
    all_red_s: float = 2.0
    walk_s: float = 25.0  # pedestrian walk (green), from the start of each vehicle green (SinD: 27-47% of the cycle)
    flash_s: float = 7.0  # flashing don't-walk (recorded as yellow), after the walk

    def validate(self, p: str = "signal") -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            _check(isinstance(v, (int, float)) and v >= 0, f"{p}.{f.name}", "a number >= 0 s", v)
        half = self.cycle_s / 2
        _check(self.cycle_s >= 20, f"{p}.cycle_s", ">= 20 s", self.cycle_s)
        _check(self.walk_s >= 1, f"{p}.walk_s", ">= 1 s", self.walk_s)
        _check(self.walk_s + self.flash_s <= half - self.yellow_s - self.all_red_s + 1e-9,
               f"{p}.walk_s + {p}.flash_s",
               f"<= half the cycle minus yellow and all-red ({half - self.yellow_s - self.all_red_s:g} s)",
               self.walk_s + self.flash_s)


@dataclass(frozen=True)
class Demand:
    peds_per_hour: float = 1200.0
    route_mix: dict = field(default_factory=lambda: {Route.WALK_ON.value: 0.35, Route.CROSS1.value: 0.22,
                                                     Route.CROSS2.value: 0.23, Route.CROSS_BOTH.value: 0.15,
                                                     Route.TURN_BACK.value: 0.05})
    curb2_share: float = 0.5  # share of walkers who approach their corner along curb 2 (the rest: curb 1)
    # share of walkers crossing one road first (cross1, cross2, cross_both) who take the road ahead of
    # them (beside the other curb) rather than the one beside their approach curb; None: cross1 and
    # cross2 name the roads themselves, whichever way the walker comes
    straight_share: float | None = 0.9  # SinD: 19 of 21 and 21 of 22 first crossings over the road ahead
    # platoons: share of walkers reaching their first kerb during walk over the walk's share of the
    # cycle (the HCM platoon ratio; 1: random arrivals; capped at every arrival during walk)
    platoon_ratio: float = 1.9  # SinD: 1.9 at both sites
    speed_mean: float = 1.3  # m/s
    speed_sd: float = 0.2
    speed_min: float = 0.7
    speed_max: float = 2.0
    violators: float = 0.03  # share of walkers who cross against the signal (striping only: JuPedSim makes them wait)
    vehicles_per_hour: float = 600.0
    intent_cue: float = 0.5  # share of walkers whose route shows before the corner zone (0: nobody's, 1: all)
    # where a walker who shows its intent starts to head for its crosswalk, m before the zone
    decision_m: tuple = (3.0, 10.0)

    def validate(self, p: str = "demand") -> None:
        _check(isinstance(self.route_mix, dict), f"{p}.route_mix", f"a table with keys {', '.join(ROUTES)}",
               self.route_mix)
        unknown = set(self.route_mix) - set(ROUTES)
        _check(not unknown, f"{p}.route_mix", f"keys among {', '.join(ROUTES)}", sorted(unknown))
        for k, v in self.route_mix.items():
            _check(isinstance(v, (int, float)) and 0 <= v <= 1, f"{p}.route_mix.{k}", "a probability in 0..1", v)
        total = sum(self.route_mix.values())
        _check(abs(total - 1.0) < 1e-6, f"{p}.route_mix", "probabilities that sum to 1", round(total, 6))
        _check(isinstance(self.curb2_share, (int, float)) and 0 <= self.curb2_share <= 1, f"{p}.curb2_share",
               "a probability in 0..1 (share of walkers approaching along curb 2)", self.curb2_share)
        _check(self.straight_share is None or (_num(self.straight_share) and 0 <= self.straight_share <= 1),
               f"{p}.straight_share", "a probability in 0..1 (share of first crossings over the road ahead), or "
               "absent", self.straight_share)
        _check(_num(self.platoon_ratio) and 1 <= self.platoon_ratio <= 10, f"{p}.platoon_ratio",
               "a ratio in [1, 10] (1: random arrivals at the kerb)", self.platoon_ratio)
        _check(_num(self.peds_per_hour) and 0 < self.peds_per_hour <= MAX_PEDS_PER_HOUR, f"{p}.peds_per_hour",
               f"a number in (0, {MAX_PEDS_PER_HOUR:g}] walkers per hour", self.peds_per_hour)
        _check(_num(self.vehicles_per_hour) and 0 <= self.vehicles_per_hour <= MAX_VEHICLES_PER_HOUR,
               f"{p}.vehicles_per_hour", f"a number in [0, {MAX_VEHICLES_PER_HOUR:g}] vehicles per hour",
               self.vehicles_per_hour)
        _check(0 < self.speed_min <= self.speed_mean <= self.speed_max <= 3.0, f"{p}.speed_mean",
               "0 < speed_min <= speed_mean <= speed_max <= 3 m/s",
               (self.speed_min, self.speed_mean, self.speed_max))
        _check(self.speed_sd >= 0, f"{p}.speed_sd", ">= 0 m/s", self.speed_sd)
        _check(isinstance(self.violators, (int, float)) and 0 <= self.violators <= 1, f"{p}.violators",
               "a probability in 0..1", self.violators)
        _check(isinstance(self.intent_cue, (int, float)) and 0 <= self.intent_cue <= 1, f"{p}.intent_cue",
               "a value in 0..1", self.intent_cue)
        d = self.decision_m
        _check(isinstance(d, tuple) and len(d) == 2 and all(isinstance(x, (int, float)) for x in d)
               and 0 <= d[0] <= d[1] <= 40, f"{p}.decision_m", "[low, high] with 0 <= low <= high <= 40 m",
               list(d) if isinstance(d, tuple) else d)


@dataclass(frozen=True)
class Pedestrians:
    """The pedestrian model, its options, and the walkers' behaviour at the kerb.

    ``jupedsim`` (default): JuPedSim's Python API in-process beside libsumo (:mod:`sim.crowd`):
    walkers move in the 2-D walkable area toward waypoints, wait in a waiting set at the kerb
    while the signal shows don't-walk, and some cross against it (``red_crossing``);
    vehicles yield to walkers on crosswalks (:mod:`sim.guard`). ``sumo-jupedsim``: JuPedSim
    through SUMO's coupling (slower; nobody crosses on red). ``striping``: SUMO's fast default;
    walkers keep to fixed stripes and cut the corner on a few fixed diagonals, so they reveal no
    intent (see the README). The behaviour parameters below apply to ``jupedsim``."""

    model: str = "jupedsim"
    jupedsim_model: str = "CollisionFreeSpeed"  # JuPedSim's operational model
    step_s: float = 0.1  # JuPedSim update interval, s; divides the 0.1 s SUMO step (SUMO's default: 0.01)
    exit_tolerance_m: float = 1.0  # distance at which a JuPedSim walker has reached its target
    waypoint_radius_m: tuple = (0.3, 1.0)  # per-walker radius of its decision waypoint (JuPedSim)
    stripe_width_m: float = 0.35  # striping only
    dawdling: float = 0.2  # striping only: random slow-downs, 0..1
    # behaviour (model "jupedsim"); defaults and their sources: README, "Pedestrian model"
    red_crossing: float = 0.10  # share of crossings that start on don't-walk
    cross_on_arrival: float = 0.5  # of those, the share who go on arrival (the rest after their endurance)
    start_on_flash: float = 0.8  # share of walkers reaching the kerb at flashing don't-walk who still start
    endurance_s: tuple = (19.0, 53.0)  # waiting endurance: median and 95th percentile, s
    clear_s: float = 4.0  # a walker crossing against the signal needs no vehicle closer than this, s
    either_road: float = 0.0  # share of one-crossing walkers who cross whichever road walks first, as diagonal ones do
    # a walker's line over a crosswalk, drawn uniform: shares of its half width, + on the side it comes from
    crosswalk_lines: tuple = (-0.9, 0.9)
    speed_under_65: tuple = (1.45, 0.19)  # desired speed, mean and sd, m/s (15th percentile 1.25)
    speed_over_65: tuple = (1.20, 0.22)  # desired speed, mean and sd, m/s (15th percentile 0.97)
    share_over_65: float = 0.15  # share of walkers aged over 65

    def validate(self, p: str = "pedestrians") -> None:
        _check(self.model in PEDESTRIAN_MODELS, f"{p}.model", f"one of {', '.join(map(repr, PEDESTRIAN_MODELS))}",
               self.model)
        _check(self.jupedsim_model in JUPEDSIM_MODELS, f"{p}.jupedsim_model",
               f"one of {', '.join(JUPEDSIM_MODELS)}", self.jupedsim_model)
        _check(self.model != "jupedsim" or self.jupedsim_model == "CollisionFreeSpeed", f"{p}.jupedsim_model",
               "'CollisionFreeSpeed' with model = 'jupedsim' (the in-process model walks those agents only; "
               "use model = 'sumo-jupedsim' for the others)", self.jupedsim_model)
        ok = isinstance(self.step_s, (int, float)) and 0.001 <= self.step_s <= 0.1
        _check(ok and abs(0.1 / self.step_s - round(0.1 / self.step_s)) < 1e-6, f"{p}.step_s",
               "a step in 0.001..0.1 s that divides 0.1 s (0.1, 0.05, 0.02, 0.01, ...)", self.step_s)
        _check(isinstance(self.exit_tolerance_m, (int, float)) and 0.1 <= self.exit_tolerance_m <= 5,
               f"{p}.exit_tolerance_m", "a distance in 0.1..5 m", self.exit_tolerance_m)
        r = self.waypoint_radius_m
        _check(isinstance(r, tuple) and len(r) == 2 and all(isinstance(x, (int, float)) for x in r)
               and 0.1 <= r[0] <= r[1] <= 5, f"{p}.waypoint_radius_m", "[low, high] with 0.1 <= low <= high <= 5 m",
               list(r) if isinstance(r, tuple) else r)
        _check(isinstance(self.stripe_width_m, (int, float)) and 0.2 <= self.stripe_width_m <= 2,
               f"{p}.stripe_width_m", "a width in 0.2..2 m", self.stripe_width_m)
        _check(isinstance(self.dawdling, (int, float)) and 0 <= self.dawdling <= 1, f"{p}.dawdling",
               "a value in 0..1", self.dawdling)
        for name in ("red_crossing", "cross_on_arrival", "start_on_flash", "share_over_65", "either_road"):
            v = getattr(self, name)
            _check(isinstance(v, (int, float)) and 0 <= v <= 1, f"{p}.{name}", "a share in 0..1", v)
        c = self.crosswalk_lines
        _check(isinstance(c, tuple) and len(c) == 2 and all(isinstance(x, (int, float)) for x in c)
               and -1 <= c[0] <= c[1] <= 1, f"{p}.crosswalk_lines",
               "[low, high] shares of the crosswalk's half width with -1 <= low <= high <= 1",
               list(c) if isinstance(c, tuple) else c)
        e = self.endurance_s
        _check(isinstance(e, tuple) and len(e) == 2 and all(isinstance(x, (int, float)) for x in e)
               and 0 < e[0] < e[1] <= 600, f"{p}.endurance_s",
               "[median, 95th percentile] with 0 < median < p95 <= 600 s", list(e) if isinstance(e, tuple) else e)
        _check(isinstance(self.clear_s, (int, float)) and 0 <= self.clear_s <= 30, f"{p}.clear_s",
               "a gap in 0..30 s", self.clear_s)
        for name in ("speed_under_65", "speed_over_65"):
            v = getattr(self, name)
            _check(isinstance(v, tuple) and len(v) == 2 and all(isinstance(x, (int, float)) for x in v)
                   and 0.2 <= v[0] <= 3 and 0 <= v[1] <= 1, f"{p}.{name}",
                   "[mean, sd] with mean in 0.2..3 m/s and sd in 0..1 m/s", list(v) if isinstance(v, tuple) else v)

    def sumo_options(self) -> list[str]:
        """Command-line options for ``sumo``."""
        if self.model in ("striping", "jupedsim"):  # in-process JuPedSim: SUMO carries no persons
            opts = ["--pedestrian.model", "striping", "--pedestrian.striping.stripe-width", f"{self.stripe_width_m:g}",
                    "--pedestrian.striping.dawdling", f"{self.dawdling:g}"]
            if self.model == "jupedsim":  # vehicles held for walkers inside the junction can lock it
                # (each waiting for a foe that waits for it) with no teleports: SUMO's own remedy
                opts += ["--ignore-junction-blocker", f"{JUNCTION_BLOCKER_S:g}"]
            return opts
        return ["--pedestrian.model", "jupedsim", "--pedestrian.jupedsim.model", self.jupedsim_model,
                "--pedestrian.jupedsim.step-length", f"{self.step_s:g}",
                "--pedestrian.jupedsim.exit-tolerance", f"{self.exit_tolerance_m:g}"]


#: in-process walkers: a vehicle standing this long (s) in the junction stops blocking its foes
JUNCTION_BLOCKER_S = 10.0


@dataclass(frozen=True)
class Noise:
    """Optional tracking noise added to recorded positions, then a moving-average smoother."""

    position_sd: float = 0.0  # m
    smooth_s: float = 0.0  # window, s (0: none)

    def validate(self, p: str = "noise") -> None:
        _check(self.position_sd >= 0, f"{p}.position_sd", ">= 0 m", self.position_sd)
        _check(self.smooth_s >= 0, f"{p}.smooth_s", ">= 0 s", self.smooth_s)


@dataclass(frozen=True)
class ScenarioSpec:
    """A four-arm signalised intersection. Road A runs along the x axis; road B crosses it at
    ``angle_deg`` (counter-clockwise from road A's east arm), unless ``arm_headings_deg`` gives
    the four arm headings explicitly."""

    name: str = "custom"
    angle_deg: float = 90.0
    arm_headings_deg: tuple | None = None
    lanes: int | tuple = 2  # vehicle lanes per direction: one number, or one per arm (CCW from road A east)
    lane_width: float | tuple = 3.2  # m: one number, or one per arm
    sidewalk_width: float = 3.0
    curb_radius: float = 4.0
    crossing_width: float = 4.0
    arm_length: float = 60.0
    speed_limit: float = 13.89  # m/s
    signal: SignalPlan = field(default_factory=SignalPlan)
    demand: Demand = field(default_factory=Demand)
    pedestrians: Pedestrians = field(default_factory=Pedestrians)
    noise: Noise = field(default_factory=Noise)
    duration_s: float = 900.0
    seed: int = 0

    def headings(self) -> tuple[float, float, float, float]:
        """Arm headings, deg, in counter-clockwise order starting with road A's east arm."""
        if self.arm_headings_deg is not None:
            return cast("tuple[float, float, float, float]", tuple(float(h) for h in self.arm_headings_deg))
        a = float(self.angle_deg)
        return (0.0, a, 180.0, 180.0 + a)

    def arm_lanes(self, k: int) -> int:
        return int(self.lanes[k]) if isinstance(self.lanes, tuple) else int(self.lanes)

    def arm_lane_width(self, k: int) -> float:
        return float(self.lane_width[k]) if isinstance(self.lane_width, tuple) else float(self.lane_width)

    def validate(self) -> ScenarioSpec:
        _check(isinstance(self.name, str) and self.name.strip() != "", "name", "a non-empty string", self.name)
        if self.arm_headings_deg is None:
            _check(isinstance(self.angle_deg, (int, float)) and 30 <= self.angle_deg <= 150, "angle_deg",
                   "an angle in 30..150 deg", self.angle_deg)
        else:
            h = self.arm_headings_deg
            _check(len(h) == 4 and all(isinstance(x, (int, float)) for x in h), "arm_headings_deg",
                   "four headings in deg", h)
            hs = sorted(float(x) % 360 for x in h)
            gaps = [(hs[(i + 1) % 4] - hs[i]) % 360 for i in range(4)]
            _check(min(gaps) >= 30, "arm_headings_deg", "arms at least 30 deg apart", list(h))
        for name, ok, what in (("lanes", lambda v: isinstance(v, int) and 1 <= v <= 4, "an integer in 1..4"),
                               ("lane_width", lambda v: isinstance(v, (int, float)) and 2.5 <= v <= 5.0,
                                "a width in 2.5..5 m")):
            v = getattr(self, name)
            vals = v if isinstance(v, tuple) else (v,)
            _check(len(vals) in (1, 4) and all(ok(x) for x in vals), name, f"{what}, or a list of 4 (one per arm)",
                   list(v) if isinstance(v, tuple) else v)
        for name, lo, hi in (("sidewalk_width", 1.0, 8.0), ("curb_radius", 0.0, 20.0),
                             ("crossing_width", 1.0, 10.0), ("arm_length", 30.0, 500.0), ("speed_limit", 1.0, 40.0),
                             ("duration_s", 1.0, MAX_DURATION_S)):
            v = getattr(self, name)
            _check(isinstance(v, (int, float)) and lo <= v <= hi, name, f"a number in {lo:g}..{hi:g}", v)
        _check(isinstance(self.seed, int) and self.seed >= 0, "seed", "an integer >= 0", self.seed)
        self._check_arms_fit()
        self.signal.validate()
        self.demand.validate()
        self.pedestrians.validate()
        self.noise.validate()
        return self

    def junction_reach(self) -> float:
        """Distance (m) from the centre to the far side of the farthest crosswalk, estimated from the
        geometry: the farthest corner point (where two curb lines meet), plus the curb radius, plus
        half a crosswalk."""
        import math

        h = self.headings()
        reach = 0.0
        for k in range(4):
            j = (k + 1) % 4
            theta = math.radians((h[j] - h[k]) % 360.0)
            a = self.arm_lanes(k) * self.arm_lane_width(k)
            b = self.arm_lanes(j) * self.arm_lane_width(j)
            corner = math.sqrt(max(a * a + b * b + 2 * a * b * math.cos(theta), 0.0)) / max(math.sin(theta), 1e-6)
            reach = max(reach, corner)
        return reach + self.curb_radius + self.crossing_width / 2

    def _check_arms_fit(self) -> None:
        reach = self.junction_reach()
        _check(self.arm_length >= reach + MIN_ARM_SIDEWALK_M, "arm_length",
               f">= {reach + MIN_ARM_SIDEWALK_M:.1f} m: the corners and crosswalks reach {reach:.1f} m from the "
               f"centre (curb_radius {self.curb_radius:g} m) and each arm needs {MIN_ARM_SIDEWALK_M:g} m of "
               "sidewalk beyond them; lengthen the arms or reduce curb_radius", self.arm_length)

    def to_dict(self) -> dict:
        d = asdict(self)
        for key in ("arm_headings_deg", "lanes", "lane_width"):
            if isinstance(d[key], tuple):
                d[key] = list(d[key])
        for sec, key in _PAIRS:
            d[sec][key] = list(d[sec][key])
        return d

    @classmethod
    def from_dict(cls, d: dict, where: str = "spec") -> ScenarioSpec:
        d = dict(d)
        known = {f.name for f in fields(cls)}
        unknown = set(d) - known
        if unknown:
            raise SpecError(f"{where}: unknown field(s) {sorted(unknown)}; expected some of {sorted(known)}")
        sub = {"signal": SignalPlan, "demand": Demand, "pedestrians": Pedestrians, "noise": Noise}
        for key, typ in sub.items():
            if key in d:
                v = d[key]
                if not isinstance(v, dict):
                    raise SpecError(f"{where}: {key}: expected a table, got {v!r}")
                names = {f.name for f in fields(typ)}
                bad = set(v) - names
                if bad:
                    raise SpecError(f"{where}: {key}: unknown field(s) {sorted(bad)}; expected some of {sorted(names)}")
                v = {k: (tuple(x) if (key, k) in _PAIRS and isinstance(x, list) else x) for k, x in v.items()}
                if key == "demand" and "route_mix" in v:  # old route names still read
                    v["route_mix"] = route_mix_from_file(v["route_mix"])
                d[key] = typ(**v)
        for key in ("arm_headings_deg", "lanes", "lane_width"):
            if isinstance(d.get(key), list):
                d[key] = tuple(d[key])
        try:
            spec = cls(**d)
        except TypeError as e:
            raise SpecError(f"{where}: {e}") from None
        try:
            return spec.validate()
        except SpecError as e:
            raise SpecError(f"{where}: {e}") from None

    def with_overrides(self, **kw) -> ScenarioSpec:
        return replace(self, **{k: v for k, v in kw.items() if v is not None}).validate()


_PAIRS = (("demand", "decision_m"), ("pedestrians", "waypoint_radius_m"), ("pedestrians", "endurance_s"),
          ("pedestrians", "speed_under_65"), ("pedestrians", "speed_over_65"),
          ("pedestrians", "crosswalk_lines"))  # pairs in TOML


def presets() -> dict[str, Path]:
    return {p.stem: p for p in sorted(PRESET_DIR.glob("*.toml"))}


def load_spec(name_or_path) -> ScenarioSpec:
    """A preset by name (see ``presets()``) or a TOML file path."""
    p = Path(str(name_or_path))
    if not p.suffix:
        known = presets()
        if str(name_or_path) not in known:
            raise SpecError(f"unknown scenario preset {str(name_or_path)!r}; presets are {', '.join(known)} "
                            f"(or give a .toml file)")
        p = known[str(name_or_path)]
    if not p.exists():
        raise SpecError(f"{p}: no such scenario file")
    try:
        data = tomllib.loads(p.read_text())
    except tomllib.TOMLDecodeError as e:
        raise SpecError(f"{p}: invalid TOML: {e}") from None
    data.setdefault("name", p.stem)
    return ScenarioSpec.from_dict(data, where=str(p))

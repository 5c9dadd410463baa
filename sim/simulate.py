"""Demand, simulation and recording: a scenario spec -> a scene folder in the common format.

Walkers and vehicles are drawn from the spec's seed into a SUMO route file; libsumo runs the
simulation at 0.1 s, a fixed-time controller sets the signals, and every person's position and
every crosswalk's pedestrian signal state are recorded. Same spec and seed -> byte-identical
tracks file. The scene folder is written under a temporary name and renamed when complete.
"""

from __future__ import annotations

import json
import shutil
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.ndimage import uniform_filter1d

from scenarios.spec import Pedestrians, ScenarioSpec
from tasnsc.scene import Scene, atomic_replace_dir, check_output_dir, save_scene

from . import sumo as S
from .network import Network, build

DT = 0.1
HIDDEN_WAYPOINT_RADIUS_M = 0.1  # a walker who hides its route reaches its decision waypoint this closely

_running = False  # libsumo holds one simulation per process


class SimulationError(RuntimeError):
    """SUMO (or its pedestrian model) failed on a scenario; the message names the model and geometry."""


def _where(spec: ScenarioSpec) -> str:
    h = ", ".join(f"{x:g}" for x in spec.headings())
    p = spec.pedestrians
    sub = f" ({p.jupedsim_model}, step {p.step_s:g} s)" if p.model == "jupedsim" else ""
    return f"scenario {spec.name!r} (arms at {h} deg) with pedestrians.model = {p.model!r}{sub}"


def start_sumo(args: list[str]):
    """Start (or restart with ``load``) the process's libsumo simulation."""
    global _running
    ls = S.libsumo()
    if _running:
        try:
            ls.load(args[1:])
            return ls
        except Exception:  # noqa: BLE001 - a closed connection: start afresh
            _running = False
    ls.start(args)
    _running = True
    return ls


def close_sumo():
    global _running
    if _running:
        try:
            S.libsumo().close()
        finally:
            _running = False


# ---------------------------------------------------------------------------------------------
# demand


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


def draw_walkers(spec: ScenarioSpec, rng: np.random.Generator, net: Network) -> list[Walker]:
    """Poisson arrivals; each walker picks a corner, an approach sidewalk (``curb2_share``), a route
    (``route_mix``), a speed, a lateral offset, and whether it shows its route before the corner zone
    (``intent_cue``): one who does heads for its crosswalk from a personal point ``decision_m`` before
    the zone; one who does not keeps to the sidewalk's centre until inside the zone."""
    d = spec.demand
    rate = d.peds_per_hour / 3600.0
    names = list(d.route_mix)
    probs = np.array([d.route_mix[k] for k in names], float)
    half = max(0.0, spec.sidewalk_width / 2 - 0.35)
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
        if first is None:  # cross_both: either road first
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
            c2, land2 = (c1 - 1, 2) if land1 == 1 else (c1 + 1, 1)
            dest = beyond(c2, land2, w.then[1])
            stages.append({"edges": f"{mid} {dest}", "arrivalPos": _far(dest, L[dest])})
    return stages


def write_routes(spec: ScenarioSpec, walkers: list[Walker], path: Path, rng: np.random.Generator,
                 net: Network) -> None:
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
    for w in walkers:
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


# ---------------------------------------------------------------------------------------------
# signals


class SignalController:
    """Fixed-time plan: road A (arms 0, 2) then road B (arms 1, 3). Crossings over road B walk
    while road A's vehicles have green, and vice versa. SUMO shows crossings green during the
    walk and red otherwise; the recorded pedestrian state adds the flashing phase as yellow."""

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

    def phase(self, t: float):
        """(vehicle state per road, pedestrian state per road crossed) at time ``t``."""
        p = self.spec.signal
        half = p.cycle_s / 2
        tc = t % p.cycle_s
        active = 0 if tc < half else 1  # road whose vehicles move
        tp = tc - active * half
        green_end = half - p.yellow_s - p.all_red_s
        veh = ["r", "r"]
        veh[active] = "G" if tp < green_end else ("y" if tp < green_end + p.yellow_s else "r")
        ped = ["red", "red"]  # index: road crossed
        other = 1 - active
        ped[other] = "green" if tp < p.walk_s else ("yellow" if tp < p.walk_s + p.flash_s else "red")
        return veh, ped

    def apply(self, t: float) -> dict[str, str] | None:
        """Set SUMO's state for time ``t``; returns the crossings' recorded states when they change."""
        veh, ped = self.phase(t)
        chars = []
        for kind in self.kind:
            if kind[0] == "veh":
                c = veh[kind[1]]
                chars.append("g" if c == "G" and not kind[2] else c)
            else:
                chars.append("G" if ped[kind[1]] == "green" else "r")
        state = "".join(chars)
        self.ls.trafficlight.setRedYellowGreenState(self.tls, state)
        rec = {f"ped_{lane}": ped[k[1]] for lane, k in ((k[2], k) for k in self.kind if k[0] == "ped")}
        if rec != self._last:
            self._last = rec
            return rec
        return None


# ---------------------------------------------------------------------------------------------
# the run


def sumo_args(net_file: Path, routes: Path, seed: int, extra=(), pedestrians: Pedestrians | None = None) -> list[str]:
    peds = pedestrians if pedestrians is not None else Pedestrians()
    return [S.binary("sumo"), "-n", str(net_file), "-r", str(routes), "--step-length", f"{DT}",
            "--seed", str(seed), "--no-step-log", "true", "--no-warnings", "true", *peds.sumo_options(),
            "--collision.check-junctions", "true", "--collision.action", "warn",
            "--time-to-teleport", "-1", "--ignore-route-errors", "true", *extra]


def run(spec: ScenarioSpec, folder: Path, *, progress: bool = True, max_wall_s: float | None = None):
    """Simulate ``spec`` with its network and routes in ``folder``; returns (Network, tracks, signals)."""
    import time

    t_start = time.perf_counter()
    rng = np.random.default_rng(spec.seed)
    net = build(spec, folder / "net")
    walkers = draw_walkers(spec, rng, net)
    routes = folder / "routes.rou.xml"
    write_routes(spec, walkers, routes, rng, net)
    error_log = folder / "sumo-errors.log"
    try:
        ls = start_sumo(sumo_args(net.net_file, routes, spec.seed, pedestrians=spec.pedestrians,
                                  extra=("--error-log", str(error_log))))
    except Exception as e:  # noqa: BLE001 - libsumo raises its own types; say which model and geometry
        close_sumo()
        raise SimulationError(f"SUMO could not start {_where(spec)}: {e}") from None
    try:
        ctrl = SignalController(spec, ls, net)
        n_steps = int(round(spec.duration_s / DT))
        t_loop = time.perf_counter()
        rec_ids, rec_pos, rec_t = [], [], []
        get_ids, get_pos = ls.person.getIDList, ls.person.getPosition
        sig_rows = []
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=int(spec.duration_s), unit="sim s", desc=f"simulate {spec.name}", leave=False)
        wall_limit = max_wall_s if max_wall_s is not None else max(120.0, 2.0 * spec.duration_s)
        for step in range(n_steps):
            t = round(step * DT, 1)
            changed = ctrl.apply(t)
            if changed:
                sig_rows += [(t, sid, st) for sid, st in sorted(changed.items())]
            try:
                ls.simulationStep()
            except Exception as e:  # noqa: BLE001
                raise SimulationError(f"SUMO failed at t = {t:g} s on {_where(spec)}: {e}") from None
            if step % 100 == 99 and time.perf_counter() - t_loop > wall_limit:
                raise SimulationError(f"{_where(spec)}: {t:g} of {spec.duration_s:g} simulated s took more than "
                                      f"{wall_limit:g} wall s; stopped (a pedestrian model that stalls?)")
            t_now = round((step + 1) * DT, 1)
            ids = get_ids()
            rec_ids.append(ids)
            rec_pos.append([get_pos(p) for p in ids])
            rec_t.append(t_now)
            if bar is not None and step % 100 == 99:
                bar.update(10)
        t_loop = time.perf_counter() - t_loop
        if bar is not None:
            bar.close()
    finally:
        close_sumo()
    _check_error_log(spec, error_log)
    tracks = _to_tracks(rec_ids, rec_pos, rec_t)
    _check_walkers_moved(spec, walkers, tracks)
    tracks = _tracking_noise(tracks, spec, np.random.default_rng(spec.seed + 1))
    counts = tracks.groupby("track_id")["t"].transform("size")
    tracks = tracks[counts >= 2].reset_index(drop=True)
    signals = pd.DataFrame(sig_rows, columns=["t", "signal", "state"])
    run.last_timing = {"loop_s": t_loop, "total_s": time.perf_counter() - t_start}
    return net, tracks, signals, walkers


def _check_error_log(spec: ScenarioSpec, path: Path) -> None:
    """SUMO prints the pedestrian model's errors (JuPedSim: "Point ... is outside of accessible area",
    agents it could not add) and carries on; a scene recorded through them is not what the spec says."""
    if not path.exists():
        return
    errors = [ln.strip() for ln in path.read_text(errors="replace").splitlines() if ln.startswith("Error")]
    if errors:
        raise SimulationError(f"{_where(spec)}: SUMO reported {len(errors)} error(s) during the run, the first: "
                              f"{errors[0]!r}")


def _check_walkers_moved(spec: ScenarioSpec, walkers: list[Walker], tracks: pd.DataFrame) -> None:
    """A pedestrian model that could not place or move the walkers (JuPedSim on a geometry it cannot
    mesh, say) leaves them absent or frozen: say so instead of recording an empty scene."""
    due = [w for w in walkers if w.depart < spec.duration_s - 60.0]
    if len(due) < 5:
        return
    seen = tracks.groupby("track_id").agg(x0=("x", "first"), y0=("y", "first"), x1=("x", "last"), y1=("y", "last"))
    moved = int((np.hypot(seen.x1 - seen.x0, seen.y1 - seen.y0) > 5.0).sum())
    if moved < 0.5 * len(due):
        raise SimulationError(f"{_where(spec)}: only {moved} of the {len(due)} walkers due in the first "
                              f"{spec.duration_s - 60:g} s were recorded walking more than 5 m; the pedestrian "
                              f"model failed on this geometry (try pedestrians.model = 'striping')")


def _to_tracks(rec_ids, rec_pos, rec_t) -> pd.DataFrame:
    """Per-step records -> a tracks table sorted by track, then time."""
    lens = np.array([len(i) for i in rec_ids], int)
    if lens.sum() == 0:
        return pd.DataFrame({"track_id": pd.Series([], dtype=str), "t": [], "x": [], "y": []})
    ids = np.concatenate([np.asarray(i, dtype=object) for i in rec_ids if len(i)]).astype(str)
    xy = np.concatenate([np.asarray(p, float) for p in rec_pos if len(p)])
    t = np.repeat(np.asarray(rec_t, float), lens)
    names, code = np.unique(ids, return_inverse=True)
    order = np.lexsort((t, code))
    return pd.DataFrame({"track_id": names[code[order]], "t": t[order], "x": xy[order, 0], "y": xy[order, 1]})


def _tracking_noise(tracks: pd.DataFrame, spec: ScenarioSpec, rng) -> pd.DataFrame:
    sd, win = spec.noise.position_sd, spec.noise.smooth_s
    if sd <= 0 and win <= 0:
        return tracks
    xy = tracks[["x", "y"]].to_numpy().copy()
    if sd > 0:
        xy += rng.normal(0.0, sd, xy.shape)
    if win > 0:
        n = max(1, int(round(win / DT)))
        starts = np.flatnonzero(np.r_[True, tracks["track_id"].to_numpy()[1:] != tracks["track_id"].to_numpy()[:-1]])
        ends = np.r_[starts[1:], len(xy)]
        for a, b in zip(starts, ends):
            xy[a:b] = uniform_filter1d(xy[a:b], size=min(n, b - a), axis=0, mode="nearest")
    out = tracks.copy()
    out[["x", "y"]] = xy
    return out


def simulate(spec: ScenarioSpec, out: Path, *, progress: bool = True, force: bool = False) -> Path:
    """Simulate ``spec`` and write the scene folder ``out`` atomically (nothing half-written).

    An existing ``out`` is replaced only if tasnsc wrote it, or with ``force``."""
    spec.validate()
    S.binary("sumo"), S.binary("netconvert")  # fail early, with the install hint
    out = check_output_dir(Path(out), force=force)  # before the simulation, not after it
    out.parent.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix=f".{out.name}.work.", dir=out.parent))
    try:
        net, tracks, signals, walkers = run(spec, work, progress=progress)
        meta = {"spec": spec.to_dict(), "seed": spec.seed, "sumo_version": S.version(),
                "pedestrian_model": {"model": spec.pedestrians.model, "options": spec.pedestrians.sumo_options()},
                "n_walkers_planned": len(walkers), "outline": net.outline, "net_file": "net.net.xml"}
        scene = Scene(spec.name, tracks, net.corners, net.crossings, signals, DT, "sumo", meta)
        staged = work / "scene"
        save_scene(scene, staged)
        shutil.copy(net.net_file, staged / "net.net.xml")
        shutil.copy(work / "routes.rou.xml", staged / "routes.rou.xml")
        atomic_replace_dir(staged, out, force=force)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return out


def scene_summary(folder: Path) -> dict:
    from tasnsc import entry_events, load_scene

    sc = load_scene(folder)
    ev, skipped = entry_events(sc)
    per_corner = {c.id: sum(e.corner_id == c.id for e in ev) for c in sc.corners}
    return {"tracks": int(sc.tracks["track_id"].nunique()), "samples": len(sc.tracks),
            "entry_events": per_corner, "labels": {l: sum(e.label == l for e in ev) for l in ("cross1", "cross2", "none")},
            "skipped": skipped}


if __name__ == "__main__":  # pragma: no cover
    import sys

    from scenarios.spec import load_spec

    print(json.dumps(scene_summary(simulate(load_spec(sys.argv[1]), Path(sys.argv[2]))), indent=2))

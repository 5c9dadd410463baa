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

from scenarios.spec import ScenarioSpec
from tasnsc.scene import Scene, atomic_replace_dir, check_output_dir, save_scene, staging_prefix, sweep_stale

from . import sumo as S
from .network import Network, build

DT = 0.1
CUE_DISTANCE_M = 15.0  # walkers show their intent over the last metres before the junction

_running = False  # libsumo holds one simulation per process
_owner = None  # weak reference to the environment holding it, if one does


class SumoBusyError(RuntimeError):
    """libsumo's one simulation of this process is held by an environment that is still open."""


def claim_sumo(owner) -> None:
    """Reserve the process's simulation for ``owner`` (an environment) until :func:`release_sumo`.

    A second owner is refused while the first is alive and has not released it."""
    import weakref

    global _owner
    held = _owner() if _owner is not None else None
    if held is not None and held is not owner:
        raise SumoBusyError(
            f"libsumo runs one simulation per process and another {type(held).__name__} in this process holds it "
            "(reset, not closed); close that one first, or run several environments each in its own process: "
            "gymnasium.vector.AsyncVectorEnv([lambda: gymnasium.make('tasnsc/PedestrianCrossing-v0'), ...])")
    _owner = weakref.ref(owner)


def release_sumo(owner) -> None:
    global _owner
    if _owner is not None and _owner() in (owner, None):
        _owner = None


def start_sumo(args: list[str], owner=None):
    """Start (or restart with ``load``) the process's libsumo simulation; refused while an environment
    other than ``owner`` holds it (see :func:`claim_sumo`)."""
    global _running
    held = _owner() if _owner is not None else None
    if held is not None and held is not owner:
        claim_sumo(owner)  # raises SumoBusyError with the explanation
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
    id: str
    depart: float
    arm: int
    route: str
    speed: float
    lateral: float
    violator: bool
    depart_pos: float
    first: str  # first manoeuvre at the corner: "turn" (over arm k), "straight" (over arm k+1), "stay"


def draw_walkers(spec: ScenarioSpec, rng: np.random.Generator) -> list[Walker]:
    d = spec.demand
    rate = d.peds_per_hour / 3600.0
    names = list(d.route_mix)
    probs = np.array([d.route_mix[k] for k in names], float)
    half = max(0.0, spec.sidewalk_width / 2 - 0.35)
    # intent cue, lateral: those who will turn onto the crossing of their own road keep to the
    # kerb, those who go straight over the next road walk in the middle, those who walk on keep to
    # the buildings. (SUMO 1.28's striping model ignores departPosLat, measured: every walker
    # takes the same stripe, so on SUMO the cue that shows is the speed one, see _cue_schedule.)
    bias = {"turn": 0.8, "straight": 0.0, "stay": -0.8}
    out, t, k = [], 0.0, 0
    while True:
        t += rng.exponential(1.0 / rate)
        if t >= spec.duration_s:
            return out
        route = names[rng.choice(len(names), p=probs / probs.sum())]
        if route == "cross_one":
            first = "turn" if rng.random() < 0.5 else "straight"
        else:
            first = {"cross_both": "straight"}.get(route, "stay")
        speed = float(np.clip(rng.normal(d.speed_mean, d.speed_sd), d.speed_min, d.speed_max))
        lat = d.intent_cue * bias[first] * half + (1 - d.intent_cue) * rng.uniform(-half, half)
        out.append(Walker(f"p{k:05d}", round(t, 1), int(rng.integers(4)), route, round(speed, 3),
                          round(float(np.clip(lat, -half, half)), 3), bool(rng.random() < d.violators),
                          round(float(rng.uniform(1.0, 8.0)), 2), first))
        k += 1


def _walk_stages(w: Walker, spec: ScenarioSpec) -> list[dict]:
    """Walking stages (edges, arrivalPos) for a walker arriving at corner ``arm`` along ``in{arm}``."""
    k, L = w.arm, spec.arm_length - 5.0
    far = f"{L - 5.0:.1f}"
    if w.route == "continue":
        return [{"edges": f"in{k} out{(k + 1) % 4}", "arrivalPos": far}]
    if w.route == "cross_one":
        if w.first == "straight":  # over arm k+1, then along arm k+2
            return [{"edges": f"in{k} out{(k + 2) % 4}", "arrivalPos": far}]
        return [{"edges": f"in{k} in{(k - 1) % 4}", "arrivalPos": "5.0"}]  # over arm k, away along arm k-1
    if w.route == "cross_both":  # over arm k+1, then over arm k+2, then along arm k+3
        return [{"edges": f"in{k} out{(k + 2) % 4}", "arrivalPos": "1.0"},
                {"edges": f"out{(k + 2) % 4} out{(k + 3) % 4}", "arrivalPos": far}]
    # turn back: up to the corner, then back along the same sidewalk
    return [{"edges": f"in{k}", "arrivalPos": f"{L - 2.0:.1f}"}, {"edges": f"in{k}", "arrivalPos": "6.0"}]


def write_routes(spec: ScenarioSpec, walkers: list[Walker], path: Path, rng: np.random.Generator) -> None:
    root = ET.Element("routes")
    ET.SubElement(root, "vType", id="ped", vClass="pedestrian")
    ET.SubElement(root, "vType", id="ped_violator", vClass="pedestrian", jmDriveAfterRedTime="600")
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
        p = ET.SubElement(root, "person", id=w.id, depart=f"{w.depart:.1f}",
                          type="ped_violator" if w.violator else "ped",
                          departPos=f"{w.depart_pos:.2f}", departPosLat=f"{w.lateral:.3f}")
        for st in _walk_stages(w, spec):
            ET.SubElement(p, "walk", speed=f"{w.speed:.3f}", **st)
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


def sumo_args(net_file: Path, routes: Path, seed: int, extra=()) -> list[str]:
    return [S.binary("sumo"), "-n", str(net_file), "-r", str(routes), "--step-length", f"{DT}",
            "--seed", str(seed), "--no-step-log", "true", "--no-warnings", "true",
            "--pedestrian.striping.stripe-width", "0.35", "--pedestrian.striping.dawdling", "0.2",
            "--collision.check-junctions", "true", "--collision.action", "warn",
            "--time-to-teleport", "-1", "--ignore-route-errors", "true", *extra]


def run(spec: ScenarioSpec, folder: Path, *, progress: bool = True):
    """Simulate ``spec`` with its network and routes in ``folder``; returns (Network, tracks, signals)."""
    import time

    t_start = time.perf_counter()
    rng = np.random.default_rng(spec.seed)
    net = build(spec, folder / "net")
    walkers = draw_walkers(spec, rng)
    routes = folder / "routes.rou.xml"
    write_routes(spec, walkers, routes, rng)
    ls = start_sumo(sumo_args(net.net_file, routes, spec.seed))
    try:
        ctrl = SignalController(spec, ls, net)
        n_steps = int(round(spec.duration_s / DT))
        t_loop = time.perf_counter()
        rec_ids, rec_pos, rec_t = [], [], []
        get_ids, get_pos = ls.person.getIDList, ls.person.getPosition
        sig_rows = []
        cue_at = _cue_schedule(spec, walkers, ls)
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=int(spec.duration_s), unit="sim s", desc=f"simulate {spec.name}", leave=False)
        for step in range(n_steps):
            t = round(step * DT, 1)
            changed = ctrl.apply(t)
            if changed:
                sig_rows += [(t, sid, st) for sid, st in sorted(changed.items())]
            ls.simulationStep()
            t_now = round((step + 1) * DT, 1)
            while cue_at and cue_at[-1][0] <= t_now:  # intent cue: slow down before the junction
                _, pid, speed = cue_at.pop()
                try:
                    ls.person.setSpeed(pid, speed)
                except Exception:  # noqa: BLE001 - already arrived
                    pass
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
    tracks = _to_tracks(rec_ids, rec_pos, rec_t)
    tracks = _tracking_noise(tracks, spec, np.random.default_rng(spec.seed + 1))
    counts = tracks.groupby("track_id")["t"].transform("size")
    tracks = tracks[counts >= 2].reset_index(drop=True)
    signals = pd.DataFrame(sig_rows, columns=["t", "signal", "state"])
    run.last_timing = {"loop_s": t_loop, "total_s": time.perf_counter() - t_start}
    return net, tracks, signals, walkers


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


def _cue_schedule(spec: ScenarioSpec, walkers: list[Walker], ls) -> list[tuple[float, str, float]]:
    """When each walker starts to slow down (``CUE_DISTANCE_M`` before the junction) and to what
    speed, by its first move at the corner: turning onto its own road's crossing slows most,
    going straight over the next road less, walking on not at all, turning back a lot; scaled by
    ``intent_cue``. Sorted for popping from the end."""
    cue = spec.demand.intent_cue
    if cue <= 0:
        return []
    length = {k: ls.lane.getLength(f"in{k}_0") for k in range(4)}
    out = []
    for w in walkers:
        slow = 0.45 if w.route == "turn_back" else {"turn": 0.35, "straight": 0.15, "stay": 0.0}[w.first]
        if slow == 0.0:
            continue
        when = w.depart + max(0.0, length[w.arm] - CUE_DISTANCE_M - w.depart_pos) / w.speed
        out.append((round(when, 1), w.id, w.speed * (1 - slow * cue)))
    return sorted(out, reverse=True)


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


def simulate(spec: ScenarioSpec, out: Path, *, progress: bool = True, force: bool = False,
             meta: dict | None = None) -> Path:
    """Simulate ``spec`` and write the scene folder ``out`` atomically (nothing half-written).

    An existing ``out`` is replaced only if tasnsc wrote it, or with ``force``. ``meta`` is added
    to ``scene.json``. A run that records no walker is an error (nothing is written)."""
    spec.validate()
    S.binary("sumo"), S.binary("netconvert")  # fail early, with the install hint
    out = check_output_dir(Path(out), force=force)  # before the simulation, not after it
    out.parent.mkdir(parents=True, exist_ok=True)
    sweep_stale(out)  # work folders of killed runs
    work = Path(tempfile.mkdtemp(prefix=staging_prefix(out, "work"), dir=out.parent))
    try:
        net, tracks, signals, walkers = run(spec, work, progress=progress)
        if len(tracks) == 0:
            raise ValueError(f"scenario {spec.name!r}: no walker was recorded in {spec.duration_s:g} s "
                             f"({len(walkers)} planned at demand.peds_per_hour = {spec.demand.peds_per_hour:g}); "
                             f"raise the demand or the duration (nothing was written to {out})")
        meta = {**(meta or {}), "spec": spec.to_dict(), "seed": spec.seed, "sumo_version": S.version(),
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

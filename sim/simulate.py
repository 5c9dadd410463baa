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
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.ndimage import uniform_filter1d

from scenarios.spec import Pedestrians, ScenarioSpec
from tasnsc.scene import Scene, atomic_replace_dir, check_output_dir, save_scene, staging_prefix, sweep_stale

from . import sumo as S
from .demand import Walker, draw_walkers, write_routes  # noqa: F401  (the env uses them from here)
from .network import Network, build

DT = 0.1

_running = False  # libsumo holds one simulation per process
_owner = None  # weak reference to the environment holding it, if one does


class SimulationError(RuntimeError):
    """SUMO (or its pedestrian model) failed on a scenario; the message names the model and geometry."""


def _where(spec: ScenarioSpec) -> str:
    h = ", ".join(f"{x:g}" for x in spec.headings())
    p = spec.pedestrians
    sub = f" ({p.jupedsim_model}, step {p.step_s:g} s)" if p.model == "jupedsim" else ""
    return f"scenario {spec.name!r} (arms at {h} deg) with pedestrians.model = {p.model!r}{sub}"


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

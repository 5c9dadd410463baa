"""Recording: a scenario spec -> a scene folder in the common format.

A :class:`~sim.world.World` draws the walkers and vehicles from the spec's seed and steps SUMO
(one :class:`~sim.session.SumoSession`) at 0.1 s under the fixed-time signal plan; every
person's position and every crosswalk's pedestrian signal state are recorded, then tracking
noise is added. Same spec and seed -> byte-identical tracks file. The scene folder is written
under a temporary name and renamed when complete.
"""

from __future__ import annotations

import json
import shutil
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.ndimage import uniform_filter1d

from scenarios.spec import ScenarioSpec
from tasnsc.data.files import staging_prefix, sweep_stale
from tasnsc.data.io import atomic_replace_dir, check_output_dir, save_scene
from tasnsc.data.manoeuvres import MANOEUVRES
from tasnsc.data.scene import Scene

from . import sumo as S
from .demand import Walker
from .network import Network, build
from .session import SumoBusyError, SumoSession
from .world import DT, SimulationError, World, where

__all__ = ["DT", "RunTiming", "Recording", "SimulationError", "SumoBusyError", "run", "simulate", "scene_summary"]


@dataclass(frozen=True)
class RunTiming:
    """Wall time (s) of one recorded run: the step-and-record loop, and end to end."""

    loop_s: float
    total_s: float


@dataclass
class Recording:
    """What :func:`run` returns: the network, the tracks ``(track_id, t, x, y)``, the signal changes
    ``(t, signal, state)``, the planned walkers and the run's :class:`RunTiming`."""

    net: Network
    tracks: pd.DataFrame
    signals: pd.DataFrame
    walkers: list[Walker]
    timing: RunTiming


def run(spec: ScenarioSpec, folder: Path, *, progress: bool = True, max_wall_s: float | None = None) -> Recording:
    """Simulate ``spec`` with its network and routes in ``folder``."""
    t_start = time.perf_counter()
    net = build(spec, folder / "net")
    world = World(spec, net, folder, record=True)
    error_log = folder / "sumo-errors.log"
    session = SumoSession(world.sumo_args(extra=("--error-log", str(error_log))), holder="scene recording")
    try:
        session.start()
    except SumoBusyError:
        raise
    except Exception as e:  # noqa: BLE001 - libsumo raises its own types; say which model and geometry
        raise SimulationError(f"SUMO could not start {where(spec)}: {e}") from None
    with session:
        world.attach(session)
        n_steps = int(round(spec.duration_s / DT))
        t_loop = time.perf_counter()
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=int(spec.duration_s), unit="sim s", desc=f"simulate {spec.name}", leave=False)
        wall_limit = max_wall_s if max_wall_s is not None else max(120.0, 2.0 * spec.duration_s)
        try:
            for step in range(n_steps):
                world.step()
                if step % 100 == 99:
                    if time.perf_counter() - t_loop > wall_limit:
                        raise SimulationError(f"{where(spec)}: {world.t:g} of {spec.duration_s:g} simulated s took "
                                              f"more than {wall_limit:g} wall s; stopped "
                                              "(a pedestrian model that stalls?)")
                    if bar is not None:
                        bar.update(10)
        finally:
            if bar is not None:
                bar.close()
        t_loop = time.perf_counter() - t_loop
    _check_error_log(spec, error_log)
    tracks = _to_tracks(*world.recorded())
    _check_walkers_moved(spec, world.walkers, tracks)
    tracks = _tracking_noise(tracks, spec, np.random.default_rng(spec.seed + 1))
    counts = tracks.groupby("track_id")["t"].transform("size")
    tracks = tracks[counts >= 2].reset_index(drop=True)
    signals = pd.DataFrame(world.signal_rows, columns=["t", "signal", "state"])
    return Recording(net, tracks, signals, world.walkers, RunTiming(t_loop, time.perf_counter() - t_start))


def _check_error_log(spec: ScenarioSpec, path: Path) -> None:
    """SUMO prints the pedestrian model's errors (JuPedSim: "Point ... is outside of accessible area",
    agents it could not add) and carries on; a scene recorded through them is not what the spec says."""
    if not path.exists():
        return
    errors = [ln.strip() for ln in path.read_text(errors="replace").splitlines() if ln.startswith("Error")]
    if errors:
        raise SimulationError(f"{where(spec)}: SUMO reported {len(errors)} error(s) during the run, the first: "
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
        raise SimulationError(f"{where(spec)}: only {moved} of the {len(due)} walkers due in the first "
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
        rec = run(spec, work, progress=progress)
        net, tracks, signals, walkers = rec.net, rec.tracks, rec.signals, rec.walkers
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
            "entry_events": per_corner, "labels": {lab: sum(e.label == lab for e in ev) for lab in MANOEUVRES},
            "skipped": skipped}


if __name__ == "__main__":  # pragma: no cover
    import sys

    from scenarios.spec import load_spec

    print(json.dumps(scene_summary(simulate(load_spec(sys.argv[1]), Path(sys.argv[2]))), indent=2))

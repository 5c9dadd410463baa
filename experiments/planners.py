"""Planner-in-the-loop study: scripted planners driving the ego in ``tasnsc/PedestrianCrossing-v0``.

- ``ignore``: drive to the cruise speed whatever the walkers do;
- ``brake-cv``: brake while a constant-velocity prediction conflicts with the ego's path;
- ``brake-tasnsc``: the same with TASNSC predictions;
- ``creep-cv`` / ``creep-tasnsc``: brake for a conflict too, but drive at the fastest of the cruise
  and a creeping speed whose extrapolated path is conflict-free (so it creeps forward once the
  predicted conflict at a crawl clears), and never park on its own crosswalk: there only a walker
  in the lane it sweeps next stops it.

A conflict is a walker within ``conflict_m`` of the ego's next 2 s of travel now, or a predicted
walker position (paths with weight >= ``min_weight``) within ``conflict_m`` of where the ego will
be at the same time, the ego extrapolated along its heading at its current speed (the creeping
planners: at the speed they consider). Planners are called with the observation and the step's
``info``; they answer with the env's normalised action (``sim.env_layout.accel_to_action``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from .io import write_json_atomic, write_text_atomic

CRUISE = 9.0  # m/s
CREEP = 2.0  # m/s, the creeping planners' crawl
BRAKE_MS2 = -5.0  # m/s^2, the braking planners' stop
SPEED_GAIN_S = 1.5  # s, acceleration = (target speed - speed) / this, within -3..2 m/s^2
STOPPED_MS = 0.3  # m/s, an ego this slow on its crosswalk is standing on it
CROSSWALK_AHEAD_M = 4.0  # m ahead of the front bumper: the creeping planners' lane on their crosswalk
CROSSWALK_BEHIND_M = 0.5  # m behind the front bumper that still counts as in front
CROSSWALK_MARGIN_M = 1.2  # m beside the ego's sides


def _accel(target_ms: float, v: float) -> float:
    return float(np.clip((target_ms - v) / SPEED_GAIN_S, -3.0, 2.0))


class Planner:
    """Cruise, and (``use_predictions``) brake while :meth:`conflict` says so."""

    def __init__(self, env, use_predictions: bool, conflict_m: float = 3.0, min_weight: float = 0.15):
        from sim.env_layout import accel_to_action

        self.layout = env.unwrapped.layout
        self.use, self.conflict_m, self.min_weight = use_predictions, conflict_m, min_weight
        p = self.layout.path_points
        self.times = np.arange(1, p + 1) * (5.0 / p)
        self.action = accel_to_action

    def in_the_way(self, obs: np.ndarray) -> bool:
        """A walker within ``conflict_m`` of the ego's next 2 s of travel (at least 3 m) now."""
        o = self.layout.unpack(obs)
        v, heading = float(o["ego"][2]), o["ego"][3:5]
        ahead = heading[None, :] * np.linspace(0.0, max(v * 2.0, 3.0), 6)[:, None]  # relative to the ego
        rel = o["rel"][o["mask"] > 0.5]
        return bool(len(rel) and (np.linalg.norm(ahead[None] - rel[:, None], axis=2) < self.conflict_m).any())

    def predicted_conflict(self, obs: np.ndarray, speed: float | None = None) -> bool:
        """A predicted walker position near where the ego will be, driving at ``speed`` (default: its own)."""
        o = self.layout.unpack(obs)
        v = float(o["ego"][2]) if speed is None else speed
        ego_future = o["ego"][3:5][None, :] * (v * self.times)[:, None]  # (p, 2), relative to the ego
        on = o["mask"] > 0.5
        paths, w = o["paths"][on], o["weights"][on]  # (n, k, p, 2), (n, k)
        near = (np.linalg.norm(paths - ego_future, axis=-1) < self.conflict_m).any(axis=-1)  # (n, k)
        return bool((near & (w >= self.min_weight)).any())

    def conflict(self, obs: np.ndarray) -> bool:
        return self.in_the_way(obs) or self.predicted_conflict(obs)

    def __call__(self, obs: np.ndarray, info: dict | None = None) -> np.ndarray:
        v = float(obs[2])
        if self.use and self.conflict(obs):
            return self.action(BRAKE_MS2)
        return self.action(_accel(CRUISE, v))


class CreepPlanner(Planner):
    """Stops for a walker in the way; otherwise drives at the fastest of ``CRUISE`` and ``creep_ms``
    whose predicted future is conflict-free, and stops only if neither is, except on its own
    crosswalk (``info["on_crosswalk"]``), where it creeps on to clear it rather than stand there:
    there a walker is in the way only inside the lane the ego sweeps next (``CROSSWALK_AHEAD_M``
    ahead of the front bumper, ``CROSSWALK_MARGIN_M`` beside the ego), not anywhere within
    ``conflict_m``, or walkers passing around the standing ego would hold it there."""

    def __init__(self, env, use_predictions: bool = True, creep_ms: float = CREEP, **kw):
        super().__init__(env, use_predictions, **kw)
        self.creep_ms = creep_ms

    def in_the_way(self, obs: np.ndarray, info: dict | None = None) -> bool:
        if info is None or not info.get("on_crosswalk"):
            return super().in_the_way(obs)
        from sim.ego import EGO_WIDTH

        o = self.layout.unpack(obs)
        heading = o["ego"][3:5]
        rel = o["rel"][o["mask"] > 0.5]
        lon, lat = rel @ heading, rel @ np.array([-heading[1], heading[0]])
        return bool(((lon > -CROSSWALK_BEHIND_M) & (lon < CROSSWALK_AHEAD_M)
                     & (np.abs(lat) < EGO_WIDTH / 2 + CROSSWALK_MARGIN_M)).any())

    def __call__(self, obs: np.ndarray, info: dict | None = None) -> np.ndarray:
        v = float(obs[2])
        if self.in_the_way(obs, info):
            return self.action(BRAKE_MS2)
        if not self.use:
            return self.action(_accel(CRUISE, v))
        for target in (CRUISE, self.creep_ms):
            if not self.predicted_conflict(obs, speed=max(target, 0.1)):
                return self.action(_accel(target, v))
        if info is not None and info.get("on_crosswalk"):
            return self.action(_accel(self.creep_ms, v))
        return self.action(BRAKE_MS2 if v > self.creep_ms else _accel(0.0, v))


#: the study's planners: name -> (predictor: None, "cv" or "tasnsc" for the study's model; planner class;
#: uses predictions)
PLANNERS = {"ignore": (None, Planner, False), "brake-cv": ("cv", Planner, True),
            "brake-tasnsc": ("tasnsc", Planner, True), "creep-cv": ("cv", CreepPlanner, True),
            "creep-tasnsc": ("tasnsc", CreepPlanner, True)}


def run_episode(env, planner: Planner, seed: int, near_miss_m: float = 1.5) -> dict:
    """One seeded episode; the row of ``episodes.csv`` (times in s, distances in m). ``planner`` is
    called as ``planner(obs, info)``, or ``planner(obs)`` if it takes one argument."""
    import inspect

    from sim.world import DT

    if len(inspect.signature(planner).parameters) < 2:
        act = planner
        planner = lambda obs, info: act(obs)  # noqa: E731
    obs, info = env.reset(seed=seed)
    min_d, lat, steps, ret = float("inf"), [], 0, 0.0
    ades = []
    on_crosswalk = stood_on_crosswalk = 0
    while True:
        obs, r, term, trunc, info = env.step(planner(obs, info))
        steps += 1
        ret += r
        min_d = min(min_d, info["min_distance_m"])
        lat.append(info.get("prediction_latency_s", 0.0))
        if info["prediction_ade_m"] is not None:
            ades.append(info["prediction_ade_m"])
        if info.get("on_crosswalk"):
            on_crosswalk += 1
            stood_on_crosswalk += bool(obs[2] < STOPPED_MS)
        if term or trunc:
            break
    return {"seed": seed, "collision": info["collisions"] > 0, "contacts_while_stopped": info["contacts_while_stopped"],
            "near_miss": min_d < near_miss_m, "min_distance_m": min_d,
            "cleared": info["cleared"], "time_to_clear_s": steps * DT if info["cleared"] else float("nan"),
            "time_on_crosswalk_s": on_crosswalk * DT, "time_stopped_on_crosswalk_s": stood_on_crosswalk * DT,
            "return": ret, "steps": steps, "median_prediction_latency_ms": 1e3 * float(np.median(lat)),
            "prediction_ade_m": float(np.mean(ades)) if ades else float("nan")}


def train_default_model(out: Path, scenario: str = "orthogonal", duration_s: float = 900.0) -> Path:
    """A TASNSC model trained on a simulated run of ``scenario`` (cached in ``out``)."""
    from experiments.runner import run_tasks
    from experiments.tasks import Task
    from scenarios.spec import load_spec

    scene = out / "train-scene"
    model = out / "tasnsc.npz"
    spec = load_spec(scenario).with_overrides(duration_s=duration_s, seed=777)
    run_tasks([Task("simulate", str(scene), {"spec": spec.to_dict()}),
               Task("train", str(model), {"model": "tasnsc", "scenes": [str(scene)], "split": "all"}, (str(scene),))],
              workers=1, progress=False)
    return model


def planner_study(out: Path, *, episodes: int = 30, model: Path | None = None, scenario: str = "orthogonal",
                  time_limit_s: float = 40.0, progress: bool = True, env_kwargs: dict | None = None,
                  models=()) -> pd.DataFrame:
    """Scripted planners over seeded episodes: every planner of :data:`PLANNERS` (ignore walkers,
    brake on CV / TASNSC conflicts, creep on CV / TASNSC conflicts), and one braking planner per
    extra model in ``models`` (built-in names or
    plugins, ``module.path:Class``), each fitted here on the same simulated training run."""
    import time

    import gymnasium as gym

    import sim  # noqa: F401  (registers the environment)

    from .study import sumo_version, timing, versions

    t0 = time.time()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    model = Path(model) if model else train_default_model(out, scenario)
    predictors = {None: None, "cv": "cv", "tasnsc": str(model)}
    setups = {name: (predictors[pred], cls, use) for name, (pred, cls, use) in PLANNERS.items()}
    if models:
        from experiments.models import make_model
        from tasnsc import load_scene

        scene = out / "train-scene"
        if not scene.exists():
            train_default_model(out, scenario)
        train = [load_scene(scene)]
        from tasnsc.evaluation.gate import guarded_call

        for m in models:
            extra = make_model(m, 0)
            setups[f"brake-{m}"] = (guarded_call(extra, "fit", extra.fit, train), Planner, True)
    rows = []
    for name, (pred, cls, use) in setups.items():
        env = gym.make("tasnsc/PedestrianCrossing-v0", scenario=scenario, predictor=pred, time_limit_s=time_limit_s,
                       **(env_kwargs or {}))
        planner = cls(env, use)
        it = range(episodes)
        if progress:
            from tqdm import tqdm

            it = tqdm(it, desc=name, unit="episode", leave=False)
        try:
            for s in it:
                rows.append({"planner": name, **run_episode(env, planner, seed=s)})
        finally:
            env.close()
    df = pd.DataFrame(rows)
    df["stopped_contact"] = df["contacts_while_stopped"] > 0
    write_text_atomic(out / "episodes.csv", df.to_csv(index=False))
    df["stood_on_crosswalk"] = df["time_stopped_on_crosswalk_s"] >= 1.0
    summary = df.groupby("planner", sort=False).agg(
        episodes=("seed", "size"), collisions=("collision", "sum"), contacts=("stopped_contact", "sum"),
        near_misses=("near_miss", "sum"),
        min_distance_m=("min_distance_m", "median"), cleared=("cleared", "sum"),
        time_to_clear_s=("time_to_clear_s", "median"), time_on_crosswalk_s=("time_on_crosswalk_s", "mean"),
        stood_on_crosswalk=("stood_on_crosswalk", "sum"), prediction_ms=("median_prediction_latency_ms", "median"),
        prediction_ade_m=("prediction_ade_m", "mean")).reset_index()
    write_text_atomic(out / "planners.csv", summary.to_csv(index=False))
    lines = ["| planner | episodes | collisions (ego moving) | walkers touched the stopped ego "
             "| near misses (< 1.5 m) | median min distance m | cleared | median time to clear s "
             "| mean time on crosswalk s | stood >= 1 s on crosswalk | prediction ms | prediction ADE m |",
             "|" + "---|" * 12]
    def cell(v: float, digits: int) -> str:  # no value (no predictions, nobody cleared): a dash, not "nan"
        return "–" if not np.isfinite(v) else f"{v:.{digits}f}"

    for r in summary.itertuples():
        lines.append(f"| {r.planner} | {r.episodes} | {r.collisions} | {r.contacts} | {r.near_misses} "
                     f"| {cell(r.min_distance_m, 2)} | {r.cleared} | {cell(r.time_to_clear_s, 1)} "
                     f"| {cell(r.time_on_crosswalk_s, 1)} | {r.stood_on_crosswalk} "
                     f"| {cell(r.prediction_ms, 2)} | {cell(r.prediction_ade_m, 2)} |")
    write_text_atomic(out / "planners.md", "\n".join(lines) + "\n")
    _plot(df, out / "planners.png")
    write_json_atomic(out / "config.json", {"episodes": episodes, "planners": list(setups), "model": str(model),
                                            "models": list(models),
                                            "scenario": scenario,
                                            "time_limit_s": time_limit_s, "env_kwargs": env_kwargs or {},
                                            "versions": versions(), "sumo": sumo_version(), **timing(t0)})
    from .report import write_report

    write_report(out, "planner-study")
    return summary


def planner_model(name: str) -> str | None:
    """The model whose predictions planner ``name`` uses (``brake-knn``: ``knn``); None for ``ignore``."""
    return PLANNERS[name][0] if name in PLANNERS else name.partition("-")[2] or None


def planner_colour(name: str) -> str:
    """A planner's colour: that of the model whose predictions it uses (:mod:`experiments.palette`)."""
    from experiments.palette import NO_MODEL, model_colour

    model = planner_model(name)
    return model_colour(model) if model else NO_MODEL


def _plot(df: pd.DataFrame, path: Path) -> None:
    """Collisions and near misses (side by side), the closest approach and the time to clear, per
    planner; a planner's colour is that of the model whose predictions it uses."""
    from matplotlib.patches import Patch
    from matplotlib.ticker import MaxNLocator

    from experiments.plots import _mpl, figure, save_figure

    plt = _mpl()
    names = list(dict.fromkeys(df["planner"]))
    fig, axes = figure(1, 3, figsize=(max(12.0, 2.4 * len(names) + 3), 4.4))
    g = df.groupby("planner", sort=False)
    cols = [planner_colour(n) for n in names]
    x = np.arange(len(names))
    axes[0].bar(x - 0.2, [g.get_group(n)["collision"].sum() for n in names], 0.4, color=cols, edgecolor="k", lw=0.5)
    axes[0].bar(x + 0.2, [g.get_group(n)["near_miss"].sum() for n in names], 0.4, color=cols, alpha=0.45,
                hatch="///", edgecolor="k", lw=0.5)
    axes[0].set_ylabel("episodes")
    axes[0].yaxis.set_major_locator(MaxNLocator(integer=True))
    axes[0].set_title("collisions (solid), near misses (hatched)", fontsize=9)
    for ax, key, clip, lab, title in ((axes[1], "min_distance_m", 15, "min distance to a walker (m, at most 15)",
                                        "closest approach"),
                                       (axes[2], "time_to_clear_s", None, "time to clear (s)", "time to clear")):
        box = ax.boxplot([g.get_group(n)[key].clip(upper=clip).dropna() for n in names], positions=x,
                         patch_artist=True, widths=0.6, medianprops={"color": "k"})
        for patch, c in zip(box["boxes"], cols):
            patch.set_facecolor(c)
            patch.set_alpha(0.8)
        ax.set_ylabel(lab)
        ax.set_title(title, fontsize=9)
    # "brake\ncv": two short lines (a plugin by its class name), so that the labels fit side by side
    ticks = [f"{n.partition('-')[0]}\n{n.partition('-')[2].rpartition(':')[2]}" if planner_model(n) else n
             for n in names]
    for ax in axes:
        ax.set_xticks(x, ticks, fontsize=8)
        ax.set_xlabel("planner")
        ax.tick_params(axis="y", labelsize=8)
        ax.grid(axis="y", alpha=0.3)
    from experiments.palette import NO_MODEL, model_colour

    models = dict.fromkeys(planner_model(n) for n in names)
    handles = [Patch(color=model_colour(m) if m else NO_MODEL, label=f"{m} predictions" if m else "no predictions")
               for m in models]
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), fontsize=8, frameon=False)
    fig.suptitle(f"Planner-in-the-loop: {g.size().iloc[0]} seeded episodes per planner")
    save_figure(fig, path)
    plt.close(fig)

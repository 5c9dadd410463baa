"""Planner-in-the-loop study: scripted planners driving the ego in ``tasnsc/PedestrianCrossing-v0``.

- ``ignore``: drive to the cruise speed whatever the walkers do;
- ``brake-cv``: brake while a constant-velocity prediction conflicts with the ego's path;
- ``brake-tasnsc``: the same with TASNSC predictions.

A conflict is a walker within ``conflict_m`` of the ego's next 2 s of travel now, or a predicted
walker position (paths with weight >= ``min_weight``) within ``conflict_m`` of where the ego will
be at the same time, the ego extrapolated along its heading at its current speed.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from .io import write_json_atomic, write_text_atomic

CRUISE = 9.0


class Planner:
    def __init__(self, env, use_predictions: bool, conflict_m: float = 3.0, min_weight: float = 0.15):
        base = env.unwrapped
        self.n, self.k, self.p = base.max_peds, base.n_paths, base.path_points
        self.per = 5 + self.k * self.p * 2 + self.k
        self.use, self.conflict_m, self.min_weight = use_predictions, conflict_m, min_weight
        self.times = np.arange(1, self.p + 1) * (5.0 / self.p)

    def conflict(self, obs: np.ndarray) -> bool:
        v, heading = obs[2], obs[3:5]
        ego_future = heading[None, :] * (v * self.times)[:, None]  # (p, 2), relative to the ego
        ahead = heading[None, :] * np.linspace(0.0, max(v * 2.0, 3.0), 6)[:, None]  # the next 2 s, >= 3 m
        for i in range(self.n):
            b = 6 + i * self.per
            if obs[b] < 0.5:
                continue
            if (np.linalg.norm(ahead - obs[b + 1:b + 3], axis=1) < self.conflict_m).any():
                return True  # someone is in the way now
            paths = obs[b + 5:b + 5 + self.k * self.p * 2].reshape(self.k, self.p, 2)
            w = obs[b + 5 + self.k * self.p * 2:b + self.per]
            for path, wt in zip(paths, w):
                if wt >= self.min_weight and (np.linalg.norm(path - ego_future, axis=1) < self.conflict_m).any():
                    return True
        return False

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        v = float(obs[2])
        if self.use and self.conflict(obs):
            return np.array([-5.0], np.float32)
        return np.array([np.clip((CRUISE - v) / 1.5, -3.0, 2.0)], np.float32)


def run_episode(env, planner: Planner, seed: int, near_miss_m: float = 1.5) -> dict:
    obs, info = env.reset(seed=seed)
    min_d, lat, steps, ret = float("inf"), [], 0, 0.0
    ades = []
    while True:
        obs, r, term, trunc, info = env.step(planner(obs))
        steps += 1
        ret += r
        min_d = min(min_d, info["min_distance_m"])
        lat.append(info.get("prediction_latency_s", 0.0))
        if info["prediction_ade_m"] is not None:
            ades.append(info["prediction_ade_m"])
        if term or trunc:
            break
    return {"seed": seed, "collision": info["collisions"] > 0, "contacts_while_stopped": info["contacts_while_stopped"],
            "near_miss": min_d < near_miss_m, "min_distance_m": min_d,
            "cleared": info["cleared"], "time_to_clear_s": steps * 0.1 if info["cleared"] else float("nan"),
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
    """Scripted planners over seeded episodes: ignore walkers, brake on CV conflicts, brake on
    TASNSC conflicts, and one braking planner per extra model in ``models`` (built-in names or
    plugins, ``module.path:Class``), each fitted here on the same simulated training run."""
    import gymnasium as gym

    import sim  # noqa: F401  (registers the environment)

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    model = Path(model) if model else train_default_model(out, scenario)
    setups = {"ignore": (None, False), "brake-cv": ("cv", True), "brake-tasnsc": (str(model), True)}
    if models:
        from experiments.models import make_model
        from tasnsc import load_scene

        scene = out / "train-scene"
        if not scene.exists():
            train_default_model(out, scenario)
        train = [load_scene(scene)]
        for m in models:
            setups[f"brake-{m}"] = (make_model(m, 0).fit(train), True)
    rows = []
    for name, (pred, use) in setups.items():
        env = gym.make("tasnsc/PedestrianCrossing-v0", scenario=scenario, predictor=pred, time_limit_s=time_limit_s,
                       **(env_kwargs or {}))
        planner = Planner(env, use)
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
    summary = df.groupby("planner", sort=False).agg(
        episodes=("seed", "size"), collisions=("collision", "sum"), contacts=("stopped_contact", "sum"),
        near_misses=("near_miss", "sum"),
        min_distance_m=("min_distance_m", "median"), cleared=("cleared", "sum"),
        time_to_clear_s=("time_to_clear_s", "median"), prediction_ms=("median_prediction_latency_ms", "median"),
        prediction_ade_m=("prediction_ade_m", "mean")).reset_index()
    write_text_atomic(out / "planners.csv", summary.to_csv(index=False))
    lines = ["| planner | episodes | collisions (ego moving) | walkers touched the stopped ego "
             "| near misses (< 1.5 m) | "
             "median min distance m | cleared | median time to clear s | prediction ms | prediction ADE m |",
             "|" + "---|" * 10]
    for r in summary.itertuples():
        lines.append(f"| {r.planner} | {r.episodes} | {r.collisions} | {r.contacts} | {r.near_misses} "
                     f"| {r.min_distance_m:.2f} | "
                     f"{r.cleared} | {r.time_to_clear_s:.1f} | {r.prediction_ms:.2f} | {r.prediction_ade_m:.2f} |")
    write_text_atomic(out / "planners.md", "\n".join(lines) + "\n")
    _plot(df, out / "planners.png")
    write_json_atomic(out / "config.json", {"episodes": episodes, "model": str(model), "models": list(models),
                                            "scenario": scenario,
                                            "time_limit_s": time_limit_s, "env_kwargs": env_kwargs or {}})
    return summary


def _plot(df: pd.DataFrame, path: Path) -> None:
    from experiments.plots import _mpl, save_figure

    plt = _mpl()
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.5))
    names = list(dict.fromkeys(df["planner"]))
    g = df.groupby("planner", sort=False)
    axes[0].bar(names, [g.get_group(n)["collision"].sum() for n in names], color="#d62728", label="collisions")
    axes[0].bar(names, [g.get_group(n)["near_miss"].sum() for n in names], color="#f2c14e", alpha=0.6,
                label="near misses")
    axes[0].legend(fontsize=8)
    axes[0].set_ylabel("episodes")
    axes[1].boxplot([g.get_group(n)["min_distance_m"].clip(upper=15) for n in names], tick_labels=names)
    axes[1].set_ylabel("min distance to a walker (m)")
    axes[2].boxplot([g.get_group(n)["time_to_clear_s"].dropna() for n in names], tick_labels=names)
    axes[2].set_ylabel("time to clear (s)")
    for ax in axes:
        ax.tick_params(labelsize=8)
    fig.suptitle(f"Planner-in-the-loop: {g.size().iloc[0]} seeded episodes per planner")
    save_figure(fig, path)
    plt.close(fig)

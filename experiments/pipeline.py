"""The study pipeline: simulate, train, evaluate same-scene and transfer; tables, sweeps, pictures.

``reproduce`` builds the paper's Table I on the A-like and B-like SUMO scenarios (``paper_a``,
``paper_b``) with constant-velocity rows beside TASNSC and ASNSC. ``sweep`` is the curb-angle
stress test. Both are task graphs (:mod:`experiments.tasks`) run by :mod:`experiments.runner`;
every task writes its own result, so a rerun skips what is finished.
"""

from __future__ import annotations

import json
import platform
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

from scenarios.spec import ScenarioSpec, load_spec

from .io import write_json_atomic as _write_json
from .io import write_text_atomic as _atomic_text
from .models import MODELS, model_label
from .models import saves as plugin_saves
from .runner import run_tasks
from .tasks import Task

#: study models whose transfers are also evaluated calibrated: the constant-velocity weight refitted
#: on the target scene's train split (``tasnsc calibrate``; the test split is never used)
CALIBRATED = ("tasnsc",)
TABLE_COLUMNS = ["algorithm", "accuracy", "mhd", "time_s", "train", "test", "tr", "ade", "fde", "min_ade",
                 "min_fde", "n_samples", "accuracy_ci_lo", "accuracy_ci_hi", "win_accuracy", "win_ade",
                 "win_fde", "win_n", "fallback_share", "win_fallback_share", "top1", "nll_5s", "win_top1",
                 "win_nll_5s", "fixed_heading", "win_fixed_heading"]


def versions() -> dict:
    import importlib.metadata as md

    out = {"python": platform.python_version()}
    for pkg in ("tasnsc", "numpy", "scipy", "scikit-learn", "pandas", "pyarrow", "eclipse-sumo", "libsumo",
                "sumolib", "gymnasium", "matplotlib"):
        try:
            out[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            out[pkg] = None
    return out


def quick_spec(spec: ScenarioSpec, factor: float) -> ScenarioSpec:
    return replace(spec, duration_s=max(120.0, spec.duration_s * factor))


def _safe(name: str) -> str:
    """A model name usable in file names (plugins are ``module.path:Class``)."""
    return name.replace(":", "-").replace("/", "-")


def study_tasks(scenes: dict[str, str], out: Path, models=MODELS, seed: int = 0, split_seed: int = 0,
                pairs=None) -> tuple[list[Task], list[Task], list[dict]]:
    """Train every model on every scene's train split; evaluate on every scene's test split.

    The SUMO studies keep the plain 15% test split (no minimum test size): their scenes are large,
    and the tables stay comparable with earlier runs. A plugin that cannot be saved is trained
    in each evaluation task instead (not cached; its results say ``trained_in_process``)."""
    train, evals, rows = [], [], []
    pairs = pairs or [(a, b) for a in scenes for b in scenes]
    for m in models:
        cached = plugin_saves(m)
        for a in scenes:
            mfile = str(out / "models" / f"{_safe(m)}-{a}-s{seed}.npz")
            if m != "cv" and cached:
                train.append(Task("train", mfile, {"model": m, "scenes": [scenes[a]], "seed": seed,
                                                   "split_seed": split_seed, "min_test": 1}, (scenes[a],)))
        for a, b in pairs:
            if m == "cv" and a != b:
                continue  # nothing to transfer
            mfile = None if m == "cv" or not cached else str(out / "models" / f"{_safe(m)}-{a}-s{seed}.npz")
            res = str(out / "results" / f"{_safe(m)}-{a}-to-{b}-s{seed}.json")
            extra = {} if cached else {"model": m, "train_scene": scenes[a], "seed": seed}
            evals.append(Task("evaluate", res, {"model_file": mfile, "scene": scenes[b], "split": "test",
                                                "split_seed": split_seed, "min_test": 1, **extra},
                              (scenes[b],) + ((mfile,) if mfile else ()) + ((scenes[a],) if extra else ())))
            rows.append({"model": m, "train": a if m != "cv" else "-", "test": b, "result": res})
        if m in CALIBRATED and cached:  # transfers with the CV weight refitted on the target's train split
            for a, b in pairs:
                if a == b:
                    continue
                src = str(out / "models" / f"{_safe(m)}-{a}-s{seed}.npz")
                cal = str(out / "models" / f"{_safe(m)}-{a}-cal-{b}-s{seed}.npz")
                train.append(Task("calibrate", cal, {"model_file": src, "scene": scenes[b], "split": "train",
                                                     "split_seed": split_seed, "min_test": 1, "seed": seed},
                                  (src, scenes[b])))
                res = str(out / "results" / f"{_safe(m)}-{a}-cal-{b}-to-{b}-s{seed}.json")
                evals.append(Task("evaluate", res, {"model_file": cal, "scene": scenes[b], "split": "test",
                                                    "split_seed": split_seed, "min_test": 1}, (scenes[b], cal)))
                rows.append({"model": m, "train": f"{a}, cal. {b}", "test": b, "result": res})
    return train, evals, rows


def table_rows(rows: list[dict]) -> pd.DataFrame:
    out = []
    for r in rows:
        m = json.loads(Path(r["result"]).read_text())
        alg, tr = model_label(r["model"])
        w = m.get("windows", {})
        m = {k: (np.nan if v is None else v) for k, v in m.items()}  # null: an empty sample set
        w = {k: (np.nan if v is None else v) for k, v in w.items()}
        ci = m["accuracy_ci95"] if isinstance(m["accuracy_ci95"], list) else [np.nan, np.nan]
        ci = [np.nan if v is None else v for v in ci]
        out.append({"algorithm": alg, "accuracy": m["accuracy"], "mhd": m["mhd"], "time_s": m["median_predict_s"],
                    "train": r["train"], "test": r["test"], "tr": tr, "ade": m["ade"], "fde": m["fde"],
                    "min_ade": m["min_ade"], "min_fde": m["min_fde"], "n_samples": m["n_samples"],
                    "accuracy_ci_lo": ci[0], "accuracy_ci_hi": ci[1],
                    "win_accuracy": w.get("accuracy"), "win_ade": w.get("ade"), "win_fde": w.get("fde"),
                    "win_n": w.get("n_samples"), "fallback_share": m.get("fallback_share", 0.0),
                    "win_fallback_share": w.get("fallback_share", 0.0), "top1": m.get("top1"),
                    "nll_5s": m.get("nll_5s"), "win_top1": w.get("top1"), "win_nll_5s": w.get("nll_5s"),
                    "fixed_heading": m.get("fixed_heading_accuracy"),
                    "win_fixed_heading": w.get("fixed_heading_accuracy")})
    return pd.DataFrame(out, columns=TABLE_COLUMNS)


def to_markdown(df: pd.DataFrame) -> str:
    """Table I layout plus our columns; per test scene a last row with the best fixed heading."""
    head = ("| algorithm | train | test | tr | acc. % [95% CI] | top-1 % | MHD m | ADE m | FDE m | NLL 5 s | "
            "fallback % | n | windows: acc. % | top-1 % | ADE m | FDE m | NLL 5 s | fallback % | n | time ms |")
    lines = [head, "|" + "|".join(["---"] * 20) + "|"]

    def f(v, fmt, scale=1.0):
        ok = v is not None and not (isinstance(v, float) and not np.isfinite(v))
        return format(scale * v, fmt) if ok else "–"

    for i, (_, r) in enumerate(df.iterrows()):
        ci = "" if not np.isfinite(r.accuracy) else f" [{f(r.accuracy_ci_lo, '.1f')}, {f(r.accuracy_ci_hi, '.1f')}]"
        lines.append(
            f"| {r.algorithm} | {r.train} | {r.test} | {r.tr} | {f(r.accuracy, '.1f')}{ci} | {f(r.top1, '.1f')} | "
            f"{f(r.mhd, '.2f')} | {f(r.ade, '.2f')} | {f(r.fde, '.2f')} | {f(r.nll_5s, '.2f')} | "
            f"{f(r.fallback_share, '.0f', 100)} | {int(r.n_samples)} | {f(r.win_accuracy, '.1f')} | "
            f"{f(r.win_top1, '.1f')} | {f(r.win_ade, '.2f')} | {f(r.win_fde, '.2f')} | {f(r.win_nll_5s, '.2f')} | "
            f"{f(r.win_fallback_share, '.0f', 100)} | {int(r.win_n)} | {f(r.time_s, '.2f', 1000)} |")
        if i + 1 == len(df) or df.iloc[i + 1].test != r.test:
            lines.append(f"| *best fixed heading* | – | {r.test} | – | {f(r.fixed_heading, '.1f')} "
                         "| – | – | – | – | – | "
                         f"– | {int(r.n_samples)} | {f(r.win_fixed_heading, '.1f')} | – | – | – | – | – | "
                         f"{int(r.win_n)} | – |")
    return "\n".join(lines) + "\n"


def reproduce(out: Path, *, quick: bool = False, workers: int | None = None, ray_address: str | None = None,
              seed: int = 0, progress: bool = True, scale: float | None = None, models=MODELS) -> pd.DataFrame:
    """The paper's Table I on SUMO scenes A (near-orthogonal, more data) and B (skewed, less)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    factor = scale if scale is not None else (0.35 if quick else 1.0)
    specs = {"A": load_spec("paper_a"), "B": load_spec("paper_b")}
    if factor != 1.0:
        specs = {k: quick_spec(v, factor) for k, v in specs.items()}
    specs = {k: replace(v, seed=v.seed + seed) for k, v in specs.items()}
    scenes = {k: str(out / "scenes" / k) for k in specs}
    sim = [Task("simulate", scenes[k], {"spec": specs[k].to_dict()}) for k in specs]
    train, evals, rows = study_tasks(scenes, out, models=models, seed=seed)
    ran = run_tasks(sim + train + evals, workers=workers, ray_address=ray_address, progress=progress, desc="reproduce")
    df = table_rows(rows)
    order = {"A": 0, "B": 1}
    df = df.sort_values(["test", "algorithm", "train", "tr"], key=lambda c: c.map(order) if c.name == "test" else c,
                        kind="stable").reset_index(drop=True)
    _atomic_text(out / "table.csv", df.to_csv(index=False))
    _atomic_text(out / "table.md", to_markdown(df))
    from .figures import prediction_figures

    prediction_figures(out, scenes, seed=seed)
    _learnability(out, scenes)
    _write_json(out / "config.json", {"command": "reproduce", "quick": quick, "scale": factor, "seed": seed,
                                      "split": {"test_frac": 0.15, "seed": 0},
                                      "scenarios": {k: ran_spec(scenes[k]) for k in specs},
                                      "models": list(MODELS), "tasks": task_summary(ran),
                                      "versions": versions(), "sumo": _sumo_version()})
    return df


def ran_spec(scene_dir) -> dict:
    """The scenario a scene folder was simulated from, as its ``scene.json`` records it."""
    return json.loads((Path(scene_dir) / "scene.json").read_text()).get("spec")


def task_summary(ran: list[dict]) -> list[dict]:
    """Each task's result, key and whether this run reused it (``reused``) or computed it."""
    return [{"out": r["out"], "key": r.get("key"), "reused": bool(r.get("skipped"))} for r in ran]


def _learnability(out: Path, scenes: dict[str, str]) -> None:
    """``learnability.json`` and ``learnability.md`` beside the table: how hard each scene is."""
    from tasnsc import load_scene

    from .learnability import learnability, learnability_markdown

    res = {k: learnability(load_scene(v)) for k, v in scenes.items()}
    _write_json(out / "learnability.json", res)
    _atomic_text(out / "learnability.md", learnability_markdown(res))


def _sumo_version() -> str | None:
    try:
        from sim.sumo import version

        return version()
    except Exception:  # noqa: BLE001 - reported as unknown
        return None


# ---------------------------------------------------------------------------------------------
# curb-angle sweep


def sweep(out: Path, train_angle: float, test_angles: list[float], *, seeds: int = 3, quick: bool = False,
          duration_s: float | None = None, workers: int | None = None, ray_address: str | None = None,
          progress: bool = True, models=("tasnsc", "asnsc", "knn", "cv")) -> pd.DataFrame:
    """Train at ``train_angle``, test at each of ``test_angles`` (deg), ``seeds`` repetitions."""
    for m in models:
        if not plugin_saves(m):
            raise ValueError(f"--models {m}: the sweep caches models in files; a plugin for it subclasses "
                             "tasnsc.Predictor "
                             "(or use tasnsc reproduce, which trains such plugins in each evaluation)")
    for a in [train_angle, *test_angles]:
        if not 30 <= a <= 150:
            raise ValueError(f"angle {a:g}: expected a crossing angle in 30..150 deg")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    base = load_spec("orthogonal")
    dur = duration_s or (240.0 if quick else 900.0)
    base = replace(base, duration_s=dur)
    tasks, rows = [], []
    for s in range(seeds):
        train_scene = str(out / "scenes" / f"train-{train_angle:g}-s{s}")
        tasks.append(Task("simulate", train_scene, {"spec": replace(base, angle_deg=float(train_angle), seed=1000 + s,
                                                                     name=f"train-{train_angle:g}").to_dict()}))
        test_scenes = {}
        for a in test_angles:
            p = str(out / "scenes" / f"test-{a:g}-s{s}")
            test_scenes[a] = p
            tasks.append(Task("simulate", p, {"spec": replace(base, angle_deg=float(a), seed=2000 + 17 * s + int(a),
                                                               name=f"test-{a:g}").to_dict()}))
        for m in models:
            mfile = None
            if m != "cv":
                mfile = str(out / "models" / f"{_safe(m)}-s{s}.npz")
                tasks.append(Task("train", mfile, {"model": m, "scenes": [train_scene], "seed": s, "split": "all"},
                                  (train_scene,)))
            for a, p in test_scenes.items():
                res = str(out / "results" / f"{_safe(m)}-{a:g}-s{s}.json")
                tasks.append(Task("evaluate", res, {"model_file": mfile, "scene": p, "split": "all"},
                                  (p,) + ((mfile,) if mfile else ())))
                rows.append({"model": m, "angle": a, "seed": s, "result": res})
    ran = run_tasks(tasks, workers=workers, ray_address=ray_address, progress=progress, desc="sweep",
                    keep_going=True)
    errors = {s["out"]: s["error"] for s in ran if "error" in s}
    failures = [{"task": out, "error": err} for out, err in sorted(errors.items())
                if not err.startswith("needs ")]  # the root causes; dependents are listed in sweep_per_seed
    per_seed, pooled = [], {}
    for r in rows:
        if not Path(r["result"]).exists():
            per_seed.append({"model": r["model"], "test_angle": r["angle"], "seed": r["seed"],
                             "error": errors.get(r["result"], "no result")})
            continue
        m = json.loads(Path(r["result"]).read_text())
        per_seed.append({"model": r["model"], "test_angle": r["angle"], "seed": r["seed"], "accuracy": m["accuracy"],
                         "mhd": m["mhd"], "ade": m["ade"], "fde": m["fde"], "n_samples": m["n_samples"],
                         "win_accuracy": m.get("windows", {}).get("accuracy")})
        key = (r["model"], r["angle"])
        acc, mhd = pooled.setdefault(key, ([], []))
        acc += m["samples"]["accuracy"]
        mhd += m["samples"]["mhd"]
    from tasnsc.evaluation.metrics import bootstrap_interval

    summary = []
    for (model, angle), (acc, mhd) in sorted(pooled.items()):
        lo, hi = bootstrap_interval(acc)
        mlo, mhi = bootstrap_interval(mhd)
        summary.append({"model": model, "train_angle": train_angle, "test_angle": angle, "seeds": seeds,
                        "accuracy": float(np.mean(acc)) if acc else np.nan, "accuracy_ci_lo": lo, "accuracy_ci_hi": hi,
                        "mhd": float(np.mean(mhd)) if mhd else np.nan, "mhd_ci_lo": mlo, "mhd_ci_hi": mhi,
                        "n_samples": len(acc)})
    df = pd.DataFrame(summary, columns=["model", "train_angle", "test_angle", "seeds", "accuracy", "accuracy_ci_lo",
                                        "accuracy_ci_hi", "mhd", "mhd_ci_lo", "mhd_ci_hi", "n_samples"])
    _write_json(out / "failures.json", failures)
    if failures:
        print(f"sweep: {len(failures)} task(s) failed (recorded in {out / 'failures.json'}):\n  "
              + "\n  ".join(f"{f['task']}: {f['error'].splitlines()[0]}" for f in failures))
    _atomic_text(out / "sweep_per_seed.csv", pd.DataFrame(per_seed).to_csv(index=False))
    _atomic_text(out / "sweep.csv", df.to_csv(index=False))
    from .figures import sweep_plot

    sweep_plot(df, out / "sweep.png", train_angle)
    _write_json(out / "config.json", {"command": "sweep", "train_angle": train_angle, "test_angles": test_angles,
                                      "seeds": seeds, "duration_s": dur, "models": list(models),
                                      "scenario": base.to_dict(), "tasks": task_summary(ran),
                                      "versions": versions(), "sumo": _sumo_version()})
    return df


# ---------------------------------------------------------------------------------------------
# the real-data study


def find_sind(real_dir: Path) -> dict[str, Path]:
    """SinD intersection folders under ``real_dir`` (or ``real_dir`` itself)."""
    need = ("Ped_smoothed_tracks.csv", "Traffic_Lights.csv", "map.osm")
    real_dir = Path(real_dir)
    cands = [real_dir] + sorted(p for p in real_dir.iterdir() if p.is_dir()) if real_dir.is_dir() else []
    found = {p.name: p for p in cands if all((p / n).exists() for n in need)}
    if not found:
        raise ValueError(f"{real_dir}: no SinD folder (one with {', '.join(need)}) in it or under it")
    return found


REAL_COLUMNS = ["algorithm", "tr", "train", "test", "protocol", "n_tracks", "n_windows", "win_accuracy",
                "win_accuracy_ci_lo", "win_accuracy_ci_hi", "win_ade", "win_fde", "win_fde_ci_lo", "win_fde_ci_hi",
                "win_mhd", "win_top1", "win_nll_5s", "win_fallback_share", "n_events", "n_event_tracks", "accuracy",
                "fde"]


def real_study_tasks(real: dict[str, str], sources: dict[str, str], out: Path, models=MODELS, seed: int = 0,
                     folds: int = 5, split_seed: int = 0) -> tuple[list[Task], list[Task], list[dict]]:
    """The real-data study's tasks and table groups.

    Same site: ``folds``-fold cross-validation by track (each track tested once, by a model that
    never saw it). Across sites and from simulation: trained on every track of the source, tested
    on every track of the target. So every row of one test site scores the same tracks."""
    train, evals, groups = [], [], []

    def ev(res, mfile, scene, **split):
        evals.append(Task("evaluate", res, {"model_file": mfile, "scene": scene, "split_seed": split_seed, **split},
                          (scene,) + ((mfile,) if mfile else ())))
        return res

    for m in models:
        if m == "cv":
            for b, p in real.items():
                res = ev(str(out / "results" / f"cv-{b}-s{seed}.json"), None, p, split="all")
                groups.append({"model": m, "train": "-", "test": b, "protocol": "all tracks", "results": [res]})
            continue
        for a, p in real.items():  # same site, k-fold by track
            results = []
            for f in range(folds):
                mfile = str(out / "models" / f"{_safe(m)}-{a}-fold{f}of{folds}-s{seed}.npz")
                train.append(Task("train", mfile, {"model": m, "scenes": [p], "seed": seed, "split": "train",
                                                   "folds": folds, "fold": f, "split_seed": split_seed}, (p,)))
                res = out / "results" / f"{_safe(m)}-{a}-to-{a}-fold{f}of{folds}-s{seed}.json"
                results.append(ev(str(res), mfile, p, split="test", folds=folds, fold=f))
            groups.append({"model": m, "train": a, "test": a, "protocol": f"{folds}-fold by track", "results": results})
        for a, p in sources.items():  # other sites and simulation: all tracks -> all tracks
            mfile = str(out / "models" / f"{_safe(m)}-{a}-all-s{seed}.npz")
            targets = [b for b in real if b != a]
            if not targets:
                continue
            train.append(Task("train", mfile, {"model": m, "scenes": [p], "seed": seed, "split": "all"}, (p,)))
            for b in targets:
                res = ev(str(out / "results" / f"{_safe(m)}-{a}-to-{b}-all-s{seed}.json"), mfile, real[b], split="all")
                groups.append({"model": m, "train": a, "test": b, "protocol": "all tracks", "results": [res]})
                if m not in CALIBRATED:
                    continue
                results = []  # calibrated on the other folds of the target, tested on each fold once
                for f in range(folds):
                    cal = str(out / "models" / f"{_safe(m)}-{a}-all-cal-{b}-fold{f}of{folds}-s{seed}.npz")
                    train.append(Task("calibrate", cal, {"model_file": mfile, "scene": real[b], "split": "train",
                                                         "folds": folds, "fold": f, "split_seed": split_seed,
                                                         "seed": seed}, (mfile, real[b])))
                    res = out / "results" / f"{_safe(m)}-{a}-cal-{b}-to-{b}-fold{f}of{folds}-s{seed}.json"
                    results.append(ev(str(res), cal, real[b], split="test", folds=folds, fold=f))
                groups.append({"model": m, "train": f"{a}, cal. {b}", "test": b,
                               "protocol": f"{folds}-fold by track, calibrated on the other folds",
                               "results": results})
    return train, evals, groups


def pooled_row(group: dict, seed: int = 0) -> dict:
    """One table row from a group's result files: samples pooled over folds; intervals by track."""
    from tasnsc.evaluation.intervals import bootstrap_by_track

    win = {k: [] for k in ("accuracy", "top1", "ade", "fde", "mhd", "nll_5s", "track", "fallback")}
    evs = {k: [] for k in ("accuracy", "fde", "track")}
    for path in group["results"]:
        m = json.loads(Path(path).read_text())
        ws = m.get("windows", {}).get("samples", {})
        for k in win:
            win[k] += ws.get(k, [])
        for k in evs:
            evs[k] += m.get("samples", {}).get(k, [])
    alg, tr = model_label(group["model"])

    def mean(v):
        return float(np.mean(v)) if len(v) else float("nan")

    lo, hi = bootstrap_by_track(win["accuracy"], win["track"], seed=seed)
    flo, fhi = bootstrap_by_track(win["fde"], win["track"], seed=seed)
    return {"algorithm": alg, "tr": tr, "train": group["train"], "test": group["test"], "protocol": group["protocol"],
            "n_tracks": len(set(win["track"])), "n_windows": len(win["accuracy"]),
            "win_accuracy": mean(win["accuracy"]), "win_accuracy_ci_lo": lo, "win_accuracy_ci_hi": hi,
            "win_ade": mean(win["ade"]), "win_fde": mean(win["fde"]), "win_fde_ci_lo": flo, "win_fde_ci_hi": fhi,
            "win_mhd": mean(win["mhd"]), "win_top1": mean(win["top1"]), "win_nll_5s": mean(win["nll_5s"]),
            "win_fallback_share": mean(win["fallback"]) if win["fallback"] else 0.0,
            "n_events": len(evs["accuracy"]), "n_event_tracks": len(set(evs["track"])),
            "accuracy": mean(evs["accuracy"]), "fde": mean(evs["fde"])}


def real_markdown(df: pd.DataFrame) -> str:
    head = ("| algorithm | tr | train | test | protocol | tracks | windows | acc. % [95% CI by track] "
            "| top-1 % | ADE m | "
            "FDE m [95% CI by track] | NLL 5 s | fallback % | corner events (tracks) | events acc. % | events FDE m |")
    lines = [head, "|" + "|".join(["---"] * 16) + "|"]

    def f(v, fmt):
        return "–" if v is None or (isinstance(v, float) and not np.isfinite(v)) else format(v, fmt)

    for _, r in df.iterrows():
        lines.append(
            f"| {r.algorithm} | {r.tr} | {r.train} | {r.test} | {r.protocol} | {int(r.n_tracks)} "
            f"| {int(r.n_windows)} | "
            f"{f(r.win_accuracy, '.1f')} [{f(r.win_accuracy_ci_lo, '.1f')}, {f(r.win_accuracy_ci_hi, '.1f')}] | "
            f"{f(r.win_top1, '.1f')} | {f(r.win_ade, '.2f')} | "
            f"{f(r.win_fde, '.2f')} [{f(r.win_fde_ci_lo, '.2f')}, {f(r.win_fde_ci_hi, '.2f')}] "
            f"| {f(r.win_nll_5s, '.2f')} | "
            f"{f(100 * r.win_fallback_share, '.0f')} | {int(r.n_events)} ({int(r.n_event_tracks)}) | "
            f"{f(r.accuracy, '.1f')} | {f(r.fde, '.2f')} |")
    return "\n".join(lines) + "\n"


def reproduce_real(out: Path, real_dir: Path, *, quick: bool = False, workers: int | None = None,
                   ray_address: str | None = None, seed: int = 0, progress: bool = True,
                   scale: float | None = None, folds: int = 5, models=MODELS) -> pd.DataFrame:
    """Same-site (k-fold by track), transfer between real intersections, and sim-to-real from SUMO
    scene A, scored on sliding windows (every test track; corner events beside them where any)."""
    import warnings

    from tasnsc.data.adapters import save_imported
    from tasnsc.data.adapters.lanelet import CornerWarning
    from tasnsc.data.adapters.sind import import_sind

    out = Path(out)
    (out / "scenes").mkdir(parents=True, exist_ok=True)
    real = {}
    from .tasks import fingerprint

    for name, src in find_sind(real_dir).items():
        dest = out / "scenes" / name
        fp = fingerprint(src)  # re-import when the recording differs from the one imported before
        try:
            have = json.loads((dest / "scene.json").read_text()).get("source_fingerprint")
        except (OSError, ValueError):
            have = None
        if have != fp:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", CornerWarning)  # kept in scene.json (corner_checks)
                sc = import_sind(src, name=name)
            sc.meta["source_fingerprint"] = fp
            save_imported(sc, dest)
        real[name] = str(dest)
    factor = scale if scale is not None else (0.35 if quick else 1.0)
    spec = load_spec("paper_a")
    spec = replace(quick_spec(spec, factor) if factor != 1.0 else spec, seed=spec.seed + seed)
    sumo = str(out / "scenes" / "SUMO-A")
    train, evals, groups = real_study_tasks(real, {**real, "SUMO-A": sumo}, out, models=models, seed=seed, folds=folds)
    sim = [Task("simulate", sumo, {"spec": spec.to_dict()})]
    ran = run_tasks(sim + train + evals, workers=workers, ray_address=ray_address, progress=progress, desc="real study")
    df = pd.DataFrame([pooled_row(g, seed) for g in groups], columns=REAL_COLUMNS)
    df = df.sort_values(["test", "algorithm", "train", "tr"], kind="stable").reset_index(drop=True)
    _atomic_text(out / "table.csv", df.to_csv(index=False))
    _atomic_text(out / "table.md", real_markdown(df))
    from .figures import corner_frame_figures, prediction_figures_real

    corner_frame_figures(out, real)
    prediction_figures_real(out, real, seed=seed, folds=folds)
    _learnability(out, {**real, "SUMO-A": sumo})
    _write_json(out / "config.json", {"command": "reproduce --real",
                                      "real": {k: str(v) for k, v in find_sind(real_dir).items()},
                                      "quick": quick, "scale": factor, "seed": seed, "sumo_scenario": ran_spec(sumo),
                                      "protocol": {"same_site": f"{folds}-fold cross-validation by track (seed 0)",
                                                   "other_sites_and_sumo": "trained on all tracks of the source, "
                                                                           "tested on all tracks of the target",
                                                   "samples": "sliding windows (headline) and corner entry events",
                                                   "intervals": "95% percentile bootstrap over tracks"},
                                      "models": list(models), "tasks": task_summary(ran),
                                      "versions": versions(), "sumo": _sumo_version()})
    return df

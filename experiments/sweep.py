"""The curb-angle sweep: train at one crossing angle, test at others, repeated over seeds.

A composition of the shared study skeleton (:mod:`experiments.study`): per seed a training scene
and one scene per test angle are simulated; every model is trained on all tracks of the training
scene (a model that learns nothing is evaluated untrained) and evaluated on all tracks of each
test scene. Failed tasks are recorded (``failures.json``) and the rest of the sweep goes on.
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

from scenarios.spec import load_spec
from tasnsc.evaluation.protocol import DECISION_TAUS_S

from .io import write_json_atomic as _write_json
from .io import write_text_atomic as _atomic_text
from .models import saves
from .results import HEADLINE_TAU, decision_columns, decision_flat, pooled_decisions
from .study import Study, safe_name

#: the sweep's models by default
SWEEP_MODELS = ("tasnsc", "asnsc", "knn", "cv")
#: the columns of ``sweep.csv``: corner events (the paper's protocol), then the decision events at tau = 2 s
SWEEP_COLUMNS = (["model", "train_angle", "test_angle", "seeds", "accuracy", "accuracy_ci_lo", "accuracy_ci_hi", "mhd",
                  "mhd_ci_lo", "mhd_ci_hi", "n_samples"] + decision_columns([HEADLINE_TAU])
                 + [f"dec{HEADLINE_TAU}_n_tracks"])


def sweep(out: Path, train_angle: float, test_angles: list[float], *, seeds: int = 3, quick: bool = False,
          duration_s: float | None = None, workers: int | None = None, ray_address: str | None = None,
          progress: bool = True, models=SWEEP_MODELS, params: dict | None = None,
          taus=DECISION_TAUS_S) -> pd.DataFrame:
    """Train at ``train_angle``, test at each of ``test_angles`` (deg), ``seeds`` repetitions;
    ``duration_s``: simulated seconds per scene (default 900, quick 240); ``params``: model
    parameters set on every model the sweep trains (checked before any work)."""
    for m in models:
        if not saves(m):
            raise ValueError(f"--models {m}: the sweep caches models in files; a plugin for it subclasses "
                             "tasnsc.Predictor "
                             "(or use tasnsc reproduce, which trains such plugins in each evaluation)")
    for a in [train_angle, *test_angles]:
        if not 30 <= a <= 150:
            raise ValueError(f"angle {a:g}: expected a crossing angle in 30..150 deg")
    out = Path(out)
    study = Study(out, models, params=params, taus=taus)
    out.mkdir(parents=True, exist_ok=True)
    base = load_spec("orthogonal")
    dur = duration_s or (240.0 if quick else 900.0)
    base = replace(base, duration_s=dur)
    rows = []
    for s in range(seeds):
        train_scene = study.simulate(str(out / "scenes" / f"train-{train_angle:g}-s{s}"),
                                     replace(base, angle_deg=float(train_angle), seed=1000 + s,
                                             name=f"train-{train_angle:g}"))
        test_scenes = {a: study.simulate(str(out / "scenes" / f"test-{a:g}-s{s}"),
                                         replace(base, angle_deg=float(a), seed=2000 + 17 * s + int(a),
                                                 name=f"test-{a:g}"))
                       for a in test_angles}
        for m in models:
            src = study.model(m, f"{safe_name(m)}-s{s}.npz", [train_scene], seed=s, split="all")
            for a, p in test_scenes.items():
                res = study.evaluate(src, p, f"{safe_name(m)}-{a:g}-s{s}.json", split="all")
                rows.append({"model": m, "angle": a, "seed": s, "result": res})
    ran = study.run(desc="sweep", workers=workers, ray_address=ray_address, progress=progress, keep_going=True)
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
                         "win_accuracy": m.get("windows", {}).get("accuracy"),
                         **decision_flat(m, HEADLINE_TAU)})
        key = (r["model"], r["angle"])
        acc, mhd, results = pooled.setdefault(key, ([], [], []))
        acc += m["samples"]["accuracy"]
        mhd += m["samples"]["mhd"]
        results.append((r["seed"], m))
    from tasnsc.evaluation.metrics import bootstrap_interval

    summary = []
    for (model, angle), (acc, mhd, results) in sorted(pooled.items()):
        lo, hi = bootstrap_interval(acc)
        mlo, mhi = bootstrap_interval(mhd)
        dec = pooled_decisions([m for _, m in results], HEADLINE_TAU, track_prefixes=[f"s{s}" for s, _ in results])
        summary.append({"model": model, "train_angle": train_angle, "test_angle": angle, "seeds": seeds,
                        "accuracy": float(np.mean(acc)) if acc else np.nan, "accuracy_ci_lo": lo, "accuracy_ci_hi": hi,
                        "mhd": float(np.mean(mhd)) if mhd else np.nan, "mhd_ci_lo": mlo, "mhd_ci_hi": mhi,
                        "n_samples": len(acc), **dec})
    df = pd.DataFrame(summary, columns=SWEEP_COLUMNS)
    _write_json(out / "failures.json", failures)
    if failures:
        print(f"sweep: {len(failures)} task(s) failed (recorded in {out / 'failures.json'}):\n  "
              + "\n  ".join(f"{f['task']}: {f['error'].splitlines()[0]}" for f in failures))
    _atomic_text(out / "sweep_per_seed.csv", pd.DataFrame(per_seed).to_csv(index=False))
    _atomic_text(out / "sweep.csv", df.to_csv(index=False))
    from .decision_table import decision_markdown

    table = df.rename(columns={"test_angle": "test"}).assign(train=df["train_angle"]).sort_values(["test", "model"])
    _atomic_text(out / "sweep.md", decision_markdown(table, HEADLINE_TAU, cases=("model", "train", "test")))
    from .figures import sweep_plot

    sweep_plot(df, out / "sweep.png", train_angle)
    study.write_config("sweep", train_angle=train_angle, test_angles=test_angles, seeds=seeds, duration_s=dur,
                       scenario=base.to_dict())
    from .report import write_report

    write_report(out, "sweep")
    return df



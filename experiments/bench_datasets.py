"""``tasnsc bench datasets``: every model on every dataset, in one table.

Rows: model x dataset; columns: decision events at tau = 2 s (manoeuvre accuracy and its paired
difference to constant velocity, minFDE over 6 paths, miss rate, the best fixed manoeuvre), corner
events and sliding windows (likelihood-weighted and top-1 40-degree accuracy, the best fixed
heading, ADE, FDE, NLL 5 s, fallback share) and the median single-prediction latency. Datasets:
the synthetic corners of ``bench quality`` (90 and 60 degrees, separate generator seeds for
training and test) and any scene folders given as
``NAME=DIR`` (a seeded split of its tracks, as ``tasnsc reproduce`` makes) or
``NAME=TRAIN_DIR:TEST_DIR`` (trained on all of one, tested on all of the other).
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

COLUMNS = {"acc": "accuracy", "top1": "top1", "fixed": "fixed_heading_accuracy", "ade": "ade", "fde": "fde",
           "nll5": "nll_5s", "fallback": "fallback_share", "n": "n_samples"}


def parse_dataset(text: str) -> tuple[str, Path, Path | None]:
    """``NAME=DIR`` or ``NAME=TRAIN_DIR:TEST_DIR``; ValueError naming what is wrong."""
    name, sep, dirs = text.partition("=")
    if not sep or not name or not dirs:
        raise ValueError(f"--scene {text!r}: expected NAME=DIR or NAME=TRAIN_DIR:TEST_DIR")
    train, _, test = dirs.partition(":")
    paths = [Path(train)] + ([Path(test)] if test else [])
    for p in paths:
        if not (p / "scene.json").exists():
            raise ValueError(f"--scene {text!r}: {p} is not a scene folder (no scene.json)")
    return name, paths[0], paths[1] if test else None


def synthetic_datasets(n_tracks: int = 400) -> list[tuple[str, object, object]]:
    """The synthetic 90 and 60 degree corners of ``bench quality`` (test draws): (name, train, test)."""
    from tasnsc.data.synthetic import make_intersection

    return [(f"synthetic {a:g}", make_intersection(a, n_tracks, seed=int(a)),
             make_intersection(a, n_tracks // 2, seed=900 + int(a))) for a in (90.0, 60.0)]


def scene_dataset(name: str, train_dir: Path, test_dir: Path | None, seed: int = 0):
    """(name, train scene, test scene) of a folder split by track, or of two folders."""
    from experiments.models import split_scene
    from tasnsc.data.io import load_scene

    if test_dir is not None:
        return name, load_scene(train_dir), load_scene(test_dir)
    sc = load_scene(train_dir)
    train, split = split_scene(sc, "train", 0.15, seed)
    return name, train, sc.subset(split["test"])


def bench_datasets(datasets, models=("tasnsc", "tasnsc-paper", "asnsc", "knn", "cv"), *, seed: int = 0,
                   max_windows: int = 2000, progress: bool = True) -> pd.DataFrame:
    """One row per dataset and model; ``datasets``: (name, train scene, test scene) triples."""
    from tqdm import tqdm

    from experiments.models import make_model
    from experiments.results import decision_summary
    from tasnsc.evaluation.evaluate import evaluate

    rows = []
    bar = tqdm(total=len(datasets) * len(models), desc="bench datasets", unit="fit", disable=not progress)
    for name, train, test in datasets:
        for m in models:
            model = make_model(m, seed).fit(train)
            res = evaluate(model, test, seed=seed, max_windows=max_windows)
            row = {"dataset": name, "model": m}
            row.update({f"ev_{k}": res.get(v, float("nan")) for k, v in COLUMNS.items()})
            row.update({f"win_{k}": res["windows"].get(v, float("nan")) for k, v in COLUMNS.items()})
            row.update(decision_summary(res))
            row["ms"] = 1e3 * res["median_predict_s"]
            row["cv_weight"] = getattr(model, "cv_weight_", float("nan"))
            rows.append(row)
            bar.update()
    bar.close()
    return pd.DataFrame(rows)


def to_markdown(df: pd.DataFrame) -> str:
    """The table as GitHub markdown (percentages to 0.1, metres and nats to 0.01)."""
    from experiments.results import format_delta

    head = ["dataset", "model", "decisions n", "manoeuvre %", "vs CV [95% CI]", "minFDE6 m", "miss %",
            "fixed manoeuvre %", "events n", "acc. %", "top-1 %", "fixed %", "ADE m", "FDE m", "NLL 5 s",
            "windows n", "acc. %", "top-1 %", "fixed %", "ADE m", "FDE m", "NLL 5 s", "fallback %", "CV weight",
            "time ms"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]

    def f(v, fmt):
        return "–" if pd.isna(v) else format(v, fmt)

    for _, r in df.iterrows():
        cells = [r["dataset"], r["model"], f(r["dec_n"], ".0f"), f(r["dec_man"], ".1f"), format_delta(r["dec_d_man"]),
                 f(r["dec_min_fde6"], ".2f"), f(100 * r["dec_miss"], ".0f"), f(r["dec_fixed_man"], ".1f"),
                 f(r["ev_n"], ".0f")]
        cells += [f(r[f"ev_{k}"], ".1f") for k in ("acc", "top1", "fixed")]
        cells += [f(r[f"ev_{k}"], ".2f") for k in ("ade", "fde", "nll5")]
        cells += [f(r["win_n"], ".0f")]
        cells += [f(r[f"win_{k}"], ".1f") for k in ("acc", "top1", "fixed")]
        cells += [f(r[f"win_{k}"], ".2f") for k in ("ade", "fde", "nll5")]
        cells += [f(100 * r["win_fallback"], ".0f"), f(r["cv_weight"], ".2f"), f(r["ms"], ".2f")]
        lines.append("| " + " | ".join(str(c) for c in cells) + " |")
    return "\n".join(lines) + "\n"

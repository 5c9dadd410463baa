"""The paper's study: simulate, train, evaluate same-scene and transfer; its table.

``reproduce`` builds the paper's Table I on the A-like and B-like SUMO scenarios (``paper_a``,
``paper_b``) with constant-velocity rows beside TASNSC and ASNSC, headed by the decision events.
The curb-angle sweep is :mod:`experiments.sweep`, the real-data study
:mod:`experiments.real_study`. Each is a composition of tasks of the shared skeleton
(:mod:`experiments.study`) run by :mod:`experiments.runner`; every task writes its own result,
so a rerun skips what is finished.
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

from scenarios.spec import load_spec
from tasnsc.evaluation.protocol import DECISION_TAUS_S

from .decision_table import TAUS, decision_markdown
from .io import write_text_atomic as _atomic_text
from .models import MODELS, model_label
from .results import decision_columns, decision_flat
from .study import CALIBRATED, QUICK_FACTOR, Study, quick_spec, ran_spec, safe_name, write_learnability

__all__ = ["TABLE_COLUMNS", "reproduce", "study_tasks", "table_columns", "table_rows", "to_markdown"]

BASE_COLUMNS = ["algorithm", "accuracy", "mhd", "time_s", "train", "test", "tr", "ade", "fde", "min_ade",
                 "min_fde", "n_samples", "accuracy_ci_lo", "accuracy_ci_hi", "win_accuracy", "win_ade",
                 "win_fde", "win_n", "fallback_share", "win_fallback_share", "top1", "nll_5s", "win_top1",
                 "win_nll_5s", "fixed_heading", "win_fixed_heading"]


def table_columns(taus=TAUS) -> list[str]:
    """The columns of ``table.csv``: the paper's protocol and windows, then the decision events of each tau."""
    return BASE_COLUMNS + decision_columns(taus)


TABLE_COLUMNS = table_columns()


def study_tasks(study: Study, scenes: dict[str, str], split_seed: int = 0, pairs=None) -> list[dict]:
    """Every model trained on every scene's train split, evaluated on every scene's test split
    (and, for :data:`CALIBRATED` models that save, transfers calibrated on the target's train
    split); adds the tasks to ``study`` and returns the table rows (model, train, test, result).

    The SUMO studies keep the plain 15% test split (no minimum test size): their scenes are large,
    and the tables stay comparable with earlier runs."""
    rows = []
    pairs = pairs or [(a, b) for a in scenes for b in scenes]
    seed = study.seed
    split = {"split_seed": split_seed, "min_test": 1}
    for m in study.models:
        for a, b, label in study.cells(m, pairs):
            src = study.model(m, f"{safe_name(m)}-{a}-s{seed}.npz", [scenes[a]], **split)
            res = study.evaluate(src, scenes[b], f"{safe_name(m)}-{a}-to-{b}-s{seed}.json", split="test", **split)
            rows.append({"model": m, "train": label, "test": b, "result": res})
        if m not in CALIBRATED:
            continue
        for a, b in pairs:  # transfers with the CV weight refitted on the target's train split
            if a == b:
                continue
            src = study.model(m, f"{safe_name(m)}-{a}-s{seed}.npz", [scenes[a]], **split)
            cal = study.calibrated(src, scenes[b], f"{safe_name(m)}-{a}-cal-{b}-s{seed}.npz", split="train", **split)
            if cal is None:
                continue
            res = study.evaluate(cal, scenes[b], f"{safe_name(m)}-{a}-cal-{b}-to-{b}-s{seed}.json", split="test",
                                 **split)
            rows.append({"model": m, "train": f"{a}, cal. {b}", "test": b, "result": res})
    return rows


def table_rows(rows: list[dict], taus=TAUS) -> pd.DataFrame:
    """One row per result of ``rows`` (model, train, test, result file), the columns of :func:`table_columns`."""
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
                    "win_fixed_heading": w.get("fixed_heading_accuracy"),
                    **{k: v for t in taus for k, v in decision_flat(m, t).items()}})
    return pd.DataFrame(out, columns=table_columns(taus))


def to_markdown(df: pd.DataFrame) -> str:
    """The paper's protocol (corner entry events) in Table I's layout plus our columns, and sliding
    windows; per test scene a last row with the best fixed heading."""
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
              seed: int = 0, progress: bool = True, scale: float | None = None, models=MODELS,
              params: dict | None = None, taus=DECISION_TAUS_S) -> pd.DataFrame:
    """The paper's Table I on SUMO scenes A (near-orthogonal) and B (skewed), headed by the
    decision events at each of ``taus`` (s).

    The presets simulate long enough for at least 300 test decision events per scene at tau = 2 s
    (``--quick``, :data:`QUICK_FACTOR` of that: at least 100). ``params``: model parameters set on
    every model the study trains (checked before any work)."""
    out = Path(out)
    study = Study(out, models, params=params, seed=seed, taus=taus)
    out.mkdir(parents=True, exist_ok=True)
    factor = scale if scale is not None else (QUICK_FACTOR if quick else 1.0)
    specs = {"A": load_spec("paper_a"), "B": load_spec("paper_b")}
    if factor != 1.0:
        specs = {k: quick_spec(v, factor) for k, v in specs.items()}
    specs = {k: replace(v, seed=v.seed + seed) for k, v in specs.items()}
    scenes = {k: study.simulate(str(out / "scenes" / k), specs[k]) for k in specs}
    rows = study_tasks(study, scenes)
    study.run(desc="reproduce", workers=workers, ray_address=ray_address, progress=progress)
    tau_keys = tuple(f"{float(t):g}" for t in taus)
    df = table_rows(rows, tau_keys)
    order = {"A": 0, "B": 1}
    df = df.sort_values(["test", "algorithm", "train", "tr"], key=lambda c: c.map(order) if c.name == "test" else c,
                        kind="stable").reset_index(drop=True)
    _atomic_text(out / "table.csv", df.to_csv(index=False))
    head = "2" if "2" in tau_keys else tau_keys[0]
    _atomic_text(out / "table.md", decision_markdown(df, head) + "\nThe paper's protocol (corner entry events) and "
                 "sliding windows:\n\n" + to_markdown(df))
    _atomic_text(out / "decisions.md", "".join(decision_markdown(df, t) + "\n" for t in tau_keys))
    from .figures import prediction_figures

    prediction_figures(out, scenes, seed=seed, models=study.models)
    write_learnability(out, scenes)
    study.write_config("reproduce", quick=quick, scale=factor, seed=seed, split={"test_frac": 0.15, "seed": 0},
                       scenarios={k: ran_spec(scenes[k]) for k in specs})
    from .report import write_report

    write_report(out, "reproduce")
    return df

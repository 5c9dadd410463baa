"""The real-data study: same site (k-fold by track), across real sites, and sim-to-real.

A composition of the shared study skeleton (:mod:`experiments.study`) on SinD recordings and
one SUMO scene; every row of one test site scores the same tracks, on sliding windows (the
headline) and on corner entry events where there are any, with intervals by track.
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
from .models import MODELS, learns, model_label
from .results import decision_columns, pooled_decisions
from .study import CALIBRATED, QUICK_FACTOR, Study, quick_spec, ran_spec, safe_name, write_learnability


def find_sind(real_dir: Path) -> dict[str, Path]:
    """SinD intersection folders under ``real_dir`` (or ``real_dir`` itself)."""
    need = ("Ped_smoothed_tracks.csv", "Traffic_Lights.csv", "map.osm")
    real_dir = Path(real_dir)
    cands = [real_dir] + sorted(p for p in real_dir.iterdir() if p.is_dir()) if real_dir.is_dir() else []
    found = {p.name: p for p in cands if all((p / n).exists() for n in need)}
    if not found:
        raise ValueError(f"{real_dir}: no SinD folder (one with {', '.join(need)}) in it or under it")
    return found


def check_real_folds(real_dir: Path, folds: int) -> None:
    """Refuse ``--folds`` outside [2, tracks] for any SinD site under ``real_dir``, before any work:
    each site is cross-validated by track, so a fold needs at least one track (the count is the
    distinct ``track_id`` of the site's ``Ped_smoothed_tracks.csv``, before the import drops any)."""
    import pandas as pd

    for name, src in find_sind(real_dir).items():
        path = Path(src) / "Ped_smoothed_tracks.csv"
        try:
            n = pd.read_csv(path, usecols=["track_id"])["track_id"].nunique()
        except (OSError, ValueError) as e:
            raise ValueError(f"{path}: cannot count its tracks ({e}); expected a column track_id") from None
        if not 2 <= folds <= n:
            raise ValueError(f"--folds {folds}: site {name} ({path}) has {n} tracks; expected --folds in [2, {n}] "
                             "(one track at least per fold; nothing was done)")


REAL_BASE_COLUMNS = ["algorithm", "tr", "train", "test", "protocol", "n_tracks", "n_windows", "win_accuracy",
                     "win_accuracy_ci_lo", "win_accuracy_ci_hi", "win_ade", "win_fde", "win_fde_ci_lo",
                     "win_fde_ci_hi", "win_mhd", "win_top1", "win_nll_5s", "win_fallback_share", "n_events",
                     "n_event_tracks", "accuracy", "fde"]
REAL_COLUMNS = REAL_BASE_COLUMNS + decision_columns(TAUS) + [f"dec{t}_n_tracks" for t in TAUS]


def real_study_tasks(study: Study, real: dict[str, str], sources: dict[str, str], folds: int = 5,
                     split_seed: int = 0) -> list[dict]:
    """Adds the real-data study's tasks to ``study``; returns its table groups (model, train, test,
    protocol, result files).

    Same site: ``folds``-fold cross-validation by track (each track tested once, by a model that
    never saw it). Across sites and from simulation (``sources``): trained on every track of the
    source, tested on every track of the target. A model that learns nothing: every track of each
    site, once. So every row of one test site scores the same tracks."""
    groups = []
    seed = study.seed
    kfold = {"split_seed": split_seed, "folds": folds}
    for m in study.models:
        name = safe_name(m)
        if not learns(m):  # untrained, once per site, on all of its tracks
            for b, p in real.items():
                res = study.evaluate(study.model(m, "", []), p, f"{name}-{b}-s{seed}.json", split="all",
                                     split_seed=split_seed)
                groups.append({"model": m, "train": "-", "test": b, "protocol": "all tracks", "results": [res]})
            continue
        for a, p in real.items():  # same site, k-fold by track
            results = []
            for f in range(folds):
                src = study.model(m, f"{name}-{a}-fold{f}of{folds}-s{seed}.npz", [p], split="train", fold=f, **kfold)
                results.append(study.evaluate(src, p, f"{name}-{a}-to-{a}-fold{f}of{folds}-s{seed}.json",
                                              split="test", fold=f, **kfold))
            groups.append({"model": m, "train": a, "test": a, "protocol": f"{folds}-fold by track", "results": results})
        for a, p in sources.items():  # other sites and simulation: all tracks -> all tracks
            targets = [b for b in real if b != a]
            if not targets:
                continue
            src = study.model(m, f"{name}-{a}-all-s{seed}.npz", [p], split="all")
            for b in targets:
                res = study.evaluate(src, real[b], f"{name}-{a}-to-{b}-all-s{seed}.json", split="all",
                                     split_seed=split_seed)
                groups.append({"model": m, "train": a, "test": b, "protocol": "all tracks", "results": [res]})
                if m not in CALIBRATED:
                    continue
                results = []  # calibrated on the other folds of the target, tested on each fold once
                for f in range(folds):
                    cal = study.calibrated(src, real[b], f"{name}-{a}-all-cal-{b}-fold{f}of{folds}-s{seed}.npz",
                                           split="train", fold=f, **kfold)
                    if cal is None:
                        break
                    res = f"{name}-{a}-cal-{b}-to-{b}-fold{f}of{folds}-s{seed}.json"
                    results.append(study.evaluate(cal, real[b], res, split="test", fold=f, **kfold))
                if results:
                    groups.append({"model": m, "train": f"{a}, cal. {b}", "test": b,
                                   "protocol": f"{folds}-fold by track, calibrated on the other folds",
                                   "results": results})
    return groups


def pooled_row(group: dict, seed: int = 0, taus=TAUS) -> dict:
    """One table row from a group's result files: samples pooled over folds; intervals by track."""
    from tasnsc.evaluation.intervals import bootstrap_by_track

    win = {k: [] for k in ("accuracy", "top1", "ade", "fde", "mhd", "nll_5s", "track", "fallback")}
    evs = {k: [] for k in ("accuracy", "fde", "track")}
    results = [json.loads(Path(path).read_text()) for path in group["results"]]
    for m in results:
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
            "accuracy": mean(evs["accuracy"]), "fde": mean(evs["fde"]),
            **{k: v for t in taus for k, v in pooled_decisions(results, t, seed=seed).items()}}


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
                   scale: float | None = None, folds: int = 5, models=MODELS,
                   params: dict | None = None, taus=DECISION_TAUS_S) -> pd.DataFrame:
    """Same-site (k-fold by track), transfer between real intersections, and sim-to-real from SUMO
    scene A, scored on sliding windows (every test track; corner events beside them where any).

    ``params``: model parameters set on every model the study trains (checked before any work)."""
    import warnings

    from tasnsc.data.adapters import save_imported
    from tasnsc.data.adapters.lanelet import CornerWarning
    from tasnsc.data.adapters.sind import import_sind

    out = Path(out)
    study = Study(out, models, params=params, seed=seed, taus=taus)
    tau_keys = tuple(f"{float(t):g}" for t in taus)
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
    factor = scale if scale is not None else (QUICK_FACTOR if quick else 1.0)
    spec = load_spec("paper_a")
    spec = replace(quick_spec(spec, factor) if factor != 1.0 else spec, seed=spec.seed + seed)
    sumo = study.simulate(str(out / "scenes" / "SUMO-A"), spec)
    groups = real_study_tasks(study, real, {**real, "SUMO-A": sumo}, folds=folds)
    study.run(desc="real study", workers=workers, ray_address=ray_address, progress=progress)
    df = pd.DataFrame([pooled_row(g, seed, tau_keys) for g in groups],
                      columns=REAL_BASE_COLUMNS + decision_columns(tau_keys) + [f"dec{t}_n_tracks" for t in tau_keys])
    df = df.sort_values(["test", "algorithm", "train", "tr"], kind="stable").reset_index(drop=True)
    _atomic_text(out / "table.csv", df.to_csv(index=False))
    cases = ("algorithm", "tr", "train", "test", "protocol")
    head = "2" if "2" in tau_keys else tau_keys[0]
    _atomic_text(out / "table.md", decision_markdown(df, head, cases=cases) + "\nSliding windows and corner entry "
                 "events (the paper's protocol):\n\n" + real_markdown(df))
    _atomic_text(out / "decisions.md", "".join(decision_markdown(df, t, cases=cases) + "\n" for t in tau_keys))
    from .figures import corner_frame_figures, prediction_figures_real

    corner_frame_figures(out, real)
    prediction_figures_real(out, real, seed=seed, folds=folds)
    write_learnability(out, {**real, "SUMO-A": sumo})
    study.write_config("reproduce --real", real={k: str(v) for k, v in find_sind(real_dir).items()}, quick=quick,
                       scale=factor, seed=seed, sumo_scenario=ran_spec(sumo),
                       protocol={"same_site": f"{folds}-fold cross-validation by track (seed 0)",
                                 "other_sites_and_sumo": "trained on all tracks of the source, "
                                                         "tested on all tracks of the target",
                                 "samples": "sliding windows (headline) and corner entry events",
                                 "intervals": "95% percentile bootstrap over tracks"})
    from .report import write_report

    write_report(out, "reproduce")
    return df

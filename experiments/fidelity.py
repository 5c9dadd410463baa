"""Sim-to-real fidelity: does a predictor's rank in simulation predict its rank at real corners?

``tasnsc fidelity`` scores every model twice on the decision events at one ``tau``: in
simulation (trained on some simulated scenes, tested on the others) and at the real sites
(each site tested by a model trained on the other sites; with one site, cross-validated by
track). It reports both rankings, their rank correlations (Spearman, Kendall) with bootstrap
intervals resampling the test tracks of both sides, each model's sim - real difference with its
interval, and for each pair of models whether the two sides agree on their order, disagree
(misranked), or cannot tell them apart (tied). Statistics: :mod:`experiments.fidelity_stats`.

Each side is a composition of the study skeleton (:mod:`experiments.study`): its tasks are
cached and resumed like those of ``reproduce``.
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np

from .fidelity_stats import (
    MEASURES,
    N_BOOT,
    boot_means,
    correlations,
    interval,
    mean_scores,
    pair_verdicts,
    ranks,
    track_sums,
)
from .io import write_json_atomic, write_text_atomic
from .models import learns, model_label
from .study import QUICK_FACTOR, Study, quick_spec, ran_spec, safe_name

#: the models of a fidelity study unless ``--models`` says otherwise
FIDELITY_MODELS = ("tasnsc", "tasnsc-paper", "asnsc", "knn", "cv")


def _is_scene(p: Path) -> bool:
    return (p / "scene.json").is_file()


def _unique(names: dict, name: str) -> str:
    out, k = name, 2
    while out in names:
        out, k = f"{name}-{k}", k + 1
    return out


def resolve_sim(study: Study, entries, *, factor: float, seed: int) -> dict[str, str]:
    """Scene folders of ``entries``: a scene folder as it is, a preset name (or ``.toml`` file)
    simulated into ``scenes/sim-NAME`` of the study (its duration scaled by ``factor``, its seed
    offset by ``seed``)."""
    from scenarios.spec import SpecError, load_spec

    out: dict[str, str] = {}
    for e in entries:
        p = Path(str(e))
        if _is_scene(p):
            out[_unique(out, p.name)] = str(p)
            continue
        try:
            spec = load_spec(e)
        except SpecError as err:
            raise ValueError(f"--sim {e}: neither a scene folder (no {p / 'scene.json'}) nor a scenario ({err})") \
                from None
        spec = replace(quick_spec(spec, factor) if factor != 1.0 else spec, seed=spec.seed + seed)
        name = _unique(out, spec.name)
        out[name] = study.simulate(str(study.out / "scenes" / f"sim-{name}"), spec)
    return out


def resolve_real(entries) -> dict[str, str]:
    """Scene folders of ``entries`` (a recording imported with ``tasnsc import-sind`` or ``import-csv``)."""
    out: dict[str, str] = {}
    for e in entries:
        p = Path(str(e))
        if not _is_scene(p):
            hint = (" (a SinD recording: import it first with 'tasnsc import-sind --src DIR --out SCENE')"
                    if (p / "Ped_smoothed_tracks.csv").exists() else "")
            raise ValueError(f"--real {e}: not a scene folder (no {p / 'scene.json'}){hint}")
        out[_unique(out, p.name)] = str(p)
    return out


def side_tasks(study: Study, side: str, scenes: dict[str, str], *, folds: int) -> dict[str, list[tuple[str, str]]]:
    """The tasks of one side (``sim`` or ``real``); per model, its result files and their test scenes.

    Several scenes: each scene tested on all its tracks by the model trained on all tracks of the
    others. One scene: ``folds``-fold cross-validation by track. A model that learns nothing:
    every scene once, on all its tracks."""
    seed = study.seed
    out: dict[str, list[tuple[str, str]]] = {}
    for m in study.models:
        name, res = safe_name(m), []
        if not learns(m):
            for b, p in scenes.items():
                src = study.model(m, "", [])
                res.append((study.evaluate(src, p, f"{side}-{name}-{b}-s{seed}.json", split="all", windows=False), b))
        elif len(scenes) == 1:
            (b, p), = scenes.items()
            kfold = {"split_seed": 0, "folds": folds}
            for f in range(folds):
                src = study.model(m, f"{side}-{name}-{b}-fold{f}of{folds}-s{seed}.npz", [p], split="train", fold=f,
                                  **kfold)
                res.append((study.evaluate(src, p, f"{side}-{name}-{b}-fold{f}of{folds}-s{seed}.json", split="test",
                                           fold=f, windows=False, **kfold), b))
        else:
            for b, p in scenes.items():
                train = [q for a, q in scenes.items() if a != b]
                src = study.model(m, f"{side}-{name}-without-{b}-s{seed}.npz", train, split="all")
                res.append((study.evaluate(src, p, f"{side}-{name}-to-{b}-s{seed}.json", split="all", windows=False),
                            b))
        out[m] = res
    return out


def side_samples(results: list[tuple[str, str]], tau: str, measure: str) -> tuple[list, list]:
    """The per-sample ``measure`` at ``tau`` pooled over result files, with their tracks named
    ``scene/track`` (tracks of different scenes kept apart)."""
    vals: list = []
    tracks: list = []
    for path, scene in results:
        m = json.loads(Path(path).read_text())
        smp = ((m.get("decisions") or {}).get(tau) or {}).get("samples") or {}
        if measure not in smp:
            raise ValueError(f"{path}: decision events at tau {tau} s keep no per-sample {measure!r}; "
                             "rerun the study (its results are from an older tasnsc)")
        vals += smp[measure]
        tracks += [f"{scene}/{t}" for t in smp.get("track", [])]
    return vals, tracks


def summarise(sim: dict[str, tuple[list, list]], real: dict[str, tuple[list, list]], *, measure: str, tau: float,
              seed: int = 0, n_boot: int = N_BOOT) -> dict:
    """``fidelity.json``: the scores and intervals of each model on each side, the rankings,
    their rank correlations with intervals, the per-model sim - real differences and the pairs.

    ``sim`` and ``real``: model name -> (per-sample values, track ids) of that side."""
    higher = MEASURES[measure][1]
    names = list(sim)
    s_ids, s_sum, s_cnt = track_sums(sim)
    r_ids, r_sum, r_cnt = track_sums({m: real[m] for m in names})
    s_mean, r_mean = mean_scores(s_sum, s_cnt), mean_scores(r_sum, r_cnt)
    s_boot = boot_means(s_sum, s_cnt, n_boot=n_boot, seed=seed)
    r_boot = boot_means(r_sum, r_cnt, n_boot=n_boot, seed=seed + 1)
    ok = np.isfinite(s_mean) & np.isfinite(r_mean)
    kept = [n for n, k in zip(names, ok) if k]
    s_rank, r_rank = ranks(s_mean[ok], higher), ranks(r_mean[ok], higher)
    models: dict = {}
    for i, n in enumerate(names):
        k = kept.index(n) if n in kept else None
        models[n] = {"label": " ".join(x for x in model_label(n) if x and x != "-"),
                     "sim": _num(s_mean[i]), "sim_ci": interval(s_boot[:, i]),
                     "real": _num(r_mean[i]), "real_ci": interval(r_boot[:, i]),
                     "sim_rank": None if k is None else float(s_rank[k]),
                     "real_rank": None if k is None else float(r_rank[k]),
                     "diff": _num(s_mean[i] - r_mean[i]), "diff_ci": interval(s_boot[:, i] - r_boot[:, i]),
                     "n_sim": int(s_cnt[:, i].sum()), "n_real": int(r_cnt[:, i].sum())}
    corr = correlations(s_mean[ok], r_mean[ok], s_boot[:, ok], r_boot[:, ok])
    pairs = pair_verdicts(kept, s_boot[:, ok], r_boot[:, ok], s_mean[ok], r_mean[ok], higher)
    return {"measure": measure, "tau": float(tau), "higher_is_better": higher, "models": models, **corr,
            "n_sim": len(s_ids), "n_real": len(r_ids),
            "n_sim_events": int(s_cnt.sum(axis=0).max(initial=0)),
            "n_real_events": int(r_cnt.sum(axis=0).max(initial=0)),
            "n_boot": n_boot, "excluded": [n for n in names if n not in kept],
            "pairs": pairs, "pair_counts": {v: sum(p["verdict"] == v for p in pairs)
                                            for v in ("agree", "misranked", "tied")}}


def _num(x) -> float | None:
    return float(x) if np.isfinite(x) else None


def _f(v, fmt: str) -> str:
    return "–" if v is None else format(v, fmt)


def fidelity_markdown(res: dict) -> str:
    """``fidelity.md``: the two rankings side by side, the correlations and the pairs."""
    label, higher = MEASURES[res["measure"]]
    fmt = ".1f" if res["measure"] == "manoeuvre_accuracy" else ".2f"
    order = sorted(res["models"], key=lambda n: (res["models"][n]["real_rank"] is None,
                                                res["models"][n]["real_rank"] or 0))
    lines = [f"Measure: {label} at decision events, tau = {res['tau']:g} s ({'higher' if higher else 'lower'} "
             f"is better). Test tracks: {res['n_sim']} in simulation, {res['n_real']} at the real sites; "
             "95% intervals by a bootstrap over test tracks.", "",
             "| model | sim [95% CI] | sim rank | real [95% CI] | real rank | sim - real [95% CI] |",
             "|---|---|---|---|---|---|"]
    for n in order:
        m = res["models"][n]
        lines.append(f"| {n} | {_f(m['sim'], fmt)} [{_f(m['sim_ci'][0], fmt)}, {_f(m['sim_ci'][1], fmt)}] "
                     f"| {_f(m['sim_rank'], 'g')} | {_f(m['real'], fmt)} [{_f(m['real_ci'][0], fmt)}, "
                     f"{_f(m['real_ci'][1], fmt)}] | {_f(m['real_rank'], 'g')} | {_f(m['diff'], '+' + fmt)} "
                     f"[{_f(m['diff_ci'][0], '+' + fmt)}, {_f(m['diff_ci'][1], '+' + fmt)}] |")
    c = res["pair_counts"]
    lines += ["", f"Spearman {_f(res['spearman'], '+.2f')} [{_f(res['spearman_ci'][0], '+.2f')}, "
              f"{_f(res['spearman_ci'][1], '+.2f')}], Kendall {_f(res['kendall'], '+.2f')} "
              f"[{_f(res['kendall_ci'][0], '+.2f')}, {_f(res['kendall_ci'][1], '+.2f')}] over "
              f"{len(res['models']) - len(res['excluded'])} models.", "",
              f"Pairs of models: {c['agree']} ordered alike on both sides, {c['misranked']} misranked (both sides "
              f"tell them apart, in opposite orders), {c['tied']} tied (at least one side cannot tell them apart)."]
    bad = [p for p in res["pairs"] if p["verdict"] == "misranked"]
    if bad:
        lines.append("Misranked: " + "; ".join(f"{p['a']} vs {p['b']} (sim {p['sim_diff']:+.2f}, real "
                                               f"{p['real_diff']:+.2f})" for p in bad) + ".")
    if res["excluded"]:
        lines.append(f"Left out (no score on one side): {', '.join(res['excluded'])}.")
    return "\n".join(lines) + "\n"


def fidelity(out: Path, sim, real, *, models=FIDELITY_MODELS, tau: float = 2.0, measure: str = "manoeuvre_accuracy",
             folds: int = 5, quick: bool = False, scale: float | None = None, seed: int = 0,
             params: dict | None = None, workers: int | None = None, ray_address: str | None = None,
             progress: bool = True, n_boot: int = N_BOOT) -> dict:
    """Run the fidelity study into ``out``: ``fidelity.json``, ``fidelity.md``, ``fidelity.png``,
    ``config.json`` (see the module docstring). ``sim``: scene folders or scenario presets;
    ``real``: scene folders."""
    if measure not in MEASURES:
        raise ValueError(f"--measure {measure!r}: expected one of {', '.join(MEASURES)}")
    if len(models) < 2:
        raise ValueError(f"--models {','.join(models)}: a ranking needs at least two models")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    study = Study(out, models, params=params, seed=seed, taus=[tau])
    real_scenes = resolve_real(real)
    factor = scale if scale is not None else (QUICK_FACTOR if quick else 1.0)
    sim_scenes = resolve_sim(study, sim, factor=factor, seed=seed)
    sim_res = side_tasks(study, "sim", sim_scenes, folds=folds)
    real_res = side_tasks(study, "real", real_scenes, folds=folds)
    study.run(desc="fidelity", workers=workers, ray_address=ray_address, progress=progress)
    key = f"{float(tau):g}"
    res = summarise({m: side_samples(sim_res[m], key, measure) for m in models},
                    {m: side_samples(real_res[m], key, measure) for m in models},
                    measure=measure, tau=tau, seed=seed, n_boot=n_boot)
    res["sim_scenes"], res["real_scenes"] = sim_scenes, real_scenes
    res["protocol"] = {side: ("each scene tested on all its tracks by a model trained on all tracks of the others"
                              if len(sc) > 1 else f"{folds}-fold cross-validation by track")
                       for side, sc in (("sim", sim_scenes), ("real", real_scenes))}
    write_json_atomic(out / "fidelity.json", res)
    write_text_atomic(out / "fidelity.md", fidelity_markdown(res))
    from .fidelity_plot import fidelity_figure

    fidelity_figure(res, out / "fidelity.png")
    study.write_config("fidelity", sim=[str(s) for s in sim], real=[str(r) for r in real], measure=measure, tau=tau,
                       folds=folds, quick=quick, scale=factor, seed=seed, n_boot=n_boot,
                       sim_scenarios={k: ran_spec(v) for k, v in sim_scenes.items()
                                      if Path(v).is_relative_to(out)})
    from .report import write_report

    write_report(out, "fidelity")
    return res

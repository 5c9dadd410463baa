"""Prediction benchmark: latency per walker (single and batched) and training time.

Run: ``tasnsc bench predict``. Data: the synthetic four-corner intersection
(:mod:`tasnsc.data.synthetic`), so the numbers need no SUMO run. Medians and p95 are printed.
"""

from __future__ import annotations

import time

import numpy as np


def _timeit(fn, repeats: int) -> np.ndarray:
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return np.array(out)


#: the stages of a TASNSC / ASNSC prediction that ``bench predict --stages`` times: (module, attribute,
#: label); a stage's time includes the stages inside it (indented)
STAGES = (
    ("tasnsc.predictors.patterns", "standing_and_cv", "standing walkers, constant-velocity paths"),
    ("tasnsc.curbside.frame", "FrameStack.to_curb", "world -> curbside"),
    ("tasnsc.predictors.patterns", "predict_in_frame", "prediction in the learning frame"),
    ("tasnsc.learning.inference", "pattern_log_weights", "  pattern weights (scoring.pattern_log_weights)"),
    ("tasnsc.learning.gp", "FlowFieldStack.loglik", "    GP likelihood"),
    ("tasnsc.learning.scoring", "PositionDensity.__call__", "    position density"),
    ("tasnsc.learning.rollout", "ExemplarBank.paths", "  exemplar paths"),
    ("tasnsc.learning.rollout", "ExemplarBank.neighbours", "    neighbour search (k-d tree)"),
    ("tasnsc.learning.rollout", "align_to_motion", "    pace and heading alignment"),
    ("tasnsc.learning.rollout", "group_futures_batch", "    grouping into paths"),
    ("tasnsc.curbside.frame", "FrameStack.to_world", "curbside -> world"),
)


def stage_times(model, samples, corners) -> dict[str, float]:
    """Median time (us) per single prediction of each of :data:`STAGES` (inclusive), and the
    whole prediction's as ``"total"``, over ``samples`` (objects with ``obs``, ``corner_id`` and
    ``signal``) predicted one by one. The stages are timed by wrapping them for the duration of
    the call (the wrappers add about a microsecond each); they are restored afterwards.
    """
    import importlib

    spent: dict[str, float] = {}
    saved = []

    def timed(fn, label):
        def wrapper(*a, **k):
            t0 = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                spent[label] = spent.get(label, 0.0) + time.perf_counter() - t0
        return wrapper

    for mod, attr, label in STAGES:
        owner = importlib.import_module(mod)
        *path, name = attr.split(".")
        for part in path:
            owner = getattr(owner, part)
        fn = owner.__dict__[name] if name in owner.__dict__ else getattr(owner, name)
        saved.append((owner, name, fn))
        setattr(owner, name, timed(fn, label))
    rows = []
    try:
        for smp in samples:
            spent.clear()
            t0 = time.perf_counter()
            model.predict(smp.obs, corners[smp.corner_id], smp.signal)
            rows.append({"total": time.perf_counter() - t0, **spent})
    finally:
        for owner, name, fn in reversed(saved):
            setattr(owner, name, fn)
    labels = ["total"] + [label for _, _, label in STAGES]
    return {k: 1e6 * float(np.median([r.get(k, 0.0) for r in rows])) for k in labels if any(k in r for r in rows)}


def bench_predict(n_train: int = 400, n_test: int = 300, train_sizes=(1000,), seed: int = 0,
                  batch: int = 50, stages: bool = False) -> dict:
    from tasnsc import ASNSC, TASNSC, ConstantVelocity, CurbsideKNN, entry_events, sliding_windows
    from tasnsc.data.synthetic import make_intersection

    train = make_intersection(90.0, n_train, seed=seed)
    test = make_intersection(90.0, n_test, seed=seed + 1)
    events, _ = entry_events(test)
    windows = sliding_windows(test)
    results = {}
    print(f"training set: {n_train} trajectories; test: {len(events)} corner events, {len(windows)} windows")
    for name, model in (("tasnsc", TASNSC(seed=seed)), ("tasnsc-signal", TASNSC(use_signal=True, seed=seed)),
                        ("asnsc", ASNSC(seed=seed)), ("knn", CurbsideKNN(seed=seed)), ("cv", ConstantVelocity())):
        t0 = time.perf_counter()
        model.fit(train)
        fit_s = time.perf_counter() - t0
        corners = {c.id: c for c in test.corners}
        for e in events[:20]:  # warm-up: first calls pay for allocation and caches
            model.predict(e.obs, corners[e.corner_id], e.signal)
        single = np.array([_timeit(lambda e=e, m=model, cs=corners: m.predict(e.obs, cs[e.corner_id], e.signal), 1)[0]
                           for e in events])
        chunks = [windows[i:i + batch] for i in range(0, len(windows) - batch + 1, batch)][:20]
        batched = np.array([_timeit(lambda c=c, m=model, cs=corners: m.predict_batch([s.obs for s in c],
                                                                                   [cs[s.corner_id] for s in c],
                                                                                   [s.signal for s in c]), 1)[0]
                            for c in chunks])
        results[name] = {"fit_s": fit_s, "single_median_ms": 1e3 * np.median(single),
                         "single_p95_ms": 1e3 * np.percentile(single, 95),
                         f"batch{batch}_median_ms": 1e3 * np.median(batched),
                         f"batch{batch}_p95_ms": 1e3 * np.percentile(batched, 95)}
        r = results[name]
        print(f"{name:14s} fit {fit_s:6.1f} s | single: median {r['single_median_ms']:.2f} ms, "
              f"p95 {r['single_p95_ms']:.2f} ms | batch of {batch}: median {r[f'batch{batch}_median_ms']:.2f} ms, "
              f"p95 {r[f'batch{batch}_p95_ms']:.2f} ms", flush=True)
        if stages and name in ("tasnsc", "asnsc"):
            r["stages_us"] = st = stage_times(model, events, corners)
            print(f"  {name} single prediction by stage (median us, inclusive; the wrappers add ~1 us each):")
            for label, us in st.items():
                print(f"    {label:48s} {us:7.1f}")
    for n in train_sizes:
        big = make_intersection(90.0, n, seed=seed + 2)
        for name, model in (("tasnsc", TASNSC(seed=seed)), ("asnsc", ASNSC(seed=seed))):
            t0 = time.perf_counter()
            model.fit(big)
            dt = time.perf_counter() - t0
            results[f"train_{name}_{n}_s"] = dt
            print(f"training {name} on {n} trajectories: {dt:.1f} s", flush=True)
    return results


def _fit_peak_memory(n: int, model: str, seed: int) -> dict:
    """In a fresh (spawned) process: fit ``model`` on ``n`` synthetic trajectories; peak RSS in MB."""
    import resource

    from experiments.models import make_model
    from tasnsc.data.synthetic import make_intersection

    scene = make_intersection(90.0, n, seed=seed)
    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t0 = time.perf_counter()
    make_model(model, seed).fit(scene)
    fit_s = time.perf_counter() - t0
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return {"fit_s": fit_s, "peak_mb": peak / 1024, "before_fit_mb": base / 1024}


def bench_memory(sizes=(1000, 5000, 20000), models=("tasnsc",), seed: int = 0) -> list[dict]:
    """Peak resident memory of fitting each model on ``sizes`` synthetic trajectories, each fit in a
    fresh Python process (Linux ``ru_maxrss``; the scene itself is included, reported apart)."""
    import multiprocessing

    rows = []
    ctx = multiprocessing.get_context("spawn")  # a fresh interpreter per fit: its own peak
    for model in models:
        for n in sizes:
            print(f"fitting {model} on {n} trajectories in a fresh process ...", flush=True)
            with ctx.Pool(1) as pool:
                row = {"model": model, "trajectories": n, **pool.apply(_fit_peak_memory, (n, model, seed))}
            rows.append(row)
            print(f"{model:10s} {n:6d} trajectories: fit {row['fit_s']:7.1f} s, peak {row['peak_mb']:7.0f} MB "
                  f"(scene and imports {row['before_fit_mb']:.0f} MB)", flush=True)
    return rows


def _sim_spec(peds_per_hour: float, duration_s: float, model: str, step_s: float | None):
    """The orthogonal preset with ``model`` walking a crowd of ``peds_per_hour`` on 5 m sidewalks."""
    from dataclasses import replace

    from scenarios.spec import load_spec

    base = load_spec("orthogonal")
    peds = replace(base.pedestrians, model=model, **({"step_s": step_s} if step_s is not None else {}))
    return base.with_overrides(duration_s=duration_s, sidewalk_width=5.0, pedestrians=peds,
                               demand=replace(base.demand, peds_per_hour=peds_per_hour))


def _sim_run(spec, seed: int) -> tuple[float, float, float, int]:
    """One recorded run: (wall s, loop s, median walkers present in the second half, trajectories)."""
    import tempfile
    from pathlib import Path

    from sim import simulate as simmod

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        rec = simmod.run(spec.with_overrides(seed=seed), Path(tmp), progress=False)
        tracks = rec.tracks
        wall = time.perf_counter() - t0
    per_t = tracks.groupby("t").size()
    present = float(per_t[per_t.index > spec.duration_s / 2].median())
    return wall, rec.timing.loop_s, present, tracks["track_id"].nunique()


def _sim_summary(spec, runs: list[tuple[float, float, float, int]]) -> dict:
    """The medians of ``runs`` (see :func:`_sim_run`), printed."""
    walls, loops, present, trajs = (np.array(x, float) for x in zip(*runs))
    duration_s, peds, model = spec.duration_s, spec.pedestrians, spec.pedestrians.model
    wall, loop = float(np.median(walls)), float(np.median(loops))
    out = {"model": model, "jupedsim_step_s": peds.step_s if model in ("jupedsim", "sumo-jupedsim") else None,
           "loop_sim_s_per_wall_s": duration_s / loop, "end_to_end_sim_s_per_wall_s": duration_s / wall,
           "trajectories_per_wall_s": float(np.median(trajs)) / wall,
           "pedestrians_present_median": float(np.median(present)), "wall_s_median": wall, "loop_s_median": loop}
    what = f"{model}" + (f" (JuPedSim step {peds.step_s:g} s)" if model in ("jupedsim", "sumo-jupedsim") else "")
    print(f"{what}: {duration_s:g} simulated s at 0.1 s with a median "
          f"{out['pedestrians_present_median']:.0f} pedestrians present "
          f"(second half), median of {len(runs)} runs:\n"
          f"  step + record loop: {loop:.2f} s -> {out['loop_sim_s_per_wall_s']:.0f}x real time\n"
          f"  end to end (netconvert, demand, loop, tables): {wall:.2f} s -> "
          f"{out['end_to_end_sim_s_per_wall_s']:.0f}x real time, "
          f"{out['trajectories_per_wall_s']:.1f} trajectories per wall s")
    return out


def bench_simulation(peds_per_hour: float = 6500.0, duration_s: float = 600.0, repeats: int = 3,
                     model: str = "jupedsim", step_s: float | None = None) -> dict:
    """Recording speed through libsumo at 0.1 s with many walkers present: median of ``repeats`` runs
    with pedestrian ``model`` (JuPedSim at update interval ``step_s``, default the preset's)."""
    return bench_simulations((model,), peds_per_hour, duration_s, repeats, step_s)[model]


def bench_simulations(models, peds_per_hour: float = 6500.0, duration_s: float = 600.0, repeats: int = 3,
                      step_s: float | None = None) -> dict[str, dict]:
    """:func:`bench_simulation` for each of ``models``, their runs interleaved (run ``r`` of every model,
    then run ``r + 1``: on a shared machine, a slow spell then slows them all, not one model)."""
    specs = {m: _sim_spec(peds_per_hour, duration_s, m, step_s) for m in models}
    runs: dict[str, list] = {m: [] for m in models}
    for r in range(repeats):
        for m in models:
            runs[m].append(_sim_run(specs[m], seed=r))
    return {m: _sim_summary(specs[m], runs[m]) for m in models}


def bench_env(model=None, peds: int = 20, steps: int = 300) -> dict:
    """Environment steps per second with TASNSC predictions for ``peds`` pedestrians per step."""
    import tempfile
    from pathlib import Path

    import gymnasium as gym
    import numpy as np

    import sim  # noqa: F401

    with tempfile.TemporaryDirectory() as tmp:
        if model is None:
            from experiments.planners import train_default_model

            model = train_default_model(Path(tmp), duration_s=600.0)
        env = gym.make("tasnsc/PedestrianCrossing-v0", predictor=str(model), max_peds=peds, peds_per_hour=6000.0,
                       time_limit_s=steps * 0.1 + 5)
        try:
            env.reset(seed=0)
            dts, n_peds, lat = [], [], []
            for _ in range(steps):
                t0 = time.perf_counter()
                obs, r, term, trunc, info = env.step(np.array([0.0], np.float32))  # creep: stays among walkers
                dts.append(time.perf_counter() - t0)
                n_peds.append(info["n_pedestrians"])
                lat.append(info["prediction_latency_s"])
                if term or trunc:
                    env.reset(seed=len(dts))
        finally:
            env.close()
    out = {"steps_per_s": 1.0 / float(np.median(dts)), "median_step_ms": 1e3 * float(np.median(dts)),
           "median_pedestrians": float(np.median(n_peds)), "median_prediction_ms": 1e3 * float(np.median(lat))}
    print(f"{steps} steps, median {out['median_pedestrians']:.0f} pedestrians predicted per step: "
          f"median step {out['median_step_ms']:.2f} ms -> {out['steps_per_s']:.0f} steps/s "
          f"(prediction {out['median_prediction_ms']:.2f} ms of it)")
    return out


def bench_transfer(geometry: str = "curbside", seeds: int = 3, n_train: int = 250, n_test: int = 200,
                   train_angle: float = 90.0, test_angle: float = 60.0) -> dict:
    """Synthetic transfer check: TASNSC and ASNSC trained at ``train_angle`` or ``test_angle``, tested at
    ``test_angle`` (mean accuracy over ``seeds`` training draws)."""
    import numpy as np

    from tasnsc import ASNSC, TASNSC
    from tasnsc.data.synthetic import make_intersection
    from tasnsc.evaluation.evaluate import evaluate

    test = make_intersection(test_angle, n_test, seed=100, geometry=geometry)
    acc = {}
    for s in range(seeds):
        for angle in (train_angle, test_angle):
            train = make_intersection(angle, n_train, seed=10 * (1 + int(angle == test_angle)) + s, geometry=geometry)
            for name, model in (("TASNSC", TASNSC(seed=s)), ("ASNSC", ASNSC(seed=s))):
                acc.setdefault(f"{name} {angle:g}->{test_angle:g}", []).append(
                    evaluate(model.fit(train), test, windows=False)["accuracy"])
    out = {k: float(np.mean(v)) for k, v in acc.items()}
    print(f"synthetic corners, geometry={geometry}, {seeds} seeds, mean corner-event accuracy:")
    for k, v in out.items():
        print(f"  {k:22s} {v:5.1f}%  (seeds: {', '.join(f'{x:.1f}' for x in acc[k])})")
    return out


def bench_quality(models=("tasnsc", "tasnsc-paper", "knn", "cv"), *, geometry: str = "physical", cue: float = 0.8,
                  n_tracks: int = 400, seeds: int = 1, params: dict | None = None, validation: bool = False,
                  progress: bool = True):
    """Predictor quality on synthetic corners with an intent cue: train 90 -> test 90, 90 -> 60 and
    60 -> 60 (separate generator seeds for training and test), corner events and windows.

    ``validation``: test on validation draws (seeds 500+) instead of the test draws (seeds 900+),
    for choosing parameters without looking at the test scenes. Prints one row per model and case."""
    import pandas as pd
    from tqdm import tqdm

    from experiments.models import make_model
    from tasnsc.data.synthetic import make_intersection
    from tasnsc.evaluation.evaluate import evaluate

    takers = [m for m in models if m.startswith("tasnsc")]
    if params and not takers:
        raise ValueError(f"--param/--params {params}: bench quality sets them on the TASNSC models only, and "
                         f"--models {','.join(models)} has none (they would be ignored); add tasnsc to --models")
    for name in takers:  # a bad parameter fails here, before any scene is drawn
        make_model(name, 0, params)
    base = 500 if validation else 900
    tests = {a: make_intersection(a, n_tracks // 2, seed=base + int(a), geometry=geometry, cue=cue)
             for a in (90.0, 60.0)}
    cases = [(90.0, 90.0), (90.0, 60.0), (60.0, 60.0)]
    rows = []
    bar = tqdm(total=seeds * len(cases) * len(models), desc="bench quality", disable=not progress)
    for s in range(seeds):
        trains = {a: make_intersection(a, n_tracks, seed=10 * s + int(a), geometry=geometry, cue=cue)
                  for a in (90.0, 60.0)}
        for name in models:
            fitted = {}
            for tr, te in cases:
                if tr not in fitted:
                    fitted[tr] = make_model(name, s, params if name.startswith("tasnsc") else None).fit(trains[tr])
                m = evaluate(fitted[tr], tests[te], seed=s, max_windows=1000)
                w = m["windows"]
                rows.append({"model": name, "case": f"{tr:g}->{te:g}", "seed": s, "acc": m["accuracy"],
                             "top1": m["top1"], "fixed": m["fixed_heading_accuracy"], "ade": m["ade"],
                             "fde": m["fde"], "nll5": m["nll_5s"], "fallback": m["fallback_share"],
                             "win_acc": w["accuracy"], "win_fde": w["fde"], "n": m["n_samples"]})
                bar.update()
    bar.close()
    df = pd.DataFrame(rows).groupby(["case", "model"], sort=False).mean(numeric_only=True).drop(columns="seed")
    print(f"synthetic corners, geometry={geometry}, cue={cue:g}, {n_tracks} training tracks, {seeds} seed(s)"
          f"{' [validation draws]' if validation else ''}:")
    print(df.to_string(float_format=lambda v: f"{v:.2f}"))
    return df

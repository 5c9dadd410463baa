"""``tasnsc`` subcommands for predictors: train, calibrate, evaluate, tune, robustness, plot-model,
models, check-predictor."""

from __future__ import annotations

from pathlib import Path

from experiments.cliargs import (
    check_out_file,
    check_out_folder,
    param_value,
    parse_params,
)
from experiments.models import (
    fit_model,
    fit_on_train_split,
    is_model_file,
    make_model,
    split_scene,
)


def cmd_train(args) -> int:
    import time

    from experiments.plugins import can_save
    from tasnsc import load_scene

    model = make_model(args.model, args.seed, parse_params(args.param, args.params))
    check_out_file(args.out, force=args.force)
    if not can_save(model):
        raise ValueError(f"--model {args.model}: {type(model).__name__} is not a tasnsc.Predictor, so it cannot be "
                         "written to a model file; evaluate it directly: tasnsc evaluate --model "
                         f"{args.model} --scene DIR (it is trained there, on the scene's train split)")
    scenes = []
    for d in args.scene:
        sc, _ = split_scene(load_scene(d, bad_tracks=args.bad_tracks), args.split, args.test_frac, args.split_seed)
        scenes.append(sc)
    t0 = time.perf_counter()
    _, counts = fit_model(model, scenes)
    model.save(args.out)
    extra = ""
    if hasattr(model, "patterns_"):
        extra = (f", {len(model.atoms_)} atoms, {len(model.patterns_)} motion patterns from "
                 f"{model.n_train_trajectories_} trajectories")
        r = getattr(model, "field_report_", {})
        if r:
            extra += (f" (GP fields at a bound: {r['flat']} flat, {r['length_at_lower']} / {r['length_at_upper']} "
                      "with a "
                      f"length scale at its lower / upper end, {r['noise_at_floor']} at the noise floor)")
    if counts and counts["stationary_skipped"]:
        extra += f" ({counts['stationary_skipped']} stationary trajectories skipped)"
    if getattr(model, "cv_weight_", 0.0) > 0:
        extra += f"; constant-velocity path weight {model.cv_weight_:.2f}"
    print(f"trained {args.model} in {time.perf_counter() - t0:.1f} s{extra} -> {args.out}")
    return 0


def cmd_calibrate(args) -> int:
    import numpy as np

    from tasnsc import load_scene
    from tasnsc.predictors.calibration import calibrate_cv_weight
    from tasnsc.predictors.persist import read_model

    src = Path(args.model)
    if not src.is_file():
        raise ValueError(f"--model {args.model}: no such model file; expected one written by 'tasnsc train'")
    if Path(args.out).resolve() == src.resolve():
        raise ValueError(f"--out {args.out}: is the --model file; write the calibrated model to a new file")
    out = check_out_file(args.out, suffixes=(".npz",), force=args.force)
    model = read_model(src)
    if not hasattr(model, "cv_weight_"):
        raise ValueError(f"--model {args.model}: a {type(model).__name__} model has no constant-velocity weight to "
                         "calibrate; expected a TASNSC or ASNSC model file")
    scenes = []
    for d in args.scene:
        sc, _ = split_scene(load_scene(d, bad_tracks=args.bad_tracks), args.split, args.test_frac, args.split_seed)
        if args.tracks is not None:
            ids = sc.tracks["track_id"].unique()
            if len(ids) > args.tracks:
                rng = np.random.default_rng(args.seed)
                sc = sc.subset(sorted(rng.choice(ids, args.tracks, replace=False).tolist()))
        scenes.append(sc)
    info = calibrate_cv_weight(model, scenes, max_windows=args.windows, seed=args.seed)
    model.save(out)
    print(f"constant-velocity weight {info['before']:.2f} -> {info['cv_weight']:.2f}, fitted on {info['windows']} "
          f"sliding windows of {info['tracks']} tracks ({args.split} split of {', '.join(args.scene)}) -> {out}")
    return 0


def cmd_evaluate(args) -> int:
    from experiments.plugins import describe
    from experiments.results import mark_empty
    from tasnsc import ProtocolConfig, load_scene
    from tasnsc.evaluation.evaluate import evaluate
    from tasnsc.predictors.persist import read_model

    out = check_out_folder(args.out)
    trained_here = not is_model_file(args.model)
    if trained_here:  # a model name or plugin: trained in this process, not cached
        model = make_model(args.model, args.split_seed, parse_params(args.param, args.params))
        check_windows(model, args)
        src = args.train_scene or args.scene
        fit_on_train_split(model, src, test_frac=args.test_frac, split_seed=args.split_seed, bad_tracks=args.bad_tracks)
        print(f"trained {args.model} in this process on the train split of {src} (not cached)")
    else:
        model = read_model(args.model)
        check_windows(model, args)
    scene, split = split_scene(load_scene(args.scene, bad_tracks=args.bad_tracks), args.split, args.test_frac,
                               args.split_seed)
    cfg = ProtocolConfig(obs_s=args.obs, fut_s=args.future, zone_m=args.zone, stride_s=args.stride)
    metrics = mark_empty(evaluate(model, scene, cfg, windows=not args.no_windows, seed=args.split_seed))
    win_n = metrics.get("windows", {}).get("n_samples", 0)
    if metrics["n_samples"] == 0 and win_n == 0:
        sk = ", ".join(f"{v} {k.replace('_', ' ')}" for k, v in metrics["skipped"].items())
        raise ValueError(f"{args.scene}: nothing to score with --obs {args.obs:g} s and --future {args.future:g} s: "
                         f"0 corner entry events (skipped: {sk}) and 0 sliding windows in the {split['used']} split "
                         f"({len(scene.track_list)} tracks); shorten the windows or use another scene "
                         "(nothing was written)")
    params = model.get_params() if hasattr(model, "get_params") else {}
    metrics["model"] = {"file": None if trained_here else str(args.model), "spec": str(args.model),
                        "trained_in_process": trained_here, **describe(model), "params": params}
    metrics["scene"] = {"folder": str(args.scene), "name": scene.name}
    metrics["protocol"] = cfg.to_dict()
    from experiments.io import write_json_atomic

    write_json_atomic(out / "split.json", {"seed": args.split_seed, "test_frac": args.test_frac, **split})
    write_json_atomic(out / "metrics.json", metrics)
    n_tracks = scene.tracks["track_id"].nunique()
    w = metrics.get("windows")
    if w is not None and w.get("n_samples"):
        print(f"{scene.name}: {w['n_samples']} sliding windows of {w.get('n_tracks', n_tracks)} tracks, accuracy "
              f"{w['accuracy']:.1f}%, ADE/FDE {w['ade']:.2f}/{w['fde']:.2f} m")
    if metrics["n_samples"] == 0:
        print(f"{scene.name}: no corner entry events in the {split['used']} split ({n_tracks} tracks); EMPTY: "
              f"{metrics['empty']}; only the sliding windows measure this scene (real recordings start at the kerb: "
              f"use --split all or a larger --test-frac for events) -> {out / 'metrics.json'}")
        return 0
    print(f"{scene.name}: {metrics['n_samples']} corner events, accuracy {metrics['accuracy']:.1f}%, "
          f"MHD {metrics['mhd']:.2f} m, ADE/FDE {metrics['ade']:.2f}/{metrics['fde']:.2f} m, "
          f"median {1000 * metrics['median_predict_s']:.2f} ms/prediction -> {out / 'metrics.json'}")
    return 0


def check_windows(model, args) -> None:
    """Refuse windows the model cannot predict: a future past its horizon, an observation shorter
    than two of its steps, a stride shorter than one step."""
    horizon = getattr(model, "horizon_s", None)
    dt = getattr(model, "dt", 0.1)
    name = f"{type(model).__name__} model {args.model}"
    if horizon is not None and args.future > horizon + 1e-9:
        raise ValueError(f"--future {args.future:g} s: the {name} predicts {horizon:g} s ahead; "
                         f"expected --future in (0, {horizon:g}] s")
    if args.future < dt - 1e-9:
        raise ValueError(f"--future {args.future:g} s: shorter than one step of the {name} ({dt:g} s); "
                         f"expected --future >= {dt:g} s")
    if args.obs < dt - 1e-9:
        raise ValueError(f"--obs {args.obs:g} s: the {name} needs at least two observed positions; "
                         f"expected --obs >= {dt:g} s (one step)")
    if args.stride < dt - 1e-9:
        raise ValueError(f"--stride {args.stride:g} s: shorter than one step of the {name} ({dt:g} s); "
                         f"expected --stride >= {dt:g} s")


def cmd_tune(args) -> int:

    from experiments.tune import tune
    from tasnsc import load_scene

    grid = {}
    for g in args.grid:
        name, eq, values = g.partition("=")
        if not eq or not values.strip():
            raise ValueError(f"--grid {g!r}: expected NAME=V1,V2,...")
        grid[name.strip()] = [param_value(v) for v in values.split(",")]
    if not grid:
        grid = {"n_atoms": [int(v) for v in args.atoms], "lam": [float(v) for v in args.lams]}
    scenes = [split_scene(load_scene(d, bad_tracks=args.bad_tracks), "train", args.test_frac, args.split_seed)[0]
              for d in args.scene]
    df = tune(scenes, model=args.model, grid=grid, seed=args.seed, progress=not args.quiet)
    print(df.to_string(index=False, float_format=lambda v: f"{v:.3g}"))
    best = {k: (v.item() if hasattr(v, "item") else v) for k, v in ((k, df[k].iloc[0]) for k in grid)}
    print(f"best (validation score {df.iloc[0].score:.1f}%): " + " ".join(f"--param {k}={v}" for k, v in best.items()))
    if args.out:
        from experiments.io import write_json_atomic

        write_json_atomic(args.out, best)
        print(f"wrote {args.out} (use: tasnsc train --params {args.out} ...)")
    return 0


def cmd_robustness(args) -> int:
    from experiments.robustness import KINDS, crossover_lines, robustness
    from tasnsc import ConstantVelocity, load_scene
    from tasnsc.predictors.persist import read_model

    out = check_out_folder(args.out)
    kinds = {}
    for k in args.kinds.split(","):
        k = k.strip()
        if k not in KINDS:
            raise ValueError(f"--kinds: unknown kind {k!r}; expected some of {', '.join(KINDS)}")
        kinds[k] = KINDS[k]
    scene, _ = split_scene(load_scene(args.scene), args.split, args.test_frac, args.split_seed)
    estimated = None
    if args.corners:
        from tasnsc.data.adapters.csv import read_corners_file

        estimated = read_corners_file(args.corners)[0]
    models = {}
    for spec in args.model:
        if is_model_file(spec):
            models[Path(spec).stem] = read_model(spec)
        else:
            src = args.train_scene or args.scene
            models[spec] = fit_on_train_split(make_model(spec, args.split_seed), src, test_frac=args.test_frac,
                                              split_seed=args.split_seed)
            print(f"trained {spec} in this process on the train split of {src} (not cached)")
    models.setdefault("cv", ConstantVelocity())
    summary = robustness(models, scene, out, kinds=kinds, draws=args.draws, seed=args.seed, progress=not args.quiet,
                         estimated=estimated)
    print(summary.to_string(index=False, float_format=lambda v: f"{v:.2f}"))
    for line in crossover_lines(summary, kinds):
        print(line)
    print(f"-> {out / 'robustness.csv'}, {out / 'robustness.png'}")
    return 0


def cmd_plot_model(args) -> int:
    from experiments.model_plots import plot_model
    from tasnsc import load_scene
    from tasnsc.predictors.persist import read_model

    out = check_out_folder(args.out)
    scene = load_scene(args.scene) if args.scene else None
    for p in plot_model(read_model(args.model), out, scene, args.corner):
        print(f"wrote {p}")
    return 0


def cmd_models(args) -> int:
    from experiments.plugins import available_models

    for m in available_models():
        print(f"{m['name']:16s} {m['kind']:12s} {m['target']}")
    print("also: any module.path:ClassName following the predictor protocol (tasnsc.Predictor)")
    return 0


def cmd_check_predictor(args) -> int:
    from experiments.contract import check_predictor

    fails = check_predictor(args.spec, parse_params(args.param, args.params), seed=args.seed)
    for f in fails:
        print(f"FAIL {args.spec}: {f}")
    if fails:
        print(f"{args.spec}: {len(fails)} rule(s) broken")
        return 1
    print(f"{args.spec}: keeps the predictor contract (shapes, weights, world frame, horizon, determinism, save/load)")
    return 0

"""``tasnsc`` subcommands for predictors: train, calibrate, evaluate, tune, plot-model, models,
check-predictor."""

from __future__ import annotations

from pathlib import Path

from experiments.cliargs import (
    MAX_TRACKS,
    PARAM_COMMANDS,
    SEED,
    WINDOW_S,
    ZONE_M,
    _HelpFormatter,
    check_model_params,
    check_out_file,
    number,
    number_list,
    param_value,
    parse_params,
)
from experiments.cliopts import force_opt, param_opts, plugin_opt, split_opts, tau_opt
from experiments.models import (
    MODELS,
    TUNABLE_MODELS,
    fit_model,
    fit_on_train_split,
    is_model_file,
    make_model,
    split_scene,
)


def register(sub) -> None:
    """The predictor subcommands: train, calibrate, evaluate, tune, plot-model, models, check-predictor."""
    fmt = _HelpFormatter
    t = sub.add_parser("train", help="fit a predictor on one or more scene folders", formatter_class=fmt)
    t.add_argument("--scene", action="append", required=True, metavar="DIR", help="scene folder (repeatable)")
    t.add_argument("--model", default="tasnsc", metavar="NAME",
                   help=f"which predictor: {', '.join(MODELS)}, module.path:ClassName, path/to/file.py:ClassName, "
                        "or an entry point of 'tasnsc.predictors' (see 'tasnsc models')")
    t.add_argument("--out", required=True, metavar="FILE", help="model file to write (.npz)")
    t.add_argument("--seed", type=SEED, default=0, help="model seed")
    force_opt(t, "file")
    param_opts(t)
    split_opts(t, "train")
    t.set_defaults(func=cmd_train)

    ca = sub.add_parser("calibrate", formatter_class=fmt,
                        help="refit a TASNSC / ASNSC model's constant-velocity weight on tracks of the site it will "
                             "predict at (its train split by default), leaving what it learned untouched")
    ca.add_argument("--model", required=True, metavar="FILE", help="model file written by 'tasnsc train'")
    ca.add_argument("--scene", action="append", required=True, metavar="DIR",
                    help="scene folder of the target site (repeatable)")
    ca.add_argument("--out", required=True, metavar="FILE", help="calibrated model file to write (.npz); "
                    "not the --model file, and not an existing file unless --force")
    ca.add_argument("--windows", type=number(1, 1_000_000, integer=True), default=2000,
                    help="at most this many sliding windows (seeded draw)")
    ca.add_argument("--tracks", type=number(1, MAX_TRACKS, integer=True), default=None,
                    help="use only this many tracks of the split (seeded draw): how few the site needs")
    ca.add_argument("--seed", type=SEED, default=0, help="seed of the window and track draws")
    force_opt(ca, "file")
    split_opts(ca, "train")
    ca.set_defaults(func=cmd_calibrate)

    e = sub.add_parser("evaluate", help="evaluate a model file on a scene; writes metrics.json",
                       formatter_class=fmt)
    e.add_argument("--model", required=True, metavar="FILE|NAME",
                   help="model file written by 'tasnsc train', or a model name / module:Class / file.py:Class / "
                        "entry point, trained here on the train split of --train-scene (not cached)")
    e.add_argument("--train-scene", default=None, metavar="DIR",
                   help="training scene for --model NAME; None: the --scene folder")
    param_opts(e)
    e.add_argument("--scene", required=True, metavar="DIR", help="scene folder to test on")
    e.add_argument("--out", required=True, metavar="DIR",
                   help="output folder (metrics.json, split.json); new, empty, or written by an earlier evaluate")
    force_opt(e, "folder")
    e.add_argument("--obs", type=WINDOW_S, default=2.5, help="observed window, s")
    e.add_argument("--future", type=WINDOW_S, default=5.0,
                   help="predicted horizon scored, s (at most the model's own horizon). Short clips: a track "
                        "gives samples only if it spans --obs + --future; a --future below the model's horizon "
                        "scores the first seconds of its paths and lets shorter tracks count (metrics.json "
                        "'coverage' says how many tracks were too short)")
    e.add_argument("--zone", type=ZONE_M, default=None, help="corner zone size, m (default: each corner's own)")
    e.add_argument("--stride", type=number(0, 3600, lo_open=True, unit="s"), default=1.0,
                   help="sliding-window stride, s")
    e.add_argument("--no-windows", action="store_true", help="skip the sliding-window sample set")
    tau_opt(e)
    plugin_opt(e)
    split_opts(e, "test")
    e.set_defaults(func=cmd_evaluate)

    tn = sub.add_parser("tune", help="choose K (atoms) and lambda by validation prediction accuracy",
                        formatter_class=fmt)
    tn.add_argument("--scene", action="append", required=True, metavar="DIR", help="scene folder (repeatable)")
    tn.add_argument("--model", choices=TUNABLE_MODELS, default="tasnsc", help="which predictor")
    tn.add_argument("--atoms", type=number_list(1, 1000, integer=True), default="8,12,16",
                    help="comma-separated K values (when no --grid is given)")
    tn.add_argument("--lams", type=number_list(0, 100, lo_open=True), default="0.02,0.05,0.1",
                    help="comma-separated lambda values (when no --grid is given)")
    tn.add_argument("--grid", action="append", default=[], metavar="NAME=V1,V2",
                    help="a parameter and its values (repeatable; replaces --atoms/--lams), "
                         "e.g. density_bandwidth=0.2,0.3,0.5")
    tn.add_argument("--out", default=None, metavar="JSON", help="write the best parameters here (for train --params)")
    force_opt(tn, "file")
    tn.add_argument("--seed", type=SEED, default=0, help="seed of the validation split and the models")
    tn.add_argument("--quiet", action="store_true", help="no progress bar")
    split_opts(tn, "train")
    tn.set_defaults(func=cmd_tune)

    pm = sub.add_parser("plot-model", help="pictures of a learned model: primitives, motion patterns, and walkers "
                        "in the world and curbside frames", formatter_class=fmt)
    pm.add_argument("model", metavar="FILE", help="TASNSC or ASNSC model file")
    pm.add_argument("--out", required=True, metavar="DIR", help="output folder for the PNGs")
    force_opt(pm, "folder")
    pm.add_argument("--scene", default=None, metavar="DIR", help="also draw this scene's walkers in both frames")
    pm.add_argument("--corner", default=None, help="corner id for the frames picture; None: the first corner")
    pm.set_defaults(func=cmd_plot_model)

    mo = sub.add_parser("models", help="list the predictors: built-in and plugged in (entry points)",
                        formatter_class=fmt)
    mo.set_defaults(func=cmd_models)

    cp = sub.add_parser("check-predictor", help="fit a predictor on a tiny built-in scene and check its contract",
                        formatter_class=fmt)
    cp.add_argument("spec", metavar="NAME|module:Class",
                    help="a model name, module.path:ClassName, path/to/file.py:ClassName or entry point")
    cp.add_argument("--seed", type=SEED, default=0, help="seed for the fits (determinism check)")
    param_opts(cp)
    cp.set_defaults(func=cmd_check_predictor)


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
    from experiments.outputs import check_out_dir, output_dir
    from experiments.plugins import describe, read_model_file
    from experiments.results import mark_empty
    from tasnsc import ProtocolConfig, load_scene
    from tasnsc.evaluation.evaluate import check_track_lengths, evaluate

    check_out_dir(args.out, "evaluate", force=args.force)
    trained_here = not is_model_file(args.model)
    params = parse_params(args.param, args.params)
    if trained_here:  # a model name or plugin: trained in this process, not cached
        model = make_model(args.model, args.split_seed, params)
    else:
        if params:
            raise ValueError(f"--param/--params {params}: --model {args.model} is a model file, trained already, "
                             "so evaluate has no model to set them on (they would be ignored); model parameters are "
                             f"taken by: {', '.join(PARAM_COMMANDS)}; e.g. tasnsc train --param ... --out FILE, "
                             "then evaluate FILE")
        model = read_model_file(args.model, args.plugin)
        settings = {k: getattr(model, k) for k in ("dt", "horizon_s") if isinstance(getattr(model, k, None), float)}
        check_model_params(settings, where=f"--model {args.model}: its")
    check_windows(model, args)
    scene, split = split_scene(load_scene(args.scene, bad_tracks=args.bad_tracks), args.split, args.test_frac,
                               args.split_seed)
    cfg = ProtocolConfig(obs_s=args.obs, fut_s=args.future, zone_m=args.zone, stride_s=args.stride)
    try:  # before any training: a scene of clips too short for the windows asked
        check_track_lengths(scene, cfg, getattr(model, "dt", scene.dt))
    except ValueError as e:
        raise ValueError(f"{args.scene}: {e} (nothing was written)") from None
    if trained_here:
        src = args.train_scene or args.scene
        fit_on_train_split(model, src, test_frac=args.test_frac, split_seed=args.split_seed, bad_tracks=args.bad_tracks)
        print(f"trained {args.model} in this process on the train split of {src} (not cached)")
    metrics = mark_empty(evaluate(model, scene, cfg, windows=not args.no_windows, seed=args.split_seed,
                                  taus=args.tau))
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

    with output_dir(args.out, "evaluate", force=args.force) as out:
        write_json_atomic(out / "split.json", {"seed": args.split_seed, "test_frac": args.test_frac, **split})
        write_json_atomic(out / "metrics.json", metrics)
    n_tracks = scene.tracks["track_id"].nunique()
    for tau, b in metrics.get("decisions", {}).items():
        if b.get("n_samples"):
            d = b["delta_vs_cv"]["manoeuvre_accuracy"]
            print(f"{scene.name}: {b['n_samples']} decision events at tau {tau} s ({b['n_tracks']} tracks, "
                  f"{b['n_standing']} standing): manoeuvre accuracy {b['manoeuvre_accuracy']:.1f}% "
                  f"({d[0]:+.1f} [{d[1]:+.1f}, {d[2]:+.1f}] points vs constant velocity), minFDE6 "
                  f"{b['min_fde_6']:.2f} m, miss rate {100 * b['miss_rate_2m']:.0f}%")
        else:
            print(f"{scene.name}: no decision events at tau {tau} s in the {split['used']} split")
    c = metrics["coverage"]
    hint = " (a lower --future scores short clips)" if c["n_tracks_too_short"] else ""
    print(f"{scene.name}: {c['n_tracks_used']} of {c['n_tracks']} tracks give samples, {c['n_tracks_too_short']} "
          f"shorter than --obs + --future = {c['needed_s']:g} s{hint}")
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

    if args.out:
        check_out_file(args.out, suffixes=(".json",), force=args.force)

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


def cmd_plot_model(args) -> int:
    from experiments.model_plots import plot_model
    from experiments.outputs import check_out_dir, output_dir
    from tasnsc import load_scene
    from tasnsc.predictors.persist import read_model

    check_out_dir(args.out, "plot-model", force=args.force)
    scene = load_scene(args.scene) if args.scene else None
    model = read_model(args.model)
    with output_dir(args.out, "plot-model", force=args.force) as out:
        written = plot_model(model, out, scene, args.corner)
    for p in written:
        print(f"wrote {p}")
    return 0


def cmd_models(args) -> int:
    from experiments.plugins import available_models

    for m in available_models():
        print(f"{m['name']:16s} {m['kind']:12s} {m['target']}")
    print("also: any module.path:ClassName (or path/to/file.py:ClassName) following the predictor protocol "
          "(tasnsc.Predictor)")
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

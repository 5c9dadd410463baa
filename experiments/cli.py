"""The ``tasnsc`` command: one entry point with subcommands.

Each subcommand's options are in ``--help`` with their defaults. Bad input ends with a non-zero
exit and a one-line reason naming the file, field or value.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from experiments.models import (
    MODELS,
    TUNABLE_MODELS,
    fit_model,
    fit_on_train_split,
    is_model_file,
    make_model,
    split_scene,
)


def parse_params(pairs, path=None) -> dict:
    """Model parameters from ``--params FILE`` (JSON object) and ``--param name=value`` (JSON values;
    bare words are strings); ``--param`` wins."""
    import json

    out = {}
    if path:
        try:
            out = json.loads(Path(path).read_text())
        except (OSError, json.JSONDecodeError) as e:
            raise ValueError(f"--params {path}: {e}") from None
        if not isinstance(out, dict):
            raise ValueError(f"--params {path}: expected a JSON object {{name: value}}")
    for pair in pairs or []:
        name, eq, value = pair.partition("=")
        if not eq or not name.strip():
            raise ValueError(f"--param {pair!r}: expected NAME=VALUE")
        out[name.strip()] = param_value(value)
    return out


def param_value(text: str):
    """A parameter value from the command line: JSON (numbers, true/false, null, lists), else the string."""
    import json

    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text.strip()

#: ceilings of the command line's numbers: beyond them a run would take hours or mean nothing
MAX_WINDOW_S = 60.0
MAX_TRACKS = 100_000
MAX_PEDS_PER_HOUR = 36_000.0  # the scenario spec's ceiling (scenarios.spec)
MAX_DURATION_S = 86_400.0


def number(lo=None, hi=None, *, integer: bool = False, lo_open: bool = False, hi_open: bool = False,
           unit: str = ""):
    """An argparse type: a finite int or float in the stated range; the error names the range."""
    lb = "(" if lo_open else "["
    rb = ")" if hi_open else "]"
    f = (lambda v: str(int(v))) if integer else (lambda v: f"{v:g}")
    if lo is not None and hi is not None:
        rng = f"in {lb}{f(lo)}, {f(hi)}{rb}"
    elif lo is not None:
        rng = f"{'>' if lo_open else '>='} {f(lo)}"
    else:
        rng = f"{'<' if hi_open else '<='} {f(hi)}"
    what = f"{'an integer' if integer else 'a number'} {rng}{' ' + unit if unit else ''}"

    def parse(text: str):
        import math

        try:
            v = int(text) if integer else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        ok = math.isfinite(v)
        if ok and lo is not None:
            ok = v > lo if lo_open else v >= lo
        if ok and hi is not None:
            ok = v < hi if hi_open else v <= hi
        if not ok:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text}")
        return v

    parse.__name__ = "int" if integer else "float"  # argparse names the type in some messages
    parse.expected = what
    return parse


def number_list(lo=None, hi=None, *, integer: bool = False, lo_open: bool = False, unit: str = ""):
    """An argparse type: comma-separated numbers, each checked like :func:`number`."""
    one = number(lo, hi, integer=integer, lo_open=lo_open, unit=unit)

    def parse(text: str):
        vals = [one(v.strip()) for v in text.split(",") if v.strip()]
        if not vals:
            raise argparse.ArgumentTypeError(f"expected comma-separated values, got {text!r}")
        return vals

    parse.expected = f"each {one.expected.removeprefix('a ').removeprefix('an ')}"
    return parse


def _help_ranges(parser: argparse.ArgumentParser) -> None:
    """Append each numeric option's accepted range to its help text."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sp in action.choices.values():
                _help_ranges(sp)
        elif getattr(action.type, "expected", None) and action.help:
            action.help = f"{action.help}; {action.type.expected}"


SEED = number(0, 2**31 - 1, integer=True)
COUNT = number(1, integer=True)


def check_out_folder(path, what: str = "--out") -> Path:
    """An output folder we may write files into: not a file, and writable (checked before any work)."""
    import os

    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ValueError(f"{what} {path}: is a file, not a folder; choose another output folder (nothing was written)")
    probe = path
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir():
        raise ValueError(f"{what} {path}: {probe} is a file, so no folder can be made there; "
                         "choose another output folder")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise ValueError(f"{what} {path}: cannot write in {probe} (permission denied); choose another output folder")
    return path


def check_out_file(path, what: str = "--out", suffixes=None) -> Path:
    """An output file: not a folder, with one of ``suffixes`` (if given), in a writable folder."""
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{what} {path}: is a folder; expected a file name"
                         + (f" ending in {' or '.join(suffixes)}" if suffixes else ""))
    if suffixes and path.suffix.lower() not in suffixes:
        raise ValueError(f"{what} {path}: expected a file name ending in {' or '.join(suffixes)}, "
                         f"got {path.suffix or 'no extension'}")
    check_out_folder(path.parent, what=f"{what} {path}: folder")
    return path


def cmd_train(args) -> int:
    import time

    from experiments.plugins import can_save
    from tasnsc import load_scene

    check_out_file(args.out)
    model = make_model(args.model, args.seed, parse_params(args.param, args.params))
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
    print(f"trained {args.model} in {time.perf_counter() - t0:.1f} s{extra} -> {args.out}")
    return 0


def cmd_evaluate(args) -> int:
    from experiments.plugins import describe
    from experiments.results import mark_empty
    from tasnsc import ProtocolConfig, load_scene
    from tasnsc.evaluate import evaluate
    from tasnsc.modelfile import read_model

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


def cmd_bench(args) -> int:
    from experiments.bench import bench_predict

    bench_predict(n_train=args.n_train, n_test=args.n_test, train_sizes=args.train_sizes, seed=args.seed,
                  batch=args.batch)
    return 0


def cmd_synth(args) -> int:
    from tasnsc import save_scene
    from tasnsc.synthetic import make_intersection

    sc = make_intersection(args.angle, args.tracks, seed=args.seed, geometry=args.geometry, cue=args.cue)
    save_scene(sc, args.out, force=args.force)
    print(f"wrote synthetic scene {sc.name} ({args.tracks} tracks) -> {args.out}")
    return 0


def cmd_scenarios(args) -> int:
    from scenarios.spec import load_spec, presets

    for name in presets():
        s = load_spec(name)
        h = ", ".join(f"{x:g}" for x in s.headings())
        lanes = "/".join(str(s.arm_lanes(k)) for k in range(4))
        print(f"{name:12s} arms at {h} deg | {lanes} lane(s)/direction per arm, sidewalk {s.sidewalk_width:g} m | "
              f"{s.demand.peds_per_hour:g} ped/h, {s.demand.vehicles_per_hour:g} veh/h | {s.pedestrians.model}, "
              f"intent_cue {s.demand.intent_cue:g}, curb2_share {s.demand.curb2_share:g} | {s.duration_s:g} s, "
              f"seed {s.seed}")
    return 0


def cmd_simulate(args) -> int:
    from scenarios.spec import load_spec
    from sim.simulate import scene_summary, simulate

    spec = load_spec(args.scenario).with_overrides(seed=args.seed, duration_s=args.duration)
    out = simulate(spec, Path(args.out), progress=not args.quiet, force=args.force)
    s = scene_summary(out)
    print(f"{spec.name} ({spec.pedestrians.model}): {s['tracks']} walkers, corner entry events "
          f"{s['entry_events']} -> {out}")
    return 0


def cmd_learnability(args) -> int:
    from experiments.io import write_json_atomic
    from experiments.learnability import format_learnability, learnability
    from tasnsc import ProtocolConfig, load_scene

    cfg = ProtocolConfig(obs_s=args.obs, fut_s=args.future, zone_m=args.zone)
    for d in args.scene:
        r = learnability(load_scene(d), cfg, folds=args.folds, seed=args.seed)
        print(format_learnability(r))
        if args.json:
            write_json_atomic(Path(args.json) if len(args.scene) == 1 else Path(args.json) / f"{Path(d).name}.json", r)
    return 0


def cmd_realism(args) -> int:
    from experiments.realism import write_report
    from tasnsc import load_scene

    rep = write_report(load_scene(args.sim), [load_scene(d) for d in args.real], Path(args.out), force=args.force)
    print((Path(args.out) / "realism.md").read_text())
    print(f"-> {Path(args.out) / 'realism.json'}, {Path(args.out) / 'realism.png'} ({len(rep['stats'])} statistics)")
    return 0


PLOT_SUFFIXES = (".png", ".pdf", ".svg", ".jpg", ".jpeg")


def cmd_plot_scene(args) -> int:
    from experiments.plots import plot_scene
    from tasnsc import load_scene

    out = check_out_file(Path(args.out) if args.out else Path(args.scene) / "scene.png", suffixes=PLOT_SUFFIXES)
    plot_scene(load_scene(args.scene, bad_tracks=args.bad_tracks), out, max_tracks=args.max_tracks)
    print(f"wrote {out}")
    return 0


def cmd_bench_sim(args) -> int:
    from experiments.bench import bench_simulation

    for model in args.model:
        bench_simulation(peds_per_hour=args.peds_per_hour, duration_s=args.duration, repeats=args.repeats,
                         model=model, step_s=args.jupedsim_step)
    return 0


def cmd_reproduce(args) -> int:
    import time

    from experiments.pipeline import reproduce

    check_out_folder(args.out)
    t0 = time.perf_counter()
    if args.real:
        from experiments.pipeline import reproduce_real

        df = reproduce_real(Path(args.out), Path(args.real), quick=args.quick, workers=args.workers,
                            ray_address=args.ray, seed=args.seed, progress=not args.quiet, scale=args.scale,
                            folds=args.folds, models=model_list(args.models))
    else:
        df = reproduce(Path(args.out), quick=args.quick, workers=args.workers, ray_address=args.ray, seed=args.seed,
                       progress=not args.quiet, scale=args.scale, models=model_list(args.models))
    print((Path(args.out) / "table.md").read_text())
    print(f"{len(df)} rows -> {Path(args.out) / 'table.csv'} ({time.perf_counter() - t0:.0f} s)")
    return 0


def cmd_sweep(args) -> int:
    import time

    from experiments.pipeline import sweep

    check_out_folder(args.out)
    t0 = time.perf_counter()
    angles = args.test_angles
    df = sweep(Path(args.out), args.train_angle, angles, seeds=args.seeds, quick=args.quick,
               duration_s=args.duration, workers=args.workers, ray_address=args.ray, progress=not args.quiet,
               models=model_list(args.models, ("tasnsc", "asnsc", "knn", "cv")))
    cols = ["model", "test_angle", "accuracy", "accuracy_ci_lo", "accuracy_ci_hi", "mhd", "n_samples"]
    print(df[cols].to_string(index=False, float_format=lambda v: f"{v:.2f}"))
    print(f"-> {Path(args.out) / 'sweep.csv'}, {Path(args.out) / 'sweep.png'} ({time.perf_counter() - t0:.0f} s)")
    return 0


def cmd_planner_study(args) -> int:
    from experiments.planners import planner_study

    check_out_folder(args.out)
    planner_study(Path(args.out), episodes=args.episodes, model=args.model, scenario=args.scenario,
                  time_limit_s=args.time_limit, progress=not args.quiet,
                  models=model_list(args.models, ()) if args.models else ())
    print((Path(args.out) / "planners.md").read_text())
    return 0


def cmd_bench_transfer(args) -> int:
    from experiments.bench import bench_transfer

    bench_transfer(geometry=args.geometry, seeds=args.seeds)
    return 0


def cmd_bench_quality(args) -> int:
    from experiments.bench import bench_quality

    bench_quality(tuple(args.models.split(",")), geometry=args.geometry, cue=args.cue, n_tracks=args.tracks,
                  seeds=args.seeds, params=parse_params(args.param, args.params), validation=args.validation,
                  progress=not args.quiet)
    return 0


def cmd_bench_memory(args) -> int:
    from experiments.bench import bench_memory

    bench_memory(sizes=args.sizes, models=tuple(args.models.split(",")), seed=args.seed)
    return 0


def cmd_bench_env(args) -> int:
    from experiments.bench import bench_env

    bench_env(model=args.model, peds=args.peds, steps=args.steps)
    return 0


def _report_import(sc) -> None:
    """Dropped source rows and corner warnings of an import, on stderr."""
    from tasnsc.adapters import dropped_summary

    summary = dropped_summary(sc.meta.get("dropped_rows", {}))
    if summary:
        print(f"{sc.name}: dropped source rows: {summary}", file=sys.stderr)
    for cid, chk in sc.meta.get("corner_checks", {}).items():
        for w in chk.get("warnings", []):
            print(f"{sc.name}: warning: corner {cid}: {w}", file=sys.stderr)


def cmd_import_sind(args) -> int:
    import warnings

    from tasnsc import entry_events
    from tasnsc.adapters import save_imported
    from tasnsc.adapters.sind import CornerWarning, import_sind

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CornerWarning)  # reported below, once
        sc = import_sind(args.src, name=args.name, clock=args.clock)
    sc = save_imported(sc, args.out, force=args.force)
    _report_import(sc)
    ev, _ = entry_events(sc)
    print(f"{sc.name}: {sc.tracks['track_id'].nunique()} tracks, corners "
          + ", ".join(f"{c.id} {c.frame.angle_deg:.1f} deg ({sum(e.corner_id == c.id for e in ev)} entry events)"
                      for c in sc.corners)
          + f"; light clock {sc.meta['light_clock']['chosen']}; crosswalk signals "
          + ", ".join(f"{x.id}={x.signal}" for x in sc.crossings) + f" -> {args.out}")
    return 0


def cmd_corners(args) -> int:
    from tasnsc.corners import corner_errors, corners_json, estimate_corners

    from .io import write_json_atomic

    out = Path(args.out)
    if out.exists() and not args.force:
        raise SystemExit(f"error: {out} exists; pass --force to replace it")
    if out.exists() and out.is_dir():
        raise SystemExit(f"error: --out {out} is a folder; expected a JSON file name")
    truth, dt = None, None
    if args.scene:
        from tasnsc import load_scene

        sc = load_scene(args.scene)
        tracks, truth, dt, where = sc.tracks, sc.corners, sc.dt, str(args.scene)
    else:
        from tasnsc.adapters.csv import read_tracks_csv

        tracks, _ = read_tracks_csv(args.tracks, track_col=args.track_col, t_col=args.t_col, x_col=args.x_col,
                                    y_col=args.y_col, time_scale=args.time_scale)
        where = str(args.tracks)
    corners, crossings, report = estimate_corners(tracks, n_corners=args.n_corners, min_tracks=args.min_walkers,
                                                  where=where)
    print(f"{where}: {report['walkers']} walkers; corners from {report['method']}")
    for c in corners:
        print(f"  {c.id}: point ({c.point[0]:.2f}, {c.point[1]:.2f}) m, angle {c.frame.angle_deg:.1f} deg")
    if truth is not None:
        err = corner_errors(corners, truth)
        report["errors_vs_scene"] = err.round(3).to_dict(orient="records")
        print(err.round(2).to_string(index=False))
        print(f"max error: point {err.point_m.max():.2f} m, corner angle {err.angle_deg.max():.2f} deg, "
              f"curb direction {err.curb_deg.max():.2f} deg")
    write_json_atomic(out, corners_json(corners, crossings, report, dt=dt))
    print(f"-> {out}")
    return 0


def cmd_import_csv(args) -> int:
    from tasnsc.adapters import save_imported
    from tasnsc.adapters.csv import import_csv

    sc = import_csv(args.tracks, args.corners, track_col=args.track_col, t_col=args.t_col, x_col=args.x_col,
                    y_col=args.y_col, time_scale=args.time_scale, name=args.name, bad_tracks=args.bad_tracks)
    sc = save_imported(sc, args.out, force=args.force)
    _report_import(sc)
    print(f"{sc.name}: {sc.tracks['track_id'].nunique()} tracks, {len(sc.corners)} corners -> {args.out}")
    return 0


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


def model_list(text, default=None) -> tuple:
    """``--models a,b,c`` as a tuple; each name is checked (unknown names list the available ones)."""
    from experiments.models import MODELS

    if not text:
        return tuple(default or MODELS)
    names = tuple(m.strip() for m in text.split(",") if m.strip())
    if not names:
        raise ValueError("--models: expected a comma-separated list of model names")
    from experiments.plugins import is_builtin, resolve_class

    for m in names:
        if not is_builtin(m):
            resolve_class(m)
    return names


def cmd_robustness(args) -> int:
    from experiments.robustness import KINDS, crossover_lines, robustness
    from tasnsc import ConstantVelocity, load_scene
    from tasnsc.modelfile import read_model

    out = check_out_folder(args.out)
    kinds = {}
    for k in args.kinds.split(","):
        k = k.strip()
        if k not in KINDS:
            raise ValueError(f"--kinds: unknown kind {k!r}; expected some of {', '.join(KINDS)}")
        kinds[k] = KINDS[k]
    scene, _ = split_scene(load_scene(args.scene), args.split, args.test_frac, args.split_seed)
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
    estimated = None
    if args.corners:
        from tasnsc.scene import SceneError, parse_corners

        try:
            meta = json.loads(Path(args.corners).read_text())
        except (OSError, json.JSONDecodeError) as e:
            raise SceneError(f"{args.corners}: cannot read the corners file: {e}") from None
        estimated = parse_corners(meta.get("corners") if isinstance(meta, dict) else meta, str(args.corners))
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
    from tasnsc.modelfile import read_model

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
    from experiments.plugins import check_predictor

    fails = check_predictor(args.spec, parse_params(args.param, args.params), seed=args.seed)
    for f in fails:
        print(f"FAIL {args.spec}: {f}")
    if fails:
        print(f"{args.spec}: {len(fails)} rule(s) broken")
        return 1
    print(f"{args.spec}: keeps the predictor contract (shapes, weights, world frame, horizon, determinism, save/load)")
    return 0


class _HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Shows ``(default: X)`` once: not when the help already states the default, nor for None/False."""

    def _get_help_string(self, action):
        text = action.help or ""
        if ("default" in text or action.required or action.default is None or action.default is False
                or action.default == argparse.SUPPRESS):
            return text
        return super()._get_help_string(action)


def build_parser() -> argparse.ArgumentParser:
    fmt = _HelpFormatter
    p = argparse.ArgumentParser(
        prog="tasnsc", formatter_class=fmt,
        description="Transferable pedestrian motion prediction at intersections (TASNSC): simulate SUMO scenes, "
                    "import real recordings, train and evaluate predictors, reproduce the paper's table, sweep curb "
                    "angles, and test planners with a predictor in the loop.",
        epilog="Quickstart: tasnsc reproduce --quick --out runs/quick   (each subcommand has --help)")
    sub = p.add_subparsers(dest="command", required=True)

    def models_opt(sp, default):
        sp.add_argument("--models", default=default, metavar="LIST",
                        help="comma-separated models: built-in names, module.path:ClassName or entry points")

    def param_opts(sp):
        sp.add_argument("--param", "--model-param", dest="param", action="append", default=[], metavar="NAME=VALUE",
                        help="model parameter (repeatable), e.g. density_bandwidth=0.3 as printed by 'tasnsc tune'")
        sp.add_argument("--params", default=None, metavar="JSON", help="file of model parameters {name: value}")

    def track_columns_opt(sp) -> None:
        """The column options of a tracks CSV (import-csv, corners)."""
        sp.add_argument("--track-col", default="track_id", help="track id column")
        sp.add_argument("--t-col", default="t", help="time column")
        sp.add_argument("--x-col", default="x", help="x column (m)")
        sp.add_argument("--y-col", default="y", help="y column (m)")
        sp.add_argument("--time-scale", type=number(0, 1e6, lo_open=True), default=1.0,
                        help="multiply the time column by this to get s (0.001 for ms)")

    def force_opt(sp):
        sp.add_argument("--force", action="store_true",
                        help="replace --out even if it holds files tasnsc did not write (their contents are lost)")

    def split_opts(sp, default):
        sp.add_argument("--split", choices=("train", "test", "all"), default=default,
                        help="which tracks of each scene to use (seeded split by track)")
        sp.add_argument("--test-frac", type=number(0, 1, lo_open=True, hi_open=True), default=0.15,
                        help="share of tracks in the test split")
        sp.add_argument("--split-seed", type=SEED, default=0, help="seed of the track split")
        bad_tracks_opt(sp)

    def bad_tracks_opt(sp):
        sp.add_argument("--bad-tracks", choices=("refuse", "split"), default="refuse",
                        help="tracks with a step faster than 10 m/s, a gap longer than 5 dt, or far from every "
                             "corner: refuse the scene (naming them), or cut them there and drop the far ones")

    t = sub.add_parser("train", help="fit a predictor on one or more scene folders", formatter_class=fmt)
    t.add_argument("--scene", action="append", required=True, metavar="DIR", help="scene folder (repeatable)")
    t.add_argument("--model", default="tasnsc", metavar="NAME",
                   help=f"which predictor: {', '.join(MODELS)}, module.path:ClassName, or an entry point of "
                        "'tasnsc.predictors' (see 'tasnsc models')")
    t.add_argument("--out", required=True, metavar="FILE", help="model file to write (.npz)")
    t.add_argument("--seed", type=SEED, default=0, help="model seed")
    param_opts(t)
    split_opts(t, "train")
    t.set_defaults(func=cmd_train)

    e = sub.add_parser("evaluate", help="evaluate a model file on a scene; writes metrics.json",
                       formatter_class=fmt)
    e.add_argument("--model", required=True, metavar="FILE|NAME",
                   help="model file written by 'tasnsc train', or a model name / module:Class / entry point, "
                        "trained here on the train split of --train-scene (not cached)")
    e.add_argument("--train-scene", default=None, metavar="DIR",
                   help="training scene for --model NAME; None: the --scene folder")
    param_opts(e)
    e.add_argument("--scene", required=True, metavar="DIR", help="scene folder to test on")
    e.add_argument("--out", required=True, metavar="DIR", help="output folder")
    e.add_argument("--obs", type=number(0, MAX_WINDOW_S, lo_open=True, unit="s"), default=2.5,
                   help="observed window, s")
    e.add_argument("--future", type=number(0, MAX_WINDOW_S, lo_open=True, unit="s"), default=5.0,
                   help="predicted horizon, s (at most the model's own horizon)")
    e.add_argument("--zone", type=number(0, 100, lo_open=True, unit="m"), default=None,
                   help="corner zone size, m (default: each corner's own)")
    e.add_argument("--stride", type=number(0, 3600, lo_open=True, unit="s"), default=1.0,
                   help="sliding-window stride, s")
    e.add_argument("--no-windows", action="store_true", help="skip the sliding-window sample set")
    split_opts(e, "test")
    e.set_defaults(func=cmd_evaluate)

    b = sub.add_parser("bench", help="benchmarks (medians printed)", formatter_class=fmt)
    bsub = b.add_subparsers(dest="what", required=True)
    bp = bsub.add_parser("predict", help="prediction latency (single and batched) and training time",
                         formatter_class=fmt)
    bp.add_argument("--n-train", type=number(3, MAX_TRACKS, integer=True), default=400,
                    help="training trajectories for the latency model")
    bp.add_argument("--n-test", type=number(1, MAX_TRACKS, integer=True), default=300, help="test walkers")
    bp.add_argument("--batch", type=number(1, MAX_TRACKS, integer=True), default=50, help="walkers per batched call")
    bp.add_argument("--train-sizes", type=number(3, MAX_TRACKS, integer=True), nargs="*", default=[1000],
                    help="training-set sizes to time")
    bp.add_argument("--seed", type=SEED, default=0, help="seed of the synthetic scenes and the models")
    bp.set_defaults(func=cmd_bench)

    bs = bsub.add_parser("sim", help="SUMO recording speed: simulated s per wall s, trajectories per s",
                         formatter_class=fmt)
    bs.add_argument("--peds-per-hour", type=number(0, MAX_PEDS_PER_HOUR, lo_open=True), default=6500.0,
                    help="walker demand (about 200 present at once)")
    bs.add_argument("--duration", type=number(1, MAX_DURATION_S, unit="s"), default=600.0,
                    help="simulated seconds per run")
    bs.add_argument("--repeats", type=number(1, 100, integer=True), default=3, help="runs (the median is printed)")
    bs.add_argument("--model", nargs="+", choices=("jupedsim", "striping"), default=["jupedsim", "striping"],
                    help="pedestrian model(s) to time")
    bs.add_argument("--jupedsim-step", type=number(0.01, 1.0, unit="s"), default=None,
                    help="JuPedSim update interval, s (default: the preset's pedestrians.step_s)")
    bs.set_defaults(func=cmd_bench_sim)

    be = bsub.add_parser("env", help="gymnasium environment steps per second with TASNSC predictions",
                         formatter_class=fmt)
    be.add_argument("--model", default=None, metavar="FILE", help="TASNSC model file (none: train one on a SUMO run)")
    be.add_argument("--peds", type=number(1, 200, integer=True), default=20, help="pedestrian slots predicted per step")
    be.add_argument("--steps", type=number(1, 1_000_000, integer=True), default=300, help="steps to time")
    be.set_defaults(func=cmd_bench_env)
    bm = bsub.add_parser("memory", help="peak memory of a fit on 1,000 to 20,000 synthetic trajectories "
                         "(a fresh process per fit)", formatter_class=fmt)
    bm.add_argument("--sizes", type=number_list(1, 10**6, integer=True), default=(1000, 5000, 20000),
                    help="training set sizes (trajectories), comma-separated")
    bm.add_argument("--models", default="tasnsc", metavar="LIST", help="comma-separated model names")
    bm.add_argument("--seed", type=SEED, default=0, help="seed of the synthetic scenes and the models")
    bm.set_defaults(func=cmd_bench_memory)

    pl = sub.add_parser("planner-study", help="scripted planners with and without predictions in the gymnasium env",
                        formatter_class=fmt)
    pl.add_argument("--out", required=True, metavar="DIR", help="output folder")
    pl.add_argument("--episodes", type=number(1, 10_000, integer=True), default=30, help="seeded episodes per planner")
    pl.add_argument("--model", default=None, metavar="FILE", help="TASNSC model file (none: train one on a SUMO run)")
    pl.add_argument("--scenario", default="orthogonal", help="scenario preset or TOML file")
    pl.add_argument("--time-limit", type=number(0, 3600, lo_open=True, unit="s"), default=40.0,
                    help="episode time limit, s")
    pl.add_argument("--models", default=None, metavar="LIST",
                    help="extra braking planners, one per model (built-in names or module.path:ClassName), "
                         "fitted on the same simulated training run")
    pl.add_argument("--quiet", action="store_true", help="no progress bars")
    pl.set_defaults(func=cmd_planner_study)

    bt = bsub.add_parser("transfer", help="synthetic 90 -> 60 deg transfer accuracy of TASNSC and ASNSC",
                         formatter_class=fmt)
    bt.add_argument("--geometry", choices=("curbside", "physical"), default="curbside",
                    help="walker geometry of the synthetic corners (see tasnsc.synthetic)")
    bt.add_argument("--seeds", type=number(1, 100, integer=True), default=3, help="training draws")
    bt.set_defaults(func=cmd_bench_transfer)

    bq = bsub.add_parser("quality", formatter_class=fmt,
                         help="predictor quality on synthetic corners with an intent cue (90/60 deg transfer)")
    bq.add_argument("--models", default="tasnsc,tasnsc-paper,knn,cv", help="comma-separated model names")
    bq.add_argument("--geometry", choices=("curbside", "physical"), default="physical", help="walker geometry")
    bq.add_argument("--cue", type=float, default=0.8, help="intent cue of the synthetic walkers, 0..1")
    bq.add_argument("--tracks", type=int, default=400, help="training tracks per scene (test scenes: half)")
    bq.add_argument("--seeds", type=int, default=1, help="training draws")
    bq.add_argument("--validation", action="store_true",
                    help="test on validation draws (for tuning), not the test draws")
    param_opts(bq)
    bq.add_argument("--quiet", action="store_true", help="no progress bar")
    bq.set_defaults(func=cmd_bench_quality)

    sc = sub.add_parser("scenarios", help="list the built-in scenario presets", formatter_class=fmt)
    sc.set_defaults(func=cmd_scenarios)

    sm = sub.add_parser("simulate", help="simulate a scenario with SUMO and record it as a scene folder",
                        formatter_class=fmt)
    sm.add_argument("--scenario", required=True, metavar="NAME|FILE",
                    help="preset name (see 'tasnsc scenarios') or TOML file")
    sm.add_argument("--out", required=True, metavar="DIR", help="scene folder to write")
    force_opt(sm)
    sm.add_argument("--seed", type=SEED, default=None, help="override the scenario's seed")
    sm.add_argument("--duration", type=number(1, MAX_DURATION_S, unit="s"), default=None,
                    help="override the simulated duration, s")
    sm.add_argument("--quiet", action="store_true", help="no progress bar")
    sm.set_defaults(func=cmd_simulate)

    lb = sub.add_parser("learnability", help="how hard a scene is: approach curbs, manoeuvre mix, CV, best fixed "
                        "heading and a classifier's cross-validated accuracy on its corner entry events",
                        formatter_class=fmt)
    lb.add_argument("scene", nargs="+", metavar="SCENE", help="scene folder(s)")
    lb.add_argument("--obs", type=float, default=2.5, help="observed window, s")
    lb.add_argument("--future", type=float, default=5.0, help="predicted horizon, s")
    lb.add_argument("--zone", type=float, default=None, help="corner zone size, m (default: each corner's own)")
    lb.add_argument("--folds", type=int, default=5, help="cross-validation folds of the classifier")
    lb.add_argument("--seed", type=int, default=0, help="seed of the folds")
    lb.add_argument("--json", default=None, metavar="PATH",
                    help="also write the numbers as JSON (a folder for several scenes)")
    lb.set_defaults(func=cmd_learnability)

    rl = sub.add_parser("realism", help="compare simulated walkers with real recordings: speed, lateral offset, "
                        "heading change, crosswalk entry, waiting at red, stops (Wasserstein-1, histograms)",
                        formatter_class=fmt)
    rl.add_argument("--sim", required=True, metavar="SCENE", help="simulated scene folder")
    rl.add_argument("--real", required=True, action="append", metavar="SCENE", help="real scene folder (repeatable)")
    rl.add_argument("--out", required=True, metavar="DIR", help="report folder (realism.json, realism.md, realism.png)")
    rl.add_argument("--force", action="store_true",
                    help="write into --out even if it holds other files (they are kept)")
    rl.set_defaults(func=cmd_realism)

    ps = sub.add_parser("plot-scene", help="draw a scene's tracks over its outline and crosswalks (PNG)",
                        formatter_class=fmt)
    ps.add_argument("scene", metavar="DIR", help="scene folder")
    ps.add_argument("--out", default=None, metavar="PNG", help="output file (default: DIR/scene.png)")
    bad_tracks_opt(ps)
    ps.add_argument("--max-tracks", type=number(1, MAX_TRACKS, integer=True), default=400,
                    help="draw at most this many tracks")
    ps.set_defaults(func=cmd_plot_scene)

    def exec_opts(sp):
        sp.add_argument("--workers", type=number(1, 256, integer=True), default=None,
                        help="local worker processes (default: 2)")
        sp.add_argument("--ray", default=None, metavar="ADDRESS",
                        help="run the tasks on a Ray cluster at ADDRESS ('local' starts one here); needs the ray extra")
        sp.add_argument("--quiet", action="store_true", help="no progress bars")

    rp = sub.add_parser("reproduce", help="the paper's Table I on the A-like and B-like SUMO scenes, from nothing",
                        formatter_class=fmt)
    rp.add_argument("--out", required=True, metavar="DIR", help="study folder (rerun to resume)")
    rp.add_argument("--quick", action="store_true", help="shorter simulations (about a third of the data)")
    rp.add_argument("--scale", type=number(0, 10, lo_open=True), default=None,
                    help="scale the simulated durations by this factor")
    rp.add_argument("--seed", type=SEED, default=0, help="study seed (scenario and model seeds are offset by it)")
    models_opt(rp, ",".join(MODELS))
    rp.add_argument("--real", default=None, metavar="DIR",
                    help="run the real-data study instead: SinD folders in DIR (same-site k-fold by track, transfer, "
                         "sim-to-real), scored on sliding windows with intervals by track")
    rp.add_argument("--folds", type=int, default=5,
                    help="real-data study: folds of the same-site cross-validation by track")
    exec_opts(rp)
    rp.set_defaults(func=cmd_reproduce)

    sw = sub.add_parser("sweep", help="curb-angle stress test: train at one angle, test at others",
                        formatter_class=fmt)
    sw.add_argument("--train-angle", type=number(30, 150, unit="deg"), default=90.0,
                    help="crossing angle of the training scene, deg")
    sw.add_argument("--test-angles", type=number_list(30, 150, unit="deg"), default="45,60,75,90,105,120,135",
                    help="comma-separated test angles, deg (30..150)")
    sw.add_argument("--seeds", type=number(1, 100, integer=True), default=3,
                    help="repetitions (scenes and models re-drawn)")
    sw.add_argument("--quick", action="store_true", help="short simulations (240 s per scene)")
    sw.add_argument("--duration", type=number(1, MAX_DURATION_S, unit="s"), default=None,
                    help="simulated seconds per scene (default 900, quick 240)")
    sw.add_argument("--out", required=True, metavar="DIR", help="sweep folder (rerun to resume)")
    models_opt(sw, "tasnsc,asnsc,knn,cv")
    exec_opts(sw)
    sw.set_defaults(func=cmd_sweep)

    isd = sub.add_parser("import-sind", help="convert one SinD intersection folder to a scene folder",
                         formatter_class=fmt)
    isd.add_argument("--src", required=True, metavar="DIR",
                     help="folder with Ped_smoothed_tracks.csv, Traffic_Lights.csv, map.osm")
    isd.add_argument("--out", required=True, metavar="DIR", help="scene folder to write")
    force_opt(isd)
    isd.add_argument("--name", default=None, help="scene name (default: the folder name)")
    isd.add_argument("--clock", choices=("auto", "timestamp", "frames"), default="auto",
                     help="which clock of the light file to align with the tracks")
    isd.set_defaults(func=cmd_import_sind)

    icv = sub.add_parser("import-csv", help="convert your own tracks CSV and corners JSON to a scene folder",
                         formatter_class=fmt)
    icv.add_argument("--tracks", required=True, metavar="CSV", help="one row per sample")
    icv.add_argument("--corners", required=True, metavar="JSON",
                     help="corners (id, point, curb1, curb2[, zone]) and optional crossings")
    icv.add_argument("--out", required=True, metavar="DIR", help="scene folder to write")
    force_opt(icv)
    track_columns_opt(icv)
    icv.add_argument("--name", default=None, help="scene name")
    bad_tracks_opt(icv)
    icv.set_defaults(func=cmd_import_csv)

    cn = sub.add_parser("corners", help="estimate corners (point, two curbs) from tracks alone, for recordings "
                        "without a map; writes the corners file import-csv reads", formatter_class=fmt)
    src = cn.add_mutually_exclusive_group(required=True)
    src.add_argument("--tracks", metavar="CSV", help="tracks CSV, one row per sample (columns as for import-csv)")
    src.add_argument("--scene", metavar="DIR", help="scene folder: estimate from its tracks and report the "
                     "errors against its own corners")
    cn.add_argument("--n-corners", type=number(1, 16, integer=True), default=4, help="how many corners to estimate")
    cn.add_argument("--min-walkers", type=number(1, 1000, integer=True), default=3,
                    help="walkers a sidewalk or crosswalk line needs to count")
    cn.add_argument("--out", required=True, metavar="JSON", help="corners file to write")
    cn.add_argument("--force", action="store_true", help="replace --out if it exists")
    track_columns_opt(cn)
    cn.set_defaults(func=cmd_corners)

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
    tn.add_argument("--seed", type=SEED, default=0, help="seed of the validation split and the models")
    tn.add_argument("--quiet", action="store_true", help="no progress bar")
    split_opts(tn, "train")
    tn.set_defaults(func=cmd_tune)

    rb = sub.add_parser("robustness", help="curb-prior stress test: perturb the corners a model is given "
                        "(angle, rotation, point) and measure accuracy and FDE against the error", formatter_class=fmt)
    rb.add_argument("--model", action="append", required=True, metavar="FILE|NAME",
                    help="model file, or a model name / module:Class trained here (repeatable); CV is always added")
    rb.add_argument("--scene", required=True, metavar="DIR", help="scene folder to test on (true corners)")
    rb.add_argument("--train-scene", default=None, metavar="DIR",
                    help="training scene for --model NAME; None: the --scene folder")
    rb.add_argument("--out", required=True, metavar="DIR", help="output folder")
    rb.add_argument("--kinds", default="angle,rotation,shift", help="which perturbations (angle, rotation, shift)")
    rb.add_argument("--draws", type=number(1, 100, integer=True), default=3, help="draws per error level")
    rb.add_argument("--seed", type=SEED, default=0, help="seed of the perturbations")
    rb.add_argument("--corners", default=None, metavar="JSON",
                    help="estimated corners of --scene (from 'tasnsc corners'): also evaluate with them and mark "
                         "their errors on the picture")
    rb.add_argument("--quiet", action="store_true", help="no progress bar")
    split_opts(rb, "test")
    rb.set_defaults(func=cmd_robustness)

    pm = sub.add_parser("plot-model", help="pictures of a learned model: primitives, motion patterns, and walkers "
                        "in the world and curbside frames", formatter_class=fmt)
    pm.add_argument("model", metavar="FILE", help="TASNSC or ASNSC model file")
    pm.add_argument("--out", required=True, metavar="DIR", help="output folder for the PNGs")
    pm.add_argument("--scene", default=None, metavar="DIR", help="also draw this scene's walkers in both frames")
    pm.add_argument("--corner", default=None, help="corner id for the frames picture; None: the first corner")
    pm.set_defaults(func=cmd_plot_model)

    mo = sub.add_parser("models", help="list the predictors: built-in and plugged in (entry points)",
                        formatter_class=fmt)
    mo.set_defaults(func=cmd_models)

    cp = sub.add_parser("check-predictor", help="fit a predictor on a tiny built-in scene and check its contract",
                        formatter_class=fmt)
    cp.add_argument("spec", metavar="NAME|module:Class", help="a model name, module.path:ClassName or entry point")
    cp.add_argument("--seed", type=int, default=0, help="seed for the fits (determinism check)")
    param_opts(cp)
    cp.set_defaults(func=cmd_check_predictor)

    s = sub.add_parser("synth", help="write a synthetic test intersection as a scene folder", formatter_class=fmt)
    s.add_argument("--angle", type=number(30, 150, unit="deg"), default=90.0,
                   help="angle at which the roads cross, deg")
    s.add_argument("--tracks", type=number(3, MAX_TRACKS, integer=True), default=300, help="number of walkers")
    s.add_argument("--geometry", choices=("physical", "curbside"), default="physical",
                   help="walker geometry (see tasnsc.synthetic)")
    s.add_argument("--cue", type=number(0, 1), default=0.8,
                   help="how visible the route choice is before the corner, 0..1")
    s.add_argument("--seed", type=SEED, default=0, help="seed of the synthetic walkers")
    s.add_argument("--out", required=True, metavar="DIR", help="scene folder to write")
    force_opt(s)
    s.set_defaults(func=cmd_synth)

    _help_ranges(p)
    return p


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread so that ``finally`` blocks remove temporary folders."""


def _on_sigterm(signum, frame):  # noqa: ARG001 - signal handler signature
    raise Terminated()


def main(argv=None) -> int:
    import signal
    import threading

    parser = build_parser()
    args = parser.parse_args(argv)
    old = None
    if threading.current_thread() is threading.main_thread():
        old = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        return int(args.func(args) or 0)
    except (ValueError, FileNotFoundError, KeyError, RuntimeError) as e:
        msg = e.args[0] if isinstance(e, KeyError) and e.args else e
        print(f"tasnsc {args.command}: error: {msg}", file=sys.stderr)
        return 2
    except OSError as e:  # unwritable output, full disk, ...: the system's message names the path
        print(f"tasnsc {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as e:
        what = "terminated" if isinstance(e, Terminated) else "interrupted"
        print(f"tasnsc {args.command}: {what}; finished results are kept, temporary files removed "
              f"(rerun the same command to resume)", file=sys.stderr)
        return 143 if isinstance(e, Terminated) else 130
    finally:
        if old is not None:
            signal.signal(signal.SIGTERM, old)


if __name__ == "__main__":
    sys.exit(main())

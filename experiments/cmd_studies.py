"""``tasnsc`` subcommands for studies: reproduce, sweep, robustness, planner-study, and report (a
finished study's ``report.html``, rebuilt).

``reproduce``, ``sweep`` and ``robustness`` take model parameters (``--param NAME=VALUE``,
``--params FILE``) as ``train`` does; they go to every model the study trains.
"""

from __future__ import annotations

from pathlib import Path

from experiments.cliargs import (
    FOLDS,
    MAX_DURATION_S,
    SEED,
    _HelpFormatter,
    model_list,
    number,
    number_list,
    parse_params,
)
from experiments.cliopts import exec_opts, force_opt, models_opt, param_opts, plugin_opt, split_opts, tau_opt
from experiments.models import MODELS, fit_on_train_split, is_model_file, make_model, split_scene
from experiments.sweep import SWEEP_MODELS


def register(sub) -> None:
    """The study subcommands: reproduce, sweep, robustness, planner-study, report."""
    fmt = _HelpFormatter
    rp = sub.add_parser("reproduce", help="the paper's Table I on the A-like and B-like SUMO scenes, from nothing",
                        formatter_class=fmt)
    rp.add_argument("--out", required=True, metavar="DIR", help="study folder (rerun to resume)")
    force_opt(rp, "folder")
    rp.add_argument("--quick", action="store_true", help="shorter simulations (about a third of the data)")
    rp.add_argument("--scale", type=number(0, 10, lo_open=True), default=None,
                    help="scale the simulated durations by this factor")
    rp.add_argument("--seed", type=SEED, default=0, help="study seed (scenario and model seeds are offset by it)")
    models_opt(rp, ",".join(MODELS))
    param_opts(rp, "set on every model the study trains (a model that learns nothing is left as it is)")
    tau_opt(rp)
    rp.add_argument("--real", default=None, metavar="DIR",
                    help="run the real-data study instead: SinD folders in DIR (same-site k-fold by track, transfer, "
                         "sim-to-real), scored on sliding windows with intervals by track")
    rp.add_argument("--folds", type=FOLDS, default=5,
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
    force_opt(sw, "folder")
    models_opt(sw, ",".join(SWEEP_MODELS))
    param_opts(sw, "set on every model the sweep trains (a model that learns nothing is left as it is)")
    tau_opt(sw)
    exec_opts(sw)
    sw.set_defaults(func=cmd_sweep)

    rb = sub.add_parser("robustness", help="curb-prior stress test: perturb the corners a model is given "
                        "(angle, rotation, point) and measure accuracy and FDE against the error", formatter_class=fmt)
    rb.add_argument("--model", action="append", required=True, metavar="FILE|NAME",
                    help="model file, or a model name / module:Class trained here (repeatable); CV is always added")
    rb.add_argument("--scene", required=True, metavar="DIR", help="scene folder to test on (true corners)")
    rb.add_argument("--train-scene", default=None, metavar="DIR",
                    help="training scene for --model NAME; None: the --scene folder")
    param_opts(rb, "set on every --model NAME trained here")
    plugin_opt(rb)
    rb.add_argument("--out", required=True, metavar="DIR", help="output folder")
    force_opt(rb, "folder")
    rb.add_argument("--kinds", default="angle,rotation,shift", help="which perturbations (angle, rotation, shift)")
    rb.add_argument("--draws", type=number(1, 100, integer=True), default=3, help="draws per error level")
    rb.add_argument("--seed", type=SEED, default=0, help="seed of the perturbations")
    rb.add_argument("--corners", default=None, metavar="JSON",
                    help="estimated corners of --scene (from 'tasnsc corners'): also evaluate with them and mark "
                         "their errors on the picture")
    rb.add_argument("--quiet", action="store_true", help="no progress bar")
    split_opts(rb, "test")
    rb.set_defaults(func=cmd_robustness)

    pl = sub.add_parser("planner-study", help="scripted planners with and without predictions in the gymnasium env",
                        formatter_class=fmt)
    pl.add_argument("--out", required=True, metavar="DIR", help="output folder")
    force_opt(pl, "folder")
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

    rr = sub.add_parser("report", help="rebuild report.html of a finished study folder (reproduce, sweep, robustness, "
                        "planner-study, realism, fidelity): one self-contained page to read in a browser",
                        formatter_class=fmt)
    rr.add_argument("dir", metavar="DIR", help="the study's output folder (its --out)")
    rr.add_argument("--force", action="store_true",
                    help="replace a report.html in DIR that tasnsc did not write (only report.html is written)")
    rr.set_defaults(func=cmd_report)


def cmd_reproduce(args) -> int:
    import time

    from experiments.outputs import check_out_dir, output_dir
    from experiments.pipeline import reproduce

    check_out_dir(args.out, "reproduce", force=args.force)
    params = parse_params(args.param, args.params)
    models = model_list(args.models)
    t0 = time.perf_counter()
    if args.real:
        from experiments.real_study import check_real_folds, reproduce_real

        check_real_folds(Path(args.real), args.folds)
        with output_dir(args.out, "reproduce", force=args.force):
            df = reproduce_real(Path(args.out), Path(args.real), quick=args.quick, workers=args.workers,
                                ray_address=args.ray, seed=args.seed, progress=not args.quiet, scale=args.scale,
                                folds=args.folds, models=models, params=params, taus=args.tau)
    else:
        with output_dir(args.out, "reproduce", force=args.force):
            df = reproduce(Path(args.out), quick=args.quick, workers=args.workers, ray_address=args.ray,
                           seed=args.seed, progress=not args.quiet, scale=args.scale, models=models, params=params,
                           taus=args.tau)
    print((Path(args.out) / "table.md").read_text())
    print(f"{len(df)} rows -> {Path(args.out) / 'table.csv'} ({time.perf_counter() - t0:.0f} s)")
    return 0


def cmd_sweep(args) -> int:
    import time

    from experiments.outputs import check_out_dir, output_dir
    from experiments.sweep import sweep

    check_out_dir(args.out, "sweep", force=args.force)
    params = parse_params(args.param, args.params)
    models = model_list(args.models, SWEEP_MODELS)
    t0 = time.perf_counter()
    with output_dir(args.out, "sweep", force=args.force):
        df = sweep(Path(args.out), args.train_angle, args.test_angles, seeds=args.seeds, quick=args.quick,
                   duration_s=args.duration, workers=args.workers, ray_address=args.ray, progress=not args.quiet,
                   models=models, params=params, taus=args.tau)
    print((Path(args.out) / "sweep.md").read_text())
    cols = ["model", "test_angle", "accuracy", "accuracy_ci_lo", "accuracy_ci_hi", "mhd", "n_samples"]
    print("Corner entry events (the paper's protocol):")
    print(df[cols].to_string(index=False, float_format=lambda v: f"{v:.2f}"))
    print(f"-> {Path(args.out) / 'sweep.csv'}, {Path(args.out) / 'sweep.png'} ({time.perf_counter() - t0:.0f} s)")
    return 0


def cmd_robustness(args) -> int:
    import time

    from experiments.outputs import check_out_dir, output_dir
    from experiments.plugins import read_model_file
    from experiments.report import write_report
    from experiments.robustness import KINDS, crossover_lines, robustness
    from experiments.study import timing, versions
    from tasnsc import ConstantVelocity, load_scene

    t0 = time.time()
    out = check_out_dir(args.out, "robustness", force=args.force)
    kinds = {}
    for k in args.kinds.split(","):
        k = k.strip()
        if k not in KINDS:
            raise ValueError(f"--kinds: unknown kind {k!r}; expected some of {', '.join(KINDS)}")
        kinds[k] = KINDS[k]
    params = parse_params(args.param, args.params)
    names = [spec for spec in args.model if not is_model_file(spec)]
    if params and not names:
        raise ValueError(f"--param/--params {params}: set on the models trained here (--model NAME), but every "
                         "--model is a model file; train it with these parameters instead (tasnsc train --param)")
    fresh = {spec: make_model(spec, args.split_seed, params) for spec in names}  # a bad parameter fails here
    scene, _ = split_scene(load_scene(args.scene), args.split, args.test_frac, args.split_seed)
    estimated = None
    if args.corners:
        from tasnsc.data.adapters.csv import read_corners_file

        estimated = read_corners_file(args.corners)[0]
    models = {}
    for spec in args.model:
        if spec not in fresh:
            models[Path(spec).stem] = read_model_file(spec, args.plugin)
        else:
            src = args.train_scene or args.scene
            models[spec] = fit_on_train_split(fresh[spec], src, test_frac=args.test_frac,
                                              split_seed=args.split_seed)
            print(f"trained {spec} in this process on the train split of {src} (not cached)")
    models.setdefault("cv", ConstantVelocity())
    from experiments.io import write_json_atomic

    with output_dir(out, "robustness", force=args.force):
        summary = robustness(models, scene, out, kinds=kinds, draws=args.draws, seed=args.seed,
                             progress=not args.quiet, estimated=estimated)
        write_json_atomic(out / "config.json", {"command": "robustness", "models": list(models), "params": params,
                                                "scene": str(args.scene), "train_scene": args.train_scene,
                                                "kinds": list(kinds), "draws": args.draws, "seed": args.seed,
                                                "split": {"used": args.split, "test_frac": args.test_frac,
                                                          "seed": args.split_seed},
                                                "versions": versions(), **timing(t0)})
        write_report(out, "robustness")
    print(summary.to_string(index=False, float_format=lambda v: f"{v:.2f}"))
    for line in crossover_lines(summary, kinds):
        print(line)
    print(f"-> {out / 'robustness.csv'}, {out / 'robustness.png'}, {out / 'report.html'}")
    return 0


def cmd_planner_study(args) -> int:
    from experiments.outputs import check_out_dir, output_dir
    from experiments.planners import planner_study

    check_out_dir(args.out, "planner-study", force=args.force)
    models = model_list(args.models, ()) if args.models else ()
    with output_dir(args.out, "planner-study", force=args.force):
        planner_study(Path(args.out), episodes=args.episodes, model=args.model, scenario=args.scenario,
                      time_limit_s=args.time_limit, progress=not args.quiet, models=models)
    print((Path(args.out) / "planners.md").read_text())
    return 0




def cmd_report(args) -> int:
    from experiments.report import rebuild_report

    print(f"-> {rebuild_report(Path(args.dir), force=args.force)}")
    return 0

"""``tasnsc fidelity``: does a predictor's rank in simulation predict its rank at real corners?"""

from __future__ import annotations

from pathlib import Path

from experiments.cliargs import FOLDS, SEED, _HelpFormatter, model_list, number, parse_params
from experiments.cliopts import exec_opts, force_opt, models_opt, param_opts


def register(sub) -> None:
    """The ``fidelity`` subcommand."""
    from experiments.fidelity import FIDELITY_MODELS, MEASURES

    fp = sub.add_parser(
        "fidelity", formatter_class=_HelpFormatter,
        help="sim-to-real fidelity: rank models in simulation and at real sites, and correlate the rankings",
        description="Score each model in simulation (trained on some simulated scenes, tested on the others) and at "
                    "the real sites (each site tested by a model trained on the others; one site: cross-validated "
                    "by track), on the decision events at --tau. Reports both rankings, Spearman and Kendall with "
                    "bootstrap intervals over test tracks, each model's sim - real difference, and which pairs of "
                    "models the two sides order alike, misrank, or cannot tell apart.")
    fp.add_argument("--sim", nargs="+", action="extend", required=True, metavar="SCENE|PRESET",
                    help="simulated scenes: scene folders, or scenario presets / .toml files simulated here "
                    "(repeatable: the lists add up)")
    fp.add_argument("--real", nargs="+", action="extend", required=True, metavar="SCENE",
                    help="real scene folders (from 'tasnsc import-sind' or 'tasnsc import-csv'; repeatable: the lists "
                    "add up)")
    models_opt(fp, ",".join(FIDELITY_MODELS))
    fp.add_argument("--tau", type=number(0, 60, unit="s"), default=2.0,
                    help="decision events: seconds before the walker commits at which the observation ends")
    fp.add_argument("--measure", choices=tuple(MEASURES), default="manoeuvre_accuracy",
                    help="the score the models are ranked by")
    fp.add_argument("--out", required=True, metavar="DIR", help="study folder (rerun to resume)")
    force_opt(fp, "folder")
    fp.add_argument("--folds", type=FOLDS, default=5, help="folds of the cross-validation by track of a lone scene")
    fp.add_argument("--quick", action="store_true", help="shorter simulations of presets")
    fp.add_argument("--scale", type=number(0, 10, lo_open=True), default=None,
                    help="scale the presets' simulated durations by this factor")
    fp.add_argument("--seed", type=SEED, default=0, help="study seed (presets' and models' seeds are offset by it)")
    fp.add_argument("--n-boot", type=number(100, 100_000, integer=True), default=1000,
                    help="bootstrap draws behind every interval")
    param_opts(fp, "set on every model the study trains")
    exec_opts(fp)
    fp.set_defaults(func=cmd_fidelity)


def cmd_fidelity(args) -> int:
    import time

    from experiments.fidelity import FIDELITY_MODELS, fidelity
    from experiments.outputs import check_out_dir, output_dir

    check_out_dir(args.out, "fidelity", force=args.force)
    params = parse_params(args.param, args.params)
    models = model_list(args.models, FIDELITY_MODELS)
    t0 = time.perf_counter()
    with output_dir(args.out, "fidelity", force=args.force):
        fidelity(Path(args.out), args.sim, args.real, models=models, tau=args.tau, measure=args.measure,
                 folds=args.folds, quick=args.quick, scale=args.scale, seed=args.seed, params=params,
                 workers=args.workers, ray_address=args.ray, progress=not args.quiet, n_boot=args.n_boot)
    out = Path(args.out)
    print((out / "fidelity.md").read_text())
    print(f"-> {out / 'fidelity.json'}, {out / 'fidelity.png'}, {out / 'report.html'} "
          f"({time.perf_counter() - t0:.0f} s)")
    return 0

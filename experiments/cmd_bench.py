"""``tasnsc bench`` subcommands: predict, sim, env, memory, transfer, quality, datasets."""

from __future__ import annotations

from experiments.cliargs import (
    MAX_DURATION_S,
    MAX_PEDS_PER_HOUR,
    MAX_TRACKS,
    SEED,
    UNIT_SHARE,
    _HelpFormatter,
    check_out_file,
    model_list,
    number,
    number_list,
    parse_params,
)
from experiments.cliopts import force_opt, param_opts
from scenarios.spec import PEDESTRIAN_MODELS

SIM_MODELS = ("jupedsim", "striping", "sumo-jupedsim")  # bench sim --model, in this order by default


def register(sub) -> None:
    """``tasnsc bench`` and its benchmarks."""
    fmt = _HelpFormatter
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
    bp.add_argument("--stages", action="store_true",
                    help="also print where a single TASNSC / ASNSC prediction spends its time, stage by stage")
    bp.set_defaults(func=cmd_bench)

    bs = bsub.add_parser("sim", help="SUMO recording speed: simulated s per wall s, trajectories per s",
                         formatter_class=fmt)
    bs.add_argument("--peds-per-hour", type=number(0, MAX_PEDS_PER_HOUR, lo_open=True), default=6500.0,
                    help="walker demand (about 200 present at once)")
    bs.add_argument("--duration", type=number(1, MAX_DURATION_S, unit="s"), default=600.0,
                    help="simulated seconds per run")
    bs.add_argument("--repeats", type=number(1, 100, integer=True), default=3,
                    help="runs per model, interleaved across the models (the median is printed)")
    bs.add_argument("--model", nargs="+", action="extend", choices=PEDESTRIAN_MODELS,
                    default=None,
                    help="pedestrian model(s) to time: JuPedSim in-process, SUMO's striping, JuPedSim through "
                    "SUMO's coupling (repeatable; default: all three)")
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
    bm.add_argument("--sizes", type=number_list(1, 10**6, integer=True), default="1000,5000,20000",
                    help="training set sizes (trajectories), comma-separated")
    bm.add_argument("--models", default="tasnsc", metavar="LIST", help="comma-separated model names")
    bm.add_argument("--seed", type=SEED, default=0, help="seed of the synthetic scenes and the models")
    bm.set_defaults(func=cmd_bench_memory)

    bt = bsub.add_parser("transfer", help="synthetic 90 -> 60 deg transfer accuracy of TASNSC and ASNSC",
                         formatter_class=fmt)
    bt.add_argument("--geometry", choices=("curbside", "physical"), default="curbside",
                    help="walker geometry of the synthetic corners (see tasnsc.data.synthetic)")
    bt.add_argument("--seeds", type=number(1, 100, integer=True), default=3, help="training draws")
    bt.set_defaults(func=cmd_bench_transfer)

    bq = bsub.add_parser("quality", formatter_class=fmt,
                         help="predictor quality on synthetic corners with an intent cue (90/60 deg transfer)")
    bq.add_argument("--models", default="tasnsc,tasnsc-paper,knn,cv", help="comma-separated model names")
    bq.add_argument("--geometry", choices=("curbside", "physical"), default="physical", help="walker geometry")
    bq.add_argument("--cue", type=UNIT_SHARE, default=0.8, help="intent cue of the synthetic walkers, 0..1")
    bq.add_argument("--tracks", type=number(6, MAX_TRACKS, integer=True), default=400,
                    help="training tracks per scene (test scenes: half)")
    bq.add_argument("--seeds", type=number(1, 100, integer=True), default=1, help="training draws")
    bq.add_argument("--validation", action="store_true",
                    help="test on validation draws (for tuning), not the test draws")
    param_opts(bq)
    bq.add_argument("--quiet", action="store_true", help="no progress bar")
    bq.set_defaults(func=cmd_bench_quality)

    bd = bsub.add_parser("datasets", formatter_class=fmt,
                         help="every model on every dataset: synthetic 90/60 corners and the scene folders given; "
                              "events and windows (accuracy, top-1, fixed heading, ADE, FDE, NLL), latency")
    bd.add_argument("--scene", action="append", default=None, metavar="NAME=DIR[:TEST_DIR]",
                    help="a dataset: one scene folder (seeded 85/15 split by track), or train and test folders; "
                         "repeatable")
    bd.add_argument("--models", default=None, metavar="LIST",
                    help="comma-separated model names (default: tasnsc,tasnsc-paper,asnsc,knn,cv)")
    bd.add_argument("--tracks", type=number(3, MAX_TRACKS, integer=True), default=400,
                    help="training tracks per synthetic scene (test scenes: half)")
    bd.add_argument("--no-synthetic", action="store_true", help="leave out the synthetic corners")
    bd.add_argument("--seed", type=SEED, default=0, help="seed of the models and of the splits")
    bd.add_argument("--out", default=None, metavar="FILE.md",
                    help="also write the table here (and FILE.csv, and FILE.html: the report to read in a browser)")
    force_opt(bd, "file")
    bd.add_argument("--quiet", action="store_true", help="no progress bar")
    bd.set_defaults(func=cmd_bench_datasets)


def cmd_bench(args) -> int:
    from experiments.bench import bench_predict

    bench_predict(n_train=args.n_train, n_test=args.n_test, train_sizes=args.train_sizes, seed=args.seed,
                  batch=args.batch, stages=args.stages)
    return 0


def cmd_bench_sim(args) -> int:
    from experiments.bench import bench_simulations

    models = list(dict.fromkeys(args.model or SIM_MODELS))
    outs = bench_simulations(models, peds_per_hour=args.peds_per_hour, duration_s=args.duration,
                             repeats=args.repeats, step_s=args.jupedsim_step)
    rtf = {model: out["loop_sim_s_per_wall_s"] for model, out in outs.items()}
    if "jupedsim" in rtf:
        ratios = [f"{rtf['jupedsim'] / v:.2f}x {m}'s" for m, v in rtf.items() if m != "jupedsim"]
        if ratios:
            print("in-process JuPedSim runs at " + ", ".join(ratios) + " real-time factor (step + record loop)")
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


def cmd_bench_datasets(args) -> int:
    import time

    from experiments.bench_datasets import bench_datasets, parse_dataset, scene_dataset, synthetic_datasets, to_markdown
    from tasnsc.data.files import atomic_write

    t0 = time.time()
    out = check_out_file(args.out, suffixes=(".md",), force=args.force) if args.out else None
    if out is not None:  # its table as CSV beside it, and the report
        check_out_file(out.with_suffix(".csv"), "--out (its .csv)", force=args.force)
        check_out_file(out.with_suffix(".html"), "--out (its .html)", force=args.force)
    try:
        given = [parse_dataset(t) for t in args.scene or []]
    except ValueError as e:
        raise SystemExit(f"error: {e}") from None
    models = model_list(args.models, ("tasnsc", "tasnsc-paper", "asnsc", "knn", "cv"))
    datasets = [] if args.no_synthetic else synthetic_datasets(args.tracks)
    datasets += [scene_dataset(name, a, b, args.seed) for name, a, b in given]
    if not datasets:
        raise SystemExit("error: no datasets: give --scene NAME=DIR, or drop --no-synthetic")
    df = bench_datasets(datasets, models, seed=args.seed, progress=not args.quiet)
    md = to_markdown(df)
    print(md, end="")
    if out is not None:
        with atomic_write(out) as f:
            f.write(md)
        with atomic_write(out.with_suffix(".csv")) as f:
            df.to_csv(f, index=False)
        from experiments.report import write_table_report
        from experiments.study import timing, versions

        config = {"command": "bench datasets", "models": list(models), "tracks": args.tracks, "seed": args.seed,
                  "synthetic": not args.no_synthetic, "scenes": list(args.scene or []), "versions": versions(),
                  **timing(t0)}
        write_table_report(out.with_suffix(".html"), out.with_suffix(".csv"),
                           title=f"tasnsc bench datasets: {out.name}", config=config)
        print(f"wrote {out}, {out.with_suffix('.csv')} and {out.with_suffix('.html')}")
    return 0

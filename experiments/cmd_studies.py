"""``tasnsc`` subcommands for studies and benchmarks: reproduce, sweep, planner-study, bench."""

from __future__ import annotations

from pathlib import Path

from experiments.cliargs import (
    check_out_file,
    check_out_folder,
    model_list,
    parse_params,
)


def cmd_bench(args) -> int:
    from experiments.bench import bench_predict

    bench_predict(n_train=args.n_train, n_test=args.n_test, train_sizes=args.train_sizes, seed=args.seed,
                  batch=args.batch, stages=args.stages)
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


def cmd_bench_datasets(args) -> int:
    from experiments.bench_datasets import bench_datasets, parse_dataset, scene_dataset, synthetic_datasets, to_markdown
    from tasnsc.data.files import atomic_write

    out = check_out_file(args.out, suffixes=(".md",), force=args.force) if args.out else None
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
        print(f"wrote {out} and {out.with_suffix('.csv')}")
    return 0

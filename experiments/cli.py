"""The ``tasnsc`` command: one entry point with subcommands.

Each subcommand's options are in ``--help`` with their defaults. Bad input ends with a non-zero
exit and a one-line reason naming the file, field or value.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from experiments.models import MODELS, make_model, split_scene


def cmd_train(args) -> int:
    import time

    from tasnsc import load_scene

    model = make_model(args.model, args.seed)
    scenes = []
    for d in args.scene:
        sc, _ = split_scene(load_scene(d), args.split, args.test_frac, args.split_seed)
        scenes.append(sc)
    t0 = time.perf_counter()
    model.fit(scenes)
    model.save(args.out)
    extra = ""
    if hasattr(model, "patterns_"):
        extra = f", {len(model.atoms_)} atoms, {len(model.patterns_)} motion patterns from {model.n_train_trajectories_} trajectories"
    print(f"trained {args.model} in {time.perf_counter() - t0:.1f} s{extra} -> {args.out}")
    return 0


def cmd_evaluate(args) -> int:
    from tasnsc import ProtocolConfig, load_model, load_scene
    from tasnsc.evaluate import evaluate

    model = load_model(args.model)
    scene, split = split_scene(load_scene(args.scene), args.split, args.test_frac, args.split_seed)
    cfg = ProtocolConfig(obs_s=args.obs, fut_s=args.future, zone_m=args.zone, stride_s=args.stride)
    metrics = evaluate(model, scene, cfg, windows=not args.no_windows, seed=args.split_seed)
    metrics["model"] = {"file": str(args.model), "class": type(model).__name__, "params": model.get_params()}
    metrics["scene"] = {"folder": str(args.scene), "name": scene.name}
    metrics["protocol"] = cfg.to_dict()
    out = Path(args.out)
    from experiments.io import write_json_atomic

    write_json_atomic(out / "split.json", {"seed": args.split_seed, "test_frac": args.test_frac, **split})
    write_json_atomic(out / "metrics.json", metrics)
    print(f"{scene.name}: {metrics['n_samples']} corner events, accuracy {metrics['accuracy']:.1f}%, "
          f"MHD {metrics['mhd']:.2f} m, ADE/FDE {metrics['ade']:.2f}/{metrics['fde']:.2f} m, "
          f"median {1000 * metrics['median_predict_s']:.2f} ms/prediction -> {out / 'metrics.json'}")
    return 0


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
              f"intent_cue {s.demand.intent_cue:g}, curb2_share {s.demand.curb2_share:g} | {s.duration_s:g} s, seed {s.seed}")
    return 0


def cmd_simulate(args) -> int:
    from scenarios.spec import load_spec
    from sim.simulate import scene_summary, simulate

    spec = load_spec(args.scenario).with_overrides(seed=args.seed, duration_s=args.duration)
    out = simulate(spec, Path(args.out), progress=not args.quiet, force=args.force)
    s = scene_summary(out)
    print(f"{spec.name} ({spec.pedestrians.model}): {s['tracks']} walkers, corner entry events {s['entry_events']} -> {out}")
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


def cmd_plot_scene(args) -> int:
    from experiments.plots import plot_scene
    from tasnsc import load_scene

    out = Path(args.out) if args.out else Path(args.scene) / "scene.png"
    plot_scene(load_scene(args.scene), out, max_tracks=args.max_tracks)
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

    t0 = time.perf_counter()
    if args.real:
        from experiments.pipeline import reproduce_real

        df = reproduce_real(Path(args.out), Path(args.real), quick=args.quick, workers=args.workers,
                            ray_address=args.ray, seed=args.seed, progress=not args.quiet, scale=args.scale)
    else:
        df = reproduce(Path(args.out), quick=args.quick, workers=args.workers, ray_address=args.ray, seed=args.seed,
                       progress=not args.quiet, scale=args.scale)
    print((Path(args.out) / "table.md").read_text())
    print(f"{len(df)} rows -> {Path(args.out) / 'table.csv'} ({time.perf_counter() - t0:.0f} s)")
    return 0


def cmd_sweep(args) -> int:
    import time

    from experiments.pipeline import sweep

    t0 = time.perf_counter()
    angles = [float(a) for a in args.test_angles.split(",") if a.strip()]
    df = sweep(Path(args.out), args.train_angle, angles, seeds=args.seeds, quick=args.quick,
               duration_s=args.duration, workers=args.workers, ray_address=args.ray, progress=not args.quiet)
    cols = ["model", "test_angle", "accuracy", "accuracy_ci_lo", "accuracy_ci_hi", "mhd", "n_samples"]
    print(df[cols].to_string(index=False, float_format=lambda v: f"{v:.2f}"))
    print(f"-> {Path(args.out) / 'sweep.csv'}, {Path(args.out) / 'sweep.png'} ({time.perf_counter() - t0:.0f} s)")
    return 0


def cmd_planner_study(args) -> int:
    from experiments.planners import planner_study

    planner_study(Path(args.out), episodes=args.episodes, model=args.model, scenario=args.scenario,
                            time_limit_s=args.time_limit, progress=not args.quiet)
    print((Path(args.out) / "planners.md").read_text())
    return 0


def cmd_bench_transfer(args) -> int:
    from experiments.bench import bench_transfer

    bench_transfer(geometry=args.geometry, seeds=args.seeds)
    return 0


def cmd_bench_env(args) -> int:
    from experiments.bench import bench_env

    bench_env(model=args.model, peds=args.peds, steps=args.steps)
    return 0


def cmd_import_sind(args) -> int:
    from tasnsc import entry_events, save_scene
    from tasnsc.adapters.sind import import_sind

    sc = import_sind(args.src, name=args.name, clock=args.clock)
    save_scene(sc, args.out, force=args.force)
    ev, _ = entry_events(sc)
    print(f"{sc.name}: {sc.tracks['track_id'].nunique()} tracks, corners "
          + ", ".join(f"{c.id} {c.frame.angle_deg:.1f} deg ({sum(e.corner_id == c.id for e in ev)} entry events)" for c in sc.corners)
          + f"; light clock {sc.meta['light_clock']['chosen']}; crosswalk signals "
          + ", ".join(f"{x.id}={x.signal}" for x in sc.crossings) + f" -> {args.out}")
    return 0


def cmd_import_csv(args) -> int:
    from tasnsc import save_scene
    from tasnsc.adapters.csv import import_csv

    sc = import_csv(args.tracks, args.corners, track_col=args.track_col, t_col=args.t_col, x_col=args.x_col,
                    y_col=args.y_col, time_scale=args.time_scale, name=args.name)
    save_scene(sc, args.out, force=args.force)
    print(f"{sc.name}: {sc.tracks['track_id'].nunique()} tracks, {len(sc.corners)} corners -> {args.out}")
    return 0


def cmd_tune(args) -> int:
    from experiments.tune import tune
    from tasnsc import load_scene

    scenes = [split_scene(load_scene(d), "train", args.test_frac, args.split_seed)[0] for d in args.scene]
    df = tune(scenes, model=args.model, atoms=[int(v) for v in args.atoms.split(",")],
              lams=[float(v) for v in args.lams.split(",")], seed=args.seed, progress=not args.quiet)
    print(df.to_string(index=False, float_format=lambda v: f"{v:.3g}"))
    best = df.iloc[0]
    print(f"best: n_atoms={int(best.n_atoms)}, lam={best.lam:g} (validation accuracy {best.val_accuracy:.1f}%)")
    return 0


def build_parser() -> argparse.ArgumentParser:
    fmt = argparse.ArgumentDefaultsHelpFormatter
    p = argparse.ArgumentParser(
        prog="tasnsc", formatter_class=fmt,
        description="Transferable pedestrian motion prediction at intersections (TASNSC): simulate SUMO scenes, "
                    "import real recordings, train and evaluate predictors, reproduce the paper's table, sweep curb "
                    "angles, and test planners with a predictor in the loop.",
        epilog="Quickstart: tasnsc reproduce --quick --out runs/quick   (each subcommand has --help)")
    sub = p.add_subparsers(dest="command", required=True)

    def force_opt(sp):
        sp.add_argument("--force", action="store_true",
                        help="replace --out even if it holds files tasnsc did not write (their contents are lost)")

    def split_opts(sp, default):
        sp.add_argument("--split", choices=("train", "test", "all"), default=default,
                        help="which tracks of each scene to use (seeded split by track)")
        sp.add_argument("--test-frac", type=float, default=0.15, help="share of tracks in the test split")
        sp.add_argument("--split-seed", type=int, default=0, help="seed of the track split")

    t = sub.add_parser("train", help="fit a predictor on one or more scene folders", formatter_class=fmt)
    t.add_argument("--scene", action="append", required=True, metavar="DIR", help="scene folder (repeatable)")
    t.add_argument("--model", choices=MODELS, default="tasnsc", help="which predictor")
    t.add_argument("--out", required=True, metavar="FILE", help="model file to write (.npz)")
    t.add_argument("--seed", type=int, default=0, help="model seed")
    split_opts(t, "train")
    t.set_defaults(func=cmd_train)

    e = sub.add_parser("evaluate", help="evaluate a model file on a scene; writes metrics.json",
                       formatter_class=fmt)
    e.add_argument("--model", required=True, metavar="FILE", help="model file written by 'tasnsc train'")
    e.add_argument("--scene", required=True, metavar="DIR", help="scene folder to test on")
    e.add_argument("--out", required=True, metavar="DIR", help="output folder")
    e.add_argument("--obs", type=float, default=2.5, help="observed window, s")
    e.add_argument("--future", type=float, default=5.0, help="predicted horizon, s")
    e.add_argument("--zone", type=float, default=None, help="corner zone size, m (default: each corner's own)")
    e.add_argument("--stride", type=float, default=1.0, help="sliding-window stride, s")
    e.add_argument("--no-windows", action="store_true", help="skip the sliding-window sample set")
    split_opts(e, "test")
    e.set_defaults(func=cmd_evaluate)

    b = sub.add_parser("bench", help="benchmarks (medians printed)", formatter_class=fmt)
    bsub = b.add_subparsers(dest="what", required=True)
    bp = bsub.add_parser("predict", help="prediction latency (single and batched) and training time",
                         formatter_class=fmt)
    bp.add_argument("--n-train", type=int, default=400, help="training trajectories for the latency model")
    bp.add_argument("--n-test", type=int, default=300, help="test walkers")
    bp.add_argument("--batch", type=int, default=50, help="walkers per batched call")
    bp.add_argument("--train-sizes", type=int, nargs="*", default=[1000], help="training-set sizes to time")
    bp.add_argument("--seed", type=int, default=0)
    bp.set_defaults(func=cmd_bench)

    bs = bsub.add_parser("sim", help="SUMO recording speed: simulated s per wall s, trajectories per s",
                         formatter_class=fmt)
    bs.add_argument("--peds-per-hour", type=float, default=6500.0, help="walker demand (about 200 present at once)")
    bs.add_argument("--duration", type=float, default=600.0, help="simulated seconds per run")
    bs.add_argument("--repeats", type=int, default=3, help="runs (the median is printed)")
    bs.add_argument("--model", nargs="+", choices=("jupedsim", "striping"), default=["jupedsim", "striping"],
                    help="pedestrian model(s) to time")
    bs.add_argument("--jupedsim-step", type=float, default=None,
                    help="JuPedSim update interval, s (default: the preset's pedestrians.step_s)")
    bs.set_defaults(func=cmd_bench_sim)

    be = bsub.add_parser("env", help="gymnasium environment steps per second with TASNSC predictions",
                         formatter_class=fmt)
    be.add_argument("--model", default=None, metavar="FILE", help="TASNSC model file (default: train one on a SUMO run)")
    be.add_argument("--peds", type=int, default=20, help="pedestrian slots predicted per step")
    be.add_argument("--steps", type=int, default=300, help="steps to time")
    be.set_defaults(func=cmd_bench_env)

    pl = sub.add_parser("planner-study", help="scripted planners with and without predictions in the gymnasium env",
                        formatter_class=fmt)
    pl.add_argument("--out", required=True, metavar="DIR", help="output folder")
    pl.add_argument("--episodes", type=int, default=30, help="seeded episodes per planner")
    pl.add_argument("--model", default=None, metavar="FILE", help="TASNSC model file (default: train one on a SUMO run)")
    pl.add_argument("--scenario", default="orthogonal", help="scenario preset or TOML file")
    pl.add_argument("--time-limit", type=float, default=40.0, help="episode time limit, s")
    pl.add_argument("--quiet", action="store_true", help="no progress bars")
    pl.set_defaults(func=cmd_planner_study)

    bt = bsub.add_parser("transfer", help="synthetic 90 -> 60 deg transfer accuracy of TASNSC and ASNSC",
                         formatter_class=fmt)
    bt.add_argument("--geometry", choices=("curbside", "physical"), default="curbside",
                    help="walker geometry of the synthetic corners (see tasnsc.synthetic)")
    bt.add_argument("--seeds", type=int, default=3, help="training draws")
    bt.set_defaults(func=cmd_bench_transfer)

    sc = sub.add_parser("scenarios", help="list the built-in scenario presets", formatter_class=fmt)
    sc.set_defaults(func=cmd_scenarios)

    sm = sub.add_parser("simulate", help="simulate a scenario with SUMO and record it as a scene folder",
                        formatter_class=fmt)
    sm.add_argument("--scenario", required=True, metavar="NAME|FILE", help="preset name (see 'tasnsc scenarios') or TOML file")
    sm.add_argument("--out", required=True, metavar="DIR", help="scene folder to write")
    force_opt(sm)
    sm.add_argument("--seed", type=int, default=None, help="override the scenario's seed")
    sm.add_argument("--duration", type=float, default=None, help="override the simulated duration, s")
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
    lb.add_argument("--json", default=None, metavar="PATH", help="also write the numbers as JSON (a folder for several scenes)")
    lb.set_defaults(func=cmd_learnability)

    rl = sub.add_parser("realism", help="compare simulated walkers with real recordings: speed, lateral offset, "
                        "heading change, crosswalk entry, waiting at red, stops (Wasserstein-1, histograms)",
                        formatter_class=fmt)
    rl.add_argument("--sim", required=True, metavar="SCENE", help="simulated scene folder")
    rl.add_argument("--real", required=True, action="append", metavar="SCENE", help="real scene folder (repeatable)")
    rl.add_argument("--out", required=True, metavar="DIR", help="report folder (realism.json, realism.md, realism.png)")
    rl.add_argument("--force", action="store_true", help="write into --out even if it holds other files (they are kept)")
    rl.set_defaults(func=cmd_realism)

    ps = sub.add_parser("plot-scene", help="draw a scene's tracks over its outline and crosswalks (PNG)",
                        formatter_class=fmt)
    ps.add_argument("scene", metavar="DIR", help="scene folder")
    ps.add_argument("--out", default=None, metavar="PNG", help="output file (default: DIR/scene.png)")
    ps.add_argument("--max-tracks", type=int, default=400, help="draw at most this many tracks")
    ps.set_defaults(func=cmd_plot_scene)

    def exec_opts(sp):
        sp.add_argument("--workers", type=int, default=None, help="local worker processes (default: 2)")
        sp.add_argument("--ray", default=None, metavar="ADDRESS",
                        help="run the tasks on a Ray cluster at ADDRESS ('local' starts one here); needs the ray extra")
        sp.add_argument("--quiet", action="store_true", help="no progress bars")

    rp = sub.add_parser("reproduce", help="the paper's Table I on the A-like and B-like SUMO scenes, from nothing",
                        formatter_class=fmt)
    rp.add_argument("--out", required=True, metavar="DIR", help="study folder (rerun to resume)")
    rp.add_argument("--quick", action="store_true", help="shorter simulations (about a third of the data)")
    rp.add_argument("--scale", type=float, default=None, help="scale the simulated durations by this factor")
    rp.add_argument("--seed", type=int, default=0, help="study seed (scenario and model seeds are offset by it)")
    rp.add_argument("--real", default=None, metavar="DIR",
                    help="run the real-data study instead: SinD folders in DIR (same-scene, transfer, sim-to-real)")
    exec_opts(rp)
    rp.set_defaults(func=cmd_reproduce)

    sw = sub.add_parser("sweep", help="curb-angle stress test: train at one angle, test at others",
                        formatter_class=fmt)
    sw.add_argument("--train-angle", type=float, default=90.0, help="crossing angle of the training scene, deg")
    sw.add_argument("--test-angles", default="45,60,75,90,105,120,135", help="comma-separated test angles, deg (30..150)")
    sw.add_argument("--seeds", type=int, default=3, help="repetitions (scenes and models re-drawn)")
    sw.add_argument("--quick", action="store_true", help="short simulations (240 s per scene)")
    sw.add_argument("--duration", type=float, default=None, help="simulated seconds per scene (default 900, quick 240)")
    sw.add_argument("--out", required=True, metavar="DIR", help="sweep folder (rerun to resume)")
    exec_opts(sw)
    sw.set_defaults(func=cmd_sweep)

    isd = sub.add_parser("import-sind", help="convert one SinD intersection folder to a scene folder",
                         formatter_class=fmt)
    isd.add_argument("--src", required=True, metavar="DIR", help="folder with Ped_smoothed_tracks.csv, Traffic_Lights.csv, map.osm")
    isd.add_argument("--out", required=True, metavar="DIR", help="scene folder to write")
    force_opt(isd)
    isd.add_argument("--name", default=None, help="scene name (default: the folder name)")
    isd.add_argument("--clock", choices=("auto", "timestamp", "frames"), default="auto",
                     help="which clock of the light file to align with the tracks")
    isd.set_defaults(func=cmd_import_sind)

    icv = sub.add_parser("import-csv", help="convert your own tracks CSV and corners JSON to a scene folder",
                         formatter_class=fmt)
    icv.add_argument("--tracks", required=True, metavar="CSV", help="one row per sample")
    icv.add_argument("--corners", required=True, metavar="JSON", help="corners (id, point, curb1, curb2[, zone]) and optional crossings")
    icv.add_argument("--out", required=True, metavar="DIR", help="scene folder to write")
    force_opt(icv)
    icv.add_argument("--track-col", default="track_id", help="track id column")
    icv.add_argument("--t-col", default="t", help="time column")
    icv.add_argument("--x-col", default="x", help="x column (m)")
    icv.add_argument("--y-col", default="y", help="y column (m)")
    icv.add_argument("--time-scale", type=float, default=1.0, help="multiply the time column by this to get s (0.001 for ms)")
    icv.add_argument("--name", default=None, help="scene name")
    icv.set_defaults(func=cmd_import_csv)

    tn = sub.add_parser("tune", help="choose K (atoms) and lambda by validation prediction accuracy",
                        formatter_class=fmt)
    tn.add_argument("--scene", action="append", required=True, metavar="DIR", help="scene folder (repeatable)")
    tn.add_argument("--model", choices=("tasnsc", "tasnsc-signal", "asnsc"), default="tasnsc", help="which predictor")
    tn.add_argument("--atoms", default="8,12,16", help="comma-separated K values")
    tn.add_argument("--lams", default="0.02,0.05,0.1", help="comma-separated lambda values")
    tn.add_argument("--seed", type=int, default=0, help="seed of the validation split and the models")
    tn.add_argument("--quiet", action="store_true", help="no progress bar")
    split_opts(tn, "train")
    tn.set_defaults(func=cmd_tune)

    s = sub.add_parser("synth", help="write a synthetic test intersection as a scene folder", formatter_class=fmt)
    s.add_argument("--angle", type=float, default=90.0, help="angle at which the roads cross, deg")
    s.add_argument("--tracks", type=int, default=300, help="number of walkers")
    s.add_argument("--geometry", choices=("physical", "curbside"), default="physical",
                   help="walker geometry (see tasnsc.synthetic)")
    s.add_argument("--cue", type=float, default=0.8, help="how visible the route choice is before the corner, 0..1")
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--out", required=True, metavar="DIR", help="scene folder to write")
    force_opt(s)
    s.set_defaults(func=cmd_synth)

    return p


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ValueError, FileNotFoundError, KeyError, RuntimeError) as e:
        msg = e.args[0] if isinstance(e, KeyError) and e.args else e
        print(f"tasnsc {args.command}: error: {msg}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"tasnsc {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())

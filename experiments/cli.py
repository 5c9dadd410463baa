"""The ``tasnsc`` command: one entry point with subcommands.

Each subcommand's options are in ``--help`` with their defaults. Bad input ends with a non-zero
exit and a one-line reason naming the file, field or value.
"""

from __future__ import annotations

import argparse
import sys

from experiments.cliargs import (
    MAX_DURATION_S,
    MAX_PEDS_PER_HOUR,
    MAX_TRACKS,
    MAX_WINDOW_S,
    SEED,
    _help_ranges,
    _HelpFormatter,
    number,
    number_list,
)
from experiments.cmd_data import (
    cmd_corners,
    cmd_import_csv,
    cmd_import_sind,
    cmd_learnability,
    cmd_plot_scene,
    cmd_realism,
    cmd_scenarios,
    cmd_simulate,
    cmd_synth,
)
from experiments.cmd_models import (
    cmd_calibrate,
    cmd_check_predictor,
    cmd_evaluate,
    cmd_models,
    cmd_plot_model,
    cmd_robustness,
    cmd_train,
    cmd_tune,
)
from experiments.cmd_studies import (
    cmd_bench,
    cmd_bench_datasets,
    cmd_bench_env,
    cmd_bench_memory,
    cmd_bench_quality,
    cmd_bench_sim,
    cmd_bench_transfer,
    cmd_planner_study,
    cmd_reproduce,
    cmd_sweep,
)
from experiments.models import (
    MODELS,
    TUNABLE_MODELS,
)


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
    t.add_argument("--force", action="store_true", help="replace an existing --out file")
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
    ca.add_argument("--force", action="store_true", help="replace an existing --out file")
    split_opts(ca, "train")
    ca.set_defaults(func=cmd_calibrate)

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
    bp.add_argument("--stages", action="store_true",
                    help="also print where a single TASNSC / ASNSC prediction spends its time, stage by stage")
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
    bm.add_argument("--sizes", type=number_list(1, 10**6, integer=True), default="1000,5000,20000",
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
                    help="walker geometry of the synthetic corners (see tasnsc.data.synthetic)")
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
    bd.add_argument("--out", default=None, metavar="FILE.md", help="also write the table here (and FILE.csv)")
    bd.add_argument("--force", action="store_true", help="replace --out if it exists")
    bd.add_argument("--quiet", action="store_true", help="no progress bar")
    bd.set_defaults(func=cmd_bench_datasets)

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
                   help="walker geometry (see tasnsc.data.synthetic)")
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

"""``tasnsc`` subcommands for scenes: synth, scenarios, simulate, plot-scene, import-sind, import-csv,
corners, learnability, realism."""

from __future__ import annotations

import sys
from pathlib import Path

from experiments.cliargs import (
    COUNT,
    FOLDS,
    MAX_DURATION_S,
    MAX_TRACKS,
    PLOT_SUFFIXES,
    SEED,
    UNIT_SHARE,
    WINDOW_S,
    ZONE_M,
    _HelpFormatter,
    check_out_file,
    check_window_steps,
    number,
)
from experiments.cliopts import bad_tracks_opt, force_opt, tau_opt, track_columns_opt
from experiments.realism_view import VIEWS

#: ``tasnsc corners --bootstrap`` default: walker resamples (seeded) for the corners' uncertainty
CORNER_BOOTSTRAP = 30


def register(sub) -> None:
    """The scene subcommands: synth, scenarios, simulate, learnability, realism, plot-scene,
    import-sind, import-csv, corners."""
    fmt = _HelpFormatter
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

    lb = sub.add_parser("learnability", help="how hard a scene is: the manoeuvre mix, the best fixed manoeuvre, CV "
                        "and a classifier's cross-validated accuracy on its decision events at each tau, and the same "
                        "on its corner entry events",
                        formatter_class=fmt)
    lb.add_argument("scene", nargs="+", metavar="SCENE", help="scene folder(s)")
    lb.add_argument("--obs", type=WINDOW_S, default=2.5, help="observed window, s")
    lb.add_argument("--future", type=WINDOW_S, default=5.0, help="predicted horizon, s")
    lb.add_argument("--zone", type=ZONE_M, default=None, help="corner zone size, m (default: each corner's own)")
    lb.add_argument("--folds", type=FOLDS, default=5, help="cross-validation folds of the classifier")
    lb.add_argument("--seed", type=SEED, default=0, help="seed of the folds")
    lb.add_argument("--json", default=None, metavar="PATH",
                    help="also write the numbers as JSON (a folder for several scenes)")
    force_opt(lb, "file")
    tau_opt(lb)
    lb.set_defaults(func=cmd_learnability)

    rl = sub.add_parser("realism", help="pass/fail realism report of simulated walkers against real recordings, "
                        "feature by feature: speed, acceleration, heading_rate, curb_distance, "
                        "crosswalk_entry_offset, corner_heading_change, wait_at_dont_walk, red_crossing_share, "
                        "stop_share, readability_tau1/2/3 (the classifier's skill over the commonest manoeuvre, "
                        "in percent, read at matched sample sizes) (Wasserstein-1 or difference; a feature passes "
                        "within the spread between the real sites, or a stated band with one site)",
                        formatter_class=fmt)
    rl.add_argument("--sim", required=True, metavar="SCENE", help="simulated scene folder")
    rl.add_argument("--real", required=True, action="append", metavar="SCENE", help="real scene folder (repeatable)")
    rl.add_argument("--out", required=True, metavar="DIR", help="report folder (realism.json, realism.md, realism.png)")
    rl.add_argument("--min-site-values", type=COUNT, default=10, metavar="N",
                    help="a real site with fewer values of a distribution or share feature is left out of that "
                         "feature (its value still shown as 'too few')")
    rl.add_argument("--view", choices=VIEWS, default="full",
                    help="full: the whole simulated tracks; real: each simulated track cut to what the real sites' "
                         "views would have recorded (begun and ended as far from a crosswalk as the real tracks "
                         "are, the distances drawn from theirs), so both sides are measured on the same part of "
                         "the walk")
    force_opt(rl, "folder")
    rl.set_defaults(func=cmd_realism)

    ps = sub.add_parser("plot-scene", help="draw a scene's tracks over its outline and crosswalks (PNG)",
                        formatter_class=fmt)
    ps.add_argument("scene", metavar="DIR", help="scene folder")
    ps.add_argument("--out", default=None, metavar="PNG",
                    help="output file (default: DIR/scene.png, which a scene folder tasnsc wrote may replace)")
    force_opt(ps, "file")
    bad_tracks_opt(ps)
    ps.add_argument("--max-tracks", type=number(1, MAX_TRACKS, integer=True), default=400,
                    help="draw at most this many tracks")
    ps.set_defaults(func=cmd_plot_scene)

    isd = sub.add_parser("import-sind", help="convert one SinD intersection folder to a scene folder",
                         formatter_class=fmt)
    isd.add_argument("--src", required=True, metavar="DIR",
                     help="folder with Ped_smoothed_tracks.csv, Traffic_Lights.csv, map.osm")
    isd.add_argument("--out", required=True, metavar="DIR", help="scene folder to write")
    force_opt(isd)
    isd.add_argument("--name", default=None, help="scene name (default: the folder name)")
    isd.add_argument("--clock", choices=("auto", "timestamp", "frames"), default="auto",
                     help="which clock of the light file to align with the tracks")
    bad_tracks_opt(isd)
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
    icv.add_argument("--label-col", default=None, metavar="COL",
                     help="column of per-sample labels to keep (a string per row, e.g. moving, starting, stopping, "
                          "waiting); 'tasnsc evaluate' then reports every block per label (per_label), a sample "
                          "taking the label of its walker's last observed row")
    bad_tracks_opt(icv)
    icv.set_defaults(func=cmd_import_csv)

    cn = sub.add_parser("corners", help="estimate corners (point, two curbs) from tracks alone, for recordings "
                        "without a map; writes the corners file import-csv reads. Coordinates may be in any metric "
                        "frame (UTM-like too): the estimate works about a local origin near the walkers, printed, "
                        "and writes points in the data's own frame", formatter_class=fmt)
    src = cn.add_mutually_exclusive_group(required=True)
    src.add_argument("--tracks", metavar="CSV", help="tracks CSV, one row per sample (columns as for import-csv)")
    src.add_argument("--scene", metavar="DIR", help="scene folder: estimate from its tracks and report the "
                     "errors against its own corners")
    cn.add_argument("--n-corners", type=number(1, 16, integer=True), default=4, help="how many corners to estimate")
    cn.add_argument("--min-walkers", type=number(1, 1000, integer=True), default=3,
                    help="walkers a sidewalk or crosswalk line needs to count")
    cn.add_argument("--bootstrap", type=number(0, 10000, integer=True), default=CORNER_BOOTSTRAP, metavar="N",
                    help="walker resamples for each corner's uncertainty (sd of point and angle; corners the "
                    "resamples do not place are dropped); 0: off")
    cn.add_argument("--out", required=True, metavar="JSON", help="corners file to write")
    force_opt(cn, "file")
    track_columns_opt(cn)
    cn.set_defaults(func=cmd_corners)

    s = sub.add_parser("synth", help="write a synthetic test intersection as a scene folder", formatter_class=fmt)
    s.add_argument("--angle", type=number(30, 150, unit="deg"), default=90.0,
                   help="angle at which the roads cross, deg")
    s.add_argument("--tracks", type=number(3, MAX_TRACKS, integer=True), default=300, help="number of walkers")
    s.add_argument("--geometry", choices=("physical", "curbside"), default="physical",
                   help="walker geometry (see tasnsc.data.synthetic)")
    s.add_argument("--cue", type=UNIT_SHARE, default=0.8,
                   help="how visible the route choice is before the corner, 0..1")
    s.add_argument("--seed", type=SEED, default=0, help="seed of the synthetic walkers")
    s.add_argument("--out", required=True, metavar="DIR", help="scene folder to write")
    force_opt(s)
    s.set_defaults(func=cmd_synth)


def cmd_synth(args) -> int:
    from tasnsc import save_scene
    from tasnsc.data.synthetic import make_intersection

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
    from experiments.outputs import check_out_dir, output_dir
    from tasnsc import ProtocolConfig, load_scene

    several = len(args.scene) > 1
    if args.json:
        if several:
            check_out_dir(args.json, "learnability", force=args.force, what="--json")
        else:
            check_out_file(args.json, "--json", suffixes=(".json",), force=args.force)
    cfg = ProtocolConfig(obs_s=args.obs, fut_s=args.future, zone_m=args.zone)
    results = {}
    for d in args.scene:
        sc = load_scene(d)
        check_folds(args.folds, sc, d)
        check_window_steps(args, sc.dt, f"the scene {d}")
        results[d] = learnability(sc, cfg, folds=args.folds, seed=args.seed, taus=args.tau)
        print(format_learnability(results[d]))
    if args.json and several:
        with output_dir(args.json, "learnability", force=args.force, what="--json") as folder:
            for d, r in results.items():
                write_json_atomic(folder / f"{Path(d).name}.json", r)
    elif args.json:
        write_json_atomic(Path(args.json), results[args.scene[0]])
    return 0


def check_folds(folds: int, scene, where) -> None:
    """Refuse ``--folds`` above the scene's number of tracks (before any work): more folds than
    walkers leave folds without a walker of their own."""
    n = scene.tracks["track_id"].nunique()
    if folds > n:
        raise ValueError(f"--folds {folds}: {where} has {n} tracks; expected --folds in [2, {max(n, 2)}] "
                         "(at most one fold per walker)")


def cmd_realism(args) -> int:
    from experiments.realism import summary_line, write_report
    from tasnsc import load_scene

    rep = write_report(load_scene(args.sim), [load_scene(d) for d in args.real], Path(args.out), force=args.force,
                       min_site_values=args.min_site_values, view=args.view)
    print((Path(args.out) / "realism.md").read_text())
    print(f"-> {Path(args.out) / 'realism.json'}, {Path(args.out) / 'realism.png'}")
    print(summary_line(rep))
    return 0


def cmd_plot_scene(args) -> int:
    from experiments.plots import plot_scene
    from tasnsc import load_scene
    from tasnsc.data.io import OUTPUT_MARKER

    own = args.out is None and (Path(args.scene) / OUTPUT_MARKER).is_file()  # a scene folder's own picture
    out = check_out_file(Path(args.out) if args.out else Path(args.scene) / "scene.png", suffixes=PLOT_SUFFIXES,
                         force=args.force or own)
    plot_scene(load_scene(args.scene, bad_tracks=args.bad_tracks), out, max_tracks=args.max_tracks)
    print(f"wrote {out}")
    return 0


def _report_import(sc) -> None:
    """Dropped source rows and corner warnings of an import, on stderr."""
    from tasnsc.data.adapters import dropped_summary

    summary = dropped_summary(sc.meta.get("dropped_rows", {}))
    if summary:
        print(f"{sc.name}: dropped source rows: {summary}", file=sys.stderr)
    for cid, chk in sc.meta.get("corner_checks", {}).items():
        for w in chk.get("warnings", []):
            print(f"{sc.name}: warning: corner {cid}: {w}", file=sys.stderr)


def cmd_import_sind(args) -> int:
    import warnings

    from tasnsc import entry_events
    from tasnsc.data.adapters import save_imported
    from tasnsc.data.adapters.lanelet import CornerWarning
    from tasnsc.data.adapters.sind import import_sind
    from tasnsc.data.io import check_output_dir

    check_output_dir(args.out, force=args.force)  # before the import
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CornerWarning)  # reported below, once
        sc = import_sind(args.src, name=args.name, clock=args.clock)
    sc = save_imported(sc, args.out, force=args.force, bad_tracks=args.bad_tracks)
    _report_import(sc)
    ev, _ = entry_events(sc)
    print(f"{sc.name}: {sc.tracks['track_id'].nunique()} tracks, corners "
          + ", ".join(f"{c.id} {c.frame.angle_deg:.1f} deg ({sum(e.corner_id == c.id for e in ev)} entry events)"
                      for c in sc.corners)
          + f"; light clock {sc.meta['light_clock']['chosen']}; crosswalk signals "
          + ", ".join(f"{x.id}={x.signal}" for x in sc.crossings) + f" -> {args.out}")
    return 0


def _corner_tracks(args):
    """The tracks ``tasnsc corners`` reads: (tracks, true corners or None, dt or None, where)."""
    if args.scene:
        from tasnsc import load_scene

        sc = load_scene(args.scene)
        return sc.tracks, sc.corners, sc.dt, str(args.scene)
    from tasnsc.data.adapters.csv import read_tracks_csv
    from tasnsc.data.scene import SceneError

    path = Path(args.tracks)
    folder = path if path.is_dir() else path.parent
    if (folder / "scene.json").exists() and (path.is_dir() or path.suffix.lower() != ".csv"):
        raise SceneError(f"{path}: {'a scene folder' if path.is_dir() else 'part of the scene folder ' + str(folder)}"
                         f"; --tracks expects a tracks CSV: use --scene {folder}")
    tracks, _ = read_tracks_csv(path, track_col=args.track_col, t_col=args.t_col, x_col=args.x_col,
                                y_col=args.y_col, time_scale=args.time_scale)
    return tracks, None, None, str(path)


def _corner_line(c, row: dict) -> str:
    """One corner on screen: point and angle, each with its bootstrap sd when there is one."""
    p_sd = f" +- {row['point_sd_m']:.2f}" if row.get("point_sd_m") is not None else ""
    a_sd = f" +- {row['angle_sd_deg']:.1f}" if row.get("angle_sd_deg") is not None else ""
    return (f"  {c.id}: point ({c.point[0]:.2f}, {c.point[1]:.2f}){p_sd} m, angle {c.frame.angle_deg:.1f}{a_sd} deg, "
            f"support {row['support']} walkers")


def cmd_corners(args) -> int:
    import warnings

    from tasnsc.data.adapters.lanelet import CornerWarning
    from tasnsc.data.corners import corner_errors, corners_json, estimate_corners

    from .io import write_json_atomic

    out = check_out_file(args.out, force=args.force)
    tracks, truth, dt, where = _corner_tracks(args)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", CornerWarning)
        corners, crossings, report = estimate_corners(tracks, n_corners=args.n_corners, min_tracks=args.min_walkers,
                                                      where=where, bootstrap=args.bootstrap)
    boot = f", sd over {args.bootstrap} walker resamples" if args.bootstrap else ""
    ox, oy = report["local_origin"]
    frame = f"; estimated about a local origin ({ox:.0f}, {oy:.0f}) m, points in the data's frame" if ox or oy else ""
    print(f"{where}: {report['walkers']} walkers; {len(corners)} corner{'s' * (len(corners) != 1)} from "
          f"{report['method']}{boot}{frame}")
    for c, row in zip(corners, report["corners"]):
        print(_corner_line(c, row))
    for w in caught:
        if issubclass(w.category, CornerWarning):
            print(f"warning: {w.message}", file=sys.stderr)
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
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
    from tasnsc.data.adapters import save_imported
    from tasnsc.data.adapters.csv import import_csv
    from tasnsc.data.io import check_output_dir
    from tasnsc.data.scene import LABEL_COLUMN

    check_output_dir(args.out, force=args.force)  # before the import
    sc = import_csv(args.tracks, args.corners, track_col=args.track_col, t_col=args.t_col, x_col=args.x_col,
                    y_col=args.y_col, time_scale=args.time_scale, name=args.name, bad_tracks=args.bad_tracks,
                    label_col=args.label_col)
    sc = save_imported(sc, args.out, force=args.force)
    _report_import(sc)
    labels = ""
    if sc.has_labels:
        counts = sc.tracks[LABEL_COLUMN].value_counts()
        labels = ", labels " + ", ".join(f"{k} ({v} rows)" for k, v in counts.items())
    print(f"{sc.name}: {sc.tracks['track_id'].nunique()} tracks, {len(sc.corners)} corners{labels} -> {args.out}")
    return 0

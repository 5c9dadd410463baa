"""``tasnsc`` subcommands for scenes: synth, scenarios, simulate, plot-scene, import-sind, import-csv,
corners, learnability, realism."""

from __future__ import annotations

import sys
from pathlib import Path

from experiments.cliargs import (
    PLOT_SUFFIXES,
    check_out_file,
)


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

    out = check_out_file(Path(args.out) if args.out else Path(args.scene) / "scene.png", suffixes=PLOT_SUFFIXES)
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
    from tasnsc.data.corners import corner_errors, corners_json, estimate_corners

    from .io import write_json_atomic

    out = check_out_file(args.out, force=args.force)
    truth, dt = None, None
    if args.scene:
        from tasnsc import load_scene

        sc = load_scene(args.scene)
        tracks, truth, dt, where = sc.tracks, sc.corners, sc.dt, str(args.scene)
    else:
        from tasnsc.data.adapters.csv import read_tracks_csv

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
    from tasnsc.data.adapters import save_imported
    from tasnsc.data.adapters.csv import import_csv

    sc = import_csv(args.tracks, args.corners, track_col=args.track_col, t_col=args.t_col, x_col=args.x_col,
                    y_col=args.y_col, time_scale=args.time_scale, name=args.name, bad_tracks=args.bad_tracks)
    sc = save_imported(sc, args.out, force=args.force)
    _report_import(sc)
    print(f"{sc.name}: {sc.tracks['track_id'].nunique()} tracks, {len(sc.corners)} corners -> {args.out}")
    return 0

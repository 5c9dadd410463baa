"""Calibrate the walkers' behaviour on the shared real recordings: simulate a preset under each
candidate setting, run the realism report against the real scenes, print one row per candidate.

    python benchmarks/calibrate_walkers.py --real SCENE --real SCENE [--preset orthogonal]
        [--duration 900] [--seed 1,2,3] [--view full,real]
        [--set pedestrians.red_crossing=0.1,0.2 --set noise.position_sd=0,0.05]
        [--set demand.route_mix.walk_on=0.35,0.5]  (one share of a mix; the others rescaled)

Every combination of the ``--set`` values is a candidate (the product), simulated once per seed;
each simulated scene is reported through every view asked for. Rows: the candidate, per view the
number of features that pass on each seed, and per feature its largest distance to a real site
over the real spread (<= 1 passes), one number per seed (``!``: fails on some seed). Use real
scenes that are not a test split.
"""

from __future__ import annotations

import argparse
import itertools
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def with_setting(spec, key: str, value):
    """``spec`` with one field (``section.name`` or ``name``) set, validated as a scenario file is.
    ``section.name.key`` sets one share of a mix (``demand.route_mix.walk_on``) and rescales the
    mix's other shares so that it still sums to 1."""
    from scenarios.spec import ScenarioSpec

    d = spec.to_dict()
    parts = key.split(".")
    if len(parts) == 3:
        sec, name, sub = parts
        mix = dict(d[sec][name])
        if sub not in mix or not 0 <= float(value) <= 1:
            raise SystemExit(f"--set {key}={value}: expected one of {sorted(mix)} and a share in [0, 1]")
        rest = sum(v for k, v in mix.items() if k != sub)
        d[sec][name] = {k: (float(value) if k == sub else v * (1 - float(value)) / rest) for k, v in mix.items()}
        return ScenarioSpec.from_dict(d, where=f"--set {key}")
    sec, name = parts if len(parts) == 2 else (None, key)
    (d[sec] if sec else d)[name] = list(value) if isinstance(value, tuple) else value
    return ScenarioSpec.from_dict(d, where=f"--set {key}")


def parse_value(v: str):
    try:
        return float(v)
    except ValueError:
        return v


def _ints(text: str) -> list[int]:
    try:
        out = [int(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected integers separated by commas, got {text!r}") from None
    return out


def _views(text: str) -> list[str]:
    from experiments.realism_view import VIEWS

    out = text.split(",")
    bad = [v for v in out if v not in VIEWS]
    if bad:
        raise argparse.ArgumentTypeError(f"expected views among {', '.join(VIEWS)} (comma-separated), got {text!r}")
    return out


def _ratios(rep: dict) -> dict[str, float | None]:
    """Each feature's largest distance to a real site over its threshold (None: not evaluated)."""
    out: dict[str, float | None] = {}
    for k, f in rep["features"].items():
        out[k] = None if f["pass"] is None else (f["max_distance"] / f["threshold"] if f["threshold"] else float("inf"))
    return out


def main(argv=None) -> int:
    from experiments.realism import realism_report
    from scenarios.spec import load_spec
    from sim.simulate import simulate
    from tasnsc import load_scene

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--real", action="append", required=True, help="real scene folder (repeatable)")
    ap.add_argument("--preset", default="orthogonal")
    ap.add_argument("--duration", type=float, default=900.0)
    ap.add_argument("--seed", type=_ints, default=[1], metavar="S[,S...]",
                    help="seed or seeds (comma-separated): each candidate is simulated once per seed")
    ap.add_argument("--view", type=_views, default=["full"], metavar="VIEW[,VIEW...]",
                    help="the realism report's view or views (comma-separated): full (whole simulated tracks) "
                         "or real (through the real sites' view)")
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.NAME=V1,V2",
                    help="candidate values of one spec field (repeatable; pairs as low:high)")
    args = ap.parse_args(argv)
    reals = [load_scene(r) for r in args.real]
    grid = []
    for item in args.set:
        key, vals = item.split("=", 1)
        grid.append([(key, tuple(map(float, v.split(":"))) if ":" in v else parse_value(v)) for v in vals.split(",")])
    base = load_spec(args.preset).with_overrides(duration_s=args.duration)
    for combo in itertools.product(*grid) if grid else [()]:
        t0 = time.perf_counter()
        reps: dict[str, list[dict]] = {v: [] for v in args.view}
        for seed in args.seed:
            spec = base.with_overrides(seed=seed)
            for key, val in combo:
                spec = with_setting(spec, key, val)
            spec.validate()
            with tempfile.TemporaryDirectory() as d:
                scene = load_scene(simulate(spec, Path(d) / "scene", progress=False))
            for v in args.view:
                reps[v].append(realism_report(scene, reals, view=v))
        label = " ".join(f"{k}={v}" for k, v in combo) or "(preset)"
        seeds = ",".join(map(str, args.seed))
        head = " | ".join(f"{v}: pass {'/'.join(str(r['n_pass']) for r in rs)} of {rs[0]['n_features']}"
                          for v, rs in reps.items())
        print(f"{label} | seed {seeds} | {head} | {time.perf_counter() - t0:.0f} s", flush=True)
        for v, rs in reps.items():
            per = [_ratios(r) for r in rs]
            cells = []
            for k in per[0]:
                vals = [p[k] for p in per]
                if all(x is None for x in vals):
                    cells.append(f"{k}=–")
                    continue
                bad = any(r["features"][k]["pass"] is False for r in rs)  # the report's verdict, not a second rule
                cells.append(f"{k}=" + "/".join("–" if x is None else f"{x:.2f}" for x in vals) + ("!" if bad else ""))
            print(f"    {v}: " + " ".join(cells), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Calibrate the walkers' behaviour on the shared real recordings: simulate a preset under each
candidate setting, run the realism report against the real scenes, print one row per candidate.

    python benchmarks/calibrate_walkers.py --real SCENE --real SCENE [--preset orthogonal]
        [--duration 900] [--view full|real] [--set pedestrians.red_crossing=0.1,0.2 --set noise.position_sd=0,0.05]
        [--set demand.route_mix.walk_on=0.35,0.5]  (one share of a mix; the others rescaled)

Every combination of the ``--set`` values is a candidate (the product). Rows: the candidate, the
number of features that pass, and per feature its largest distance to a real site over the real
spread (<= 1 passes). Use real scenes that are not a test split.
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


def main(argv=None) -> int:
    from experiments.realism import realism_report
    from experiments.realism_view import VIEWS
    from scenarios.spec import load_spec
    from sim.simulate import simulate
    from tasnsc import load_scene

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--real", action="append", required=True, help="real scene folder (repeatable)")
    ap.add_argument("--preset", default="orthogonal")
    ap.add_argument("--duration", type=float, default=900.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--view", choices=VIEWS, default="full",
                    help="the realism report's view: whole simulated tracks, or through the real sites' view")
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.NAME=V1,V2",
                    help="candidate values of one spec field (repeatable; pairs as low:high)")
    args = ap.parse_args(argv)
    reals = [load_scene(r) for r in args.real]
    grid = []
    for item in args.set:
        key, vals = item.split("=", 1)
        grid.append([(key, tuple(map(float, v.split(":"))) if ":" in v else parse_value(v)) for v in vals.split(",")])
    base = load_spec(args.preset).with_overrides(duration_s=args.duration, seed=args.seed)
    for combo in itertools.product(*grid) if grid else [()]:
        spec = base
        for key, val in combo:
            spec = with_setting(spec, key, val)
        spec.validate()
        t0 = time.perf_counter()
        with tempfile.TemporaryDirectory() as d:
            out = simulate(spec, Path(d) / "scene", progress=False)
            rep = realism_report(load_scene(out), reals, view=args.view)
        feats = rep["features"]
        cells = []
        for k, f in feats.items():
            if f["pass"] is None:
                cells.append(f"{k}=–")
            else:
                ratio = f["max_distance"] / f["threshold"] if f["threshold"] else float("inf")
                cells.append(f"{k}={ratio:.2f}{'' if f['pass'] else '!'}")
        label = " ".join(f"{k}={v}" for k, v in combo) or "(preset)"
        print(f"{label} | pass {rep['n_pass']}/{rep['n_features']} | {time.perf_counter() - t0:.0f} s\n    "
              + " ".join(cells), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

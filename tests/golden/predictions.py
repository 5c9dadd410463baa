"""Golden predictions: every built-in study model fitted on short versions of the quick scenes
(SUMO ``paper_a`` and ``paper_b``, JuPedSim walkers) and on two synthetic corners, predicting for
fixed test windows and corner events.

The fingerprint of each prediction is its weights, its fallback flag, its number of paths and
its paths projected on three fixed random directions (``(k, 3)``), so that any change of a path
coordinate beyond 1e-12 m shows while the file stays small.

Bit for bit holds on one platform only: the fits iterate (GP hyper-parameters, dictionary
learning), so a BLAS kernel or a SIMD path of another CPU moves weights by about 1e-5 and, rarely,
flips a discrete choice (seen: 1.4% of one model's predictions). :func:`platform` names what
decides this (CPU, BLAS kernels, NumPy/SciPy/scikit-learn versions); the file beside the arrays
records it, and ``tests/test_golden.py`` compares to 1e-12 where it matches, and otherwise checks
that all but a few predictions agree to 1e-3 (:data:`PORTABLE_TOL`, :data:`PORTABLE_SHARE`).

Regenerate (only when a change is *meant* to move predictions, or to move the platform the strict
check runs on, and say so in the commit)::

    python -m tests.golden.predictions --write
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

GOLDEN = Path(__file__).with_name("predictions.npz")
PLATFORM = Path(__file__).with_name("predictions.platform.json")
#: off the recorded platform: a prediction agrees when its weights and projected paths are within
#: this, and every array must agree on at least this share of its predictions
PORTABLE_TOL = 1e-3
PORTABLE_SHARE = 0.9
#: SUMO quick scenes, cut to a short run: enough tracks to train every model
SUMO_DURATION_S = 240.0
MODELS = ("tasnsc", "tasnsc-signal", "tasnsc-paper", "asnsc", "knn", "cv")
N_SAMPLES = 40  # per scene and sample kind


def sumo_scenes(folder: Path) -> dict:
    """The quick scenes A and B, simulated (cut to ``SUMO_DURATION_S``) into ``folder``."""
    from dataclasses import replace

    from scenarios.spec import Noise, load_spec
    from sim.simulate import simulate
    from tasnsc import load_scene

    out = {}
    for key, name in (("A", "paper_a"), ("B", "paper_b")):
        d = folder / key
        if not (d / "scene.json").exists():
            spec = load_spec(name)
            # the walkers the golden arrays were recorded on (0.3.0's "jupedsim": SUMO's coupling)
            spec = replace(spec, duration_s=SUMO_DURATION_S, noise=Noise(),
                           demand=replace(spec.demand, decision_m=(3.0, 15.0)),
                           pedestrians=replace(spec.pedestrians, model="sumo-jupedsim"))
            simulate(spec, d, progress=False)
        out[key] = load_scene(d)
    return out


def synthetic_scenes() -> dict:
    from tasnsc.data.synthetic import make_intersection

    return {"S90": make_intersection(90.0, 120, seed=21), "S60": make_intersection(60.0, 90, seed=22)}


def _samples(scene, cfg) -> list:
    from tasnsc.evaluation.protocol import entry_events, sliding_windows

    ev = entry_events(scene, cfg)[0][:N_SAMPLES]
    win = sliding_windows(scene, cfg)
    step = max(1, len(win) // N_SAMPLES)
    return ev + win[::step][:N_SAMPLES]


def fingerprints(scenes: dict, train: str) -> dict[str, np.ndarray]:
    """Arrays keyed ``model/test/field`` for every model fitted on ``train``'s train split."""
    from experiments.models import make_model, split_scene
    from tasnsc.evaluation.protocol import ProtocolConfig

    cfg = ProtocolConfig()
    rng = np.random.default_rng(20261221)
    fit_on = split_scene(scenes[train], "train", 0.15, 0)[0]
    tests = {k: split_scene(sc, "test", 0.15, 0)[0] for k, sc in scenes.items()}
    out: dict[str, np.ndarray] = {}
    for name in MODELS:
        model = make_model(name, 0).fit([fit_on])
        for key, sc in tests.items():
            sc = sc.resampled(model.dt)
            samples = _samples(sc, cfg)
            preds = model.predict_batch([s.obs for s in samples], [sc.corner(s.corner_id) for s in samples],
                                        [s.signal for s in samples])
            one = model.predict(samples[0].obs, sc.corner(samples[0].corner_id), samples[0].signal)
            preds = [one] + preds  # a single call as well as the batch
            p = f"{name}/{key}/"
            out[p + "n_paths"] = np.array([len(q.weights) for q in preds])
            out[p + "fallback"] = np.array([q.fallback for q in preds])
            out[p + "weights"] = np.concatenate([q.weights for q in preds])
            paths = np.concatenate([q.paths.reshape(len(q.weights), -1) for q in preds])
            proj = rng.normal(size=(paths.shape[1], 3)) / np.sqrt(paths.shape[1])
            out[p + "paths"] = paths @ proj
            out[p + "first_path"] = preds[0].paths[0]  # one path in full
    return out


def compute(folder: Path) -> dict[str, np.ndarray]:
    """All golden arrays: SUMO models trained on A (tested on A and B), synthetic ones trained on S90."""
    out = {f"sumo/{k}": v for k, v in fingerprints(sumo_scenes(folder), "A").items()}
    out.update({f"synthetic/{k}": v for k, v in fingerprints(synthetic_scenes(), "S90").items()})
    return out


def platform() -> dict:
    """What decides the golden arrays to the last bit besides the code: CPU, BLAS, library versions."""
    import platform as pf

    import numpy
    import scipy
    import sklearn
    from threadpoolctl import threadpool_info

    cpu = pf.processor() or pf.machine()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next((ln.split(":", 1)[1].strip() for ln in f if ln.startswith("model name")), cpu)
    except OSError:
        pass
    feats = getattr(numpy._core._multiarray_umath, "__cpu_features__", {})
    return {"machine": pf.machine(), "cpu": cpu,
            "simd": sorted(k for k, on in feats.items() if on and k.startswith(("AVX", "FMA"))),
            "blas": sorted({f"{d.get('internal_api')} {d.get('version')} {d.get('architecture')}"
                            for d in threadpool_info() if d.get("user_api") == "blas"}),
            "numpy": numpy.__version__, "scipy": scipy.__version__, "scikit-learn": sklearn.__version__}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help="write tests/golden/predictions.npz")
    ap.add_argument("--scenes", type=Path, default=None,
                    help="folder for the SUMO scenes, reused when it holds them (default: a temporary folder, "
                         "so that the scenes are simulated by the code being recorded)")
    args = ap.parse_args(argv)
    if args.scenes is None:
        import tempfile

        with tempfile.TemporaryDirectory() as tmp:
            arrays = compute(Path(tmp))
    else:
        arrays = compute(args.scenes)
    if args.write:
        tmp = GOLDEN.with_suffix(".tmp.npz")
        np.savez_compressed(tmp, **arrays)
        ptmp = PLATFORM.with_suffix(".tmp")
        ptmp.write_text(json.dumps(platform(), indent=1) + "\n")
        tmp.replace(GOLDEN)
        ptmp.replace(PLATFORM)
        print(json.dumps({"written": str(GOLDEN), "arrays": len(arrays), "platform": platform()}))
    return 0


if __name__ == "__main__":
    sys.exit(main())

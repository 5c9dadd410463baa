"""Bring your own predictor: plugins by module path or entry point, listing, and a contract check.

A predictor is named in three ways wherever a command takes ``--model``:

- a built-in name (:data:`experiments.models.MODELS`);
- ``module.path:ClassName``: any importable class following the predictor protocol
  (:class:`tasnsc.Predictor`; subclassing it is the easy way);
- the name of an entry point in the group ``tasnsc.predictors`` of an installed package
  (``[project.entry-points."tasnsc.predictors"] mymodel = "mypkg.models:MyPredictor"``).

Parameters come from ``--model-param name=value`` (alias ``--param``). Results name the plugin's
class and, where the module belongs to an installed distribution, its version.
"""

from __future__ import annotations

import importlib
import importlib.metadata as md
import inspect

import numpy as np

ENTRY_POINT_GROUP = "tasnsc.predictors"


def _entry_points() -> dict:
    return {ep.name: ep for ep in md.entry_points(group=ENTRY_POINT_GROUP)}


def available_models() -> list[dict]:
    """Built-in and plugged-in models: ``[{name, kind, target}]``."""
    from experiments.models import MODELS

    out = [{"name": m, "kind": "built-in", "target": "tasnsc"} for m in MODELS]
    out += [{"name": n, "kind": "entry point", "target": ep.value} for n, ep in sorted(_entry_points().items())]
    return out


def _unknown(spec: str, why: str = "") -> ValueError:
    names = ", ".join(m["name"] for m in available_models())
    return ValueError(f"--model {spec!r}: {why + '; ' if why else ''}expected a model file, one of {names}, "
                      "or module.path:ClassName (see 'tasnsc models')")


def resolve_class(spec: str):
    """The class named by ``module.path:ClassName`` or by an entry point name."""
    eps = _entry_points()
    if ":" not in spec and spec in eps:
        spec = eps[spec].value
    if ":" not in spec:
        raise _unknown(spec)
    mod_name, _, cls_name = spec.partition(":")
    import os
    import sys

    if os.getcwd() not in sys.path and "" not in sys.path:  # as `python -m` would: modules beside you import
        sys.path.insert(0, os.getcwd())
    try:
        mod = importlib.import_module(mod_name)
    except ImportError as e:
        raise _unknown(spec, f"cannot import module {mod_name!r} ({e})") from None
    cls = mod
    for part in cls_name.split("."):
        cls = getattr(cls, part, None)
        if cls is None:
            raise _unknown(spec, f"module {mod_name!r} has no {cls_name!r}")
    if not inspect.isclass(cls):
        raise _unknown(spec, f"{spec!r} is not a class")
    missing = [a for a in ("fit", "predict_batch") if not callable(getattr(cls, a, None))]
    if missing:
        raise ValueError(f"plugin {spec}: has no {', '.join(missing)}; a predictor needs fit(scenes) -> self and "
                         "predict_batch(obs_list, corners, signals) -> list[Prediction] (see tasnsc.Predictor)")
    return cls


def make_plugin(spec: str, seed: int = 0, params: dict | None = None):
    """An unfitted instance of a plugin class, with ``params`` (and ``seed`` if it takes one)."""
    cls = resolve_class(spec)
    kw = dict(params or {})
    try:
        sig = inspect.signature(cls)
        if "seed" in sig.parameters and "seed" not in kw:
            kw["seed"] = seed
        return cls(**kw)
    except TypeError as e:
        raise ValueError(f"plugin {spec}: cannot be made with parameters {kw} ({e})") from None


def is_builtin(spec: str) -> bool:
    from experiments.models import MODELS

    return spec in MODELS


def can_save(model) -> bool:
    """Whether a model can go into a model file: subclasses of :class:`tasnsc.Predictor` (a class
    with learned state overrides ``_state`` / ``_set_state``; ``check-predictor`` tests the round
    trip). Anything else is trained in the process that uses it and not cached."""
    from tasnsc import Predictor

    return isinstance(model, Predictor)


def describe(model) -> dict:
    """Name, class path and version of a predictor, for result files."""
    cls = type(model)
    module = cls.__module__
    top = module.split(".")[0]
    version = None
    try:
        dists = md.packages_distributions().get(top, [])
        if dists:
            version = md.version(dists[0])
    except Exception:  # noqa: BLE001 - metadata is best effort
        version = None
    return {"name": getattr(model, "name", cls.__name__), "class": f"{module}:{cls.__qualname__}",
            "version": version if version is not None else getattr(model, "__version__", None)}


# ---------------------------------------------------------------------------------------------
# the contract check


def check_predictor(spec: str, params: dict | None = None, *, seed: int = 0) -> list[str]:
    """Fit ``spec`` on a tiny built-in scene and check the predictor contract; returns the
    failures (empty when the predictor keeps every rule), each saying what was expected."""
    import tempfile
    from pathlib import Path

    from experiments.models import make_model
    from tasnsc import entry_events, load_model
    from tasnsc.synthetic import make_intersection

    def build():
        return make_model(spec, seed, params)

    if not is_builtin(spec):
        resolve_class(spec)  # an unknown name or module is a usage error, not a broken rule

    train = make_intersection(90.0, 60, seed=seed + 1)
    test = make_intersection(60.0, 30, seed=seed + 2)
    events = entry_events(test)[0][:12]
    obs = [e.obs for e in events]
    corners = [test.corner(e.corner_id) for e in events]
    signals = [e.signal for e in events]
    fails: list[str] = []
    try:
        model = build()
    except Exception as e:  # noqa: BLE001 - reported as a failure
        return [f"construct: {type(e).__name__}: {e}"]
    for attr in ("horizon_s", "dt"):
        if not isinstance(getattr(model, attr, None), (int, float)):
            fails.append(f"attribute {attr}: expected a number (seconds), got {getattr(model, attr, None)!r}")
    if fails:
        return fails
    H = int(round(model.horizon_s / model.dt))
    try:
        fitted = model.fit([train])
    except Exception as e:  # noqa: BLE001
        return [f"fit: raised {type(e).__name__}: {e}; expected fit(list of Scene) to return the fitted model"]
    if fitted is not model:
        fails.append("fit: expected to return self (the fitted model)")
    try:
        preds = model.predict_batch(obs, corners, signals)
    except Exception as e:  # noqa: BLE001
        return fails + [f"predict_batch: raised {type(e).__name__}: {e}"]
    if not isinstance(preds, list) or len(preds) != len(obs):
        return fails + [f"predict_batch: expected a list of {len(obs)} Prediction objects, got {type(preds).__name__}"
                        f" of length {len(preds) if hasattr(preds, '__len__') else '?'}"]
    for i, (o, p) in enumerate(zip(obs, preds)):
        paths = np.asarray(getattr(p, "paths", None), float) if hasattr(p, "paths") else None
        w = np.asarray(getattr(p, "weights", None), float) if hasattr(p, "weights") else None
        if paths is None or w is None:
            fails.append(f"prediction {i}: expected .paths and .weights (tasnsc.Prediction)")
            break
        if paths.ndim != 3 or paths.shape[1:] != (H, 2):
            fails.append(f"prediction {i}: paths shape {paths.shape}; expected (k, {H}, 2) "
                         f"(horizon_s / dt = {model.horizon_s:g} / {model.dt:g})")
            break
        if w.shape != (len(paths),):
            fails.append(f"prediction {i}: weights shape {w.shape}; expected ({len(paths)},), one per path")
            break
        if not (np.isfinite(paths).all() and np.isfinite(w).all()):
            fails.append(f"prediction {i}: expected finite paths and weights")
            break
        if (w < 0).any() or not np.isclose(w.sum(), 1.0, atol=1e-6):
            fails.append(f"prediction {i}: weights sum to {w.sum():.6g} (min {w.min():.3g}); expected non-negative "
                         "weights summing to 1")
            break
        gap = float(np.linalg.norm(paths[:, 0] - o[-1], axis=1).max())
        if gap > 3.0:
            fails.append(f"prediction {i}: paths start {gap:.1f} m from the last observed point; expected world-frame "
                         f"paths starting near it (within 3 m after one step of {model.dt:g} s)")
            break
    try:
        again = build().fit([train]).predict_batch(obs, corners, signals)
        same = all(np.allclose(a.paths, b.paths) and np.allclose(a.weights, b.weights) for a, b in zip(preds, again))
        if not same:
            fails.append(f"determinism: two fits with seed {seed} gave different predictions; expected the same")
    except Exception as e:  # noqa: BLE001
        fails.append(f"determinism: a second fit raised {type(e).__name__}: {e}")
    if can_save(model):
        with tempfile.TemporaryDirectory() as tmp:
            try:
                path = model.save(Path(tmp) / "m.npz")
                back = load_model(path).predict_batch(obs, corners, signals)
                if not all(np.allclose(a.paths, b.paths) and np.allclose(a.weights, b.weights)
                           for a, b in zip(preds, back)):
                    fails.append("save/load: the loaded model predicts differently; expected the same predictions "
                                 "(a model with learned state overrides _state() and _set_state())")
            except Exception as e:  # noqa: BLE001
                fails.append(f"save/load: {type(e).__name__}: {e}")
    return fails

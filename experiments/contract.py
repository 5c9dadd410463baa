"""The predictor contract check (``tasnsc check-predictor``): fit a predictor on a tiny built-in
scene and check every rule of the protocol a study relies on.
"""

from __future__ import annotations

import numpy as np

from tasnsc.evaluation.gate import PluginError, PredictionError, gated_predict_batch, guarded_call

from .plugins import can_save, is_builtin, resolve_class


def _same(a, b) -> bool:
    """Whether two predictions agree (NaN equal to NaN: the finiteness rule reports those)."""
    return bool(np.allclose(a.paths, b.paths, equal_nan=True) and np.allclose(a.weights, b.weights, equal_nan=True))


def _failure(what: str, e: Exception, hint: str = "") -> str:
    """A failed call as a contract failure: what the predictor raised (unwrapped from the guard's
    :class:`PluginError`), or how the guard stopped it (an exit, the time limit)."""
    if isinstance(e, PluginError) and isinstance(e.__cause__, Exception):
        e = e.__cause__
    elif isinstance(e, PluginError):
        return f"{what}: {e}"
    return f"{what}: raised {type(e).__name__}: {e}{hint}"


def check_predictor(spec: str, params: dict | None = None, *, seed: int = 0) -> list[str]:
    """Fit ``spec`` on a tiny built-in scene and check the predictor contract; returns the
    failures (empty when the predictor keeps every rule), each saying what was expected."""
    import tempfile
    from pathlib import Path

    from experiments.models import make_model
    from tasnsc import entry_events, load_model
    from tasnsc.data.synthetic import make_intersection

    def build():
        return make_model(spec, seed, params)

    def fit(m):
        return guarded_call(m, "fit", m.fit, [train])

    def predict(m):
        return guarded_call(m, "predict_batch", m.predict_batch, obs, corners, signals)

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
        fitted = fit(model)
    except Exception as e:  # noqa: BLE001 - reported as a failure
        return [_failure("fit", e, "; expected fit(list of Scene) to return the fitted model")]
    if fitted is not model:
        fails.append("fit: expected to return self (the fitted model)")
    try:
        preds = predict(model)
    except Exception as e:  # noqa: BLE001
        return fails + [_failure("predict_batch", e)]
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
    if not fails:  # the rules above hold: the gate checks them again, and that inputs stay unchanged
        try:
            gated_predict_batch(model, [np.array(o) for o in obs], corners, [np.array(g) for g in signals])
        except PredictionError as e:
            fails.append(f"the prediction gate: {e}")
    try:
        again = predict(fit(build()))
        same = all(_same(a, b) for a, b in zip(preds, again))
        if not same:
            fails.append(f"determinism: two fits with seed {seed} gave different predictions; expected the same")
    except Exception as e:  # noqa: BLE001
        fails.append(f"determinism: a second fit raised {type(e).__name__}: {e}")
    if can_save(model):
        with tempfile.TemporaryDirectory() as tmp:
            try:
                path = model.save(Path(tmp) / "m.npz")
                back = predict(load_model(path, plugin=type(model)))
                if not all(_same(a, b) for a, b in zip(preds, back)):
                    fails.append("save/load: the loaded model predicts differently; expected the same predictions "
                                 "(a model with learned state overrides _state() and _set_state())")
            except Exception as e:  # noqa: BLE001
                fails.append(f"save/load: {type(e).__name__}: {e}")
    return fails

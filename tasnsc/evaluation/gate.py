"""The prediction gate: every prediction of every predictor passes it before any metric sees it.

Rules (:func:`check_predictions`): one prediction per input; paths finite, of shape ``(k, H, 2)``
with ``k >= 1`` and ``H = round(horizon_s / dt)`` of the model; weights ``(k,)`` finite,
non-negative and summing to 1 within :data:`WEIGHT_SUM_TOL`; the inputs (observed windows and
walk signals) unchanged by the call. A violation raises :class:`PredictionError` naming the
predictor, the rule and the first offending sample, so an invalid prediction stops a study
instead of being scored (negative weights once gave an accuracy above 100%).

A plugin's calls (any class outside ``tasnsc``) also run under :func:`guarded_call`: a per-call
time limit (``--plugin-timeout``, env ``TASNSC_PLUGIN_TIMEOUT``, default :data:`DEFAULT_TIMEOUT_S`),
and ``sys.exit``, ``os._exit`` and exceptions become a :class:`PluginError` naming the plugin and
the call, instead of ending the process silently with status 0. Built-ins skip the guard (they
are tested) but not the rules; the rules and the input check cost about 2-5 us per prediction
(2000 windows: ~5 ms, against ~32 ms for constant velocity to predict them).
"""

from __future__ import annotations

import os
import signal
import threading
import time
from collections.abc import Callable, Sequence

import numpy as np

#: weights must sum to 1 within this
WEIGHT_SUM_TOL = 1e-6
#: the per-call time limit of a plugin, s (generous: a slow model is not a broken one)
DEFAULT_TIMEOUT_S = 600.0
#: the environment variable that carries ``--plugin-timeout`` into worker processes
TIMEOUT_ENV = "TASNSC_PLUGIN_TIMEOUT"


class PredictionError(ValueError):
    """A predictor broke the prediction contract (the gate's rules); the message names the
    predictor, the rule and the first offending sample.
    """


class PluginError(PredictionError):
    """A plugin's call exited the process, overran its time limit or raised."""


class _Timeout(BaseException):
    """Raised in a plugin's call by the alarm; a BaseException so that its ``except Exception`` keeps it."""


class _Exit(BaseException):
    """Raised instead of ``os._exit`` while a plugin's call runs."""

    def __init__(self, code):
        super().__init__(code)
        self.code = code


def is_plugin(model) -> bool:
    """Whether ``model``'s class lives outside the ``tasnsc`` package (a plugin)."""
    module = type(model).__module__ or ""
    return not (module == "tasnsc" or module.startswith("tasnsc."))


def predictor_name(model) -> str:
    """How errors name a predictor: its class path for a plugin, its ``name`` for a built-in."""
    cls = type(model)
    if is_plugin(model):
        return f"plugin {cls.__module__}:{cls.__qualname__}"
    return f"predictor {getattr(model, 'name', cls.__name__)}"


def plugin_timeout() -> float:
    """The per-call time limit of plugins, s (``TASNSC_PLUGIN_TIMEOUT``; 0 means none)."""
    text = os.environ.get(TIMEOUT_ENV, "")
    try:
        value = float(text) if text else DEFAULT_TIMEOUT_S
    except ValueError:
        raise ValueError(f"{TIMEOUT_ENV}={text!r}: expected a number of seconds (0: no limit)") from None
    if not np.isfinite(value) or value < 0:
        raise ValueError(f"--plugin-timeout {text}: expected a number of seconds >= 0 (0: no limit)")
    return value


def _on_alarm(signum, frame):  # noqa: ARG001 - signal handler signature
    raise _Timeout()


def guarded_call(model, what: str, fn: Callable, *args, **kwargs):
    """``fn(*args, **kwargs)``, a call ``what`` of ``model``; for a plugin under the time limit and
    with exits and exceptions turned into :class:`PluginError` (exit status 1 in the CLI).
    """
    if not is_plugin(model):
        return fn(*args, **kwargs)
    return guarded(predictor_name(model), what, fn, *args, **kwargs)


def guarded(owner: str, what: str, fn: Callable, *args, **kwargs):
    """``fn(*args, **kwargs)`` of a plugin named ``owner`` (importing its module, making it, its
    calls) under the time limit, exits and exceptions as :class:`PluginError` (the exception
    raised is its ``__cause__``).
    """
    limit = plugin_timeout()
    alarm = bool(limit) and hasattr(signal, "setitimer") and threading.current_thread() is threading.main_thread()
    real_exit = os._exit

    def refuse_exit(code=0):
        raise _Exit(code)

    os._exit = refuse_exit
    old = signal.signal(signal.SIGALRM, _on_alarm) if alarm else None
    if alarm:
        signal.setitimer(signal.ITIMER_REAL, limit)
    try:
        return fn(*args, **kwargs)
    except _Timeout:
        raise PluginError(f"{owner}: {what} ran longer than the time limit of {limit:g} s; expected each call to "
                          "return in time (raise it with --plugin-timeout SECONDS, 0: no limit)") from None
    except (SystemExit, _Exit) as e:
        how = "os._exit" if isinstance(e, _Exit) else "sys.exit"
        raise PluginError(f"{owner}: {what} called {how}({e.code!r}); expected it to return (a plugin must not end "
                          "the process)") from None
    except PredictionError:
        raise
    except Exception as e:
        raise PluginError(f"{owner}: {what} raised {type(e).__name__}: {e}") from e
    finally:
        if alarm:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, old)
        os._exit = real_exit


def expected_steps(model) -> int | None:
    """``H = round(horizon_s / dt)`` of a model, or None when it states neither as a number."""
    h, dt = getattr(model, "horizon_s", None), getattr(model, "dt", None)
    if isinstance(h, bool) or isinstance(dt, bool) or not isinstance(h, (int, float)) \
            or not isinstance(dt, (int, float)) or not dt > 0:
        return None
    return int(round(h / dt))


def _flat(values) -> np.ndarray | None:
    """All numeric inputs in one flat float array (a copy), to compare before and after a call;
    None when some input is not numbers (the model's own checks speak of it).
    """
    if not values:
        return None
    try:  # the common case, arrays throughout: one call
        return np.concatenate(values, axis=None, dtype=float)
    except (TypeError, ValueError):
        pass
    try:
        return np.concatenate([np.asarray(v, dtype=float).ravel() for v in values if v is not None] or [np.zeros(0)])
    except (TypeError, ValueError):
        return None


def _first_changed(values, before: np.ndarray | None) -> int | None:
    """The index of the first input whose values differ from ``before`` (:func:`_flat`), or None."""
    if before is None:
        return None
    after = _flat(values)
    if after is not None and after.shape == before.shape and (
            bool((after == before).all()) or np.array_equal(after, before, equal_nan=True)):
        return None
    at = 0
    for i, v in enumerate(values):
        if v is None:
            continue
        a = np.asarray(v, dtype=float).ravel()
        if not np.array_equal(a, before[at:at + a.size], equal_nan=True):
            return i
        at += a.size
    return len(values) - 1


def _rule_broken(p, H: int | None) -> str | None:
    """What rule one prediction breaks, or None."""
    paths, w = getattr(p, "paths", None), getattr(p, "weights", None)
    if paths is None or w is None:
        return f"a {type(p).__name__} without .paths and .weights; expected a tasnsc.Prediction"
    try:
        paths, w = np.asarray(paths, dtype=float), np.asarray(w, dtype=float)
    except (TypeError, ValueError) as e:
        return f"paths or weights are not real numbers ({e})"
    want = f"(k, {H}, 2)" if H is not None else "(k, H, 2)"
    if paths.ndim != 3 or paths.shape[2] != 2 or (H is not None and paths.shape[1] != H):
        return f"paths of shape {paths.shape}; expected {want} (horizon_s / dt steps of x, y)"
    if paths.shape[0] < 1:
        return f"paths of shape {paths.shape}: no path; expected k >= 1 paths {want}"
    if w.shape != (paths.shape[0],):
        return f"weights of shape {w.shape}; expected ({paths.shape[0]},), one per path"
    if not np.isfinite(paths).all():
        return f"{int((~np.isfinite(paths)).sum())} non-finite path values (NaN or inf); expected finite paths"
    if not np.isfinite(w).all():
        return f"weights {w.tolist()[:6]}: not finite; expected finite weights"
    if (w < 0).any():
        return f"weights {np.round(w, 6).tolist()[:6]}: negative (min {w.min():.6g}); expected non-negative weights"
    if abs(float(w.sum()) - 1.0) > WEIGHT_SUM_TOL:
        return f"weights sum to {float(w.sum()):.9g}; expected 1 within {WEIGHT_SUM_TOL:g}"
    return None


def check_predictions(model, n_inputs: int, preds, *, describe: Callable[[int], str] | None = None) -> list:
    """``preds`` if they keep the gate's rules for ``n_inputs`` inputs of ``model``; else
    :class:`PredictionError` naming the predictor, the rule and the first offending sample
    (``describe(i)`` says which sample input ``i`` is).
    """
    owner = predictor_name(model)
    if not isinstance(preds, (list, tuple)) or len(preds) != n_inputs:
        n = len(preds) if hasattr(preds, "__len__") else "?"
        raise PredictionError(f"{owner}: predict_batch returned a {type(preds).__name__} of {n} predictions for "
                              f"{n_inputs} inputs; expected a list of one Prediction per input")
    H = expected_steps(model)
    if not _all_valid(preds, H):
        for i, p in enumerate(preds):
            why = _rule_broken(p, H)
            if why is not None:
                where = describe(i) if describe else f"input {i} of the batch"
                raise PredictionError(f"{owner}: prediction for {where}: {why}")
    return list(preds)


def _all_valid(preds, H: int | None) -> bool:
    """Whether every prediction keeps the rules, checked in one pass over all of them (the common
    case; :func:`_rule_broken` then finds the first offender, if any).
    """
    try:
        paths = [p.paths for p in preds]
        weights = [p.weights for p in preds]
        if not all(isinstance(a, np.ndarray) for a in paths) or not all(isinstance(w, np.ndarray) for w in weights):
            return False
        shapes = [a.shape for a in paths]
        if any(len(sh) != 3 or sh[0] < 1 or sh[2] != 2 or (H is not None and sh[1] != H) for sh in shapes):
            return False
        if any(w.shape != (sh[0],) for w, sh in zip(weights, shapes)):
            return False
        if not preds:
            return True
        flat_p = np.concatenate(paths, axis=None, dtype=float)
        flat_w = np.concatenate(weights, dtype=float)
    except (AttributeError, TypeError, ValueError):
        return False
    # a finite sum means every value is finite (NaN and inf carry through a sum); an overflowing
    # sum of finite values goes to the one-by-one check, which passes them
    if not (np.isfinite(flat_p.sum()) and np.isfinite(flat_w).all() and (flat_w >= 0).all()):
        return False
    starts = np.cumsum([0] + [sh[0] for sh in shapes[:-1]])
    return bool((np.abs(np.add.reduceat(flat_w, starts) - 1.0) <= WEIGHT_SUM_TOL).all())


def gated_predict_batch(model, obs_list: Sequence, corners=None, signals=None, *,
                        describe: Callable[[int], str] | None = None, timings: list | None = None) -> list:
    """``model.predict_batch(obs_list, corners, signals)`` through the gate: guarded for a plugin,
    its predictions checked (:func:`check_predictions`) and its inputs checked unchanged.
    ``timings``: the call's own duration (s) is appended, without the gate's checks (latency figures).
    """
    obs_before, sig_before = _flat(obs_list), _flat(signals)
    t0 = time.perf_counter()
    preds = guarded_call(model, "predict_batch", model.predict_batch, obs_list, corners, signals)
    if timings is not None:
        timings.append(time.perf_counter() - t0)
    preds = check_predictions(model, len(obs_list), preds, describe=describe)
    for what, values, before in (("observed window", obs_list, obs_before), ("walk signal", signals, sig_before)):
        i = _first_changed(values, before)
        if i is not None:
            where = describe(i) if describe else f"input {i} of the batch"
            raise PredictionError(f"{predictor_name(model)}: predict_batch changed its input ({what} of {where}); "
                                  "expected inputs left unchanged (copy before writing)")
    return preds

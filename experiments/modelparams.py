"""Checked numbers: the argparse types of the command line's numeric options (:func:`number`,
:func:`number_list`) and the bounds of model parameters (:data:`PARAM_BOUNDS`,
:func:`check_model_params`), which every ``--param``, ``--params`` and ``tune --grid`` value
passes before any work. Imports nothing of the project, so models and the command line share it."""

from __future__ import annotations

import argparse

#: ceilings of the command line's numbers: beyond them a run would take hours or mean nothing
MAX_WINDOW_S = 60.0
MAX_TRACKS = 100_000
MAX_PEDS_PER_HOUR = 36_000.0  # the scenario spec's ceiling (scenarios.spec)
MAX_DURATION_S = 86_400.0


def number(lo=None, hi=None, *, integer: bool = False, lo_open: bool = False, hi_open: bool = False,
           unit: str = ""):
    """An argparse type: a finite int or float in the stated range; the error names the range."""
    lb = "(" if lo_open else "["
    rb = ")" if hi_open else "]"
    f = (lambda v: str(int(v))) if integer else (lambda v: f"{v:g}")
    if lo is not None and hi is not None:
        rng = f"in {lb}{f(lo)}, {f(hi)}{rb}"
    elif lo is not None:
        rng = f"{'>' if lo_open else '>='} {f(lo)}"
    else:
        rng = f"{'<' if hi_open else '<='} {f(hi)}"
    what = f"{'an integer' if integer else 'a number'} {rng}{' ' + unit if unit else ''}"

    def parse(text: str):
        import math

        try:
            v = int(text) if integer else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        ok = math.isfinite(v)
        if ok and lo is not None:
            ok = v > lo if lo_open else v >= lo
        if ok and hi is not None:
            ok = v < hi if hi_open else v <= hi
        if not ok:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text}")
        return v

    parse.__name__ = "int" if integer else "float"  # argparse names the type in some messages
    parse.expected = what
    return parse


def number_list(lo=None, hi=None, *, integer: bool = False, lo_open: bool = False, unit: str = ""):
    """An argparse type: comma-separated numbers, each checked like :func:`number`."""
    one = number(lo, hi, integer=integer, lo_open=lo_open, unit=unit)

    def parse(text: str):
        vals = [one(v.strip()) for v in text.split(",") if v.strip()]
        if not vals:
            raise argparse.ArgumentTypeError(f"expected comma-separated values, got {text!r}")
        return vals

    parse.expected = f"each {one.expected.removeprefix('a ').removeprefix('an ')}"
    return parse


#: a share or cue in [0, 1]
UNIT_SHARE = number(0, 1)


#: model parameters given on the command line (``--param``/``--params``) are checked against these
#: bounds, whichever model takes them (words a parameter also takes are listed beside it)
PARAM_BOUNDS: dict[str, tuple] = {
    "dt": (number(0.01, 1.0, unit="s"), ()),
    "horizon_s": (number(0, MAX_WINDOW_S, lo_open=True, unit="s"), ()),
    "window_s": (number(0, MAX_WINDOW_S, lo_open=True, unit="s"), ()),
    "obs_s": (number(0, MAX_WINDOW_S, lo_open=True, unit="s"), ()),
    "sample_s": (number(0, MAX_WINDOW_S, lo_open=True, unit="s"), ()),
    "stride_s": (number(0, MAX_WINDOW_S, lo_open=True, unit="s"), ()),
    "lik_stride_s": (number(0, MAX_WINDOW_S, lo_open=True, unit="s"), ()),
    "density_stride_s": (number(0, MAX_WINDOW_S, lo_open=True, unit="s"), ()),
    "min_run_s": (number(0, MAX_WINDOW_S, unit="s"), ()),
    "n_atoms": (number(1, 1000, integer=True), ()),
    "max_paths": (number(1, 1000, integer=True), ()),
    "max_points": (number(2, 1_000_000, integer=True), ()),
    "max_iter": (number(1, 100_000, integer=True), ()),
    "max_windows": (number(1, 10_000_000, integer=True), ()),
    "exemplar_k": (number(1, 100_000, integer=True), ()),
    "exemplar_max": (number(1, 10_000_000, integer=True), ()),
    "n_neighbors": (number(1, 100_000, integer=True), ()),
    "min_support": (number(1, 1_000_000, integer=True), ()),
    "lam": (number(0, 100, lo_open=True), ()),
    "blur": (number(0, 100), ()),
    "cell": (number(0, 100, lo_open=True, unit="m"), ()),
    "density_cell": (number(0, 100, lo_open=True, unit="m"), ()),
    "flow_grid_cell": (number(0, 100, lo_open=True, unit="m"), ()),
    "density_bandwidth": (number(0, 100, lo_open=True, unit="m"), ()),
    "group_m": (number(0, 100, lo_open=True, unit="m"), ()),
    "coverage_m": (number(0, 100, lo_open=True, unit="m"), ()),
    "gp_noise_floor": (number(0, 1000, lo_open=True), ()),
    "likelihood_weight": (number(0, 1000), ()),
    "cv_weight": (UNIT_SHARE, ("auto",)),
    "min_weight": (UNIT_SHARE, ()),
    "support_threshold": (UNIT_SHARE, ()),
    "coverage_mass": (UNIT_SHARE, ()),
}
#: the most steps (horizon_s / dt) a predicted path may have: 60 s at 0.01 s
MAX_PATH_STEPS = 6000
#: the commands that pass model parameters to a model they train
PARAM_COMMANDS = ("train", "evaluate --model NAME", "reproduce", "sweep", "robustness --model NAME",
                  "check-predictor", "tune --grid", "bench quality")


def _path_bytes(params: dict) -> tuple[float, float]:
    """``(steps, bytes)`` of one prediction's paths with these settings: horizon_s / dt steps,
    ``max_paths`` paths (default 6) of two float64 coordinates."""
    steps = float(params["horizon_s"]) / float(params["dt"])
    return steps, steps * int(params.get("max_paths") or 6) * 2 * 8


def _gib(b: float) -> str:
    return f"{b / 2**30:.1f} GiB" if b >= 2**30 else f"{b / 2**20:.1f} MiB"


def check_model_params(params: dict, takes=None, where: str = "--param") -> None:
    """Refuse model parameters outside :data:`PARAM_BOUNDS` (naming the parameter, its value and the
    range), and a horizon that would need more than :data:`MAX_PATH_STEPS` steps a path (naming the
    memory one prediction would take). ``takes``: the model's own settings, which fill in dt,
    horizon_s and max_paths for the step check."""
    for name, value in params.items():
        rule = PARAM_BOUNDS.get(name)
        if rule is None or (isinstance(value, str) and value in rule[1]):
            continue
        parse, words = rule
        if isinstance(value, bool) or not isinstance(value, (int, float, str)):
            bad = True
        else:
            try:
                parse(str(value))
                bad = False
            except argparse.ArgumentTypeError:
                bad = True
        if bad:
            also = f" or {' or '.join(repr(w) for w in words)}" if words else ""
            shown = f"{value:g}" if isinstance(value, float) else repr(value)
            raise ValueError(f"{where} {name}={shown}: expected {parse.expected}{also}"
                             + (_memory_note({**(takes or {}), **params}) if name in ("dt", "horizon_s") else ""))
    merged = {**(takes or {}), **params}
    note = _memory_note(merged)
    if note:
        raise ValueError(f"{where} horizon_s={merged['horizon_s']:g}, dt={merged['dt']:g}: expected at most "
                         f"{MAX_PATH_STEPS} steps a path (horizon_s / dt){note}")


def _memory_note(settings: dict) -> str:
    """``"; ... would take X GiB"``: what a path of horizon_s / dt steps costs, when that is more than
    :data:`MAX_PATH_STEPS` steps (else "")."""
    try:
        steps, size = _path_bytes(settings)
    except (KeyError, TypeError, ValueError, ZeroDivisionError):
        return ""
    if not 0 < steps or steps <= MAX_PATH_STEPS:
        return ""
    return (f"; {steps:.3g} steps a path: one prediction's {int(settings.get('max_paths') or 6)} paths alone would "
            f"take {_gib(size)}, and an evaluation holds thousands")

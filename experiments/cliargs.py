"""Argument types, limits and output checks shared by the ``tasnsc`` subcommands."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from experiments.models import (
    MODELS,
)


def parse_params(pairs, path=None) -> dict:
    """Model parameters from ``--params FILE`` (JSON object) and ``--param name=value`` (JSON values;
    bare words are strings); ``--param`` wins."""

    out = {}
    if path:
        try:
            out = json.loads(Path(path).read_text())
        except (OSError, json.JSONDecodeError) as e:
            raise ValueError(f"--params {path}: {e}") from None
        if not isinstance(out, dict):
            raise ValueError(f"--params {path}: expected a JSON object {{name: value}}")
    for pair in pairs or []:
        name, eq, value = pair.partition("=")
        if not eq or not name.strip():
            raise ValueError(f"--param {pair!r}: expected NAME=VALUE")
        out[name.strip()] = param_value(value)
    return out


def param_value(text: str):
    """A parameter value from the command line: JSON (numbers, true/false, null, lists), else the string."""

    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text.strip()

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


def _help_ranges(parser: argparse.ArgumentParser) -> None:
    """Append each numeric option's accepted range to its help text."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sp in action.choices.values():
                _help_ranges(sp)
        elif getattr(action.type, "expected", None) and action.help:
            action.help = f"{action.help}; {action.type.expected}"


SEED = number(0, 2**31 - 1, integer=True)
COUNT = number(1, integer=True)
#: folds of a cross-validation by track
FOLDS = number(2, 100, integer=True)
#: an observed or predicted window, s
WINDOW_S = number(0, MAX_WINDOW_S, lo_open=True, unit="s")
#: a corner zone size, m
ZONE_M = number(0, 100, lo_open=True, unit="m")
#: a share or cue in [0, 1]
UNIT_SHARE = number(0, 1)


def check_window_steps(args, dt: float, whose: str) -> None:
    """Refuse ``--obs`` / ``--future`` (and ``--stride`` when given) shorter than one step ``dt``
    (s) of ``whose`` (a model or a scene): an observation needs two positions, a future and a
    stride at least one step."""
    for opt, need in (("obs", "at least two observed positions"), ("future", "at least one predicted step"),
                      ("stride", "a stride of at least one step")):
        v = getattr(args, opt, None)
        if v is not None and v < dt - 1e-9:
            raise ValueError(f"--{opt} {v:g} s: shorter than one step of {whose} ({dt:g} s), which needs {need}; "
                             f"expected --{opt} >= {dt:g} s")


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


def check_out_folder(path, what: str = "--out") -> Path:
    """An output folder we may write files into: not a file, and writable (checked before any work)."""
    import os

    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ValueError(f"{what} {path}: is a file, not a folder; choose another output folder (nothing was written)")
    probe = path
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir():
        raise ValueError(f"{what} {path}: {probe} is a file, so no folder can be made there; "
                         "choose another output folder")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise ValueError(f"{what} {path}: cannot write in {probe} (permission denied); choose another output folder")
    return path


def check_out_file(path, what: str = "--out", suffixes=None, *, force: bool = False) -> Path:
    """An output file: not a link, not a folder, with one of ``suffixes`` (if given), in a writable
    folder, and not an existing file unless ``force`` (a lone file records no writer, so any
    existing one may be the user's). Checked before any work."""
    import os

    from tasnsc.data.io import OutputExistsError

    path = Path(path)
    if path.is_symlink():
        raise OutputExistsError(f"{what} {path}: is a symbolic link (to {os.readlink(path)}); tasnsc never writes "
                                "through a link, even with --force: give the file's own path (nothing was written)")
    if path.is_dir():
        raise ValueError(f"{what} {path}: is a folder; expected a file name"
                         + (f" ending in {' or '.join(suffixes)}" if suffixes else ""))
    if suffixes and path.suffix.lower() not in suffixes:
        raise ValueError(f"{what} {path}: expected a file name ending in {' or '.join(suffixes)}, "
                         f"got {path.suffix or 'no extension'}")
    if not force and path.exists():
        raise OutputExistsError(f"{what} {path}: exists; choose a new file name or pass --force to replace it "
                                "(nothing was written)")
    check_out_folder(path.parent, what=f"{what} {path}: folder")
    return path


PLOT_SUFFIXES = (".png", ".pdf", ".svg", ".jpg", ".jpeg")


def model_list(text, default=None) -> tuple:
    """``--models a,b,c`` as a tuple; each name is checked (unknown names list the available ones)."""

    if not text:
        return tuple(default or MODELS)
    names = tuple(m.strip() for m in text.split(",") if m.strip())
    if not names:
        raise ValueError("--models: expected a comma-separated list of model names")
    from experiments.plugins import is_builtin, resolve_class

    for m in names:
        if not is_builtin(m):
            resolve_class(m)
    return names


class _HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Shows ``(default: X)`` once: not when the help already states the default, nor for None/False."""

    def _get_help_string(self, action):
        text = action.help or ""
        if ("default" in text or action.required or action.default is None or action.default is False
                or action.default == argparse.SUPPRESS):
            return text
        return super()._get_help_string(action)

"""Argument types, limits and output checks shared by the ``tasnsc`` subcommands."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from experiments.modelparams import (  # noqa: F401 - the command line's types, re-exported
    MAX_DURATION_S,
    MAX_PEDS_PER_HOUR,
    MAX_TRACKS,
    MAX_WINDOW_S,
    PARAM_BOUNDS,
    PARAM_COMMANDS,
    UNIT_SHARE,
    check_model_params,
    number,
    number_list,
)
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

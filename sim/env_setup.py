"""The environment's setup checks: its numeric settings' ranges, and the sweep of the temporary
folders of killed runs (split off :mod:`sim.gym_env`)."""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import numpy as np

from tasnsc.evaluation.protocol import ProtocolConfig

from .env_layout import MAX_EGO_SPEED_MS
from .world import DT

WORK_PREFIX = "tasnsc-env-"
HORIZON_STEPS = int(round(ProtocolConfig().fut_s / DT))  # points of a predicted path


def _sweep_env_folders() -> None:
    """Remove ``tasnsc-env-PID-*`` temporary folders whose process is gone (a killed run's)."""
    from tasnsc.data.files import _pid_alive

    tmp = Path(tempfile.gettempdir())
    for p in tmp.glob(f"{WORK_PREFIX}*-*"):
        pid = p.name[len(WORK_PREFIX):].split("-", 1)[0]
        if pid.isdigit() and p.is_dir() and not p.is_symlink() and not _pid_alive(int(pid)):
            shutil.rmtree(p, ignore_errors=True)


#: the environment's numeric settings: (integer?, lowest, lowest allowed itself?, highest), units in the names
SETTINGS = {
    "max_peds": (True, 1, True, 200), "n_paths": (True, 1, True, 20), "path_points": (True, 1, True, HORIZON_STEPS),
    "time_limit_s": (False, 0.0, False, 3600.0), "near_miss_m": (False, 0.0, True, 50.0),
    "peds_per_hour": (False, 0.0, True, 100_000.0), "warmup_s": (False, 0.0, True, 3600.0),
    "ego_speed": (False, 0.0, True, MAX_EGO_SPEED_MS), "visible_m": (False, 0.0, False, 1000.0),
}


def _check_settings(**values) -> None:
    """Refuse a construction value that is not a real number in its range (:data:`SETTINGS`),
    naming it, the value and the range: ``time_limit_s=-1`` once made an episode of one step."""
    for name, v in values.items():
        integer, lo, lo_ok, hi = SETTINGS[name]
        kind = "an integer" if integer else "a number"
        ok_type = isinstance(v, (int, np.integer)) if integer else isinstance(v, (int, float, np.integer, np.floating))
        ok = (not isinstance(v, (bool, np.bool_)) and ok_type and np.isfinite(float(v))
              and (v >= lo if lo_ok else v > lo) and v <= hi)
        if not ok:
            raise ValueError(f"{name}={v!r}: expected {kind} in {'[' if lo_ok else '('}{lo:g}, {hi:g}]")

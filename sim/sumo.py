"""Finding SUMO: binaries from the ``eclipse-sumo`` wheel, the in-process API from ``libsumo``.

Nothing here runs at import time; each function fails at its call site with an error that says
how to install what is missing.
"""

from __future__ import annotations

import os
from functools import cache

INSTALL_HINT = "install SUMO from PyPI: pip install eclipse-sumo libsumo sumolib (or pip install -e . in this project)"


class SumoNotFound(RuntimeError):
    pass


@cache
def sumo_home() -> str:
    """Folder of the ``eclipse-sumo`` package (``bin/`` holds its binaries); read-only.

    The binaries are passed to SUMO by path (:func:`binary`), so nothing here writes
    ``os.environ``. Importing the ``sumo`` package sets ``SUMO_HOME`` itself when it is unset
    (libsumo reads its data files there); it is imported before libsumo, whose own import would
    otherwise point ``SUMO_HOME`` at a data-only folder."""
    try:
        import sumo  # noqa: F401  (the eclipse-sumo wheel)
    except ImportError:
        raise SumoNotFound(f"the eclipse-sumo package is not installed; {INSTALL_HINT}") from None
    return getattr(sumo, "SUMO_HOME", None) or os.path.dirname(sumo.__file__)


@cache
def binary(name: str) -> str:
    """Path of a SUMO binary (``netconvert``, ``sumo``) inside the eclipse-sumo wheel."""
    home = sumo_home()
    path = os.path.join(home, "bin", name)
    if os.name == "nt":
        path += ".exe"
    if not os.path.exists(path):
        try:
            import sumolib

            path = sumolib.checkBinary(name)
        except Exception:  # noqa: BLE001 - any failure means: not found
            path = ""
    if not path or not os.path.exists(path):
        raise SumoNotFound(f"SUMO binary {name!r} not found under {home}; {INSTALL_HINT}")
    return path


def libsumo():
    """The libsumo module (one simulation per process)."""
    sumo_home()
    try:
        import libsumo as ls
    except ImportError:
        raise SumoNotFound(f"the libsumo package is not installed; {INSTALL_HINT}") from None
    return ls


def version() -> str:
    ls = libsumo()
    v = ls.getVersion()
    return v[1] if isinstance(v, tuple) else str(v)

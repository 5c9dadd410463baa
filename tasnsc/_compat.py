"""Module paths of tasnsc before 0.3, for one release: importing one warns (``DeprecationWarning``
naming the new path) and gives a module whose names are looked up in the new modules.

No file stands at an old path: a finder on :data:`sys.meta_path` answers for the names in
:data:`MOVED`, so nothing inside tasnsc can import an old path by accident, and there is no
re-export module to keep. Remove this module (and its ``install`` call) in 0.4.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import sys
import types
import warnings

#: old module path -> the new modules its names now live in (searched in order)
MOVED: dict[str, tuple[str, ...]] = {
    "tasnsc.frame": ("tasnsc.curbside.frame",),
    "tasnsc.geometry": ("tasnsc.curbside.geometry",),
    "tasnsc.scene": ("tasnsc.data.scene", "tasnsc.data.io", "tasnsc.data.validation", "tasnsc.curbside.geometry",
                     "tasnsc.data.files"),
    "tasnsc.sceneio": ("tasnsc.data.io",),
    "tasnsc.validation": ("tasnsc.data.validation",),
    "tasnsc.atomic": ("tasnsc.data.files",),
    "tasnsc.synthetic": ("tasnsc.data.synthetic",),
    "tasnsc.manoeuvres": ("tasnsc.data.manoeuvres",),
    "tasnsc.corners": ("tasnsc.data.corners",),
    "tasnsc.walking_lines": ("tasnsc.data.walking_lines",),
    "tasnsc.adapters": ("tasnsc.data.adapters",),
    "tasnsc.adapters.csv": ("tasnsc.data.adapters.csv",),
    "tasnsc.adapters.kerbs": ("tasnsc.data.adapters.kerbs",),
    "tasnsc.adapters.lanelet": ("tasnsc.data.adapters.lanelet",),
    "tasnsc.adapters.sind": ("tasnsc.data.adapters.sind",),
    "tasnsc.protocol": ("tasnsc.evaluation.protocol", "tasnsc.data.scene", "tasnsc.data.manoeuvres"),
    "tasnsc.metrics": ("tasnsc.evaluation.metrics", "tasnsc.curbside.geometry"),
    "tasnsc.intervals": ("tasnsc.evaluation.intervals",),
    "tasnsc.evaluate": ("tasnsc.evaluation.evaluate",),
    "tasnsc.asnsc": ("tasnsc.learning.asnsc", "tasnsc.learning.segments"),
    "tasnsc.gp": ("tasnsc.learning.gp",),
    "tasnsc.training": ("tasnsc.learning.training",),
    "tasnsc.scoring": ("tasnsc.learning.scoring",),
    "tasnsc.rollout": ("tasnsc.learning.rollout",),
    "tasnsc.workspace": ("tasnsc.learning.workspace",),
    "tasnsc.calibration": ("tasnsc.predictors.calibration", "tasnsc.learning.mixture"),
    "tasnsc.baselines": ("tasnsc.predictors.baselines", "tasnsc.data.motion"),
    "tasnsc.knn": ("tasnsc.predictors.knn", "tasnsc.learning.grouping"),
    "tasnsc.patterns": ("tasnsc.predictors.patterns", "tasnsc.learning.inference", "tasnsc.learning.fitting"),
    "tasnsc.predictor": ("tasnsc.predictors.base", "tasnsc.predictors.persist", "tasnsc.data.motion"),
    "tasnsc.modelfile": ("tasnsc.predictors.persist",),
    "tasnsc.models": ("tasnsc.predictors.patterns", "tasnsc.predictors.baselines", "tasnsc.predictors.knn",
                      "tasnsc.predictors.base", "tasnsc.predictors.persist"),
}


class _OldModule(types.ModuleType):
    """An old module path: each name is looked up in the new modules (:data:`MOVED`)."""

    def __getattr__(self, name: str):
        if name.startswith("__"):
            raise AttributeError(name)
        for target in MOVED[self.__name__]:
            mod = importlib.import_module(target)
            if hasattr(mod, name):
                return getattr(mod, name)
        raise AttributeError(f"module {self.__name__!r} (moved to {MOVED[self.__name__][0]!r}) has no "
                             f"attribute {name!r}")

    def __dir__(self):
        return sorted({n for t in MOVED[self.__name__] for n in dir(importlib.import_module(t))})


def _caller() -> tuple[str, int, str]:
    """File, line and module name of the first frame outside the import machinery and this module."""
    f: types.FrameType | None = sys._getframe(1)
    while f is not None and (f.f_code.co_filename.startswith("<frozen") or f.f_code.co_filename == __file__
                             or f.f_globals.get("__name__", "").startswith("importlib")):
        f = f.f_back
    if f is None:
        return "<unknown>", 0, "tasnsc"
    return f.f_code.co_filename, f.f_lineno, f.f_globals.get("__name__", "")


class _Loader(importlib.abc.Loader):
    def create_module(self, spec):
        mod = _OldModule(spec.name)
        if any(k.startswith(spec.name + ".") for k in MOVED):
            mod.__path__ = []  # a package: its old submodules import too
        return mod

    def exec_module(self, module):
        filename, lineno, caller = _caller()
        warnings.warn_explicit(f"{module.__name__} is deprecated since tasnsc 0.3 and goes in 0.4; import from "
                               f"{MOVED[module.__name__][0]} (or the names tasnsc exports) instead",
                               DeprecationWarning, filename, lineno, module=caller)


class _Finder(importlib.abc.MetaPathFinder):
    def find_spec(self, fullname, path=None, target=None):
        if fullname not in MOVED:
            return None
        return importlib.machinery.ModuleSpec(fullname, _Loader())


def install() -> None:
    """Put the finder on :data:`sys.meta_path` (once)."""
    if not any(isinstance(f, _Finder) for f in sys.meta_path):
        sys.meta_path.append(_Finder())

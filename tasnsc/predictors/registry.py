"""The one registry of built-in predictors: study name, table label, class, constructor settings,
and whether the model learns from data.

Everything that asks "which predictors exist" reads it: the CLI's ``--model`` names, the study
tables' labels, model files (a file names its class; only the classes listed here, or a plugin the
user names on the command line, are resolved), and the studies (a model that learns nothing is
evaluated once per test scene, untrained). Adding a built-in predictor is one module plus one
:func:`register` line at the end of this file (see CONTRIBUTING.md).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

from .base import Predictor


@dataclass(frozen=True)
class PredictorEntry:
    """One built-in predictor.

    ``name``: its name on the command line and in result files; ``label``: its name in tables;
    ``cls``: the :class:`~tasnsc.predictors.base.Predictor` subclass; ``params``: constructor
    parameters that make this entry what it is (``tasnsc-paper`` is TASNSC with four settings);
    ``signal``: whether it uses the walk signals (the tables' "tr" column).
    """

    name: str
    label: str
    cls: type[Predictor]
    params: Mapping[str, Any] = field(default_factory=dict)
    signal: bool = False

    @property
    def learns(self) -> bool:
        """Whether the model learns from training scenes (scikit-learn's ``requires_fit`` tag)."""
        return bool(self.cls().__sklearn_tags__().requires_fit)

    def make(self, seed: int = 0, params: Mapping[str, Any] | None = None) -> Predictor:
        """A fresh, unfitted model: the entry's settings, ``seed`` where the class takes one, then ``params``."""
        kw = dict(self.params)
        if "seed" in self.cls._get_param_names():
            kw["seed"] = seed
        model = self.cls(**kw)
        return model.set_params(**params) if params else model  # scikit-learn names an unknown parameter


_ENTRIES: dict[str, PredictorEntry] = {}


def register(entry: PredictorEntry) -> PredictorEntry:
    """Add a built-in predictor; its name must be new."""
    if entry.name in _ENTRIES:
        raise ValueError(f"predictor {entry.name!r} is registered already")
    _ENTRIES[entry.name] = entry
    return entry


def entries() -> Mapping[str, PredictorEntry]:
    """Every built-in predictor by name, in registration order (read-only)."""
    return MappingProxyType(_ENTRIES)


def names() -> tuple[str, ...]:
    """The built-in predictors' names, in registration order."""
    return tuple(_ENTRIES)


def get(name: str) -> PredictorEntry:
    """The entry of ``name``; ValueError listing the names otherwise."""
    try:
        return _ENTRIES[name]
    except KeyError:
        raise ValueError(f"unknown predictor {name!r}; expected one of {', '.join(_ENTRIES)}") from None


def model_classes() -> dict[str, type[Predictor]]:
    """The classes a model file may name, by class name (each built-in class once)."""
    return {e.cls.__name__: e.cls for e in _ENTRIES.values()}


def _builtins() -> None:
    from .baselines import ConstantVelocity
    from .knn import CurbsideKNN
    from .patterns import ASNSC, TASNSC

    register(PredictorEntry("tasnsc", "TASNSC", TASNSC))
    register(PredictorEntry("tasnsc-signal", "TASNSC", TASNSC, {"use_signal": True}, signal=True))
    register(PredictorEntry("tasnsc-paper", "TASNSC-paper", TASNSC,  # as published: no fallback, GP-flow paths
                            {"coverage": False, "keep_speed": False, "path_mode": "flow", "cv_weight": 0.0}))
    register(PredictorEntry("asnsc", "ASNSC", ASNSC))
    register(PredictorEntry("knn", "kNN", CurbsideKNN))
    register(PredictorEntry("cv", "CV", ConstantVelocity))


_builtins()

"""The predictor interface, its result type, and the versioned model file format.

Every predictor is a scikit-learn estimator (:class:`Predictor` subclasses
:class:`~sklearn.base.BaseEstimator`): keyword-only parameters in ``__init__``, stored unchanged
and validated at fit; learned state in attributes ending in ``_``; ``fit(scenes) -> self``;
``predict_batch(obs_list, corners, signals) -> list[Prediction]`` with world-frame paths
``(k, H, 2)`` and weights ``(k,)`` summing to 1; ``save(path)`` (read back by
:func:`tasnsc.predictors.persist.load_model`). Built-in classes are listed in
:mod:`tasnsc.predictors.registry`.
"""

from __future__ import annotations

import inspect
import json
import os
import tempfile
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike
from sklearn.base import BaseEstimator
from sklearn.utils.validation import check_is_fitted

from ..data.scene import Corner, Scene

MODEL_FORMAT = "tasnsc-model"
MODEL_VERSION = 2


class ModelFileError(ValueError):
    """A model file is missing, damaged, or not one tasnsc wrote."""


@dataclass
class Prediction:
    """Predicted paths ``(k, H, 2)`` (world frame, m, at the model's dt) with weights ``(k,)``.

    ``fallback`` is True when no learned pattern covers the walker (or it stands) and the model
    extrapolated its velocity instead.
    """

    paths: np.ndarray
    weights: np.ndarray
    fallback: bool = False

    @property
    def best(self) -> np.ndarray:
        """The heaviest path ``(H, 2)``."""
        return self.paths[int(np.argmax(self.weights))]


def as_scene_list(scenes) -> list[Scene]:
    """``scenes`` (one Scene or an iterable of them) as a non-empty list; else ValueError."""
    if isinstance(scenes, Scene):
        return [scenes]
    scenes = list(scenes)
    if not scenes or not all(isinstance(s, Scene) for s in scenes):
        raise ValueError("fit: expected a Scene or a non-empty list of Scene objects")
    return scenes


def check_roi(owner: str, roi) -> None:
    """A region of interest is None or ``(lo, hi)`` in m with ``lo < hi``; else ValueError naming it."""
    if roi is None:
        return
    try:
        lo, hi = (float(v) for v in roi)
    except (TypeError, ValueError):
        raise ValueError(f"{owner}: parameter roi is {roi!r}; expected None or (lo, hi) in m") from None
    if not (np.isfinite([lo, hi]).all() and lo < hi):
        raise ValueError(f"{owner}: parameter roi is {roi!r}; expected (lo, hi) in m with lo < hi")


def with_defaults(init: Callable, **defaults) -> Callable:
    """The ``__init__`` ``init`` with other default values, for a subclass that changes a default.

    The parameters stay declared once, in ``init``'s signature; the copy's ``__signature__``
    carries the new defaults, which :class:`~sklearn.base.BaseEstimator` reads (``get_params``,
    the repr) like any signature.
    """
    sig = inspect.signature(init)
    unknown = sorted(set(defaults) - set(sig.parameters))
    if unknown:
        raise TypeError(f"with_defaults: {init.__qualname__} takes no parameter(s) {unknown}")

    def __init__(self, **params):
        init(self, **{**defaults, **params})

    __init__.__signature__ = sig.replace(  # type: ignore[attr-defined]
        parameters=[p.replace(default=defaults.get(p.name, p.default)) for p in sig.parameters.values()])
    __init__.__doc__, __init__.__qualname__ = init.__doc__, init.__qualname__
    return __init__


class Predictor(BaseEstimator, ABC):
    """Common shell of every predictor: a scikit-learn estimator with the predictor protocol.

    Parameters are the keyword-only arguments of ``__init__``, stored unchanged (no logic in
    ``__init__``): :class:`~sklearn.base.BaseEstimator` reads them from the signature, so
    ``get_params``, ``set_params``, :func:`sklearn.base.clone` and the repr need no list of names.
    ``_parameter_constraints`` (sklearn's constraint language) declares their valid values;
    ``fit`` checks them with :meth:`_validate_params` and returns ``self``. Learned state ends
    in ``_``; :meth:`predict_batch` raises :class:`~sklearn.exceptions.NotFittedError` before
    ``fit`` (unless the class's tags say it needs no fit).
    """

    name = "predictor"
    _parameter_constraints: dict = {}

    def _check_fitted(self) -> None:
        """Raise :class:`~sklearn.exceptions.NotFittedError` unless the model is fitted."""
        if self.__dict__.get("fitted_") is True and not hasattr(self, "__sklearn_is_fitted__"):
            return  # what check_is_fitted would find (a fitted attribute), without its scan of vars()
        check_is_fitted(self, msg=f"this {type(self).__name__} is not fitted yet; call fit(scenes) first")

    @abstractmethod
    def fit(self, scenes) -> Predictor:
        """Learn from one scene or a list of scenes; returns ``self``."""

    def predict(self, obs: ArrayLike, corner: Corner | None = None, signal: ArrayLike | None = None) -> Prediction:
        """Predict from one observed window ``obs`` ``(n_obs, 2)`` (world, m, at ``dt``).

        ``corner``: the walker's corner (curbside models need it); ``signal``: the walk signals
        ``(2,)`` of its two crossings (0 red .. 1 green), for models with signal context.
        """
        return self.predict_batch([obs], [corner], None if signal is None else [signal])[0]

    @abstractmethod
    def predict_batch(self, obs_list: Sequence[ArrayLike], corners: Sequence[Corner | None] | None = None,
                      signals: Sequence[ArrayLike | None] | None = None) -> list[Prediction]:
        """Predict for many walkers: windows ``(n_obs, 2)``, their corners and walk signals."""

    # -- persistence ---------------------------------------------------------------------------
    def _state(self) -> tuple[dict, dict]:
        """Learned state for the model file: JSON metadata and named arrays."""
        return {}, {}

    def _set_state(self, meta: dict, arrays: dict) -> None:  # noqa: B027 (nothing to restore by default)
        """Restore what :meth:`_state` wrote."""

    @classmethod
    def check_state(cls, path, params: dict, meta, arrays: dict) -> None:
        """Check the learned state of a model file of this class before it is loaded (the arrays'
        names, shapes and values): raise :class:`ModelFileError` naming ``path`` and what is wrong.
        Nothing to check by default (a class without learned state).
        """

    def save(self, path) -> Path:
        """Write the fitted model to ``path`` (``.npz``) atomically."""
        self._check_fitted()
        meta, arrays = self._state()
        cls = type(self)
        header = {"format": MODEL_FORMAT, "version": MODEL_VERSION, "class": cls.__name__,
                  "class_path": f"{cls.__module__}:{cls.__qualname__}",
                  "params": _jsonable(self.get_params(deep=False)), "meta": meta}
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".npz", dir=path.parent)
        os.close(fd)
        try:
            np.savez(tmp, __header__=np.array(json.dumps(header)), **arrays)
            os.chmod(tmp, 0o644)
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        return path


def _jsonable(value):
    """``value`` with tuples as lists and NumPy scalars and arrays as Python values (for the header)."""
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (np.generic, np.ndarray)):
        return value.tolist()
    return value



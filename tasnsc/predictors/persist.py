"""Reading model files: checks before loading, so that a damaged or edited file gives a message,
and :func:`load_model`.

:func:`check_model_file` reads an ``.npz`` written by :meth:`tasnsc.Predictor.save`
(without unpickling anything) and raises :class:`ModelFileError` naming the file and what is
wrong: not a file, empty, not an ``.npz`` archive, truncated, no or bad header, unknown class,
parameters the class does not take, a missing or misshapen array, or a header class that the
learned state contradicts (a TASNSC file relabelled ASNSC or the reverse; each class checks its
own state layout, ``check_state``). :func:`read_model` checks, then loads. Built-in classes come
from :mod:`tasnsc.predictors.registry`.
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np

from . import registry
from .base import MODEL_FORMAT, MODEL_VERSION, ModelFileError, Predictor

#: the entry-point group through which installed packages provide predictors
ENTRY_POINT_GROUP = "tasnsc.predictors"


def _init_params(cls) -> set[str]:
    """The parameter names of a predictor class (its ``__init__`` signature, as scikit-learn reads it)."""
    return set(cls._get_param_names())


def check_model_file(path) -> dict:
    """Validate the model file ``path``; returns its header. Raises :class:`ModelFileError`."""
    path = Path(path)
    if not path.exists():
        raise ModelFileError(f"{path}: no such model file")
    if path.is_dir():
        raise ModelFileError(f"{path}: is a folder; expected a model file written by 'tasnsc train' (.npz)")
    if path.stat().st_size == 0:
        raise ModelFileError(f"{path}: empty file (0 bytes); expected a model file written by 'tasnsc train'")
    if not zipfile.is_zipfile(path):
        with open(path, "rb") as f:
            if f.read(4) == b"PK\x03\x04":  # starts as an archive: its end (the directory) is missing
                raise ModelFileError(f"{path}: truncated or damaged .npz archive ({path.stat().st_size} bytes, no "
                                     "end of archive); the copy or the write was cut short; retrain with "
                                     "'tasnsc train'")
        raise ModelFileError(f"{path}: not a {MODEL_FORMAT} file: not an .npz archive (random bytes, another "
                             f"format, or the start of the file is damaged); retrain with 'tasnsc train'")
    try:
        with np.load(path, allow_pickle=False) as z:
            names = set(z.files)
            if "__header__" not in names:
                raise ModelFileError(f"{path}: not a {MODEL_FORMAT} file: the archive has no __header__ "
                                     f"(arrays: {', '.join(sorted(names)[:5])})")
            header = json.loads(str(z["__header__"]))
            arrays = {k: z[k] for k in names - {"__header__"}}
    except ModelFileError:
        raise
    except (json.JSONDecodeError, UnicodeDecodeError):
        raise ModelFileError(f"{path}: the header is not valid JSON; the file is damaged or was edited") from None
    except Exception as e:  # noqa: BLE001 - zipfile, zlib, EOFError, ValueError of a damaged archive
        raise ModelFileError(f"{path}: truncated or damaged .npz archive ({type(e).__name__}: {e}); "
                             "retrain with 'tasnsc train'") from None
    if not isinstance(header, dict):
        raise ModelFileError(f"{path}: the header is {type(header).__name__}; expected a JSON object")
    if header.get("format") != MODEL_FORMAT:
        raise ModelFileError(f"{path}: format {header.get('format')!r}; expected {MODEL_FORMAT!r}")
    if header.get("version") != MODEL_VERSION:
        raise ModelFileError(f"{path}: model file version {header.get('version')}; this tasnsc reads version "
                             f"{MODEL_VERSION}. Retrain the model with this version (tasnsc train ...)")
    classes = registry.model_classes()
    name = header.get("class")
    class_path = str(header.get("class_path") or "")
    if class_path and not class_path.startswith("tasnsc."):
        return header  # a plugin's file: its own class loads and checks it (tasnsc.predictors.base.load_model)
    if name not in classes:
        raise ModelFileError(f"{path}: unknown model class {name!r}; expected one of {sorted(classes)}")
    params = header.get("params")
    if not isinstance(params, dict):
        raise ModelFileError(f"{path}: header field 'params' is {params!r}; expected an object")
    unknown = sorted(set(params) - _init_params(classes[name]))
    if unknown:
        raise ModelFileError(f"{path}: header class {name} takes no parameter(s) {unknown}; the header's class and "
                             "params disagree (the file was edited or written by another version)")
    classes[name].check_state(path, params, header.get("meta"), arrays)  # the class's own state layout
    return header


def read_model(path, *, plugin: type | None = None):
    """:func:`check_model_file`, then :func:`load_model`; errors are :class:`ModelFileError`."""
    check_model_file(path)
    try:
        return load_model(path, plugin=plugin)
    except ModelFileError:
        raise
    except Exception as e:  # noqa: BLE001 - anything the checks above did not foresee
        raise ModelFileError(f"{path}: cannot load the model ({type(e).__name__}: {e})") from None


def _class_path(cls) -> str:
    return f"{cls.__module__}:{cls.__qualname__}"


def _model_class(header: dict, path: Path, plugin: type | None = None) -> type:
    """The class a model file names: a built-in by name (:mod:`.registry`); a plugin's ``module:Class``
    only when it is ``plugin`` (the class the user named) or an installed entry point of the group
    ``tasnsc.predictors`` with that value. A file never makes tasnsc import a module it names.
    """
    name, class_path = header.get("class"), str(header.get("class_path") or "")
    if class_path and not class_path.startswith("tasnsc."):
        if plugin is not None:
            if _class_path(plugin) != class_path:
                raise ValueError(f"{path}: the file holds a {class_path!r} model; expected {_class_path(plugin)!r} "
                                 "(the plugin given)")
            cls = plugin
        else:
            import importlib.metadata as md

            eps = [ep for ep in md.entry_points(group=ENTRY_POINT_GROUP) if ep.value == class_path]
            if not eps:
                raise ValueError(f"{path}: model class {class_path!r} is a plugin, and tasnsc imports no module a "
                                 "model file names; name the plugin where the file is loaded (the command's "
                                 f"--plugin {class_path}, or load_model(path, plugin=Class)), or install it as an "
                                 f"entry point of {ENTRY_POINT_GROUP!r}")
            cls = eps[0].load()  # an installed package registered it
        if not (isinstance(cls, type) and issubclass(cls, Predictor)):
            raise ValueError(f"{path}: {class_path!r} is not a tasnsc.Predictor subclass")
        return cls
    builtin = registry.model_classes()
    if name not in builtin:
        raise ValueError(f"{path}: unknown model class {name!r}; expected one of {sorted(builtin)}")
    return builtin[name]


def load_model(path, *, plugin: type | None = None) -> Predictor:
    """Load a model written by :meth:`Predictor.save`; refuses other formats and versions.

    ``plugin``: the class of a plugin's model file, named by the user (see :func:`_model_class`).
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such model file")
    try:
        with np.load(path, allow_pickle=False) as z:
            header = json.loads(str(z["__header__"]))
            arrays = {k: z[k] for k in z.files if k != "__header__"}
    except (ValueError, KeyError, OSError) as e:
        raise ValueError(f"{path}: not a {MODEL_FORMAT} file ({e})") from None
    if header.get("format") != MODEL_FORMAT:
        raise ValueError(f"{path}: format {header.get('format')!r}; expected {MODEL_FORMAT!r}")
    if header.get("version") != MODEL_VERSION:
        raise ValueError(f"{path}: model file version {header.get('version')}; this tasnsc reads version "
                         f"{MODEL_VERSION}. Retrain the model with this version (tasnsc train ...)")
    cls = _model_class(header, path, plugin)
    model = cls(**{**getattr(cls, "_legacy_params", {}), **header["params"]})
    model._set_state(header["meta"], arrays)
    model.fitted_ = True
    return model

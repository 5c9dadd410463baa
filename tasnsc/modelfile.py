"""Checks of a model file before it is loaded, so that a damaged or edited file gives a message.

:func:`check_model_file` reads an ``.npz`` written by :meth:`tasnsc.models.Predictor.save`
(without unpickling anything) and raises :class:`ModelFileError` naming the file and what is
wrong: not a file, empty, not an ``.npz`` archive, truncated, no or bad header, unknown class,
parameters the class does not take, a missing or misshapen array, or a header class that the
learned state contradicts (a TASNSC file relabelled ASNSC or the reverse). :func:`read_model`
checks, then loads.
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np

PATTERN_ARRAYS = ("atoms", "transitions", "patterns", "log_prior", "f_X", "f_alpha", "f_Kinv", "f_inv_ls",
                  "f_sf2", "f_sn2", "f_mu", "f_n_points")


class ModelFileError(ValueError):
    """A model file is missing, damaged, or not one tasnsc wrote."""


def _classes() -> dict:
    from .models import ASNSC, TASNSC, ConstantVelocity, CurbsideKNN

    return {c.__name__: c for c in (ConstantVelocity, ASNSC, TASNSC, CurbsideKNN)}


def _init_params(cls) -> set[str]:
    """The parameter names of a predictor class (its ``__init__`` signature, as scikit-learn reads it)."""
    return set(cls._get_param_names())


def check_model_file(path) -> dict:
    """Validate the model file ``path``; returns its header. Raises :class:`ModelFileError`."""
    from .models import MODEL_FORMAT, MODEL_VERSION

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
    classes = _classes()
    name = header.get("class")
    class_path = str(header.get("class_path") or "")
    if class_path and not class_path.startswith("tasnsc."):
        return header  # a plugin's file: its own class loads and checks it (tasnsc.predictor.load_model)
    if name not in classes:
        raise ModelFileError(f"{path}: unknown model class {name!r}; expected one of {sorted(classes)}")
    params = header.get("params")
    if not isinstance(params, dict):
        raise ModelFileError(f"{path}: header field 'params' is {params!r}; expected an object")
    unknown = sorted(set(params) - _init_params(classes[name]))
    if unknown:
        raise ModelFileError(f"{path}: header class {name} takes no parameter(s) {unknown}; the header's class and "
                             "params disagree (the file was edited or written by another version)")
    if name == "CurbsideKNN":
        _check_knn_state(path, arrays)
    elif name != "ConstantVelocity":
        _check_pattern_state(path, str(name), params, header.get("meta"), arrays)
    return header


def _check_knn_state(path, a: dict) -> None:
    missing = [k for k in ("X", "futures") if k not in a]
    if missing:
        raise ModelFileError(f"{path}: CurbsideKNN model file lacks array(s) {missing}; retrain with 'tasnsc train'")
    X, F = a["X"], a["futures"]
    if X.ndim != 2 or F.ndim != 3 or len(X) != len(F) or F.shape[2] != 2 or len(X) == 0:
        raise ModelFileError(f"{path}: arrays 'X' {X.shape} and 'futures' {F.shape} disagree; expected (n, d) and "
                             "(n, H, 2) with n > 0 (the file is damaged or was edited)")
    if not (np.isfinite(X).all() and np.isfinite(F).all()):
        raise ModelFileError(f"{path}: CurbsideKNN arrays hold non-finite values")


def _check_pattern_state(path, name: str, params: dict, meta, a: dict) -> None:
    missing = [k for k in PATTERN_ARRAYS if k not in a]
    if missing:
        raise ModelFileError(f"{path}: {name} model file lacks array(s) {missing}; the file is damaged or was "
                             "edited; retrain with 'tasnsc train'")
    if not isinstance(meta, dict) or not isinstance(meta.get("grid"), list) or len(meta["grid"]) != 5:
        raise ModelFileError(f"{path}: header field 'meta.grid' is missing or not [x0, y0, cell, nx, ny]")
    try:
        x0, y0, cell, nx, ny = (float(v) for v in meta["grid"])
    except (TypeError, ValueError):
        raise ModelFileError(f"{path}: header field 'meta.grid' is {meta['grid']!r}; expected five numbers") from None
    if not (cell > 0 and nx >= 1 and ny >= 1 and np.isfinite([x0, y0]).all()):
        raise ModelFileError(f"{path}: header field 'meta.grid' is {meta['grid']!r}; expected cell > 0, nx, ny >= 1")
    K = len(a["atoms"])
    P = len(a["patterns"])
    d = 2 + 2 * bool(params.get("use_signal")) + 2 * bool(params.get("use_curb_distance"))
    shapes = {"atoms": (K, 3 * int(nx) * int(ny)), "transitions": (K, K), "patterns": (P, 2), "log_prior": (P,),
              "f_inv_ls": (P, d), "f_sf2": (P,), "f_sn2": (P,), "f_mu": (P, 2), "f_n_points": (P,)}
    n = a["f_X"].shape[1] if a["f_X"].ndim == 3 else -1
    shapes.update({"f_X": (P, n, d), "f_alpha": (P, n, 2), "f_Kinv": (P, n, n)})
    for k, want in shapes.items():
        if a[k].shape != want:
            raise ModelFileError(f"{path}: array {k!r} has shape {a[k].shape}; expected {want} from the header "
                                 f"and the other arrays (the file is damaged or was edited)")
        if a[k].dtype.kind not in "fiu" or not np.isfinite(a[k]).all():
            raise ModelFileError(f"{path}: array {k!r} holds non-finite or non-numeric values")
    if P == 0:
        raise ModelFileError(f"{path}: no motion patterns in the file; retrain with 'tasnsc train'")
    # TASNSC learns on a square curbside raster (x0 = y0, nx = ny, upper edge at the ROI's end);
    # ASNSC on the scene's own extents. A header class that contradicts the raster was edited.
    square = x0 == y0 and nx == ny
    roi_hi = float(params["roi"][1]) if params.get("roi") else 30.0
    curbside = square and abs(x0 + nx * cell - roi_hi) < cell
    if name == "TASNSC" and not curbside:
        raise ModelFileError(f"{path}: header class TASNSC, but the raster {meta['grid']} is not a curbside ROI "
                             "(it looks like an ASNSC file relabelled); retrain or restore the file")
    if name == "ASNSC" and curbside and (x0 < 0 < x0 + nx * cell) and params.get("roi") is None:
        raise ModelFileError(f"{path}: header class ASNSC, but the raster {meta['grid']} is a curbside ROI "
                             "(it looks like a TASNSC file relabelled); retrain or restore the file")


def read_model(path):
    """:func:`check_model_file`, then :func:`tasnsc.models.load_model`; errors are :class:`ModelFileError`."""
    from .models import load_model

    check_model_file(path)
    try:
        return load_model(path)
    except ModelFileError:
        raise
    except Exception as e:  # noqa: BLE001 - anything the checks above did not foresee
        raise ModelFileError(f"{path}: cannot load the model ({type(e).__name__}: {e})") from None

"""Atomic writes of result files (see :mod:`tasnsc.data.files`): a temporary name in the same folder,
then a rename, so no reader ever sees half a file."""

from __future__ import annotations

import json
import math
from pathlib import Path

from tasnsc.data.files import atomic_write


def write_text_atomic(path, text: str) -> Path:
    path = Path(path)
    with atomic_write(path) as f:
        f.write(text)
    return path


def strict_jsonable(obj):
    """``obj`` with NumPy scalars and arrays as Python values, tuples as lists, and every NaN or
    infinity as None: what strict JSON parsers accept (``null``, never ``NaN``)."""
    if isinstance(obj, dict):
        return {str(k): strict_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [strict_jsonable(v) for v in obj]
    if hasattr(obj, "tolist") and type(obj).__module__ == "numpy":  # ndarray or NumPy scalar
        return strict_jsonable(obj.tolist())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def write_json_atomic(path, obj) -> Path:
    """``obj`` as strict JSON (:func:`strict_jsonable`), written atomically."""
    return write_text_atomic(path, json.dumps(strict_jsonable(obj), indent=2, allow_nan=False, default=str))

"""Atomic writes of result files (see :mod:`tasnsc.data.files`): a temporary name in the same folder,
then a rename, so no reader ever sees half a file."""

from __future__ import annotations

import json
from pathlib import Path

from tasnsc.data.files import atomic_write


def write_text_atomic(path, text: str) -> Path:
    path = Path(path)
    with atomic_write(path) as f:
        f.write(text)
    return path


def write_json_atomic(path, obj) -> Path:
    return write_text_atomic(path, json.dumps(obj, indent=2, default=float))

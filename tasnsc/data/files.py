"""Atomic writes: a temporary name beside the target, then a rename, so no reader ever sees half
a file or half a folder, and a failed or interrupted write leaves nothing behind.

- :func:`atomic_write` (a file object) and :func:`atomic_path` (a path, for writers that want a
  file name, e.g. ``np.savez`` or ``savefig``): one file.
- :func:`staged_dir`: a hidden sibling folder to build a folder in before it is moved into place
  (see :func:`tasnsc.data.io.atomic_replace_dir`); named by :func:`staging_prefix` so that
  :func:`sweep_stale` can remove the ones a killed run left.
"""

from __future__ import annotations

import os
import re
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path

#: permissions of a finished file (``mkstemp`` makes files private; results are meant to be read)
FILE_MODE = 0o644


@contextmanager
def atomic_path(path):
    """Yield a temporary path in ``path``'s folder (same suffix) to write; on success it is
    renamed to ``path`` (readable by all, :data:`FILE_MODE`), on any error removed. The folder is
    created if missing.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    tmp = Path(tmp)
    try:
        yield tmp
        os.chmod(tmp, FILE_MODE)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


@contextmanager
def atomic_write(path, mode: str = "w", **open_kw):
    """``with atomic_write(path) as f: f.write(...)``: ``f`` is open on a temporary file in the
    same folder (``mode`` ``"w"`` or ``"wb"``, ``open_kw`` as for :func:`open`); it replaces
    ``path`` when the block ends without an error, and is removed when it raises.
    """
    if mode not in ("w", "wt", "wb"):
        raise ValueError(f"mode: expected 'w' (text) or 'wb' (bytes), got {mode!r}")
    with atomic_path(path) as tmp:
        with open(tmp, mode, **open_kw) as f:
            yield f


def staging_prefix(dest, kind: str) -> str:
    """Name prefix of a hidden sibling of ``dest`` used while writing it: ``.NAME.KIND-PID-``.

    The process id lets a later run tell a folder left by a killed run from one still in use.
    """
    return f".{Path(dest).name}.{kind}-{os.getpid()}-"


@contextmanager
def staged_dir(dest, kind: str = "tmp"):
    """Yield a new private folder beside ``dest`` (named by :func:`staging_prefix`), to build
    ``dest``'s contents in; whatever of it is still there when the block ends is removed (moved
    into place it is gone already). ``kind``: ``tmp``, ``work`` or ``old``.
    """
    dest = Path(dest)
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=staging_prefix(dest, kind), dir=dest.parent))
    try:
        yield tmp
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # e.g. another user's process
        return True
    return True


pid_alive = _pid_alive


def sweep_stale(dest) -> list[Path]:
    """Remove the hidden staging siblings of ``dest`` (see :func:`staging_prefix`) whose process is
    gone, i.e. left by a run that was killed; returns what was removed. Nothing else is touched.
    """
    dest = Path(dest)
    parent = dest.parent
    if not parent.is_dir():
        return []
    pat = re.compile(rf"^\.{re.escape(dest.name)}\.(work|tmp|old)-(\d+)-[^/]+$")
    removed = []
    for p in parent.iterdir():
        m = pat.match(p.name)
        if m and p.is_dir() and not p.is_symlink() and not _pid_alive(int(m.group(2))):
            shutil.rmtree(p, ignore_errors=True)
            removed.append(p)
    return removed

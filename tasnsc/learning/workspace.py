"""Memory kept from call to call for the large temporaries of prediction.

A fresh large array costs page faults on every call (the allocator hands big blocks back to the
system when they are freed), often more than the arithmetic done in it. A :class:`Workspace`
keeps one buffer per name and lends out views of it; :func:`thread_workspace` is the calling
thread's own (predictions from several threads do not share memory).
"""

from __future__ import annotations

import math
import threading

import numpy as np


class Workspace:
    """One buffer per (name, dtype), lent out as a C-contiguous array of the shape asked for.

    A buffer grows (with some headroom) when a larger array is asked for, so calls whose sizes
    vary a little reuse it. Buffers over ``max_bytes`` are not kept (memory held between calls
    stays bounded). An array lent out is overwritten by the next :meth:`get` of the same name.
    """

    def __init__(self, max_bytes: int = 16 << 20):
        self._buffers: dict[tuple[str, np.dtype], np.ndarray] = {}
        self.max_bytes = max_bytes

    def get(self, name: str, shape: tuple, dtype) -> np.ndarray:
        """An uninitialised array ``shape`` of ``dtype``, from the buffer ``name``."""
        dtype = np.dtype(dtype)
        n = math.prod(shape)
        buf = self._buffers.get((name, dtype))
        if buf is None or buf.size < n:
            buf = np.empty(n + n // 4, dtype)  # headroom: the next call may be a little larger
            if buf.nbytes <= self.max_bytes:
                self._buffers[(name, dtype)] = buf
            else:
                self._buffers.pop((name, dtype), None)
        return buf[:n].reshape(shape)


class _ThreadWorkspaces(threading.local):
    def __init__(self):
        self.work = Workspace()


_WORK = _ThreadWorkspaces()


def thread_workspace() -> Workspace:
    """The calling thread's :class:`Workspace`."""
    return _WORK.work

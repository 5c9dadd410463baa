"""One libsumo simulation per process, held by an explicit session object.

libsumo runs a single simulation in the process. :class:`SumoSession` is that simulation's one
handle: ``start`` while another session of this process is open raises :class:`SumoBusyError`
(as traci refuses a second connection under one label), and the session closes SUMO on exit,
on an exception inside its ``with`` block, and when it is garbage-collected unclosed::

    with SumoSession(args, holder="scene recording") as session:
        session.ls.simulationStep()

(``with session:`` after an explicit ``session.start()`` also closes it on exit.)

A long-lived holder (the gymnasium environment) calls :meth:`start`, :meth:`restart` (a fast
``libsumo.load`` of new arguments) and :meth:`close` itself.
"""

from __future__ import annotations

import weakref

from . import sumo as S

_open: weakref.ref | None = None  # the session of this process that holds libsumo, if any


class SumoBusyError(RuntimeError):
    """libsumo's one simulation of this process is held by another open session."""


def current() -> SumoSession | None:
    """The open session of this process, or None."""
    held = _open() if _open is not None else None
    return held if held is not None and held.is_open else None


def _close_libsumo(ls) -> None:
    """Close libsumo's simulation (finaliser of a session dropped without ``close``)."""
    global _open
    try:
        ls.close()
    except Exception:  # noqa: BLE001 - already closed, or never fully started
        pass
    if _open is not None and _open() is None:
        _open = None


class SumoSession:
    """The process's libsumo simulation, started with the full command line ``args`` (binary first).

    ``holder`` names what runs it (for the error a second start gets)."""

    def __init__(self, args: list[str], *, holder: str = "simulation"):
        self.args = list(args)
        self.holder = holder
        self.ls = None
        self._finalizer = None

    @property
    def is_open(self) -> bool:
        return self.ls is not None

    def start(self) -> SumoSession:
        """Start SUMO; raises :class:`SumoBusyError` if another session of this process is open."""
        global _open
        held = current()
        if held is self:
            raise SumoBusyError(f"this {self.holder}'s SUMO session is already running; "
                                "use restart(args) to load a new run, or close() it first")
        if held is not None:
            raise SumoBusyError(
                f"libsumo runs one simulation per process and a {held.holder} in this process holds it "
                "(still open); close that one first, or run each in its own process, e.g. several environments as "
                "gymnasium.vector.AsyncVectorEnv([lambda: gymnasium.make('tasnsc/PedestrianCrossing-v0'), ...])")
        ls = S.libsumo()
        try:
            ls.start(self.args)
        except Exception:
            _close_libsumo(ls)  # a half-started simulation would refuse the next start
            raise
        self.ls = ls
        _open = weakref.ref(self)
        self._finalizer = weakref.finalize(self, _close_libsumo, ls)
        return self

    def restart(self, args: list[str]) -> SumoSession:
        """Load a new run (``args``, binary first) into this open session (libsumo.load, about 5 ms)."""
        if not self.is_open:
            self.args = list(args)
            return self.start()
        self.args = list(args)
        self.ls.load(self.args[1:])
        return self

    def close(self) -> None:
        """Close SUMO (idempotent)."""
        global _open
        if self.ls is None:
            return
        try:
            if self._finalizer is not None:
                self._finalizer()  # closes libsumo once, and never again at garbage collection
        finally:
            self.ls, self._finalizer = None, None
            if _open is not None and _open() in (self, None):
                _open = None

    def __enter__(self) -> SumoSession:
        """Start the session (unless :meth:`start` already did) and close it when the block ends."""
        return self if self.is_open else self.start()

    def __exit__(self, *exc) -> None:
        self.close()

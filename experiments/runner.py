"""Running a study's tasks: a local process pool by default, a Ray cluster when asked.

Tasks run in dependency order; a task whose result carries its key (see
:mod:`experiments.tasks`) is skipped, so a rerun resumes and a rerun with other parameters
redoes what they change. One SUMO per process: the pool's workers are separate processes
(spawned, not forked).

Interruption: Ctrl-C (SIGINT) or SIGTERM in the main process cancels the tasks not started and
terminates the workers at once (each removes its temporary folders on the way out); a worker
whose parent dies, even by SIGKILL, exits within a second.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import threading
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool

from .tasks import Task, run_task, task_keys

#: seconds a terminated worker has to clean up before it is killed
TERMINATE_GRACE_S = 3.0


def _ready(task: Task, finished: set[str], todo_outs: set[str]) -> bool:
    """Every dependency is finished in this run, or was already done before it."""
    return all(d in finished or (d not in todo_outs and os.path.exists(d)) for d in task.deps)


def run_tasks(tasks: list[Task], *, workers: int | None = None, ray_address: str | None = None,
              progress: bool = True, desc: str = "tasks", keep_going: bool = False) -> list[dict]:
    """Run ``tasks``; returns their summaries in the order given (``skipped``: the result was reused).

    With ``keep_going``, a task that raises is recorded (its summary has ``error``) and the tasks
    that need its result are skipped with an ``error`` naming it; otherwise the first failure raises."""
    if workers is not None and workers < 1:
        raise ValueError(f"workers: expected an integer >= 1, got {workers}")
    tasks = task_keys(tasks)
    todo = [t for t in tasks if not t.done]
    pending = {x.out for x in todo}
    results = {t.out: {"out": t.out, "skipped": True, "key": t.key} for t in tasks if t.out not in pending}
    bar = None
    if progress and todo:
        from tqdm import tqdm

        bar = tqdm(total=len(todo), desc=desc, unit="task")
    try:
        if ray_address:
            _run_ray(todo, ray_address, results, bar)
        else:
            _run_pool(todo, workers or min(2, os.cpu_count() or 1), results, bar, keep_going)
    finally:
        if bar is not None:
            bar.close()
    return [results[t.out] for t in tasks]


def _sigterm_as_exit(signum, frame):  # noqa: ARG001 - signal handler signature
    raise SystemExit(128 + signum)


def _watch_parent(parent: int) -> None:
    while True:
        time.sleep(0.5)
        if os.getppid() != parent:  # re-parented: the parent died (even by SIGKILL)
            os._exit(1)


def _worker_init(parent: int) -> None:
    """In each worker: Ctrl-C is the parent's to handle; SIGTERM unwinds (``finally`` blocks remove
    temporary folders); the worker exits when its parent dies."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _sigterm_as_exit)
    try:  # Linux: the kernel sends SIGTERM when the parent dies
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()


def _stop_pool(pool: ProcessPoolExecutor) -> None:
    """Cancel what has not started, SIGTERM the workers, SIGKILL those still alive after the grace."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    for p in procs:
        if p.is_alive():
            p.terminate()
    deadline = time.monotonic() + TERMINATE_GRACE_S
    for p in procs:
        p.join(max(0.0, deadline - time.monotonic()))
        if p.is_alive():
            p.kill()
    pool.shutdown(wait=False, cancel_futures=True)


def _remove_partial_files(tasks) -> None:
    """Remove the temporary files stopped tasks may have left beside their results: the atomic
    writers' ``.{name}.XXXXXXXX{suffix}`` (a worker killed, or stopped between creating its
    temporary file and the ``try`` that removes it). Run in the parent, after the workers are gone."""
    import glob
    from pathlib import Path

    for t in tasks:
        out = Path(t.out)
        if out.parent.is_dir():
            for f in out.parent.glob(f".{glob.escape(out.name)}.*"):
                if f.is_file() and not f.is_symlink():
                    f.unlink(missing_ok=True)


def _failed_dep(task: Task, results: dict) -> str | None:
    for d in task.deps:
        if "error" in results.get(d, {}):
            return d
    return None


def _names_plugin(task: Task) -> bool:
    """Whether a task runs a plugin's code (its arguments name a model outside tasnsc)."""
    from .tasks import plugin_digests

    return bool(plugin_digests(task.args))


def _worker_died(task: Task, e: BaseException) -> Exception:
    """The error for a worker process that ended while running ``task`` (a crash, a signal, or a
    plugin's ``os._exit`` outside the guard): named after the plugin when the task runs one."""
    from tasnsc.evaluation.gate import PluginError

    from .tasks import plugin_digests

    plugins = ", ".join(plugin_digests(task.args))
    if plugins:
        return PluginError(f"plugin {plugins}: the worker process running task {task.out} ended abruptly "
                           f"({type(e).__name__}); expected the plugin's calls to return (a crash, a signal or an exit "
                           "in the plugin's code ends its process)")
    return RuntimeError(f"task {task.out}: its worker process ended abruptly ({type(e).__name__}: {e})")


def _attempt(fn, task: Task, results: dict, keep_going: bool) -> None:
    """Run ``fn`` (a task, or its future's result) and record its summary. With ``keep_going`` an
    error is recorded instead of raised, except an invalid prediction (the gate's
    :class:`~tasnsc.evaluation.gate.PredictionError`) and a dead worker, which stop the study."""
    from tasnsc.evaluation.gate import PredictionError

    try:
        results[task.out] = fn()
    except BrokenProcessPool as e:
        raise _worker_died(task, e) from None
    except PredictionError:
        raise
    except Exception as e:  # noqa: BLE001 - recorded per task when keep_going
        if not keep_going:
            raise
        results[task.out] = {"out": task.out, "skipped": False, "error": f"{type(e).__name__}: {e}"}


def _run_pool(todo: list[Task], workers: int, results: dict, bar, keep_going: bool = False) -> None:
    """Run ``todo`` in dependency order: in this process with one worker, unless a task runs a
    plugin (then always in worker processes, so that its crash or exit is a named error)."""
    if workers <= 1 and not any(_names_plugin(t) for t in todo):
        for t in _order(todo):
            dep = _failed_dep(t, results)
            if dep is not None:
                results[t.out] = {"out": t.out, "skipped": True, "error": f"needs {dep}, which failed"}
            else:
                _attempt(lambda t=t: run_task(t.to_dict()), t, results, keep_going)
            bar and bar.update(1)
        return
    finished: set[str] = set()
    todo_outs = {t.out for t in todo}
    pending = list(todo)
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"),
                               initializer=_worker_init, initargs=(os.getpid(),))
    old_term = signal.getsignal(signal.SIGTERM)
    main_thread = threading.current_thread() is threading.main_thread()
    if main_thread:
        signal.signal(signal.SIGTERM, _sigterm_as_exit)
    running: dict = {}
    try:
        while pending or running:
            for t in [t for t in pending if _ready(t, finished, todo_outs)]:
                pending.remove(t)
                dep = _failed_dep(t, results)
                if dep is not None:
                    results[t.out] = {"out": t.out, "skipped": True, "error": f"needs {dep}, which failed"}
                    finished.add(t.out)
                    bar and bar.update(1)
                    continue
                running[pool.submit(run_task, t.to_dict())] = t
            if not running and pending and all(_ready(t, finished, todo_outs) for t in pending):
                continue
            if not running and not pending:
                break
            if not running:
                missing = sorted({d for t in pending for d in t.deps if not os.path.exists(d)})
                raise RuntimeError(f"tasks wait for results nothing produces: {missing[:3]}")
            done, _ = wait(list(running), return_when=FIRST_COMPLETED)
            for fut in done:
                t = running.pop(fut)
                _attempt(fut.result, t, results, keep_going)
                finished.add(t.out)
                bar and bar.update(1)
    except BaseException:
        _stop_pool(pool)
        _remove_partial_files(running.values())
        raise
    else:
        pool.shutdown(wait=True)
    finally:
        if main_thread:
            signal.signal(signal.SIGTERM, old_term)


def _order(todo: list[Task]) -> list[Task]:
    out, finished, pending = [], set(), list(todo)
    todo_outs = {t.out for t in todo}
    while pending:
        ready = [t for t in pending if _ready(t, finished, todo_outs)]
        if not ready:
            raise RuntimeError("tasks have unmet or circular dependencies")
        for t in ready:
            out.append(t)
            finished.add(t.out)
            pending.remove(t)
    return out


def _run_ray(todo: list[Task], address: str, results: dict, bar) -> None:
    try:
        import ray
    except ImportError:
        raise RuntimeError("--ray needs the optional Ray extra: pip install 'tasnsc[ray]'") from None
    if not ray.is_initialized():
        ray.init(address=None if address == "local" else address, ignore_reinit_error=True,
                 log_to_driver=False, include_dashboard=False)
    remote = ray.remote(run_task)
    finished: set[str] = set()
    todo_outs = {t.out for t in todo}
    pending = list(todo)
    running = {}
    try:
        while pending or running:
            for t in [t for t in pending if _ready(t, finished, todo_outs)]:
                running[remote.remote(t.to_dict())] = t
                pending.remove(t)
            if not running:
                raise RuntimeError("tasks have unmet or circular dependencies")
            done, _ = ray.wait(list(running), num_returns=1)
            for ref in done:
                t = running.pop(ref)
                results[t.out] = ray.get(ref)
                finished.add(t.out)
                bar and bar.update(1)
    except BaseException:
        for ref in running:
            ray.cancel(ref, force=True)
        raise

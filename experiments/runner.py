"""Running a study's tasks: a local process pool by default, a Ray cluster when asked.

Tasks run in dependency order; a task whose result exists is skipped, so a rerun resumes.
One SUMO per process: the pool's workers are separate processes (spawned, not forked).
"""

from __future__ import annotations

import multiprocessing as mp
import os
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

from .tasks import Task, run_task


def _ready(task: Task, finished: set[str]) -> bool:
    return all(d in finished or os.path.exists(d) for d in task.deps)


def run_tasks(tasks: list[Task], *, workers: int | None = None, ray_address: str | None = None,
              progress: bool = True, desc: str = "tasks") -> list[dict]:
    """Run ``tasks``; returns their summaries in the order given."""
    todo = [t for t in tasks if not t.done]
    results = {t.out: {"out": t.out, "skipped": True} for t in tasks if t.done}
    bar = None
    if progress and todo:
        from tqdm import tqdm

        bar = tqdm(total=len(todo), desc=desc, unit="task")
    try:
        if ray_address:
            _run_ray(todo, ray_address, results, bar)
        else:
            _run_pool(todo, workers or min(2, os.cpu_count() or 1), results, bar)
    finally:
        if bar is not None:
            bar.close()
    return [results[t.out] for t in tasks]


def _run_pool(todo: list[Task], workers: int, results: dict, bar) -> None:
    if workers <= 1:
        for t in _order(todo):
            results[t.out] = run_task(t.to_dict())
            bar and bar.update(1)
        return
    finished: set[str] = set()
    pending = list(todo)
    with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as pool:
        running = {}
        while pending or running:
            for t in [t for t in pending if _ready(t, finished)]:
                running[pool.submit(run_task, t.to_dict())] = t
                pending.remove(t)
            if not running:
                missing = sorted({d for t in pending for d in t.deps if not os.path.exists(d)})
                raise RuntimeError(f"tasks wait for results nothing produces: {missing[:3]}")
            done, _ = wait(list(running), return_when=FIRST_COMPLETED)
            for fut in done:
                t = running.pop(fut)
                results[t.out] = fut.result()
                finished.add(t.out)
                bar and bar.update(1)


def _order(todo: list[Task]) -> list[Task]:
    out, finished, pending = [], set(), list(todo)
    while pending:
        ready = [t for t in pending if _ready(t, finished)]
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
    pending = list(todo)
    running = {}
    while pending or running:
        for t in [t for t in pending if _ready(t, finished)]:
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

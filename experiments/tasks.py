"""Independent tasks of a study: simulate, train, calibrate, evaluate.

Each task is a plain function of a JSON-able dict and writes its result atomically to the path
the dict names. A task has a *key*: a hash of everything that determines its result (its kind
and arguments, the keys or contents of what it reads, the versions of the libraries that
compute it, a digest of the project's own source files that do, so an edited checkout does
not reuse results of the code before the edit, and the source hash and version of any plugin it
names). The key is stored with the result
(``task_key`` in an evaluation's JSON and in a scene's ``scene.json``; a ``.task.json`` file
beside a model file) with the fingerprints of the inputs it read (and of a model file as
written), and a task is skipped only when the stored key equals its own, the inputs on disk are
those it read and its model file is intact (:func:`is_current`), so a rerun
with other parameters redoes what they change and an interrupted study resumes where it
stopped. The same functions run on the local process pool and on Ray.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import dataclass, field
from functools import cache, lru_cache
from pathlib import Path

from .io import write_json_atomic

#: bump when a task's code changes what it writes, so old results are redone
TASK_FORMAT = 1
_CODE_PACKAGES = ("tasnsc", "numpy", "scipy", "scikit-learn", "pandas", "eclipse-sumo", "libsumo")
#: the project's packages whose source a task's result depends on, by task kind
_SOURCE_PACKAGES = {"simulate": ("tasnsc", "sim", "scenarios")}
_SOURCE_DEFAULT = ("tasnsc", "experiments")


@dataclass(frozen=True)
class Task:
    """One unit of a study, as data: what it computes (``kind``, one of :data:`RUNNERS`), its
    parameters (``args``, JSON-able: model name, model parameters, seeds, split), the results of
    other tasks or input files it reads (``deps``), where it writes (``out``) and its digest (``key``)."""

    kind: str  # "simulate" | "train" | "calibrate" | "evaluate"
    out: str  # the result this task writes (a folder or a file)
    args: dict = field(default_factory=dict)
    deps: tuple = ()  # outputs of other tasks this one reads
    key: str | None = None  # see task_keys(); None: computed from kind and args alone

    @property
    def done(self) -> bool:
        """The result exists, intact, written by a task with this task's key from inputs with the
        contents they have now (:func:`is_current`)."""
        return is_current(self.out, self.key or own_key(self), self.deps)

    def to_dict(self) -> dict:
        return {"kind": self.kind, "out": self.out, "args": self.args, "deps": list(self.deps),
                "key": self.key or own_key(self)}


@lru_cache(maxsize=1)
def _code_versions() -> tuple:
    import importlib.metadata as md

    out = {"task_format": TASK_FORMAT}
    for pkg in _CODE_PACKAGES:
        try:
            out[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            out[pkg] = None
    return tuple(out.items())


def code_versions() -> dict:
    """Versions of the code and libraries that compute a task's result (part of its key)."""
    return dict(_code_versions())


@cache
def source_digest(packages: tuple) -> str:
    """Hash of the ``.py`` and ``.toml`` files of the project ``packages`` as imported (an editable
    checkout or an installed copy): part of a task's key, so that editing the code without a
    version bump redoes the results it computes instead of serving them stale."""
    import importlib.util

    h = hashlib.sha256()
    for pkg in packages:
        spec = importlib.util.find_spec(pkg)
        roots = list(spec.submodule_search_locations or []) if spec else []
        for root in map(Path, roots):
            for f in sorted(f for f in root.rglob("*") if f.suffix in (".py", ".toml") and f.is_file()):
                h.update(f"{pkg}/{f.relative_to(root).as_posix()}".encode())
                h.update(f.read_bytes())
    return h.hexdigest()[:32]


def _hash(obj) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()[:32]


@lru_cache(maxsize=1)
def _distributions() -> dict:
    """Top-level module -> installing distributions (scanned once per process: it reads every
    installed package's metadata)."""
    import importlib.metadata as md

    return dict(md.packages_distributions())


def _module_digest(spec: str) -> dict:
    """What a plugin's results depend on beyond tasnsc: the source of the module that defines it
    (hashed) and the version of the distribution that installs it, if any. Found without
    importing the module itself (only its parent packages, as ``importlib.util.find_spec`` does)."""
    import importlib.metadata as md
    import importlib.util
    import os
    import sys

    from experiments.plugins import _entry_points, module_spec

    eps = _entry_points() if ":" not in spec else {}  # an entry point's name has no colon
    target = module_spec(eps[spec].value if spec in eps else spec)  # a plugin file: its module name
    mod = target.partition(":")[0]
    if os.getcwd() not in sys.path and "" not in sys.path:  # as resolve_class imports it
        sys.path.insert(0, os.getcwd())
    try:
        found = importlib.util.find_spec(mod)
    except (ImportError, ValueError):
        found = None
    origin = Path(found.origin) if found is not None and found.origin and Path(found.origin).is_file() else None
    try:
        dists = _distributions().get(mod.split(".")[0], [])
        version = md.version(dists[0]) if dists else None
    except Exception:  # noqa: BLE001 - metadata is best effort; the source hash still keys it
        version = None
    files = [origin] if origin else []
    if version is None:  # a local plugin (not an installed distribution): all of its package's source
        files = sorted(set(files) | set(_package_sources(mod.split(".")[0])))
    return {"target": target, "source": _source_hash(files) if files else None, "version": version}


def _source_hash(files: list[Path]) -> str:
    """Hash of source files' names and contents (not their folder: a moved checkout keys the same)."""
    h = hashlib.sha256()
    for f in files:
        h.update(f.name.encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:32]


def _package_sources(top: str) -> list[Path]:
    """The ``.py`` files of the local package ``top`` (none for a single module: its own file is
    hashed), so that editing a helper module of a plugin's package redoes its tasks too."""
    import importlib.util

    try:
        found = importlib.util.find_spec(top)
    except (ImportError, ValueError):
        return []
    roots = list(found.submodule_search_locations or []) if found else []
    return [f for root in map(Path, roots) for f in root.rglob("*.py") if f.is_file()]


def plugin_digests(args: dict) -> dict:
    """:func:`_module_digest` of each plugin a task's arguments name (``model``, and ``train.model``
    of an evaluation that trains its model): an edited plugin redoes its tasks."""
    from experiments.plugins import is_builtin

    names = {args.get("model"), (args.get("train") or {}).get("model")}
    return {n: _module_digest(n) for n in sorted(x for x in names if isinstance(x, str) and not is_builtin(x))}


def own_key(task: Task, dep_keys: list | None = None) -> str:
    """The digest of everything that determines a task's result: its kind and arguments, its
    inputs' keys (``dep_keys``), the library versions, the project's source and any plugin's source."""
    source = source_digest(_SOURCE_PACKAGES.get(task.kind, _SOURCE_DEFAULT))
    key = {"kind": task.kind, "args": task.args, "deps": dep_keys or [], "code": code_versions(), "source": source}
    plugins = plugin_digests(task.args)
    if plugins:
        key["plugins"] = plugins
    return _hash(key)


_FINGERPRINTS: dict = {}


def fingerprint(path) -> str:
    """Hash of a file's or folder's contents (inputs, and model files as written). Cached in the
    process by each file's size and modification time, so a study hashes each input once."""
    p = Path(path)
    if not p.exists():
        return "missing"
    files = [p] if p.is_file() else sorted(f for f in p.rglob("*") if f.is_file())
    try:
        stats = [(str(f), f.stat()) for f in files]
        stamp = (str(p), tuple((n, st.st_size, st.st_mtime_ns, st.st_ino) for n, st in stats))
    except OSError:
        return "missing"
    if stamp not in _FINGERPRINTS:
        _FINGERPRINTS[stamp] = _hash_files(p, files)
    return _FINGERPRINTS[stamp]


def _hash_files(p: Path, files: list[Path]) -> str:
    """Hash of the names (relative to ``p``) and contents of ``files``."""
    h = hashlib.sha256()
    for f in files:
        h.update(str(f.relative_to(p) if f != p else f.name).encode())
        with open(f, "rb") as fh:
            for chunk in iter(lambda: fh.read(1 << 20), b""):
                h.update(chunk)
    return h.hexdigest()[:32]


def task_keys(tasks: list[Task]) -> list[Task]:
    """The tasks with their keys: a task's key covers the keys of the tasks whose results it
    reads, and the contents of inputs no task produces, so a redone dependency redoes it too."""
    by_out = {t.out: t for t in tasks}
    keys: dict[str, str] = {}

    def key(t: Task, stack=()) -> str:
        if t.out in keys:
            return keys[t.out]
        if t.out in stack:
            raise RuntimeError(f"tasks have circular dependencies through {t.out}")
        deps = [key(by_out[d], stack + (t.out,)) if d in by_out else fingerprint(d) for d in t.deps]
        keys[t.out] = own_key(t, deps)
        return keys[t.out]

    return [Task(t.kind, t.out, t.args, t.deps, key(t)) for t in tasks]


def _record_path(out: Path) -> Path:
    return out.with_name(out.name + ".task.json")


def stored_record(out) -> dict | None:
    """What is stored with a result: ``task_key``, ``task_inputs`` (fingerprints of the inputs it
    was computed from) and, for a model file, ``output`` (the file's fingerprint as written);
    None without a result or a readable record."""
    out = Path(out)
    try:
        if out.is_dir():
            rec = json.loads((out / "scene.json").read_text())
        elif out.suffix == ".json" and out.is_file():
            rec = json.loads(out.read_text())
        elif out.is_file():
            rec = json.loads(_record_path(out).read_text())
        else:
            return None
    except (OSError, ValueError, AttributeError):
        return None
    return rec if isinstance(rec, dict) else None


def stored_key(out) -> str | None:
    """The key stored with a result, or None (no result, or one written without a key)."""
    rec = stored_record(out)
    return rec.get("task_key") if rec else None


def input_fingerprints(deps) -> dict:
    """The fingerprint of each input a task reads, recorded with its result."""
    return {str(d): fingerprint(d) for d in deps}


def is_current(out, key: str, deps=()) -> bool:
    """Whether the result at ``out`` can be reused: written with ``key``, intact (a model file
    hashes as it was written: a truncated or replaced one is redone) and computed from inputs
    whose contents are those on disk now (replaced tracks, a retrained model: redone)."""
    rec = stored_record(out)
    if rec is None or rec.get("task_key") != key:
        return False
    if "output" in rec and rec["output"] != fingerprint(out):
        return False
    if not Path(out).is_dir() and Path(out).suffix != ".json" and "output" not in rec:
        return False  # a model file without its fingerprint (an older tasnsc): not trusted
    inputs = rec.get("task_inputs")
    if deps and not isinstance(inputs, dict):
        return False
    return all(inputs.get(str(d)) == fingerprint(d) for d in deps) if deps else True


def _scene_part(a: dict, scene_dir, which: str):
    """The ``which`` part (``a["split"]`` if given) of a scene folder, as a task's split arguments
    say: ``test_frac``, ``split_seed``, ``folds``/``fold``, ``min_test``, ``bad_tracks``."""
    from experiments.models import MIN_TEST_TRACKS, split_scene
    from tasnsc import load_scene

    return split_scene(load_scene(scene_dir, bad_tracks=a.get("bad_tracks", "refuse")), a.get("split", which),
                       a.get("test_frac", 0.15), a.get("split_seed", 0), folds=a.get("folds"), fold=a.get("fold"),
                       min_test=a.get("min_test", MIN_TEST_TRACKS))


def _fit(a: dict):
    """A model ``a["model"]`` with ``a["seed"]`` and ``a["params"]``, fitted on the (train) parts of
    ``a["scenes"]``: what a train task saves and an evaluation of an unsaved plugin uses."""
    from experiments.models import fit_model, make_model

    model = make_model(a["model"], a.get("seed", 0), a.get("params") or None)
    return fit_model(model, [_scene_part(a, d, "train")[0] for d in a["scenes"]])[0]


def _simulate(task: dict, key: str) -> None:
    from scenarios.spec import ScenarioSpec
    from sim.simulate import simulate

    simulate(ScenarioSpec.from_dict(task["args"]["spec"]), Path(task["out"]), progress=False,
             meta={"task_key": key, "task_inputs": task.get("inputs", {})})


def _write_model_record(out: Path, key: str, task: dict) -> None:
    """The record beside a model file: its key, the inputs' fingerprints, and its own fingerprint."""
    write_json_atomic(_record_path(out), {"task_key": key, "task": task, "task_inputs": task.get("inputs", {}),
                                          "output": fingerprint(out)})


def _train(task: dict, key: str) -> None:
    out = Path(task["out"])
    _record_path(out).unlink(missing_ok=True)  # the record of an older model is void from now
    _fit(task["args"]).save(out)
    _write_model_record(out, key, task)


def _calibrate(task: dict, key: str) -> None:
    from tasnsc.predictors.calibration import calibrate_cv_weight
    from tasnsc.predictors.persist import read_model

    out, a = Path(task["out"]), task["args"]
    _record_path(out).unlink(missing_ok=True)
    model = read_model(a["model_file"])
    calibrate_cv_weight(model, [_scene_part(a, a["scene"], "train")[0]], seed=a.get("seed", 0))
    model.save(out)
    _write_model_record(out, key, task)


def _evaluate(task: dict, key: str) -> None:
    """Evaluate ``model_file``; or ``model`` (with ``seed``, ``params``) fitted here on ``train``
    (a train task's arguments: a plugin that cannot be saved, not cached); or ``model`` untrained
    when there is no ``train`` (a model that learns nothing)."""
    from experiments.models import make_model
    from experiments.plugins import describe, read_model_file
    from tasnsc import ProtocolConfig
    from tasnsc.evaluation.evaluate import evaluate
    from tasnsc.evaluation.protocol import DECISION_TAUS_S

    from .results import mark_empty

    a = task["args"]
    if a.get("model_file"):
        model = read_model_file(a["model_file"], a.get("model"))
    elif a.get("model") and a.get("train"):
        model = _fit({"model": a["model"], "seed": a.get("seed", 0), "params": a.get("params"), **a["train"]})
    elif a.get("model"):
        model = make_model(a["model"], a.get("seed", 0), a.get("params") or None)
    else:
        raise ValueError(f"evaluate task {task['out']}: expected a model_file or a model name, got neither")
    scene, split = _scene_part(a, a["scene"], "test")
    metrics = evaluate(model, scene, ProtocolConfig(**a.get("protocol", {})), seed=a.get("split_seed", 0),
                       keep_samples=True, taus=a.get("taus", DECISION_TAUS_S), windows=a.get("windows", True))
    metrics = mark_empty(metrics)
    metrics["model_info"] = {**describe(model),
                             "trained_in_process": bool(a.get("train") and not a.get("model_file"))}
    metrics["task"] = task
    metrics["task_key"] = key
    metrics["task_inputs"] = task.get("inputs", {})
    metrics["split"] = {"used": split["used"], "n_test_tracks": len(split["test"]),
                        "n_tracks": int(scene.tracks["track_id"].nunique())}
    if a.get("folds"):
        metrics["split"].update({"folds": a["folds"], "fold": a["fold"]})
    write_json_atomic(Path(task["out"]), metrics)


#: what runs each kind of task: a function of the task's dict and its key, writing ``task["out"]``
RUNNERS = {"simulate": _simulate, "train": _train, "calibrate": _calibrate, "evaluate": _evaluate}


def run_task(task: dict) -> dict:
    """Run one task (a ``Task.to_dict()``) of any kind in :data:`RUNNERS`; returns a small summary.
    Skips a task whose result is current (:func:`is_current`); any other result at its path is replaced."""
    out = Path(task["out"])
    key = task.get("key") or own_key(Task(task["kind"], task["out"], task["args"], tuple(task.get("deps", ()))))
    deps = tuple(task.get("deps", ()))
    if is_current(out, key, deps):
        return {"out": str(out), "skipped": True, "key": key}
    runner = RUNNERS.get(task["kind"])
    if runner is None:
        raise ValueError(f"task kind: expected one of {', '.join(RUNNERS)}, got {task['kind']!r}")
    t0 = time.perf_counter()
    runner({**task, "inputs": input_fingerprints(deps)}, key)
    return {"out": str(out), "skipped": False, "seconds": time.perf_counter() - t0, "key": key}

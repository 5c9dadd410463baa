"""The skeleton every study shares: its tasks built from model properties, run, and recorded.

A study (``reproduce``, ``sweep``, ``reproduce --real``) is a composition of :class:`Study`
calls: scenes to simulate, a model source per model and training set (:meth:`Study.model`),
evaluations of sources on test scenes (:meth:`Study.evaluate`), calibrated sources
(:meth:`Study.calibrated`); then :meth:`Study.run` and :meth:`Study.write_config`. No model is
special-cased by name; its registry properties decide (:func:`experiments.models.learns`,
:func:`experiments.models.saves`):

- a model that learns nothing is evaluated untrained, once per test scene (train column ``-``);
- a model that saves is trained once per training set by a train task and cached as a model file;
- any other plugin is trained inside each evaluation task that uses it (not cached).

Model parameters (``--param``/``--params``) go to every model the study trains and are part of
its tasks' arguments, so of their keys: a changed parameter redoes what it changes.
"""

from __future__ import annotations

import json
import platform
from pathlib import Path

from tasnsc.evaluation.protocol import DECISION_TAUS_S

from .io import write_json_atomic, write_text_atomic
from .models import learns, make_model, saves
from .runner import run_tasks
from .tasks import Task

#: study models whose transfers are also evaluated calibrated: the constant-velocity weight refitted
#: on the target scene's train split (``tasnsc calibrate``; the test split is never used)
CALIBRATED = ("tasnsc",)
#: a study's ``--quick`` (reproduce, reproduce --real) simulates this share of each preset's duration:
#: at least 100 test decision events per scene at tau = 2 s (measured on seed 0: A 1320 s about 130,
#: B 1800 s about 130; the full presets about 350)
QUICK_FACTOR = 0.4


def quick_spec(spec, factor: float):
    """A :class:`scenarios.spec.ScenarioSpec` with its duration scaled by ``factor`` (at least 120 s)."""
    from dataclasses import replace

    return replace(spec, duration_s=max(120.0, spec.duration_s * factor))


def versions() -> dict:
    """Versions of Python and the libraries a study's results depend on."""
    import importlib.metadata as md

    import tasnsc

    out = {"python": platform.python_version(), "tasnsc": tasnsc.__version__}  # the code's, not an install's record
    for pkg in ("numpy", "scipy", "scikit-learn", "pandas", "pyarrow", "eclipse-sumo", "libsumo",
                "sumolib", "gymnasium", "matplotlib"):
        try:
            out[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            out[pkg] = None
    return out


def timing(t0: float) -> dict:
    """When a run started and ended (UTC, ISO 8601) and its wall time (s), from its start ``t0``
    (:func:`time.time`); for a resumed run, those of the invocation that finished it."""
    import time
    from datetime import UTC, datetime

    now = time.time()

    def iso(t: float) -> str:
        return datetime.fromtimestamp(t, UTC).isoformat(timespec="seconds")

    return {"started_utc": iso(t0), "finished_utc": iso(now), "wall_s": round(now - t0, 3)}


def sumo_version() -> str | None:
    try:
        from sim.sumo import version

        return version()
    except Exception:  # noqa: BLE001 - reported as unknown
        return None


def safe_name(name: str) -> str:
    """A model name usable in file names (plugins are ``module.path:Class``)."""
    return name.replace(":", "-").replace("/", "-")


def ran_spec(scene_dir) -> dict:
    """The scenario a scene folder was simulated from, as its ``scene.json`` records it."""
    return json.loads((Path(scene_dir) / "scene.json").read_text()).get("spec")


def task_summary(ran: list[dict]) -> list[dict]:
    """Each task's result, key and whether this run reused it (``reused``) or computed it."""
    return [{"out": r["out"], "key": r.get("key"), "reused": bool(r.get("skipped"))} for r in ran]


def check_params(models, params: dict | None, seed: int = 0) -> None:
    """Build every model that will be trained with ``params`` once, so that a parameter a model
    does not take fails here, before any simulation or training."""
    if not params:
        return
    for m in models:
        if learns(m):
            try:
                make_model(m, seed, params)
            except (ValueError, TypeError) as e:
                raise ValueError(f"--param/--params {params}: model {m} does not take them ({e}); "
                                 "nothing was run") from None


class Study:
    """The tasks of one study in ``out``: ``models/`` (model files), ``results/`` (evaluations)."""

    def __init__(self, out: Path, models, *, params: dict | None = None, seed: int = 0, taus=DECISION_TAUS_S):
        import time

        self.t0 = time.time()  # the wall time in config.json counts from here
        self.out = Path(out)
        self.models = tuple(models)
        self.params = dict(params or {})
        self.seed = seed
        self.taus = [float(t) for t in taus]  # the decision events' times before the decision (s)
        check_params(self.models, self.params, seed)
        self.tasks: list[Task] = []
        self._outs: set[str] = set()
        self.ran: list[dict] = []

    def _add(self, task: Task) -> str:
        if task.out not in self._outs:  # one task per result (a source shared by several evaluations)
            self._outs.add(task.out)
            self.tasks.append(task)
        return task.out

    def simulate(self, scene_dir: str, spec) -> str:
        """A SUMO scene to record from the scenario ``spec`` (:class:`scenarios.spec.ScenarioSpec`)."""
        return self._add(Task("simulate", str(scene_dir), {"spec": spec.to_dict()}))

    def model(self, m: str, file_name: str, scenes: list[str], *, seed: int | None = None, **split) -> dict:
        """The source of model ``m`` trained on the ``split`` part (``split``, ``split_seed``,
        ``folds``/``fold``, ``min_test``) of ``scenes``: the evaluation arguments that name it.

        ``file_name``: the model file under ``models/`` when ``m`` saves. A model that learns
        nothing is untrained (``scenes`` unused)."""
        seed = self.seed if seed is None else seed
        if not learns(m):
            return {"model": m, "seed": seed}
        train = {"scenes": [str(s) for s in scenes], **split}
        if not saves(m):
            return {"model": m, "seed": seed, "params": self.params, "train": train}
        mfile = str(self.out / "models" / file_name)
        self._add(Task("train", mfile, {"model": m, "seed": seed, "params": self.params, **train},
                       tuple(train["scenes"])))
        return {"model_file": mfile, "model": m}  # the name: the class a plugin's file must hold

    def calibrated(self, source: dict, scene: str, file_name: str, **split) -> dict | None:
        """``source`` (a model file) with its constant-velocity weight refitted on the ``split`` part
        of ``scene`` (``tasnsc calibrate``); None when the source is not a model file."""
        if not source.get("model_file"):
            return None
        cal = str(self.out / "models" / file_name)
        self._add(Task("calibrate", cal, {"model_file": source["model_file"], "scene": str(scene), "seed": self.seed,
                                          **split}, (source["model_file"], str(scene))))
        return {"model_file": cal}

    def evaluate(self, source: dict, scene: str, file_name: str, **split) -> str:
        """Evaluate ``source`` on the ``split`` part of ``scene``; the result file under ``results/``."""
        res = str(self.out / "results" / file_name)
        deps = [str(scene)]
        if source.get("model_file"):
            deps.append(source["model_file"])
        deps += [d for d in source.get("train", {}).get("scenes", []) if d not in deps]
        return self._add(Task("evaluate", res, {**source, "scene": str(scene), "taus": self.taus, **split},
                              tuple(deps)))

    @staticmethod
    def cells(m: str, pairs) -> list[tuple[str, str, str]]:
        """``(train, test, train label)`` of the (train scene, test scene) ``pairs`` ``m`` is
        evaluated on: every pair for a model that learns; one per test scene, label ``-``, otherwise
        (its train scene is then the test scene, which it does not learn from)."""
        if learns(m):
            return [(a, b, a) for a, b in pairs]
        tests = dict.fromkeys(b for _, b in pairs)
        return [(b, b, "-") for b in tests]

    def run(self, *, desc: str, workers: int | None = None, ray_address: str | None = None,
            progress: bool = True, keep_going: bool = False) -> list[dict]:
        """Run the tasks (:func:`experiments.runner.run_tasks`); finished ones are reused."""
        self.ran = run_tasks(self.tasks, workers=workers, ray_address=ray_address, progress=progress, desc=desc,
                             keep_going=keep_going)
        return self.ran

    def write_config(self, command: str, **fields) -> None:
        """``config.json``: the command, its ``fields``, the models and their parameters, each task's
        key and reuse, the versions of the code and the wall time (:func:`timing`)."""
        write_json_atomic(self.out / "config.json", {
            "command": command, **fields, "models": list(self.models), "params": self.params, "taus": self.taus,
            "tasks": task_summary(self.ran), "versions": versions(), "sumo": sumo_version(),
            **timing(self.t0)})


def write_learnability(out: Path, scenes: dict[str, str]) -> None:
    """``learnability.json`` and ``learnability.md`` beside the table: how hard each scene is."""
    from tasnsc import load_scene

    from .learnability import learnability, learnability_markdown

    res = {k: learnability(load_scene(v)) for k, v in scenes.items()}
    write_json_atomic(out / "learnability.json", res)
    write_text_atomic(out / "learnability.md", learnability_markdown(res))

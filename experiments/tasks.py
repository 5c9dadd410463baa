"""Independent tasks of a study: simulate, train, evaluate.

Each task is a plain function of a JSON-able dict, writes its result atomically to the path
the dict names, and is skipped when that result already exists, so an interrupted study
resumes where it stopped. The same functions run on the local process pool and on Ray.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

from .io import write_json_atomic


@dataclass(frozen=True)
class Task:
    kind: str  # "simulate" | "train" | "evaluate"
    out: str  # the result this task writes (a folder or a file)
    args: dict = field(default_factory=dict)
    deps: tuple = ()  # outputs of other tasks this one reads

    @property
    def done(self) -> bool:
        return Path(self.out).exists()

    def to_dict(self) -> dict:
        return {"kind": self.kind, "out": self.out, "args": self.args, "deps": list(self.deps)}


def run_task(task: dict) -> dict:
    """Run one task (a ``Task.to_dict()``); returns a small summary. Skips finished tasks."""
    out = Path(task["out"])
    if out.exists():
        return {"out": str(out), "skipped": True}
    t0 = time.perf_counter()
    kind, a = task["kind"], task["args"]
    if kind == "simulate":
        from scenarios.spec import ScenarioSpec
        from sim.simulate import simulate

        simulate(ScenarioSpec.from_dict(a["spec"]), out, progress=False)
    elif kind == "train":
        from experiments.models import MIN_TEST_TRACKS, fit_model, make_model, split_scene
        from tasnsc import load_scene

        scenes = [split_scene(load_scene(d), a.get("split", "train"), a.get("test_frac", 0.15), a.get("split_seed", 0),
                              folds=a.get("folds"), fold=a.get("fold"), min_test=a.get("min_test", MIN_TEST_TRACKS))[0]
                  for d in a["scenes"]]
        fit_model(make_model(a["model"], a.get("seed", 0)), scenes)[0].save(out)
    elif kind == "evaluate":
        from experiments.models import MIN_TEST_TRACKS, make_model, split_scene
        from tasnsc import ProtocolConfig, load_model, load_scene
        from tasnsc.evaluate import evaluate

        model = load_model(a["model_file"]) if a.get("model_file") else make_model("cv")
        scene, split = split_scene(load_scene(a["scene"]), a.get("split", "test"), a.get("test_frac", 0.15),
                                   a.get("split_seed", 0), folds=a.get("folds"), fold=a.get("fold"),
                                   min_test=a.get("min_test", MIN_TEST_TRACKS))
        metrics = evaluate(model, scene, ProtocolConfig(**a.get("protocol", {})), seed=a.get("split_seed", 0),
                           keep_samples=True)
        metrics["task"] = task
        metrics["split"] = {"used": split["used"], "n_test_tracks": len(split["test"]),
                            "n_tracks": int(scene.tracks["track_id"].nunique())}
        if a.get("folds"):
            metrics["split"].update({"folds": a["folds"], "fold": a["fold"]})
        write_json_atomic(out, metrics)
    else:
        raise ValueError(f"task kind: expected simulate, train or evaluate, got {kind!r}")
    return {"out": str(out), "skipped": False, "seconds": time.perf_counter() - t0}

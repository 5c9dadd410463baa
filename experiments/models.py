"""Model names of the command line and studies, and seeded track splits of scenes."""

from __future__ import annotations

#: study models: TASNSC (with coverage fallback), with signal context, as published (no fallback,
#: GP-flow paths at the pattern's pace), the ASNSC baseline, the curbside nearest-neighbour peer, constant velocity
MODELS = ("tasnsc", "tasnsc-signal", "tasnsc-paper", "asnsc", "knn", "cv")
TUNABLE_MODELS = tuple(m for m in MODELS if m != "cv")


def make_model(name: str, seed: int = 0, params: dict | None = None):
    """A fresh model by study name, plugin path (``module:Class``) or entry point name, with
    ``params`` (``--model-param name=value``) set on it."""
    from tasnsc import ASNSC, TASNSC, ConstantVelocity, CurbsideKNN

    makers = {"tasnsc": lambda: TASNSC(seed=seed),
              "tasnsc-signal": lambda: TASNSC(use_signal=True, seed=seed),
              "tasnsc-paper": lambda: TASNSC(coverage=False, keep_speed=False, path_mode="flow", seed=seed),
              "asnsc": lambda: ASNSC(seed=seed),
              "knn": lambda: CurbsideKNN(seed=seed),
              "cv": lambda: ConstantVelocity()}
    if name not in makers:
        from experiments.plugins import make_plugin

        return make_plugin(name, seed, params)  # module.path:ClassName or an entry point
    model = makers[name]()
    return model.set_params(**params) if params else model


def split_scene(scene, which: str, test_frac: float, seed: int):
    """The ``train``, ``test`` or ``all`` tracks of a scene, with the split's track ids."""
    from tasnsc import split_tracks

    train, test = split_tracks(scene.tracks["track_id"].unique(), test_frac, seed)
    if which == "all":
        return scene, {"train": train, "test": test, "used": "all"}
    ids = train if which == "train" else test
    return scene.subset(ids), {"train": train, "test": test, "used": which}

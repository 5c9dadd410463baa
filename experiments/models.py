"""Model names of the command line and studies, and seeded track splits of scenes."""

from __future__ import annotations

from tasnsc.predictors import registry

#: the built-in study models, from the one registry (:mod:`tasnsc.predictors.registry`)
MODELS = registry.names()
#: the models with parameters to tune: those that learn
TUNABLE_MODELS = tuple(m for m, e in registry.entries().items() if e.learns)


def make_model(name: str, seed: int = 0, params: dict | None = None):
    """A fresh model by study name, plugin path (``module:Class``) or entry point name, with
    ``params`` (``--model-param name=value``) set on it; their values are checked against
    :data:`experiments.modelparams.PARAM_BOUNDS` and the model's path length (ValueError naming them)."""
    if name not in MODELS:
        from experiments.plugins import make_plugin

        model = make_plugin(name, seed, params)  # module.path:ClassName or an entry point
    else:
        model = registry.get(name).make(seed, params)
    if params:
        from experiments.modelparams import check_model_params

        takes = model.get_params() if hasattr(model, "get_params") else {}
        check_model_params(params, takes, where=f"--param (model {name})")
    return model


def model_label(name: str) -> tuple[str, str]:
    """Table label and signal-context flag ("Y"/"N") of a study model (plugins: their class name)."""
    if name in MODELS:
        e = registry.get(name)
        return e.label, "Y" if e.signal else "N"
    return name.rpartition(":")[2] or name, "N"


def learns(name: str) -> bool:
    """Whether a study model learns from training scenes (a built-in's registry entry says; a plugin
    is taken to learn unless its class's scikit-learn tags say ``requires_fit=False``)."""
    if name in MODELS:
        return registry.get(name).learns
    from experiments.plugins import resolve_class

    cls = resolve_class(name)
    try:
        return bool(cls().__sklearn_tags__().requires_fit)
    except Exception:  # noqa: BLE001 - a plugin without defaults or tags: it learns
        return True


def saves(name: str) -> bool:
    """Whether a study model is trained once and cached as a model file (built-ins and
    :class:`tasnsc.Predictor` subclasses); other plugins are trained inside each evaluation."""
    if name in MODELS:
        return True
    from experiments.plugins import resolve_class
    from tasnsc import Predictor

    return issubclass(resolve_class(name), Predictor)


#: the test split has at least this many tracks (at most half the scene's): real sites are small
MIN_TEST_TRACKS = 10


def split_scene(scene, which: str, test_frac: float, seed: int, *, folds: int | None = None,
                fold: int | None = None, min_test: int = MIN_TEST_TRACKS):
    """The ``train``, ``test`` or ``all`` tracks of a scene, with the split's track ids.

    By default a seeded split with ``test_frac`` of the tracks (at least ``min_test``) in test;
    with ``folds`` and ``fold``, fold ``fold`` of a seeded k-fold split by track is the test part."""
    from tasnsc.evaluation.protocol import kfold_tracks, split_tracks

    ids = scene.tracks["track_id"].unique()
    if folds:
        train, test = kfold_tracks(ids, folds, seed)[fold]
    else:
        train, test = split_tracks(ids, test_frac, seed, min_test=min_test)
    info = {"train": train, "test": test, "used": which}
    if folds:
        info.update({"folds": folds, "fold": fold})
    if which == "all":
        return scene, info
    return scene.subset(train if which == "train" else test), info


def training_counts(model, scenes) -> dict | None:
    """Tracks and training trajectories a pattern model would see, and how many of the
    trajectories never move (stationary: no sample faster than 0.2 m/s; they give no motion
    and are skipped by the dictionary). None for models that learn nothing."""
    if not hasattr(model, "training_trajectories"):
        return None
    from tasnsc.learning.asnsc import headings

    trajs = model.training_trajectories(scenes)
    still = sum(1 for q, _ in trajs if len(q) < 2 or not headings(q, model.dt)[1].any())
    return {"scenes": [s.name for s in scenes], "tracks": int(sum(s.tracks["track_id"].nunique() for s in scenes)),
            "trajectories": len(trajs), "stationary_skipped": still, "moving": len(trajs) - still}


def fit_model(model, scenes):
    """``model.fit(scenes)`` with thin data explained: too few moving trajectories, or no motion
    pattern reaching support, end in a ValueError naming the scenes, the counts and the parameter
    to lower. Returns ``(model, counts)`` (counts from :func:`training_counts`)."""
    from tasnsc.learning.gp import NoPatternError

    counts = training_counts(model, scenes)
    if counts is not None and counts["moving"] < 3:
        raise ValueError(f"train on {', '.join(counts['scenes'])}: {counts['tracks']} tracks give "
                         f"{counts['trajectories']} "
                         f"training trajectories, {counts['stationary_skipped']} of them stationary (skipped), "
                         f"{counts['moving']} moving; expected at least 3 moving ones (train on more tracks, "
                         "e.g. --split all)")
    from tasnsc.evaluation.gate import guarded_call

    try:
        guarded_call(model, "fit", model.fit, scenes)
    except NoPatternError:
        raise ValueError(f"train on {', '.join(counts['scenes'])}: no motion pattern reaches support: "
                         f"{counts['moving']} moving training trajectories "
                         f"({counts['stationary_skipped']} stationary skipped) "
                         f"leave no dictionary atom used by 2 or more of them (n_atoms={model.n_atoms}, "
                         f"min_support={model.min_support}); lower n_atoms (e.g. 4), or train on more tracks") from None
    return model, counts


def is_model_file(spec: str) -> bool:
    """Whether ``--model`` names a model file (anything path-like) rather than a model name or plugin.
    A bare name that is also a folder here (``tasnsc`` in the project's own folder) is a name, and a
    plugin named by its file (``path/to/file.py:ClassName``) a plugin."""
    from pathlib import Path

    from experiments.plugins import is_file_spec

    if is_file_spec(spec):
        return False
    p = Path(spec)
    return (p.exists() and not p.is_dir()) or p.suffix == ".npz" or "/" in spec or "\\" in spec


def fit_on_train_split(model, scene_dir, *, test_frac: float = 0.15, split_seed: int = 0,
                       bad_tracks: str = "refuse", min_test: int = MIN_TEST_TRACKS):
    """Fit ``model`` in this process on the train split of ``scene_dir`` (not cached); returns it."""
    from tasnsc import load_scene

    scene = load_scene(scene_dir, bad_tracks=bad_tracks)
    from tasnsc.evaluation.gate import guarded_call

    part = split_scene(scene, "train", test_frac, split_seed, min_test=min_test)[0]
    guarded_call(model, "fit", model.fit, [part])
    return model

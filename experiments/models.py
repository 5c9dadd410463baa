"""Model names of the command line and studies, and seeded track splits of scenes."""

from __future__ import annotations

MODELS = ("tasnsc", "tasnsc-signal", "asnsc", "cv")


def make_model(name: str, seed: int = 0):
    from tasnsc import ASNSC, TASNSC, ConstantVelocity

    if name == "tasnsc":
        return TASNSC(seed=seed)
    if name == "tasnsc-signal":
        return TASNSC(use_signal=True, seed=seed)
    if name == "asnsc":
        return ASNSC(seed=seed)
    if name == "cv":
        return ConstantVelocity()
    raise ValueError(f"--model: unknown model {name!r}; expected one of {', '.join(MODELS)}")


def split_scene(scene, which: str, test_frac: float, seed: int):
    """The ``train``, ``test`` or ``all`` tracks of a scene, with the split's track ids."""
    from tasnsc import split_tracks

    train, test = split_tracks(scene.tracks["track_id"].unique(), test_frac, seed)
    if which == "all":
        return scene, {"train": train, "test": test, "used": "all"}
    ids = train if which == "train" else test
    return scene.subset(ids), {"train": train, "test": test, "used": which}

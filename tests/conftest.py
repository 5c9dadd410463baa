import warnings

import pytest

from tasnsc.data.synthetic import make_intersection

warnings.filterwarnings("ignore", category=UserWarning, module="sklearn")


@pytest.fixture(scope="session")
def scene90():
    return make_intersection(90.0, 160, seed=11)


@pytest.fixture(scope="session")
def scene60():
    return make_intersection(60.0, 120, seed=12)


@pytest.fixture(scope="session")
def fitted_on_scene90(scene90):
    """``get(name)``: the study model ``name`` (default parameters, seed 0) fitted on ``scene90``,
    fitted once per session and shared: read it, do not refit it or set its parameters."""
    from experiments.models import make_model

    cache = {}

    def get(name):
        if name not in cache:
            cache[name] = make_model(name, 0).fit(scene90)
        return cache[name]

    return get


@pytest.fixture(scope="session")
def small(tmp_path_factory):
    """A 30-walker synthetic scene folder (``scene``), a constant-velocity model file and small
    TASNSC / ASNSC ones (``cv.npz``, ``tasnsc.npz``, ``asnsc.npz``), shared: read them, do not
    write into the folder."""
    from experiments.cli import main
    from tasnsc import ASNSC, TASNSC, save_scene

    d = tmp_path_factory.mktemp("small")
    sc = make_intersection(90.0, 30, seed=5)
    save_scene(sc, d / "scene")
    assert main(["train", "--scene", str(d / "scene"), "--model", "cv", "--out", str(d / "cv.npz")]) == 0
    fast = dict(n_atoms=4, max_iter=4, gp_optimise=False, max_points=20)
    TASNSC(seed=0, **fast).fit(sc).save(d / "tasnsc.npz")
    ASNSC(seed=0, **fast).fit(sc).save(d / "asnsc.npz")
    return d

"""The coverage rule: a pattern covers a walker inside its highest-density region (``coverage_mass``)."""

import numpy as np
import pytest

from tasnsc import TASNSC, sliding_windows
from tasnsc.data.synthetic import make_intersection
from tasnsc.learning.scoring import PositionDensity


def test_levels_bound_the_highest_density_region_of_a_gaussian():
    """For a standard 2-D Gaussian the region holding 90% of the mass is the disc of radius
    sqrt(-2 ln 0.1), where the density is 0.1 / (2 pi): log -4.14 per m^2."""
    pos = np.random.default_rng(0).normal(size=(200_000, 2))
    dens = PositionDensity.fit([pos, 2.0 * pos], (-9, -9), (9, 9), bandwidth=0.2, cell=0.1)
    lv = dens.levels(0.9)
    assert lv[0] == pytest.approx(np.log(0.1 / (2 * np.pi)), abs=0.1)
    # the same shape twice as wide: a quarter of the density everywhere, the same region
    assert lv[1] == pytest.approx(lv[0] - np.log(4.0), abs=0.1)
    g = dens.log_density[0].astype(float)
    mass = np.exp(g) * 0.01
    assert mass[g >= lv[0]].sum() == pytest.approx(0.9, abs=0.01)
    assert np.all(dens.levels(1.0) == -np.inf)


@pytest.fixture(scope="module")
def model_and_windows():
    train = make_intersection(90.0, 150, seed=0)
    test = make_intersection(90.0, 60, seed=1)
    w = sliding_windows(test)[:400]
    return TASNSC(seed=0).fit(train), test, w


def test_a_smaller_home_region_falls_back_more(model_and_windows):
    model, test, w = model_and_windows
    share = {}
    for mass in (1.0, 0.9, 0.5):
        model.set_params(coverage_mass=mass)
        preds = model.predict_batch([s.obs for s in w], [test.corner(s.corner_id) for s in w])
        share[mass] = np.mean([p.fallback for p in preds])
    model.set_params(coverage_mass=1.0)
    assert share[1.0] <= share[0.9] <= share[0.5]
    assert share[0.5] > share[1.0] + 0.05


def test_coverage_mass_is_validated():
    with pytest.raises(ValueError, match="coverage_mass"):
        TASNSC(coverage_mass=0.0).fit(make_intersection(90.0, 20, seed=0))

import warnings

import pytest

from tasnsc.synthetic import make_intersection

warnings.filterwarnings("ignore", category=UserWarning, module="sklearn")


@pytest.fixture(scope="session")
def scene90():
    return make_intersection(90.0, 160, seed=11)


@pytest.fixture(scope="session")
def scene60():
    return make_intersection(60.0, 120, seed=12)

"""Predictions stay what they were: every built-in model, fitted on the quick SUMO scenes (cut
short) and on synthetic corners, predicts the golden paths and weights to 1e-12 (see
tests/golden/predictions.py, which also regenerates the file when a change means to move them)."""

import numpy as np
import pytest

from tests.golden.predictions import GOLDEN, compute

pytestmark = pytest.mark.sumo


@pytest.fixture(scope="module")
def computed(tmp_path_factory):
    return compute(tmp_path_factory.mktemp("golden"))


def test_predictions_equal_the_golden_ones(computed):
    with np.load(GOLDEN) as z:
        golden = {k: z[k] for k in z.files}
    assert sorted(computed) == sorted(golden)
    for key, want in golden.items():
        got = computed[key]
        assert got.shape == want.shape, key
        if want.dtype.kind == "f":
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-12, err_msg=key)
        else:
            np.testing.assert_array_equal(got, want, err_msg=key)

"""Predictions stay what they were: every built-in model, fitted on the quick SUMO scenes (cut
short) and on synthetic corners, predicts the golden paths and weights to 1e-12 on the platform
the file was made on, and all but a few predictions to 1e-3 elsewhere (see
tests/golden/predictions.py, which also regenerates the file when a change means to move them)."""

import json

import numpy as np
import pytest

from tests.golden.predictions import GOLDEN, PLATFORM, PORTABLE_SHARE, PORTABLE_TOL, compute, platform

pytestmark = pytest.mark.sumo


@pytest.fixture(scope="module")
def computed(tmp_path_factory):
    return compute(tmp_path_factory.mktemp("golden"))


def _golden() -> dict:
    with np.load(GOLDEN) as z:
        return {k: z[k] for k in z.files}


def _per_prediction(arrays: dict, prefix: str, field: str) -> list[np.ndarray]:
    """``field`` of model/test ``prefix`` split into one block per prediction (by ``n_paths``)."""
    n = arrays[prefix + "n_paths"]
    return np.split(arrays[prefix + field], np.cumsum(n)[:-1])


def agreement(got: dict, want: dict, tol: float = PORTABLE_TOL) -> dict[str, float]:
    """Per model/test: the share of its predictions whose path count, fallback flag, weights and
    projected paths all agree (to ``tol``)."""
    out = {}
    for prefix in sorted({k.rsplit("/", 1)[0] + "/" for k in want if k.endswith("n_paths")}):
        same = np.ones(len(want[prefix + "n_paths"]), bool)
        for field in ("n_paths", "fallback"):
            same &= got[prefix + field] == want[prefix + field]
        for field in ("weights", "paths"):
            g, w = _per_prediction(got, prefix, field), _per_prediction(want, prefix, field)
            same &= np.array([a.shape == b.shape and bool(np.all(np.abs(a - b) <= tol)) for a, b in zip(g, w)])
        out[prefix.rstrip("/")] = float(same.mean())
    return out


def test_predictions_equal_the_golden_ones(computed):
    golden = _golden()
    assert sorted(computed) == sorted(golden)
    recorded = json.loads(PLATFORM.read_text())
    if recorded != platform():  # another CPU or BLAS: the fits' last bits move, the predictions must not
        share = agreement(computed, golden)
        low = {k: v for k, v in share.items() if v < PORTABLE_SHARE}
        assert not low, f"predictions agreeing to {PORTABLE_TOL:g} (platform {platform()} vs {recorded}): {low}"
        return
    for key, want in golden.items():
        got = computed[key]
        assert got.shape == want.shape, key
        if want.dtype.kind == "f":
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-12, err_msg=key)
        else:
            np.testing.assert_array_equal(got, want, err_msg=key)


def test_the_portable_check_catches_a_moved_model():
    """Off the recorded platform the check is looser, not blind: one model's weights moved by 1e-2
    on a fifth of its predictions fail it."""
    golden = _golden()
    moved = {k: v.copy() for k, v in golden.items()}
    prefix = "synthetic/tasnsc/S60/"
    blocks = _per_prediction(moved, prefix, "weights")
    for b in blocks[::5]:
        b += 1e-2
    moved[prefix + "weights"] = np.concatenate(blocks)
    share = agreement(moved, golden)
    assert share[prefix.rstrip("/")] < PORTABLE_SHARE
    assert min(v for k, v in share.items() if k != prefix.rstrip("/")) == 1.0

import numpy as np
import pytest

from tasnsc.evaluation.metrics import (
    ade,
    aggregate,
    bootstrap_interval,
    classification_accuracy,
    fde,
    modified_hausdorff,
    sample_metrics,
)


def test_accuracy_weights_correct_paths():
    origin = np.zeros(2)
    truth = np.array([[1.0, 0.0], [2.0, 0.0]])
    paths = np.array([[[1, 0.1], [2, 0.5]],  # 14 deg off: correct
                      [[1, 1], [2, 2]],  # 45 deg off: wrong
                      [[0, 1], [0, 2]]], float)  # 90 deg: wrong
    assert classification_accuracy(paths, [0.5, 0.3, 0.2], truth, origin) == pytest.approx(50.0)
    assert classification_accuracy(paths, [1, 1, 2], truth, origin) == pytest.approx(25.0)


def test_accuracy_of_a_waiting_walker():
    truth = np.array([[0.1, 0.0], [0.2, 0.0]])
    paths = np.array([[[0.1, 0], [0.3, 0]], [[1, 0], [3, 0]]], float)
    assert classification_accuracy(paths, [0.25, 0.75], truth, np.zeros(2)) == pytest.approx(25.0)


def test_modified_hausdorff_hand_computed():
    a = np.array([[0, 0], [1, 0], [2, 0]], float)
    b = np.array([[0, 1], [2, 1]], float)
    # d(A,B): 1, sqrt(2), 1 -> mean (2 + sqrt 2)/3; d(B,A): 1, 1 -> 1
    assert modified_hausdorff(a, b) == pytest.approx((2 + np.sqrt(2)) / 3)
    assert modified_hausdorff(a, a) == 0.0


def test_ade_fde_and_min_over_paths():
    truth = np.array([[1, 0], [2, 0]], float)
    good = np.array([[1, 0], [2, 1]], float)
    bad = np.array([[1, 2], [2, 4]], float)
    assert ade(good, truth) == pytest.approx(0.5)
    assert fde(bad, truth) == pytest.approx(4.0)
    m = sample_metrics(np.stack([bad, good]), np.array([0.7, 0.3]), truth, np.zeros(2))
    assert m["ade"] == pytest.approx(3.0)  # best-weighted path is the bad one
    assert m["min_ade"] == pytest.approx(0.5)
    assert m["min_fde"] == pytest.approx(1.0)


def test_aggregate_per_manoeuvre():
    rows = [dict(accuracy=100.0, mhd=1, ade=1, fde=1, min_ade=1, min_fde=1),
            dict(accuracy=0.0, mhd=3, ade=3, fde=3, min_ade=3, min_fde=3)]
    out = aggregate(rows, ["cross1", "none"])
    assert out["accuracy"] == 50.0 and out["n_samples"] == 2
    assert out["per_manoeuvre"]["none"]["mhd"] == 3


def test_bootstrap_interval_brackets_the_mean():
    v = np.r_[np.zeros(50), np.full(50, 100.0)]
    lo, hi = bootstrap_interval(v, seed=1)
    assert lo < 50 < hi and hi - lo < 30


def test_top1_and_weighted_accuracy_differ_on_a_hedge():
    truth = np.stack([np.linspace(0.1, 5, 50), np.zeros(50)], axis=1)
    right, wrong = truth.copy(), truth[:, ::-1].copy()
    m = sample_metrics(np.stack([wrong, right]), np.array([0.6, 0.4]), truth, np.zeros(2))
    assert m["accuracy"] == pytest.approx(40.0) and m["top1"] == 0.0
    m = sample_metrics(np.stack([wrong, right]), np.array([0.4, 0.6]), truth, np.zeros(2))
    assert m["top1"] == 100.0


def test_mixture_nll_is_proper():
    from tasnsc.evaluation.metrics import mixture_nll, nll_sigma

    truth = np.stack([np.linspace(0.1, 5, 50), np.zeros(50)], axis=1)
    off = truth + [0.0, 1.0]
    step, sig = 29, nll_sigma(3.0)
    exact = mixture_nll(truth[None], np.ones(1), truth, step, sig)
    assert exact == pytest.approx(np.log(2 * np.pi * sig**2))  # the Gaussian's peak
    assert mixture_nll(off[None], np.ones(1), truth, step, sig) > exact
    # putting weight on the right path lowers the score; a hedge lies between
    hedge = mixture_nll(np.stack([truth, off]), np.array([0.5, 0.5]), truth, step, sig)
    assert exact < hedge < mixture_nll(off[None], np.ones(1), truth, step, sig)
    assert np.isnan(mixture_nll(truth[None, :10], np.ones(1), truth, step, sig))


def test_fixed_heading_accuracy_finds_the_common_turn():
    from tasnsc.evaluation.metrics import fixed_heading_accuracy

    obs = np.stack([np.linspace(-2.5, 0, 26), np.zeros(26)], axis=1)  # walking along +x
    left = np.stack([np.zeros(50), np.linspace(0.1, 5, 50)], axis=1)  # then turning 90 deg left
    ahead = np.stack([np.linspace(0.1, 5, 50), np.zeros(50)], axis=1)
    acc, theta = fixed_heading_accuracy([obs] * 3, [left, left, ahead])
    assert acc == pytest.approx(100 * 2 / 3) and abs(theta - 90) <= 40
    acc, _ = fixed_heading_accuracy([obs] * 2, [left, -left])  # opposite turns: one direction gets half
    assert acc == pytest.approx(50.0)

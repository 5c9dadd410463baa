import numpy as np

from tasnsc.learning.gp import FlowFieldStack, fit_flow_field


def field(p):
    return np.stack([1.0 + 0.1 * p[:, 1], 0.5 * np.sin(p[:, 0] / 3.0)], axis=1)


def test_recovers_an_analytic_flow_field():
    rng = np.random.default_rng(0)
    Z = rng.uniform(-8, 8, (400, 2))
    V = field(Z) + rng.normal(0, 0.05, Z.shape)
    f = fit_flow_field(Z, V, max_points=200, seed=0)
    stack = FlowFieldStack.from_fields([f])
    q = rng.uniform(-6, 6, (200, 2))
    g = stack.gather(np.zeros(len(q), int))
    mean, support = g.mean_and_support(q)
    rmse = np.sqrt(np.mean((mean - field(q)) ** 2))
    assert rmse < 0.06
    assert np.all(support > 0.3)
    # far from the data the mean reverts to the pattern's mean velocity and support vanishes
    far = np.array([[100.0, 100.0]])
    m_far, s_far = stack.gather(np.zeros(1, int)).mean_and_support(far)
    assert np.allclose(m_far, f.mu) and s_far[0] < 1e-6


def test_likelihood_prefers_the_matching_field():
    rng = np.random.default_rng(1)
    Z = rng.uniform(-5, 5, (200, 2))
    east = fit_flow_field(Z, np.tile([1.2, 0.0], (200, 1)) + rng.normal(0, 0.05, (200, 2)), seed=0)
    north = fit_flow_field(Z, np.tile([0.0, 1.2], (200, 1)) + rng.normal(0, 0.05, (200, 2)), seed=0)
    stack = FlowFieldStack.from_fields([east, north])
    ll = stack.loglik(np.zeros((3, 2)), np.tile([1.1, 0.1], (3, 1)))
    assert ll.shape == (2, 3) and np.all(ll[0] > ll[1])


def test_padding_does_not_change_results():
    rng = np.random.default_rng(2)
    Z = rng.uniform(-5, 5, (60, 2))
    a = fit_flow_field(Z, field(Z), max_points=60, optimise=False)
    b = fit_flow_field(Z[:20], field(Z[:20]), max_points=20, optimise=False)
    alone = FlowFieldStack.from_fields([b])
    padded = FlowFieldStack.from_fields([a, b])
    q = rng.uniform(-4, 4, (5, 2))
    assert np.allclose(alone.loglik(q, field(q))[0], padded.loglik(q, field(q))[1])
    m1, _ = alone.gather(np.zeros(5, int)).mean_and_support(q)
    m2, _ = padded.gather(np.ones(5, int)).mean_and_support(q)
    assert np.allclose(m1, m2)

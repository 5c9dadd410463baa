"""The env's walker histories (:class:`sim.env_predict.WalkerHistory`, one ring buffer) keep what
a deque of positions per walker kept: the same walkers in the same order, the same positions, the
same padded windows."""

from collections import deque

import numpy as np

from sim.env_predict import PredictionLog, WalkerHistory, tail


def _random_steps(rng, n_steps=200, pool=40):
    """Steps of (ids, positions): walkers arrive, leave and (some ids) come back."""
    present: list[str] = []
    for _ in range(n_steps):
        present = [p for p in present if rng.random() > 0.03]
        for _ in range(rng.poisson(0.6)):
            pid = f"p{rng.integers(pool)}"
            if pid not in present:
                present.append(pid)
        order = list(rng.permutation(present)) if rng.random() < 0.2 else present
        yield tuple(order), [tuple(rng.normal(size=2) * 20) for _ in order]


def test_walker_history_matches_one_deque_per_walker():
    rng = np.random.default_rng(3)
    keep, obs = 12, 5
    ring, ref = WalkerHistory(keep), {}
    for ids, pos in _random_steps(rng):
        ring.append(ids, pos)
        for pid, xy in zip(ids, pos):  # what the env did before: a deque per walker
            ref.setdefault(pid, deque(maxlen=keep)).append(xy)
        for pid in [p for p in ref if p not in set(ids)]:
            del ref[pid]
        assert list(ring) == list(ref) and len(ring) == len(ref)
        for pid, h in ref.items():
            np.testing.assert_array_equal(ring[pid], np.array(h, float).reshape(-1, 2))
        if not ref:
            continue
        slots = ring.slots()
        np.testing.assert_array_equal(ring.last(slots), np.array([h[-1] for h in ref.values()]))
        np.testing.assert_array_equal(ring.lengths(slots), [len(h) for h in ref.values()])
        m = np.minimum(ring.lengths(slots), 3)
        np.testing.assert_array_equal(ring.back(slots, m), np.array([h[-k] for h, k in zip(ref.values(), m)]))
        want = []
        for h in ref.values():
            w = tail(h, obs)
            want.append(np.vstack([np.repeat(w[:1], obs - len(w), axis=0), w]))
        np.testing.assert_array_equal(ring.windows(slots, obs), np.stack(want))


def test_prediction_log_reads_a_walker_history_as_a_dict_of_positions():
    from types import SimpleNamespace

    from tasnsc.data.scene import Corner
    from tasnsc.predictors.baselines import ConstantVelocity

    corners = [Corner("c0", (0.0, 0.0), (1.0, 0.0), (0.0, 1.0), 5.0), Corner("c1", (30.0, 0.0), (-1.0, 0.0),
                                                                           (0.0, 1.0), 5.0)]
    net = SimpleNamespace(corners=corners)
    rng = np.random.default_rng(4)
    ring, plain = WalkerHistory(20), {}
    for ids, pos in _random_steps(rng, n_steps=60, pool=10):
        ring.append(ids, pos)
        for pid, xy in zip(ids, pos):
            plain.setdefault(pid, []).append(xy)
        for pid in [p for p in plain if p not in set(ids)]:
            del plain[pid]
    sel = list(ring)[:5]
    log_a, log_b = PredictionLog(ConstantVelocity(), net, 8, 5.0), PredictionLog(ConstantVelocity(), net, 8, 5.0)
    a = log_a.predict(ring, sel, {}, 6.0, {})
    b = log_b.predict({k: v[-20:] for k, v in plain.items()}, sel, {}, 6.0, {})
    assert len(a) == len(b) == len(sel)
    for p, q in zip(a, b):
        np.testing.assert_array_equal(p.paths, q.paths)
        np.testing.assert_array_equal(p.weights, q.weights)
    # scored against what the walkers did: the paths are 50 steps, the ring keeps 20 -> none scored ...
    info_a, info_b = {}, {}
    log_a.score(ring, 11.0, info_a)
    log_b.score({k: v[-20:] for k, v in plain.items()}, 11.0, info_b)
    assert info_a == info_b == {}
    # ... and with paths as short as the kept history, the same errors either way
    log_a.pending.extend((11.0, pid, rng.normal(size=(12, 2))) for pid in sel)
    log_b.pending.extend(log_a.pending)
    log_a.score(ring, 11.0, info_a)
    log_b.score({k: v[-20:] for k, v in plain.items()}, 11.0, info_b)
    assert info_a and info_a == info_b

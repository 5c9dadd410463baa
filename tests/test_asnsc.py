import numpy as np
import pytest

from tasnsc.learning import asnsc, segments

DT = 0.1
APPROACH, EXIT = (0, 90, 45), (180, 270, 225)


def ray(theta, inward):
    d = np.array([np.cos(np.radians(theta)), np.sin(np.radians(theta))])
    s = np.arange(0, 10, 1.3 * DT)
    return (10 - s)[:, None] * d if inward else s[:, None] * d


@pytest.fixture(scope="module")
def planted():
    """Nine routes at a corner: three approach arms x three exit arms, ten walkers each."""
    rng = np.random.default_rng(0)
    trajs, routes = [], []
    for k in range(90):
        a, e = APPROACH[k % 3], EXIT[(k // 3) % 3]
        q = np.concatenate([ray(a, True), ray(e, False)[1:]]) + rng.normal(0, 0.3, 2) + rng.normal(0, 0.03, (1, 2))
        trajs.append(q)
        routes.append((a, e))
    grid = asnsc.Grid.covering((-12, -12), (12, 12), 1.0)
    X = np.stack([asnsc.raster_vector(q, grid, DT) for q in trajs])
    res = asnsc.learn_dictionary(X, 6, 0.01, grid.n_cells, max_iter=200, seed=0)
    return trajs, routes, grid, X, res


def arm_masks(grid):
    cx = grid.x0 + (np.arange(grid.nx) + 0.5) * grid.cell
    cy = grid.y0 + (np.arange(grid.ny) + 0.5) * grid.cell
    xx, yy = np.meshgrid(cx, cy)
    r = np.hypot(xx, yy).ravel()
    ang = np.degrees(np.arctan2(yy, xx)).ravel() % 360
    return {t: (r > 2) & (np.abs(((ang - t + 180) % 360) - 180) < 12) for t in APPROACH + EXIT}


def test_data_vectors_satisfy_the_cone_and_unit_norm(planted):
    _, _, grid, X, _ = planted
    g = grid.n_cells
    assert np.allclose(np.linalg.norm(X, axis=1), 1.0)
    assert np.all(np.hypot(X[:, :g], X[:, g:2 * g]) <= X[:, 2 * g:] + 1e-12)


def test_cone_projection():
    rng = np.random.default_rng(1)
    D = rng.normal(size=(20, 30))
    P = asnsc.project_cone(D, 10)
    assert np.all(np.hypot(P[:, :10], P[:, 10:20]) <= P[:, 20:] + 1e-12)
    assert np.all(np.linalg.norm(P, axis=1) <= 1 + 1e-12)
    # idempotent, and points already inside stay put
    assert np.allclose(asnsc.project_cone(P, 10), P)
    inside = np.r_[np.full(10, 0.1), np.zeros(10), np.full(10, 0.2)][None] / 2
    assert np.allclose(asnsc.project_cone(inside, 10), inside)
    # (r, dm) = (1, -2): zeroed; (1, 0): halfway onto the cone
    v = np.array([[1.0, 0.0, -2.0], [1.0, 0.0, 0.0]]).reshape(2, 3)
    out = asnsc.project_cone(v, 1)
    assert np.allclose(out[0], 0) and np.allclose(out[1], [0.5, 0, 0.5])


def test_recovers_shared_approach_and_exit_primitives(planted):
    _, _, grid, _, res = planted
    g = grid.n_cells
    masks = arm_masks(grid)
    mags = res.atoms[:, 2 * g:]
    share = np.array([[m[masks[t]].sum() / m.sum() for t in APPROACH + EXIT] for m in mags])
    # each atom sits on exactly one arm, and every arm has its own atom
    assert share.shape == (6, 6)
    assert np.all(share.max(axis=1) > 0.45)
    assert np.all(np.sort(share, axis=1)[:, -2] < 0.1)
    assert sorted(share.argmax(axis=1).tolist()) == list(range(6))
    assert res.objective[-1] <= res.objective[0]


def test_segmentation_and_transitions(planted):
    trajs, routes, grid, _, res = planted
    g = grid.n_cells
    masks = arm_masks(grid)
    arm_of_atom = [APPROACH + EXIT for _ in range(1)][0]
    atom_arm = {k: arm_of_atom[int(np.argmax([res.atoms[k, 2 * g:][masks[t]].sum() for t in APPROACH + EXIT]))]
                for k in range(len(res.atoms))}
    seqs = []
    for i, q in enumerate(trajs):
        lab = segments.segment(q, res.codes[i], res.atoms, grid, DT, min_run=10)
        seqs.append(segments.atom_sequence(lab))
    ok = sum([atom_arm[k] for k in s] == list(r) for s, r in zip(seqs, routes))
    assert ok >= 0.9 * len(trajs)
    T = segments.transition_counts(seqs, len(res.atoms))
    assert (T >= 8).sum() == 9  # the nine planted approach -> exit transitions


def test_prunes_atoms_nobody_uses():
    rng = np.random.default_rng(2)
    grid = asnsc.Grid.covering((-12, -12), (12, 12), 1.0)
    X = np.stack([asnsc.raster_vector(ray(0, True) + rng.normal(0, 0.2, 2), grid, DT) for _ in range(10)])
    res = asnsc.learn_dictionary(X, 5, 0.05, grid.n_cells, seed=0)
    assert 1 <= len(res.atoms) < 5

"""Decision events (where walkers commit at a corner) and the field's metrics beside the paper's."""

import numpy as np
import pandas as pd
import pytest

from tasnsc import Corner, Prediction, ProtocolConfig, Scene
from tasnsc.data.synthetic import make_intersection
from tasnsc.evaluation.evaluate import DECISION_FIELDS, evaluate, evaluate_decisions
from tasnsc.evaluation.metrics import fixed_manoeuvre_accuracy, sample_metrics
from tasnsc.evaluation.protocol import (
    decision_events,
    decision_moments,
    entry_events,
    first_decisions,
    label_manoeuvres,
)


def track_scene(segments, dt=0.1, start=(8.0, 2.0), zone=4.0):
    """One walker from ``start`` (m) through ``segments`` [(velocity (vx, vy) m/s, duration s), ...],
    at a corner at the origin with curb 1 along +x and curb 2 along +y."""
    pts, t = [np.array(start, float)], [0.0]
    for v, dur in segments:
        for _ in range(int(round(dur / dt))):
            pts.append(pts[-1] + np.array(v, float) * dt)
            t.append(t[-1] + dt)
    xy = np.array(pts)
    tracks = pd.DataFrame({"track_id": "w", "t": np.round(t, 9), "x": xy[:, 0], "y": xy[:, 1]})
    corner = Corner.from_curbs("c", (0.0, 0.0), (1, 0), (0, 1), zone=zone)
    return Scene("hand", tracks, [corner], dt=dt)


# towards the corner along curb 1 (6 s at 1 m/s: x 8 -> 2 at y = 2), then 9 s in one direction
TURNS = {"cross1": ((0, -1), 8.6), "cross2": ((-1, 0), 8.6), "none": ((0, 1), 8.1)}


@pytest.mark.parametrize("label", sorted(TURNS))
def test_the_decision_moment_is_known_to_a_tenth_of_a_second(label):
    (v, t_dec) = TURNS[label]
    sc = track_scene([((-1, 0), 6.0), (v, 9.0)])
    # over a kerb: the first sample 0.5 m into the road (2.5 m after the turn); walking on: out of
    # the zone (y' > 4: 2 m after the turn)
    for tau in (1.0, 2.0, 3.0):
        (ev,), skipped = decision_events(sc, ProtocolConfig(), tau)
        assert ev.label == label and ev.kind == "decision"
        assert ev.t_decision == pytest.approx(t_dec, abs=0.1 + 1e-9)
        assert ev.t0 == pytest.approx(t_dec - tau, abs=0.1 + 1e-9)
        assert ev.obs.shape == (26, 2) and ev.future.shape == (50, 2) and not ev.standing
        assert np.allclose(ev.obs[-1], sc.tracks[["x", "y"]].to_numpy()[int(round(ev.t0 / 0.1))])


def test_a_walker_who_appears_near_the_corner_counts():
    # the track starts inside the zone (x' = 3.5): no corner entry, but a decision 2.6 s later
    sc = track_scene([((-1, 0), 1.5), ((0, -1), 9.0)], start=(3.5, 2.0))
    assert entry_events(sc)[0] == []
    assert decision_events(sc, ProtocolConfig(), 2.0)[0] == []  # 2.5 s + tau of track before it: not yet
    sc = track_scene([((-1, 0), 4.0), ((0, -1), 9.0)], start=(6.0, 2.0))
    (ev,), _ = decision_events(sc, ProtocolConfig(), 1.0)
    assert ev.label == "cross1" and ev.t_decision == pytest.approx(6.6, abs=0.11)


def test_a_walker_waiting_at_the_kerb_is_kept_and_flagged():
    # to the kerb of road 2 (x' = 0.3), 6 s of waiting, then across
    sc = track_scene([((-1, 0), 7.7), ((0, 0), 6.0), ((-1, 0), 6.0)])
    (ev,), _ = decision_events(sc, ProtocolConfig(), 2.0)
    assert ev.label == "cross2" and ev.standing
    (ev,), _ = decision_events(sc, ProtocolConfig(), 0.3)
    assert not ev.standing  # 0.3 s before stepping off it is walking again


def test_visits_without_a_decision_are_counted():
    moments, undecided = decision_moments(np.array([[3.0, 2.0], [2.9, 2.0], [2.8, 2.0]]), 4.0)
    assert moments == [] and undecided == 1
    with pytest.raises(ValueError, match="tau: expected a time >= 0 s"):
        decision_events(track_scene([((-1, 0), 6.0)]), ProtocolConfig(), -1.0)


def test_paths_are_labelled_by_the_decision_rule():
    q = np.array([[[1.0, 1.0], [1.0, -0.6]], [[1.0, 1.0], [-0.6, 1.0]], [[1.0, 1.0], [2.0, 2.0]],
                  [[1.0, 1.0], [-0.6, -0.6]], [[1.0, 1.0], [5.0, 1.0]], [[6.0, 1.0], [6.0, -1.0]],
                  [[1.0, -2.0], [1.0, 1.0]]])
    idx, label = first_decisions(q, 4.0)
    # over a kerb; walked on out of the zone; never in the zone (so not over a kerb here); from the road
    # into the zone and no decision yet
    assert label.tolist() == ["cross1", "cross2", "none", "cross1", "none", "none", "none"]
    assert idx.tolist() == [1, 1, -1, 1, 1, -1, -1]
    # the paper protocol's labeller (60 s after entry) keeps its own rule: a tie goes to cross2
    assert label_manoeuvres(q[:4]).tolist() == ["cross1", "cross2", "none", "cross2"]


class Oracle:
    """Predicts the true future (looked up by the observed window)."""

    horizon_s, dt = 5.0, 0.1

    def __init__(self, samples):
        self.truth = {s.obs.tobytes(): s.future for s in samples}

    def predict_batch(self, obs_list, corners=None, signals=None):
        return [Prediction(self.truth[np.asarray(o, float).tobytes()][None], np.ones(1)) for o in obs_list]


class Standing:
    """Predicts that every walker stays where it is (so it never leaves the block: "none")."""

    horizon_s, dt = 5.0, 0.1

    def predict_batch(self, obs_list, corners=None, signals=None):
        return [Prediction(np.repeat(np.asarray(o, float)[-1:], 50, axis=0)[None], np.ones(1)) for o in obs_list]


@pytest.fixture(scope="module")
def scene():
    return make_intersection(60.0, 120, seed=7).resampled(0.1)


def test_an_oracle_scores_full_manoeuvre_accuracy_and_no_error(scene):
    samples = [s for tau in (1.0, 2.0, 3.0) for s in decision_events(scene, ProtocolConfig(), tau)[0]]
    out = evaluate_decisions(Oracle(samples), scene, ProtocolConfig())
    for tau in ("1", "2", "3"):
        b = out[tau]
        assert set(DECISION_FIELDS) <= set(b) and b["n_samples"] > 50
        assert b["manoeuvre_accuracy"] == 100.0 and b["manoeuvre_top1"] == 100.0
        assert b["min_fde_6"] == 0.0 and b["miss_rate_2m"] == 0.0 and b["brier_min_fde"] == 0.0
        assert b["delta_vs_cv"]["min_fde_6"][0] < 0 and b["delta_vs_cv"]["manoeuvre_accuracy"][0] > 0
        lo, hi = b["delta_vs_cv"]["fde"][1:]
        assert lo <= b["delta_vs_cv"]["fde"][0] <= hi


def test_always_walking_on_scores_the_share_of_none(scene):
    out = evaluate_decisions(Standing(), scene, ProtocolConfig(), taus=(2.0,))["2"]
    events = decision_events(scene, ProtocolConfig(), 2.0)[0]
    share = 100.0 * np.mean([e.label == "none" for e in events])
    assert out["manoeuvre_accuracy"] == pytest.approx(share)
    moving = [e.label for e in events if not e.standing]
    assert out["fixed_manoeuvre_accuracy"] == pytest.approx(fixed_manoeuvre_accuracy(moving)[0])
    assert out["moving"]["n_samples"] == len(moving) and out["n_standing"] == len(events) - len(moving)


def test_min_fde_miss_rate_and_brier_by_hand():
    truth = np.stack([np.linspace(0.1, 5.0, 50), np.zeros(50)], axis=1)
    paths = np.stack([truth + [0.0, 3.0], truth + [0.0, 1.0], truth * 0.5])  # end errors 3, 1 and 2.5 m
    w = np.array([0.5, 0.3, 0.2])
    m = sample_metrics(paths, w, truth, np.zeros(2))
    assert m["min_fde_6"] == pytest.approx(1.0) and m["min_ade_6"] == pytest.approx(1.0)
    assert m["miss_rate_2m"] == 0.0
    assert m["brier_min_fde"] == pytest.approx(1.0 + (1 - 0.3) ** 2)
    far = sample_metrics(paths[[0, 2]], w[[0, 2]], truth, np.zeros(2))
    assert far["min_fde_6"] == pytest.approx(2.5) and far["miss_rate_2m"] == 1.0
    assert far["brier_min_fde"] == pytest.approx(2.5 + (1 - 0.2 / 0.7) ** 2)
    # only the 6 heaviest paths count
    many = np.concatenate([np.repeat(paths[:1], 6, axis=0), paths[1:2]])
    mw = np.r_[np.full(6, 0.15), 0.1]
    assert sample_metrics(many, mw, truth, np.zeros(2))["min_fde_6"] == pytest.approx(3.0)


def test_evaluate_writes_the_decision_blocks(scene, fitted_on_scene90):
    from tasnsc.evaluation.protocol import DECISION_TAUS_S

    m = evaluate(fitted_on_scene90("knn"), scene, windows=False)
    assert sorted(m["decisions"]) == sorted(f"{t:g}" for t in DECISION_TAUS_S) == ["1", "2", "3"]
    b = m["decisions"]["2"]
    assert 0 <= b["manoeuvre_accuracy"] <= 100 and set(b["delta_vs_cv"]) == {"manoeuvre_accuracy", "min_fde_6", "fde"}
    assert all(len(v) == 3 for v in b["delta_vs_cv"].values())


def test_evaluate_and_learnability_count_the_same_events(fitted_on_scene90):
    from experiments.learnability import learnability

    # a scene recorded at another step: both resample it the same way
    raw = make_intersection(60.0, 60, seed=9)
    sc = raw.resampled(0.05)
    m = evaluate(fitted_on_scene90("cv"), sc, windows=False)
    r = learnability(sc)
    assert r["n_events"] == m["n_samples"]
    for tau in ("1", "2", "3"):
        assert r["decisions"][tau]["n_events"] == m["decisions"][tau]["n_samples"] > 0
        assert np.isfinite(r["decisions"][tau]["classifier_accuracy"])


def test_a_manoeuvre_with_a_single_event_is_left_out_of_the_classifier():
    """A manoeuvre seen once cannot be cross-validated: its event is left out and the others are
    classified (before, the whole scene's readability was lost), with the commonest answer among
    the events classified."""
    from experiments.learnability import _classifier, approach_curb, protocol_scene

    sc = protocol_scene(make_intersection(90.0, 60, seed=3))
    events, _ = decision_events(sc, ProtocolConfig(), 2.0)
    curbs = np.array([approach_curb(sc, e) for e in events])
    canon = np.array(["cross2"] * len(events), dtype=object)
    canon[: len(events) // 3] = "none"
    canon[-1] = "cross1"  # the single event
    r = _classifier(sc, events, curbs, canon, 5, 0)
    assert r["classifier_left_out"] == {"cross1": 1}
    assert np.isfinite(r["classifier_accuracy"]) and r["classifier_folds"] == 5
    kept = canon[:-1]
    assert r["classifier_commonest"] == pytest.approx(100.0 * np.mean(kept == "cross2"))
    canon[0] = "cross1"  # two events of it: nothing is left out
    assert _classifier(sc, events, curbs, canon, 5, 0)["classifier_left_out"] == {}
    assert not np.isfinite(_classifier(sc, events, curbs, np.array(["none"] * (len(events) - 1) + ["cross1"]),
                                       5, 0)["classifier_accuracy"])  # one manoeuvre left: no classifier


@pytest.mark.slow
@pytest.mark.sumo
def test_the_quick_study_has_100_test_decision_events_per_scene(tmp_path):
    """``reproduce --quick`` simulates long enough for at least 100 test decision events per scene at
    tau = 2 s (the paired interval's half-width then about 8 points or less); about 2 minutes."""
    from dataclasses import replace

    from experiments.models import split_scene
    from experiments.study import QUICK_FACTOR, quick_spec
    from scenarios.spec import load_spec
    from sim.simulate import simulate
    from tasnsc import load_scene

    for name in ("paper_a", "paper_b"):
        spec = quick_spec(load_spec(name), QUICK_FACTOR)
        scene = load_scene(simulate(replace(spec, seed=spec.seed), tmp_path / name, progress=False))
        test = split_scene(scene, "test", 0.15, 0, min_test=1)[0].resampled(0.1)
        assert len(decision_events(test, ProtocolConfig(), 2.0)[0]) >= 100, name

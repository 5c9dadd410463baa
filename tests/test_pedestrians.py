"""The pedestrian model in the spec, walkers from both sidewalks and the intent knob: real SUMO runs."""

import json
from dataclasses import replace

import numpy as np
import pytest

from experiments.learnability import approach_curb, learnability
from scenarios.spec import Noise, Pedestrians, ScenarioSpec, SpecError, load_spec
from sim.simulate import SimulationError, run, simulate
from tasnsc import entry_events, load_scene

pytestmark = pytest.mark.sumo


def _spec(angle: float, *, duration: float = 240.0, seed: int = 7, **demand) -> ScenarioSpec:
    base = load_spec("orthogonal")
    d = replace(base.demand, **{"peds_per_hour": 2400.0, "vehicles_per_hour": 300.0, **demand})
    # no tracking noise: these tests recover the built geometry from the tracks
    return base.with_overrides(angle_deg=float(angle), duration_s=duration, seed=seed, demand=d, noise=Noise())


@pytest.fixture(scope="module", params=[90.0, 60.0], ids=["90deg", "60deg"])
def jps_scene(request, tmp_path_factory):
    # 480 s: at 240 s one corner of the 60-degree scene saw too few walkers for its sidewalk edges
    # (1.65 m off with 0.3.3's walkers, 0.7 m at 480 s)
    spec = _spec(request.param, duration=480.0)
    assert spec.pedestrians.model == "jupedsim"
    return spec, simulate(spec, tmp_path_factory.mktemp("jps") / "scene", progress=False)


def test_jupedsim_scene_builds_and_records_its_model(jps_scene):
    spec, out = jps_scene
    meta = json.loads((out / "scene.json").read_text())
    assert meta["spec"]["pedestrians"]["model"] == "jupedsim"
    assert meta["pedestrian_model"]["model"] == "jupedsim"
    assert meta["spec"]["pedestrians"]["red_crossing"] == spec.pedestrians.red_crossing  # in-process JuPedSim
    sc = load_scene(out)
    assert sorted(round(c.frame.angle_deg) for c in sc.corners) == sorted([spec.angle_deg, 180 - spec.angle_deg] * 2)
    assert sc.tracks["track_id"].nunique() > 100


def test_both_curbs_have_entry_events(jps_scene):
    _, out = jps_scene
    sc = load_scene(out)
    ev, _ = entry_events(sc)
    curbs = {(e.corner_id, approach_curb(sc, e)) for e in ev}
    for c in sc.corners:
        assert (c.id, 1) in curbs and (c.id, 2) in curbs, (c.id, sorted(curbs))
    assert {"cross1", "cross2", "none"} <= {e.label for e in ev}


def test_curb2_share_sets_the_approach_mix(tmp_path):
    """All walkers on curb 1 when curb2_share is 0: the knob is what decides the mix."""
    out = simulate(_spec(90.0, duration=150.0, curb2_share=0.0), tmp_path / "s", progress=False)
    sc = load_scene(out)
    ev, _ = entry_events(sc)
    assert len(ev) > 20
    assert np.mean([approach_curb(sc, e) == 1 for e in ev]) > 0.95


def test_intent_cue_moves_the_classifier_accuracy(tmp_path):
    """Fixed seeds: with intent_cue 1 the manoeuvre is readable from the observed window, with 0 it
    is not; the classifier's cross-validated accuracy must rise by a clear margin."""
    acc = {}
    for cue in (0.0, 1.0):
        spec = _spec(90.0, duration=240.0, seed=21, intent_cue=cue, peds_per_hour=3000.0)
        r = learnability(load_scene(simulate(spec, tmp_path / f"cue{cue:g}", progress=False)), seed=0)
        assert r["n_events"] > 120
        acc[cue] = r
    lo, hi = acc[0.0], acc[1.0]
    assert hi["classifier_accuracy"] - lo["classifier_accuracy"] > 10.0, (lo, hi)
    assert lo["classifier_accuracy"] < lo["commonest_answer"] + 12.0, lo  # near guessing the commonest


def test_stalled_run_is_stopped_with_a_clear_error(tmp_path):
    with pytest.raises(SimulationError, match=r"pedestrians.model = 'jupedsim'.*took more than"):
        run(_spec(90.0, duration=60.0), tmp_path, progress=False, max_wall_s=1e-6)


def test_jupedsim_errors_are_reported_not_recorded(tmp_path):
    """SocialForce in a crowd pushes agents out of the walkable area; SUMO prints JuPedSim's error
    and carries on. The build must stop with the error instead of recording the scene."""
    spec = _spec(90.0, duration=200.0, peds_per_hour=6500.0)
    spec = spec.with_overrides(pedestrians=replace(spec.pedestrians, model="sumo-jupedsim",
                                                   jupedsim_model="SocialForce"))
    with pytest.raises(SimulationError, match="outside of accessible area"):
        simulate(spec, tmp_path / "s", progress=False)
    assert not (tmp_path / "s").exists()


@pytest.mark.parametrize("section,change,field", [
    ("pedestrians", {"model": "social"},
     r"pedestrians.model: expected one of 'jupedsim', 'sumo-jupedsim', 'striping', got 'social'"),
    ("pedestrians", {"jupedsim_model": "Magic"}, "pedestrians.jupedsim_model"),
    ("pedestrians", {"jupedsim_model": "SocialForce"},
     "pedestrians.jupedsim_model: expected 'CollisionFreeSpeed' with model = 'jupedsim'"),
    ("pedestrians", {"step_s": 0.03}, "pedestrians.step_s: expected a step in 0.001..0.1 s that divides 0.1 s"),
    ("demand", {"route_mix": {"walk_on": 1.5, "cross1": -0.5}}, r"demand.route_mix.walk_on: expected a probability"),
    ("demand", {"curb2_share": 1.2}, r"demand.curb2_share: expected a probability in 0..1"),
    ("demand", {"decision_m": [10.0, 2.0]}, r"demand.decision_m"),
    ("pedestrians", {"crosswalk_lines": [0.5, 1.5]},
     r"pedestrians.crosswalk_lines: expected \[low, high\] shares of the crosswalk's half width"),
    ("pedestrians", {"crosswalk_lines": [0.5, -0.5]}, r"pedestrians.crosswalk_lines"),
])
def test_bad_pedestrian_input_names_the_field(section, change, field):
    d = load_spec("orthogonal").to_dict()
    d[section] = {**d[section], **change}
    with pytest.raises(SpecError, match=field):
        ScenarioSpec.from_dict(d)


def test_pedestrians_round_trip_and_toml(tmp_path):
    spec = load_spec("skew60")
    assert ScenarioSpec.from_dict(spec.to_dict()) == spec
    f = tmp_path / "s.toml"
    f.write_text('angle_deg = 70.0\n[pedestrians]\nmodel = "striping"\n'
                 '[demand]\ncurb2_share = 0.3\ndecision_m = [2, 9]\n')
    s = load_spec(f)
    assert s.pedestrians == replace(Pedestrians(), model="striping") and s.demand.decision_m == (2, 9)
    assert "--pedestrian.striping.stripe-width" in s.pedestrians.sumo_options()
    f.write_text('[pedestrians]\nmodel = "nope"\n')
    with pytest.raises(SpecError, match=rf"{f}: pedestrians.model"):
        load_spec(f)


def test_sweep_runner_records_a_failed_scene_and_goes_on(tmp_path):
    from experiments.runner import run_tasks
    from experiments.tasks import Task

    bad = load_spec("orthogonal").to_dict()
    bad["pedestrians"]["model"] = "nope"
    scene = str(tmp_path / "scene")
    tasks = [Task("simulate", scene, {"spec": bad}),
             Task("evaluate", str(tmp_path / "r.json"), {"model": "cv", "scene": scene}, (scene,))]
    res = run_tasks(tasks, workers=1, progress=False, keep_going=True)
    assert "pedestrians.model" in res[0]["error"]
    assert res[1]["error"] == f"needs {scene}, which failed"
    with pytest.raises(SpecError, match="pedestrians.model"):
        run_tasks(tasks, workers=1, progress=False)


def test_corners_from_tracks_match_the_built_network(jps_scene):
    # corners estimated without the map (tasnsc corners) against the corners measured from the net
    from tasnsc.data.corners import corner_errors, estimate_corners

    spec, out = jps_scene
    sc = load_scene(out)
    est, _, rep = estimate_corners(sc.tracks)
    err = corner_errors(est, sc.corners)
    assert rep["method"] == "sidewalks" and len(err) == 4
    # walkers waiting spread along the kerb (both sides of a crosswalk's centre line, as at SinD)
    # pull the sidewalks' road-side edge out: up to 1.3 m on this scene (0.6 m when they all
    # waited at the centre line); the bound for corners from tracks is 1.5 m
    assert err.point_m.max() < 1.5, err
    assert err.angle_deg.max() < 1.0 and err.curb_deg.max() < 1.0, err


def test_corners_from_tracks_on_wide_sidewalks(tmp_path):
    """On 5 m sidewalks the walkers spread wider than the sidewalk band read around the busiest
    walking line; the band reaches on toward the road while walkers still walk at its edge. With
    the fixed 2.5 m band this 60-degree scene's corners were 1.5-1.8 m off; 0.6-1.0 m now."""
    from tasnsc.data.corners import corner_errors, estimate_corners

    spec = _spec(60.0, duration=480.0).with_overrides(sidewalk_width=5.0)
    sc = load_scene(simulate(spec, tmp_path / "scene", progress=False))
    est, _, rep = estimate_corners(sc.tracks)
    err = corner_errors(est, sc.corners)
    assert rep["method"] == "sidewalks" and len(err) == 4
    assert err.point_m.max() < 1.5, err
    assert err.angle_deg.max() < 1.0 and err.curb_deg.max() < 1.0, err

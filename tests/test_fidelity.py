"""The sim-to-real fidelity study (``tasnsc fidelity``): rankings, correlations, strict JSON.

The scenes are synthetic (:func:`tasnsc.data.synthetic.make_intersection`) with routes that
depend on the curb a walker arrives along, so that a curb-aware predictor has something to
learn; their "mirrored" twin swaps the routes between the two curbs.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from experiments.cli import main
from experiments.fidelity import fidelity, summarise
from experiments.fidelity_plot import build_figure
from experiments.plots import layout_problems
from tasnsc.data.io import save_scene
from tasnsc.data.synthetic import make_intersection

#: routes by arrival curb: along curb 1 nearly all cross beside, along curb 2 nearly all walk on
MIX = ((0.9, 0.1, 0.0), (0.0, 0.1, 0.9))
#: the same walkers with the routes swapped between the curbs
MIRRORED = MIX[::-1]
PLUGIN = "examples.damped_velocity:DampedVelocity"


@pytest.fixture(scope="module")
def scenes(tmp_path_factory):
    root = tmp_path_factory.mktemp("fidelity-scenes")
    out = {}
    for name, seed, mix in (("n1", 1, MIX), ("m2", 2, MIRRORED), ("r", 3, MIX)):
        out[name] = str(save_scene(make_intersection(90.0, 60, seed=seed, cue=0.0, route_mix=mix, name=name),
                                   root / name))
    return out


def _strict(path):
    def bad(c):
        raise AssertionError(f"{path}: non-strict JSON constant {c}")

    return json.loads(path.read_text(), parse_constant=bad)


def test_identical_walkers_correlate_perfectly(scenes, tmp_path):
    """The same scene on both sides: the same scores, so both rank correlations are 1."""
    res = fidelity(tmp_path / "same", [scenes["r"]], [scenes["r"]], models=("cv", "knn", PLUGIN), folds=2,
                   progress=False, n_boot=200)
    for m in res["models"].values():
        assert m["sim"] == pytest.approx(m["real"])
        assert m["diff"] == pytest.approx(0.0)
        assert m["diff_ci"][0] <= 0.0 <= m["diff_ci"][1]
    assert res["spearman"] == pytest.approx(1.0)
    assert res["kendall"] == pytest.approx(1.0)
    assert res["pair_counts"]["misranked"] == 0
    doc = _strict(tmp_path / "same" / "fidelity.json")
    assert set(doc) >= {"measure", "tau", "models", "spearman", "spearman_ci", "kendall", "n_sim", "n_real"}
    assert set(doc["models"]["knn"]) >= {"sim", "sim_ci", "real", "real_ci"}
    assert doc["measure"] == "manoeuvre_accuracy" and doc["tau"] == 2.0
    assert doc["n_sim"] == doc["n_real"] > 0
    assert (tmp_path / "same" / "fidelity.png").stat().st_size > 10_000
    fig = build_figure(res)
    assert layout_problems(fig) == []
    assert "Spearman +1.00" in (tmp_path / "same" / "fidelity.md").read_text()
    report = (tmp_path / "same" / "report.html").read_text()  # its report: fidelity.md's tables beside the picture
    section = report.split('<section class="results" data-file="fidelity.md">')[1].split("</section>")[0]
    assert 'data-file="fidelity.png"' in section and "Spearman +1.00" in section and "wall time" in report


def test_mirrored_walkers_rank_a_curb_aware_predictor_below_a_curb_blind_one(scenes, tmp_path):
    """kNN (curb-aware: it matches walkers in the curbside frame) beats constant velocity
    (curb-blind) at the real site, whose walkers choose their routes by the curb they arrive
    along. In a simulation whose test corner's walkers are mirrored against its training corner
    (routes swapped between the curbs), kNN's error grows by metres and it falls below constant
    velocity: the pair is misranked and the correlation drops to -1."""
    res = fidelity(tmp_path / "mirror", [scenes["n1"], scenes["m2"]], [scenes["r"]], models=("cv", "knn"),
                   measure="fde", folds=2, progress=False, n_boot=300, workers=1)
    assert res["higher_is_better"] is False
    knn, cv = res["models"]["knn"], res["models"]["cv"]
    assert knn["real_ci"][1] < cv["real_ci"][0]  # the real site: kNN clearly better (lower FDE)
    assert knn["real_rank"] == 1.0 and knn["sim_rank"] == 2.0
    assert knn["sim_ci"][0] > cv["sim_ci"][1]  # the mirrored simulation: clearly worse
    assert knn["diff_ci"][0] > 2.0  # the drop, sim - real, of metres
    assert cv["diff_ci"][0] < 1.0  # constant velocity learns nothing: the mirror hardly moves it
    assert res["spearman"] == pytest.approx(-1.0) and res["pair_counts"]["misranked"] == 1
    assert "Misranked: cv vs knn" in (tmp_path / "mirror" / "fidelity.md").read_text()


def test_summary_statistics():
    """Paired bootstrap over tracks: a clear gap on both sides agrees, a reversed one is
    misranked, overlapping scores are tied; nothing in it is NaN."""
    rng = np.random.default_rng(0)
    tracks = [f"t{i // 4}" for i in range(200)]

    def side(means):
        return {m: (list(mu + rng.normal(0, 1.0, 200)), tracks) for m, mu in means.items()}

    res = summarise(side({"a": 10.0, "b": 5.0, "c": 5.05}), side({"a": 9.0, "b": 4.0, "c": 4.0}),
                    measure="manoeuvre_accuracy", tau=2.0, n_boot=400)
    verdicts = {(p["a"], p["b"]): p["verdict"] for p in res["pairs"]}
    assert verdicts[("a", "b")] == "agree" and verdicts[("a", "c")] == "agree" and verdicts[("b", "c")] == "tied"
    assert res["models"]["a"]["sim_rank"] == 1.0
    assert res["spearman_ci"][0] <= res["spearman"] <= res["spearman_ci"][1]
    flipped = summarise(side({"a": 10.0, "b": 5.0}), side({"a": 4.0, "b": 9.0}), measure="fde", tau=2.0, n_boot=400)
    assert flipped["pairs"][0]["verdict"] == "misranked" and flipped["spearman"] == pytest.approx(-1.0)
    assert flipped["models"]["a"]["sim_rank"] == 2.0  # lower FDE is better
    json.dumps(res, allow_nan=False)
    one_track = summarise({"a": ([1.0], ["x"]), "b": ([float("nan")], ["x"])},
                          {"a": ([2.0], ["y"]), "b": ([3.0], ["y"])}, measure="fde", tau=2.0, n_boot=100)
    assert one_track["excluded"] == ["b"] and one_track["spearman"] is None  # b has no simulated score
    assert math.isfinite(one_track["models"]["a"]["sim"])
    json.dumps(one_track, allow_nan=False)


def test_cli_refuses_bad_inputs(scenes, tmp_path, capsys):
    raw = tmp_path / "raw"
    raw.mkdir()
    (raw / "Ped_smoothed_tracks.csv").write_text("track_id\n")
    assert main(["fidelity", "--sim", scenes["n1"], "--real", str(raw), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert f"--real {raw}: not a scene folder" in err and "tasnsc import-sind" in err
    assert main(["fidelity", "--sim", "no-such-preset", "--real", scenes["r"], "--out", str(tmp_path / "o2")]) == 2
    assert "--sim no-such-preset: neither a scene folder" in capsys.readouterr().err
    assert main(["fidelity", "--sim", scenes["n1"], "--real", scenes["r"], "--models", "cv",
                 "--out", str(tmp_path / "o3")]) == 2
    assert "at least two models" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["fidelity", "--sim", scenes["n1"], "--real", scenes["r"], "--measure", "ade", "--out", str(tmp_path)])

"""SUMO tests: real netconvert and libsumo from the PyPI wheels, no mocks of SUMO."""

import json
import xml.etree.ElementTree as ET
from dataclasses import replace

import numpy as np
import pytest

from scenarios.spec import Demand, ScenarioSpec, SignalPlan, SpecError, load_spec, presets
from sim import network
from sim.simulate import simulate
from tasnsc import entry_events, load_scene

pytestmark = pytest.mark.sumo


@pytest.mark.parametrize("angle", [45, 60, 75, 90, 105, 120])
def test_networks_at_many_angles(tmp_path, angle):
    spec = load_spec("orthogonal").with_overrides(angle_deg=float(angle))
    net = network.build(spec, tmp_path)
    root = ET.parse(net.net_file).getroot()
    funcs = [e.get("function") for e in root.iter("edge")]
    assert funcs.count("crossing") == 4
    assert funcs.count("walkingarea") >= 4
    ped_links = [c for c in root.iter("connection") if c.get("tl") == "C" and c.get("from", "").startswith(":C_w")]
    assert len(ped_links) == 4  # each crossing is controlled by the traffic light
    expected = sorted([angle, 180 - angle] * 2)
    assert sorted(round(c.frame.angle_deg, 1) for c in net.corners) == pytest.approx(expected, abs=0.5)
    for c in net.corners:
        assert c.crossing1 is not None and c.crossing2 is not None
        assert c.zone >= 4.0


def test_presets_are_listed_and_valid():
    names = set(presets())
    assert {"orthogonal", "skew60", "skew75", "paper_a", "paper_b"} <= names
    assert load_spec("skew60").angle_deg == 60.0


@pytest.mark.parametrize("change,field", [
    ({"angle_deg": 20.0}, "angle_deg"),
    ({"sidewalk_width": -1.0}, "sidewalk_width"),
    ({"demand": {"route_mix": {"walk_on": 0.5, "cross1": 0.2}}}, "demand.route_mix"),
    ({"demand": {"route_mix": {"fly": 1.0}}}, "demand.route_mix"),
    ({"colour": "red"}, "unknown field"),
    ({"demand": {"peds_per_hour": float("inf")}}, r"demand.peds_per_hour: expected a number in \(0, 36000\]"),
    ({"demand": {"peds_per_hour": 1e6}}, "demand.peds_per_hour"),
    ({"demand": {"vehicles_per_hour": float("nan")}}, "demand.vehicles_per_hour"),
    ({"duration_s": 1e7}, "duration_s"),
    ({"arm_length": 30.0, "curb_radius": 20.0}, "arm_length: expected >= 37.1 m: the corners and crosswalks reach"),
])
def test_invalid_specs_name_the_field(change, field):
    d = load_spec("orthogonal").to_dict()
    for k, v in change.items():
        d[k] = {**d[k], **v} if isinstance(v, dict) and isinstance(d.get(k), dict) else v
    if "route_mix" in str(change):
        d["demand"]["route_mix"] = change["demand"]["route_mix"]
    with pytest.raises(SpecError, match=field):
        ScenarioSpec.from_dict(d)


def test_unknown_preset_lists_the_presets():
    with pytest.raises(SpecError, match="unknown scenario preset 'nope'; presets are .*orthogonal"):
        load_spec("nope")


def test_invalid_spec_fails_before_sumo(tmp_path, monkeypatch):
    import sim.simulate as simmod

    def boom(*a, **k):
        raise AssertionError("SUMO was started")

    monkeypatch.setattr(simmod, "run", boom)
    bad = ScenarioSpec(angle_deg=10.0)
    with pytest.raises(SpecError, match="angle_deg: expected an angle in 30..150 deg, got 10.0"):
        simulate(bad, tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_netconvert_failure_shows_its_stderr(tmp_path, monkeypatch):
    def broken(spec, folder):
        (folder / "plain.nod.xml").write_text("<nodes><node id='C' x='zero' y='0'/></nodes>")
        (folder / "plain.edg.xml").write_text("<edges/>")
        return folder / "plain.nod.xml", folder / "plain.edg.xml"

    monkeypatch.setattr(network, "write_plain", broken)
    with pytest.raises(network.NetworkError, match=r"netconvert failed .*\n.*(Error|error)"):
        network.netconvert(load_spec("orthogonal"), tmp_path)


def test_missing_sumo_binary_says_how_to_install(monkeypatch, tmp_path):
    from sim import sumo as S

    S.binary.cache_clear()
    monkeypatch.setattr(S, "sumo_home", lambda: str(tmp_path))
    import sumolib

    monkeypatch.setattr(sumolib, "checkBinary", lambda name: str(tmp_path / "bin" / name))
    try:
        with pytest.raises(S.SumoNotFound, match="pip install eclipse-sumo libsumo sumolib"):
            S.binary("sumo")
    finally:
        S.binary.cache_clear()


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    base = load_spec("orthogonal")
    spec = base.with_overrides(duration_s=420.0, seed=5,
                               demand=Demand(**{**base.demand.__dict__, "peds_per_hour": 2400.0, "violators": 0.05}),
                               pedestrians=replace(base.pedestrians, red_crossing=0.0, start_on_flash=0.0))
    out = simulate(spec, tmp_path_factory.mktemp("sim") / "scene", progress=False)
    return spec, out


def test_short_simulation_records_a_valid_scene(short_run):
    spec, out = short_run
    sc = load_scene(out)
    meta = json.loads((out / "scene.json").read_text())
    assert meta["source"] == "sumo" and meta["seed"] == 5 and meta["sumo_version"].startswith("SUMO")
    assert meta["spec"]["angle_deg"] == 90.0
    ev, _ = entry_events(sc)
    per_corner = {c.id: sum(e.corner_id == c.id for e in ev) for c in sc.corners}
    assert all(n > 0 for n in per_corner.values()), per_corner
    assert {"cross1", "cross2", "none"} <= {e.label for e in ev}
    states = set(sc.signals["state"])
    assert {"green", "red"} <= states
    assert set(sc.signals["signal"]) == {x.signal for x in sc.crossings}


def test_nobody_enters_a_crosswalk_on_dont_walk_at_red_crossing_0(short_run):
    spec, out = short_run
    sc = load_scene(out)
    routes = ET.parse(out / "routes.rou.xml").getroot()
    violators = {p.get("id") for p in routes.iter("person") if p.get("type") == "ped_violator"}
    entries, bad = 0, []
    for x in sc.crossings:
        a, b = np.asarray(x.centreline)[[0, -1]]
        length = np.linalg.norm(b - a)
        u = (b - a) / length
        half_w = 0.5 * spec.crossing_width
        for tr in sc.track_list:
            rel = tr.xy - a
            s = rel @ u
            d = np.abs(rel @ np.array([-u[1], u[0]]))
            on_any = (s > 0.0) & (s < length) & (d < half_w)
            mid = (s > 1.5) & (s < length - 1.5) & on_any  # well onto the crosswalk
            for i in np.flatnonzero(mid[1:] & ~mid[:-1]) + 1:
                j = i
                while j > 0 and on_any[j - 1]:  # back to where the walker stepped off the kerb
                    j -= 1
                entries += 1
                state = sc.signal_state(x.signal, tr.t[j])
                if state == "red" and tr.id not in violators:  # flashing: released at walk, still crossing
                    bad.append((tr.id, x.id, float(tr.t[j]), state))
    assert entries > 20
    # (in-process JuPedSim has no violators; a few released at the end of a walk phase step on late)
    assert len(bad) <= 0.03 * entries, bad[:5]


def test_same_seed_gives_byte_identical_tracks(tmp_path):
    spec = load_spec("skew60").with_overrides(duration_s=90.0, seed=3)
    a = simulate(spec, tmp_path / "a", progress=False)
    b = simulate(spec, tmp_path / "b", progress=False)
    assert (a / "tracks.parquet").read_bytes() == (b / "tracks.parquet").read_bytes()
    c = simulate(spec.with_overrides(seed=4), tmp_path / "c", progress=False)
    assert (a / "tracks.parquet").read_bytes() != (c / "tracks.parquet").read_bytes()


def test_interrupted_run_leaves_no_scene_folder(tmp_path, monkeypatch):
    from sim.signals import SignalController

    calls = {"n": 0}
    orig = SignalController.apply

    def interrupt(self, t):
        calls["n"] += 1
        if calls["n"] > 50:
            raise KeyboardInterrupt
        return orig(self, t)

    monkeypatch.setattr(SignalController, "apply", interrupt)
    with pytest.raises(KeyboardInterrupt):
        simulate(load_spec("orthogonal").with_overrides(duration_s=60.0), tmp_path / "scene", progress=False)
    assert list(tmp_path.iterdir()) == []


def test_plot_scene(short_run, tmp_path):
    from experiments.cli import main

    _, out = short_run
    png = tmp_path / "s.png"
    assert main(["plot-scene", str(out), "--out", str(png)]) == 0
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_per_arm_lanes_and_round_trip(tmp_path):
    d = load_spec("orthogonal").to_dict()
    d.update(lanes=[1, 2, 1, 3], lane_width=[3.0, 3.5, 3.0, 3.2], angle_deg=75.0)
    spec = ScenarioSpec.from_dict(d)
    assert ScenarioSpec.from_dict(spec.to_dict()) == spec
    net = network.build(spec, tmp_path)
    root = ET.parse(net.net_file).getroot()
    n_lanes = {e.get("id"): len(list(e.iter("lane"))) for e in root.iter("edge") if e.get("function") is None}
    assert n_lanes["in1"] == 3 and n_lanes["in3"] == 4 and n_lanes["out0"] == 2
    bad = dict(d, lanes=[1, 2])
    with pytest.raises(SpecError, match="lanes: expected an integer in 1..4, or a list of 4"):
        ScenarioSpec.from_dict(bad)


@pytest.mark.parametrize("sig,code", [("SIGTERM", 143), ("SIGINT", 130)])
def test_signal_during_simulate_removes_the_work_folder(tmp_path, sig, code):
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "scene"
    proc = subprocess.Popen([sys.executable, "-m", "experiments.cli", "simulate", "--scenario", "orthogonal",
                             "--duration", "3000", "--quiet", "--out", str(out)], stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))  # as in a terminal
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not list(tmp_path.glob(".scene.work-*/routes.rou.xml")):
        time.sleep(0.1)
    assert list(tmp_path.glob(".scene.work-*")), "the simulation did not start"
    time.sleep(1.0)
    proc.send_signal(getattr(signal, sig))
    assert proc.wait(timeout=20) == code
    assert "finished results are kept, temporary files removed" in proc.stderr.read()
    assert list(tmp_path.iterdir()) == []


def test_zero_walkers_is_an_error_and_writes_nothing(tmp_path, capsys):
    from experiments.cli import main

    spec = tmp_path / "empty.toml"
    spec.write_text('name = "empty"\nduration_s = 5.0\n[demand]\npeds_per_hour = 1.0\n')
    assert main(["simulate", "--scenario", str(spec), "--quiet", "--out", str(tmp_path / "s")]) == 2
    err = capsys.readouterr().err
    assert "no walker was recorded in 5 s" in err and "nothing was written" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty.toml"]


# -- session, signal plan and World (issue 12) ------------------------------------------------


#: the plan these tests time (the default is the SinD-fitted 75 s one)
PLAN_60 = SignalPlan(cycle_s=60.0, walk_s=14.0, flash_s=8.0)


def _small_world(tmp_path, duration_s=70.0):
    from sim.world import World

    base = load_spec("orthogonal")
    spec = base.with_overrides(duration_s=duration_s, seed=3, signal=PLAN_60,
                               demand=Demand(**{**base.demand.__dict__, "peds_per_hour": 600.0}))
    return World(spec, network.build(spec, tmp_path / "net"), tmp_path)


def test_one_session_per_process_and_closed_on_an_exception(tmp_path):
    from sim import session
    from sim.session import SumoBusyError, SumoSession

    world = _small_world(tmp_path)
    with pytest.raises(RuntimeError, match="boom"):
        with SumoSession(world.sumo_args(), holder="unit test") as s:
            assert session.current() is s
            with pytest.raises(SumoBusyError,
                               match="one simulation per process and a unit test in this process holds it"):
                SumoSession(world.sumo_args(), holder="other").start()
            with pytest.raises(SumoBusyError, match="already running"):
                s.start()
            raise RuntimeError("boom")
    assert session.current() is None and not s.is_open
    s.close()  # idempotent
    with SumoSession(world.sumo_args()) as s2:  # free again after the exception
        world.attach(s2).step()
        assert world.t == pytest.approx(0.1)
    assert session.current() is None


def test_the_recorder_refuses_while_an_env_holds_the_simulation(tmp_path):
    import gymnasium as gym

    import sim
    from sim.session import SumoBusyError
    from sim.simulate import run

    env = gym.make(sim.ENV_ID, time_limit_s=3.0, warmup_s=1.0, max_peds=2)
    try:
        env.reset(seed=0)
        with pytest.raises(SumoBusyError, match="PedestrianCrossingEnv in this process holds it"):
            run(load_spec("orthogonal").with_overrides(duration_s=5.0), tmp_path, progress=False)
        env.step(np.zeros(1, np.float32))  # the env's run is untouched
    finally:
        env.close()


@pytest.mark.parametrize("t,veh,ped", [
    (0.0, ["G", "r"], ["red", "green"]), (13.9, ["G", "r"], ["red", "green"]), (14.0, ["G", "r"], ["red", "yellow"]),
    (21.9, ["G", "r"], ["red", "yellow"]), (22.0, ["G", "r"], ["red", "red"]), (24.9, ["G", "r"], ["red", "red"]),
    (25.0, ["y", "r"], ["red", "red"]), (27.9, ["y", "r"], ["red", "red"]), (28.0, ["r", "r"], ["red", "red"]),
    (30.0, ["r", "G"], ["green", "red"]), (44.0, ["r", "G"], ["yellow", "red"]), (52.0, ["r", "G"], ["red", "red"]),
    (55.0, ["r", "y"], ["red", "red"]), (58.0, ["r", "r"], ["red", "red"]), (60.0, ["G", "r"], ["red", "green"]),
])
def test_signal_plan_phase_boundaries(t, veh, ped):
    """A plan of 60 s cycle, walk 14 s, flash 8 s, yellow 3 s, all-red 2 s: walkers over road B walk
    while road A's vehicles have green, and vice versa."""
    from sim.signals import plan_phase

    assert plan_phase(PLAN_60, t) == (veh, ped)


def test_sumo_signals_walk_flash_and_dont_walk_at_the_plan_times(tmp_path):
    from sim.session import SumoSession

    world = _small_world(tmp_path)
    sumo_walk = {}  # (crossing lane, t) -> SUMO's character for its link
    with SumoSession(world.sumo_args()) as s:
        world.attach(s)
        ped_links = [(i, k[2]) for i, k in enumerate(world.controller.kind) if k[0] == "ped"]
        while world.t < 61.0:
            t = world.t
            world.step()
            state = s.ls.trafficlight.getRedYellowGreenState("C")
            for i, lane in ped_links:
                sumo_walk[lane, t] = state[i]
    assert len(ped_links) == 4
    changes = {}
    for t, sig, st in world.signal_rows:  # a change of any signal writes a row for each
        if not changes.get(sig) or changes[sig][-1][1] != st:
            changes.setdefault(sig, []).append((t, st))
    for lane, road in ((lane, world.net.crossing_arm[lane] % 2) for _, lane in ped_links):
        if road == 1:  # walks first
            assert changes[f"ped_{lane}"] == [(0.0, "green"), (14.0, "yellow"), (22.0, "red"), (60.0, "green")]
        else:
            assert changes[f"ped_{lane}"] == [(0.0, "red"), (30.0, "green"), (44.0, "yellow"), (52.0, "red")]
        walk = (0.0, 13.9) if road == 1 else (30.0, 43.9)
        assert sumo_walk[lane, walk[0]] == sumo_walk[lane, walk[1]] == "G"  # SUMO shows only the walk as green
        for t in (walk[1] + 0.1, walk[1] + 8.0, walk[1] + 10.0):
            assert sumo_walk[lane, round(t, 1)] == "r", (lane, t)

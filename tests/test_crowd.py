"""In-process JuPedSim walkers beside libsumo: waiting sets, crossing on red, green first, vehicles
that yield, determinism. Real SUMO and JuPedSim runs."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from scenarios.spec import load_spec
from sim.network import build
from sim.session import SumoSession
from sim.world import World


def _spec(duration: float, vehicles: float = 900.0, **peds):
    spec = load_spec("orthogonal")
    spec = replace(spec, duration_s=duration, pedestrians=replace(spec.pedestrians, **peds),
                   demand=replace(spec.demand, peds_per_hour=2400.0, vehicles_per_hour=vehicles))
    return spec.validate()


def _footprint(x, y, angle_deg, length, width):
    """A SUMO vehicle's rectangle: (x, y) is its front bumper's centre, angle clockwise from north."""
    from shapely.geometry import Polygon

    a = np.radians(angle_deg)
    fwd = np.array([np.sin(a), np.cos(a)])
    left = np.array([-fwd[1], fwd[0]])
    front = np.array([x, y])
    back = front - length * fwd
    return Polygon([front + left * width / 2, front - left * width / 2, back - left * width / 2,
                    back + left * width / 2])


def _run(spec, tmp_path, *, watch_vehicles: bool = False):
    """Step a World over the whole spec; per step the signal state per crossing and, with
    ``watch_vehicles``, the smallest distance from any vehicle to a walker on a crosswalk."""
    from shapely import contains_xy
    from shapely.geometry import Point, Polygon

    net = build(spec, tmp_path / "net")
    world = World(spec, net, tmp_path, record=True)
    polys = {x.id: Polygon(x.polygon) for x in net.crossings}
    closest = np.inf
    states = []
    steps_on, steps_close = 0, 0  # steps with a walker on a crosswalk; of those, with a vehicle within 1 m
    with SumoSession(world.sumo_args(), holder="test") as session:
        world.attach(session)
        ls = session.ls
        for _ in range(int(spec.duration_s * 10)):
            world.step()
            _v, ped = world.controller.phase(world.t)
            states.append((world.t, {c: ped[net.crossing_arm[c] % 2] for c in net.crossing_arm}))
            if watch_vehicles and world.positions:
                xy = np.asarray(world.positions, float)
                on = np.zeros(len(xy), bool)
                for p in polys.values():
                    on |= contains_xy(p, xy[:, 0], xy[:, 1])
                if on.any():
                    steps_on += 1
                    near = np.inf
                    for vid in ls.vehicle.getIDList():
                        x, y = ls.vehicle.getPosition(vid)
                        if min(np.hypot(*(xy[on] - (x, y)).T)) > 12:
                            continue
                        fp = _footprint(x, y, ls.vehicle.getAngle(vid), ls.vehicle.getLength(vid),
                                        ls.vehicle.getWidth(vid))
                        near = min(near, min(fp.distance(Point(q)) for q in xy[on]))
                    closest = min(closest, near)
                    steps_close += near < 1.0
    return world, net, states, (closest, steps_close / max(steps_on, 1))


@pytest.fixture(scope="module")
def busy(tmp_path_factory):
    """15 minutes at 2400 walkers and 900 vehicles an hour, 15% of crossings on red."""
    return _run(_spec(900.0, red_crossing=0.15), tmp_path_factory.mktemp("busy"), watch_vehicles=True)


def _entries(world, net, states):
    """(walker, crossing, time, signal state) of every step onto a crosswalk, from the recorded tracks."""
    from shapely import contains_xy
    from shapely.geometry import Polygon

    from sim.simulate import _to_tracks

    tracks = _to_tracks(*world.recorded())
    at = {round(t, 1): s for t, s in states}
    out = []
    for x in net.crossings:
        poly = Polygon(x.polygon)
        a, b = np.asarray(x.centreline, float)[[0, -1]]
        u = (b - a) / np.linalg.norm(b - a)
        for tid, g in tracks.groupby("track_id"):
            xy = g[["x", "y"]].to_numpy()
            inside = contains_xy(poly, xy[:, 0], xy[:, 1])
            along = (xy - a) @ u / np.linalg.norm(b - a)  # 0 at one end, 1 at the other
            for i in np.flatnonzero(inside[1:] & ~inside[:-1]) + 1:
                start = along[i] < 0.5
                rest = along[i:i + 600][inside[i:i + 600]]
                if not len(rest) or (rest.max() < 0.75 if start else rest.min() > 0.25):
                    continue  # touched the crosswalk's end, did not cross
                t = round(float(g.t.to_numpy()[i]), 1)
                if out and out[-1][0] == tid and out[-1][1] == x.id and t - out[-1][2] < 5:
                    continue  # the same crossing, its entry jittering over the kerb line
                out.append((tid, x.id, t, at.get(t, {}).get(x.id)))
    return out


def test_waiting_sets_hold_at_red_and_release_at_green(tmp_path):
    world, net, states, _ = _run(_spec(600.0, red_crossing=0.0, start_on_flash=0.0), tmp_path)
    entries = _entries(world, net, states)
    assert len(entries) > 150
    on_red = [e for e in entries if e[3] == "red"]
    # only walkers released late in a walk phase, slowed in the crowd at the kerb
    assert len(on_red) <= 0.03 * len(entries), on_red[:5]
    waited = [pl for pl in world.crowd.plans() if pl.arrived]
    assert len(waited) > 30  # walkers reached a kerb at don't-walk and waited there
    assert all(not pl.red_starts for pl in world.crowd.plans())


def test_impatient_walkers_go_early(busy):
    world, net, states, _ = busy
    plans = world.crowd.plans()
    early = [pl for pl in plans if pl.red_starts]
    assert early, "somebody crosses on red at red_crossing = 0.15"
    entries = _entries(world, net, states)
    red = sum(e[3] == "red" for e in entries)
    # 900 vehicles an hour leave fewer gaps: impatient walkers wait for one, some until the walk signal
    # (seeds 1-4 measured 2-10% of entries on red, against 15% asked: the gaps, not the draw, vary)
    assert 0.01 <= red / len(entries) <= 0.20


@pytest.mark.parametrize("share", [0.05, 0.15, 0.3])
def test_red_crossing_share_follows_its_parameter(tmp_path, share):
    """Within 3 points of the parameter where the road leaves gaps (300 vehicles an hour) and
    walkers arrive at random (``platoon_ratio`` 1: with platoons fewer reach a kerb at don't-walk,
    and the share is capped by those who do)."""
    spec = _spec(900.0, vehicles=300.0, red_crossing=share)
    spec = replace(spec, demand=replace(spec.demand, platoon_ratio=1.0)).validate()
    world, net, states, _ = _run(spec, tmp_path)
    entries = _entries(world, net, states)
    measured = np.mean([e[3] == "red" for e in entries])
    assert abs(measured - share) <= 0.03, (share, measured, len(entries))


def test_diagonal_walkers_take_the_crosswalk_that_walks_first(busy):
    world, net, states, _ = busy
    diag = [pl for pl in world.crowd.plans() if pl.walker.route == "cross_both" and pl.waits]
    assert len(diag) > 20
    for pl in diag:
        assert pl.waits[pl.choice] == min(pl.waits)
    first_entry = {}
    for tid, cid, _t, _ in sorted(_entries(world, net, states), key=lambda e: e[2]):
        first_entry.setdefault(tid, cid)
    checked = 0
    for pl in diag:
        kerb = pl.journeys[pl.choice][2][2]
        if pl.walker.id in first_entry:
            assert first_entry[pl.walker.id] == kerb.crossing, pl.walker.id
            checked += 1
    assert checked > 20


def test_no_vehicle_comes_within_1_m_of_a_walker_on_a_crosswalk(busy):
    """The issue's target: never, over 15 minutes at 900 vehicles and 2400 walkers an hour, red
    crossings included (the vehicle's rectangle against every walker on a crosswalk, each step)."""
    _world, _net, _states, (closest, share_close) = busy
    assert np.isfinite(closest)
    assert closest >= 1.0, (closest, share_close)


def test_same_seed_same_tracks(tmp_path):
    from sim.simulate import run

    spec = _spec(150.0, red_crossing=0.2)
    a = run(spec, tmp_path / "a", progress=False).tracks
    # another run in between: JuPedSim's agent ids go on across simulations of a process
    run(replace(spec, seed=spec.seed + 1, duration_s=60.0), tmp_path / "other", progress=False)
    b = run(spec, tmp_path / "b", progress=False).tracks
    assert len(a) > 1000
    assert a.equals(b)


def test_crowd_bookkeeping_follows_jupedsim(tmp_path, monkeypatch):
    """The crowd reads its agents' ids only when some left (JuPedSim keeps their order; CHECK_ORDER
    checks it every step): each step its walkers and positions are JuPedSim's agents', in order, and
    a walker parked at a kerb (nothing to decide until the signal or a vehicle hold changes) is in
    its waiting set."""
    import sim.crowd as crowd_mod

    monkeypatch.setattr(crowd_mod, "CHECK_ORDER", True)
    spec = _spec(120.0)
    net = build(spec, tmp_path / "net")
    world = World(spec, net, tmp_path, record=True)
    parked = 0
    with SumoSession(world.sumo_args(), holder="test") as session:
        world.attach(session)
        for _ in range(int(spec.duration_s * 10)):
            world.step()
            crowd = world.crowd
            agents = list(crowd.sim.agents())
            assert list(world.ids) == [crowd.active[a.id].walker.id for a in agents]
            assert world.positions == [a.position for a in agents]
            stage = {a.id: a.stage_id for a in agents}
            assert all(stage[aid] == sid for aid, (_cid, sid) in crowd._parked.items())
            parked += len(crowd._parked)
    assert parked > 0


@pytest.mark.parametrize("angle", [30.0, 45.0, 135.0, 150.0])
def test_acute_and_obtuse_corners_have_room_to_wait(angle, tmp_path):
    """The sweep's extreme angles (30-150 deg): at the tip of an acute corner the sidewalk behind a
    crosswalk is a narrow wedge, and every kerb still gets its two waiting sets; walkers cross."""
    from sim.simulate import run

    spec = replace(_spec(90.0), angle_deg=angle).validate()
    rec = run(spec, tmp_path / "s", progress=False)
    assert rec.tracks["track_id"].nunique() > 20

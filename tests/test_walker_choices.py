"""The walkers' choices in JuPedSim beside libsumo: diagonal walkers cross two roads, one-crossing
walkers who take either road take the one that walks first, the first road ahead or beside,
arrivals in platoons, and walkers who start when the walk signal shows (vehicles stopped at their
own red light do not hold them). Real SUMO and JuPedSim runs."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from scenarios.spec import load_spec
from sim.demand import draw_walkers, with_platoons
from sim.network import build
from tests.test_crowd import _entries, _run, _spec


@pytest.fixture(scope="module")
def either(tmp_path_factory):
    """5 minutes at 2400 walkers and 900 vehicles an hour; every one-crossing walker takes either road."""
    return _run(_spec(300.0, either_road=1.0), tmp_path_factory.mktemp("either"))


def test_diagonal_walkers_cross_two_roads_not_one_twice(either):
    world, net, states, _ = either
    entries = sorted(_entries(world, net, states), key=lambda e: e[2])
    by_walker: dict[str, list[str]] = {}
    for tid, cid, _t, _ in entries:
        by_walker.setdefault(tid, []).append(cid)
    diag = [pl.walker.id for pl in world.crowd.plans() if pl.walker.route == "cross_both"]
    crossed = {w: by_walker[w] for w in diag if len(by_walker.get(w, ())) >= 2}
    assert len(crossed) > 10
    for w, cids in crossed.items():
        assert cids[0] != cids[1], (w, cids)  # over the other road, not back over the first


def test_either_road_walkers_take_the_road_that_walks_first(either):
    world, net, states, _ = either
    flexible = [pl for pl in world.crowd.plans() if pl.walker.route in ("cross1", "cross2") and pl.waits]
    assert len(flexible) > 30
    for pl in flexible:
        assert len(pl.journeys) == 2 and pl.waits[pl.choice] == min(pl.waits)
        assert pl.walker.route == pl.walker.first  # the road it took
    first_entry: dict[str, str] = {}
    for tid, cid, _t, _ in sorted(_entries(world, net, states), key=lambda e: e[2]):
        first_entry.setdefault(tid, cid)
    checked = sum(first_entry[pl.walker.id] == pl.journeys[pl.choice][2][2].crossing
                  for pl in flexible if pl.walker.id in first_entry)
    assert checked >= 0.9 * sum(pl.walker.id in first_entry for pl in flexible) > 20


def _walk_waits(world, net, states) -> np.ndarray:
    """Per walker who stood at a kerb before stepping onto a crosswalk: the seconds of it stood
    there while that crosswalk showed walk."""
    from sim.simulate import _to_tracks

    tracks = _to_tracks(*world.recorded())
    at = {round(t, 1): s for t, s in states}
    walks = []
    for tid, cid, t_in, _ in _entries(world, net, states):
        g = tracks[tracks.track_id == tid]
        t, xy = g.t.to_numpy(), g[["x", "y"]].to_numpy()
        i = int(np.searchsorted(t, t_in))
        j0 = max(0, i - 600)
        speed = np.r_[np.full(10, np.inf), np.linalg.norm(xy[10:] - xy[:-10], axis=1)][j0:i]  # m/s over 1 s
        near = np.linalg.norm(xy[j0:i] - xy[i], axis=1) < 3.0
        still = (speed < 0.3) & near
        if still.any():
            walks.append(0.1 * sum(at.get(round(float(x), 1), {}).get(cid) == "green" for x in t[j0:i][still]))
    return np.array(walks)


def test_walkers_start_at_walk_though_vehicles_wait_at_their_red(either):
    """A vehicle queued at its red light (its nose in the crosswalk's clearance) does not hold the
    walkers of the crosswalk in front of it: of the walkers who wait at a kerb, nearly none still
    stand there more than a few seconds into the walk."""
    walks = _walk_waits(*either[:3])
    assert len(walks) > 20
    # the rows behind the kerb take a few seconds to move off; before, vehicles queued at their red
    # held the walkers through most of the walk (45% more than 2 s, up to 28 s of it). A vehicle that
    # cannot stop before the crosswalk still holds its walkers now and then: on seeds 1-6, 0-2 of
    # 31-39 waiting walkers stand more than 6 s into the walk, so the bound is a share, not the largest wait
    assert np.mean(walks > 6.0) <= 0.1 and np.median(walks) <= 1.0, sorted(walks)[-5:]


def test_vehicles_queued_in_the_box_do_not_hold_the_walk(tmp_path):
    """Don't block the box: a follower does not drive onto a crosswalk behind a leader held inside
    the junction (a left turn waiting for walkers on the far crosswalk) unless it can clear the
    crosswalk. At this seed, before the rule, two such followers stood on the near crosswalk
    through its walk and 9 of its 40 waiting walkers stood more than 6 s into the walk (21 s the
    longest); with it, 2 of 32 (a leader held for walkers after its follower has entered still
    holds the follower on the crosswalk behind it)."""
    world, net, states, _ = _run(_spec(300.0, either_road=1.0).with_overrides(seed=4), tmp_path)
    walks = _walk_waits(world, net, states)
    assert len(walks) > 20
    assert np.mean(walks > 6.0) <= 0.1 and np.median(walks) <= 1.0, sorted(walks)[-5:]


def test_straight_share_picks_the_first_road(tmp_path):
    base = load_spec("orthogonal").with_overrides(duration_s=1800.0)
    spec = replace(base, demand=replace(base.demand, straight_share=None)).validate()
    net = build(spec, tmp_path / "net")
    for share, want_ahead in ((1.0, True), (0.0, False)):
        s = replace(spec, demand=replace(spec.demand, straight_share=share)).validate()
        walkers = [w for w in draw_walkers(s, np.random.default_rng(0), net) if w.first != "none"]
        assert len(walkers) > 200
        for w in walkers:
            side = 1 if w.approach == "curb1" else 2
            ahead = w.first == f"cross{3 - side}"  # the road beside the other curb
            assert ahead == want_ahead, (share, w)
            if w.route != "cross_both":
                assert w.route == w.first
    # unset: cross1 and cross2 name the roads, whichever way the walker comes (about half ahead)
    walkers = [w for w in draw_walkers(spec, np.random.default_rng(0), net) if w.route in ("cross1", "cross2")]
    ahead = np.mean([w.first == f"cross{3 - (1 if w.approach == 'curb1' else 2)}" for w in walkers])
    assert 0.35 < ahead < 0.65


def test_platoons_bring_arrivals_into_the_walk(tmp_path):
    """At the first kerb, by the walkers' own walk there: the share arriving during walk is the
    platoon ratio times the walk's share of the cycle (the drawn shifts), and a ratio of 1 leaves
    the walkers as drawn."""
    from sim.demand import first_kerb
    from sim.signals import time_to_walk

    base = load_spec("orthogonal").with_overrides(duration_s=3600.0)
    spec = replace(base, demand=replace(base.demand, platoon_ratio=1.0)).validate()
    net = build(spec, tmp_path / "net")
    walkers = draw_walkers(spec, np.random.default_rng(0), net)
    assert with_platoons(spec, net, walkers) is walkers

    def in_walk(ws, s):
        out = []
        for w in ws:
            if w.first == "none":
                continue
            t_kerb, road = first_kerb(s, net, w)
            out.append(time_to_walk(s.signal, road, t_kerb) == 0.0)
        return float(np.mean(out))

    g = spec.signal.walk_s / spec.signal.cycle_s
    assert abs(in_walk(walkers, spec) - g) < 0.04
    for ratio in (1.9, 3.0):
        s = replace(spec, demand=replace(spec.demand, platoon_ratio=ratio)).validate()
        shifted = with_platoons(s, net, walkers)
        assert [w.depart for w in shifted] == sorted(w.depart for w in shifted)
        assert abs(in_walk(shifted, s) - min(1.0, ratio * g)) < 0.04, ratio


def test_the_platoons_draw_from_their_own_stream():
    """The platoon shifts must not reuse the behaviour draws (age, patience) of the same walkers."""
    from sim.crowd import BEHAVIOUR_SEED_OFFSET
    from sim.demand import PLATOON_SEED_OFFSET

    assert PLATOON_SEED_OFFSET != BEHAVIOUR_SEED_OFFSET


def test_walkers_keep_their_own_lines_across_the_sidewalk(either):
    """Each walker keeps a lateral line of its own, toward its corner and away from it after the
    junction: the walkers' median distances from the curb spread over most of the 4 m sidewalk
    (10th to 90th percentile over 2 m or more). Before 0.3.4 the walls' push and the exits' centre
    squeezed them into 1.2 m around the centre line."""
    from sim.simulate import _to_tracks

    world, net, _, _ = either
    tracks = _to_tracks(*world.recorded())
    width = world.spec.sidewalk_width
    toward, away = [], []
    for _, g in tracks.groupby("track_id"):
        xy = g[["x", "y"]].to_numpy()
        for c in net.corners:
            q = c.frame.to_curb(xy)
            for along, across in ((0, 1), (1, 0)):
                on = (q[:, along] > c.zone + 2.0) & (q[:, along] < c.zone + 20.0) & (q[:, across] > 0) & (
                    q[:, across] < width)
                if on.sum() >= 20:
                    heading_in = np.mean(np.diff(q[on, along])) < 0
                    (toward if heading_in else away).append(float(np.median(q[on, across])))
    for name, d in (("toward the corner", toward), ("away from it", away)):
        lo, hi = np.percentile(d, [10, 90])
        assert len(d) > 100 and hi - lo >= 2.0, (name, len(d), lo, hi)
        assert 0.3 < lo and hi < width - 0.3, (name, lo, hi)  # on the sidewalk, off its edges


def _entry_offsets(world, net, states):
    """Each step onto a crosswalk: its distance from the centre line (m), whether on the corner's
    side of it, and the distances of the walkers who waited at the kerb."""
    from sim.simulate import _to_tracks

    tracks = {tid: g for tid, g in _to_tracks(*world.recorded()).groupby("track_id")}
    waited = {pl.walker.id for pl in world.crowd.plans() if pl.arrived}
    polys = {x.id: x for x in net.crossings}
    offs, corner_side, waited_offs = [], [], []
    for tid, cid, t, _ in _entries(world, net, states):
        x = polys[cid]
        a, b = np.asarray(x.centreline, float)[[0, -1]]
        u = (b - a) / np.linalg.norm(b - a)
        n = np.array([-u[1], u[0]])
        g = tracks[tid]
        i = int(np.argmin(np.abs(g["t"].to_numpy() - t)))
        q = g[["x", "y"]].to_numpy()[i]
        end = a if np.linalg.norm(q - a) < np.linalg.norm(q - b) else b
        corner = min(net.corners, key=lambda c: float(np.linalg.norm(np.asarray(c.point) - end))).point
        off = float((q - a) @ n)
        offs.append(abs(off))
        corner_side.append(off * float((np.asarray(corner) - end) @ n) > 0)
        if tid in waited:
            waited_offs.append(abs(off))
    return np.array(offs), np.array(corner_side), np.array(waited_offs)


def test_walkers_cross_anywhere_across_the_crosswalk(either):
    """Walkers step onto a crosswalk anywhere across its width, as real ones do (SinD: the distance
    of the entry from the centre line spreads over 0.3-2.8 m, 10th to 90th percentile), on both
    sides of its centre line, and the walkers who waited at the kerb too (each waits on its own line,
    not all at the middle of their side). Until 0.3.5 each walker kept to the side it came from, and
    the waiting places filled from one line: entries bunched 1-2 m from the centre line, on the
    corner's side. No line comes nearer the edge than a tenth of the half width."""
    world, net, states, _ = either
    offs, corner_side, waited_offs = _entry_offsets(world, net, states)
    half = world.spec.crossing_width / 2
    lo, hi = np.percentile(offs, [10, 90])
    assert len(offs) > 100 and lo < 0.6 and hi > 2.0, (len(offs), lo, hi)
    assert offs.max() <= 0.9 * half + 0.35  # the lines' edge, and a step of tracking noise
    assert 0.25 < corner_side.mean() < 0.75, corner_side.mean()
    w_lo, w_hi = np.percentile(waited_offs, [10, 90])
    assert len(waited_offs) > 30 and w_hi - w_lo >= 1.2, (len(waited_offs), w_lo, w_hi)


def test_crosswalk_lines_set_where_walkers_cross(tmp_path):
    """``pedestrians.crosswalk_lines`` [0.5, 0.5]: every walker's line is half way to the edge on
    the side it comes from, so the entries gather there (the corner's side, for most; measured
    10th-90th percentile 0.4-1.8 m, half of them within 1.1-1.7 m: the crowd and the pull toward
    walkable ground spread them)."""
    world, net, states, _ = _run(_spec(180.0, crosswalk_lines=(0.5, 0.5)), tmp_path)
    offs, corner_side, _ = _entry_offsets(world, net, states)
    half = world.spec.crossing_width / 2
    q25, q50, q75 = np.percentile(offs, [25, 50, 75])
    assert len(offs) > 40 and abs(q50 - 0.5 * half) < 0.3 and q75 - q25 < 0.9, (len(offs), q25, q50, q75)
    assert corner_side.mean() > 0.75, corner_side.mean()

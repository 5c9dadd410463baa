"""What in-process JuPedSim is given: each walker's stages, added when it spawns. Real netconvert and
SUMO runs."""

from __future__ import annotations

from dataclasses import replace

import pytest

from scenarios.spec import load_spec
from sim.network import build
from sim.session import SumoSession
from sim.world import World

pytestmark = pytest.mark.sumo


def test_walker_stages_are_added_when_it_spawns(tmp_path):
    spec = load_spec("orthogonal")
    spec = replace(spec, duration_s=60.0, demand=replace(spec.demand, peds_per_hour=2400.0)).validate()
    net = build(spec, tmp_path / "net")
    world = World(spec, net, tmp_path)
    crowd = world.crowd
    assert crowd.pending and all(pl.recipe and not pl.journeys for pl in crowd.pending)
    with SumoSession(world.sumo_args(), holder="test") as session:
        world.attach(session)
        for _ in range(300):
            world.step()
    spawned = [*crowd.done, *crowd.active.values()]
    assert len(spawned) > 5
    assert all(pl.journeys and not pl.recipe for pl in spawned)
    assert all(pl.recipe and not pl.journeys for pl in crowd.pending)
    for pl in spawned:  # its journeys' stages: the shared decision waypoint first, then its own
        stages = [st for _jid, sts, _k in pl.journeys for st in sts]
        assert len({sts[0] for _jid, sts, _k in pl.journeys}) == 1 and all(isinstance(s, int) for s in stages)

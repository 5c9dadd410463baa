"""What in-process JuPedSim is given: the walkable area's outline (simplified, within a few cm of the
exact one) and each walker's stages (added when it spawns). Real netconvert and SUMO runs."""

from __future__ import annotations

from dataclasses import replace

import pytest

from scenarios.spec import load_spec
from sim import walkable
from sim.network import build
from sim.session import SumoSession
from sim.world import World

pytestmark = pytest.mark.sumo


def _vertices(area) -> int:
    return len(area.exterior.coords) + sum(len(r.coords) for r in area.interiors)


@pytest.mark.parametrize("angle", [30.0, 90.0, 150.0])
def test_simplified_outline_stays_within_a_few_cm(angle, tmp_path, monkeypatch):
    spec = replace(load_spec("orthogonal"), angle_deg=angle).validate()
    net = build(spec, tmp_path / "net")
    area, tol = walkable.walkable_area(net), walkable.SIMPLIFY_M
    monkeypatch.setattr(walkable, "SIMPLIFY_M", 0.01)  # the outline as it was (1 cm)
    fine = walkable.walkable_area(net)
    assert area.is_valid and area.geom_type == "Polygon"
    assert area.hausdorff_distance(fine) <= tol + 1e-9
    assert abs(area.area - fine.area) < 0.005 * fine.area
    assert _vertices(area) < 0.8 * _vertices(fine)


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

import numpy as np
import pandas as pd

from tasnsc import Corner, ProtocolConfig, Scene, entry_events, sliding_windows, split_tracks
from tasnsc.data.scene import assign_track_corner
from tasnsc.evaluation.protocol import label_manoeuvre


def walker_scene(exit_dir, n_before=60, n_after=80, speed=1.0, y0=2.0):
    """One walker beside curb 1 (at y = ``y0``: 2 m on the sidewalk by default) walking towards a
    corner at the origin, then along ``exit_dir``."""
    t = np.arange(n_before + n_after) * 0.1
    x = np.where(t < n_before * 0.1, 8.0 - speed * t, 8.0 - speed * n_before * 0.1)
    y = np.full_like(t, y0)
    after = t >= n_before * 0.1
    s = (t - n_before * 0.1) * speed
    x = x + np.where(after, exit_dir[0] * s, 0)
    y = y + np.where(after, exit_dir[1] * s, 0)
    tracks = pd.DataFrame({"track_id": "w", "t": t, "x": x, "y": y})
    corner = Corner.from_curbs("c", (0.0, 0.0), (1, 0), (0, 1), zone=4.0)
    return Scene("walker", tracks, [corner], dt=0.1)


def test_entry_event_window_and_label():
    sc = walker_scene((0, -1))  # turns and crosses the road beside curb 1
    ev, skipped = entry_events(sc)
    assert len(ev) == 1 and skipped == {"short_observation": 0, "short_future": 0}
    e = ev[0]
    assert e.obs.shape == (26, 2) and e.future.shape == (50, 2)
    assert np.isclose(e.obs[-1, 0], 4.0, atol=0.11)  # enters the zone at x' = 4
    assert np.isclose(e.t0, 4.0, atol=0.11)
    assert e.label == "cross1"
    assert entry_events(walker_scene((-1, 0)))[0][0].label == "cross2"
    assert entry_events(walker_scene((0, 1)))[0][0].label == "none"


def test_short_windows_are_skipped_and_counted():
    sc = walker_scene((0, -1), n_before=45, n_after=20)
    ev, skipped = entry_events(sc, ProtocolConfig(obs_s=2.5, fut_s=5.0))
    assert ev == [] and skipped["short_future"] == 1


def test_configurable_windows():
    sc = walker_scene((0, -1))
    ev, _ = entry_events(sc, ProtocolConfig(obs_s=1.0, fut_s=2.0, zone_m=3.0))
    assert ev[0].obs.shape == (11, 2) and ev[0].future.shape == (20, 2)
    assert np.isclose(ev[0].obs[-1, 0], 3.0, atol=0.11)


def test_walker_arriving_from_the_road_is_not_an_entry():
    # in the road 2 m beside curb 1, towards the corner, then up across the curb into the zone
    ev, skipped = entry_events(walker_scene((0, 1), y0=-2.0))
    assert ev == [] and skipped == {"short_observation": 0, "short_future": 0}
    # the same walk 2 m on the sidewalk side is an entry, observed on the sidewalk
    ev, _ = entry_events(walker_scene((0, 1), y0=2.0))
    assert len(ev) == 1 and (ev[0].obs[:, 1] > 0).all()


def test_sliding_windows():
    sc = walker_scene((0, -1))
    w = sliding_windows(sc, ProtocolConfig(stride_s=1.0))
    # 140 samples: ends from index 25 to 89 every 10
    assert len(w) == len(range(25, 140 - 50, 10)) > 0
    assert all(s.kind == "window" for s in w)


def test_label_manoeuvre_first_crossing_wins():
    q = np.array([[2, 2], [2, -1], [-1, -1]], float)
    assert label_manoeuvre(q) == "cross1"
    assert label_manoeuvre(q[:, ::-1]) == "cross2"


def test_split_is_seeded_and_disjoint():
    ids = [f"t{i}" for i in range(100)]
    a = split_tracks(ids, 0.15, seed=3)
    b = split_tracks(ids, 0.15, seed=3)
    c = split_tracks(ids, 0.15, seed=4)
    assert a == b and a != c
    assert len(a[1]) == 15 and not set(a[0]) & set(a[1])


def test_events_on_the_synthetic_intersection(scene90):
    ev, _ = entry_events(scene90)
    labels = {e.label for e in ev}
    assert labels == {"cross1", "cross2", "none"}
    assert {e.corner_id for e in ev} == {c.id for c in scene90.corners}
    tr = scene90.track_list[0]
    assert assign_track_corner(tr.xy, scene90.corners) in {c.id for c in scene90.corners}

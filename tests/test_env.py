"""The gymnasium environment on real SUMO (libsumo), no mocks."""

from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import sim
from experiments.planners import CreepPlanner, Planner, run_episode
from scenarios.spec import Noise
from sim import gym_env, session
from sim.env_layout import accel_to_action, action_to_accel

pytestmark = pytest.mark.sumo

KW = dict(time_limit_s=12.0, warmup_s=20.0, max_peds=8)


def make(**kw):
    return gym.make(sim.ENV_ID, **{**KW, **kw})


def test_registered_and_lazy():
    assert sim.ENV_ID in gym.registry
    assert session.current() is None
    env = make(predictor="cv")
    assert session.current() is None  # SUMO starts in reset, not in __init__
    env.close()
    env.close()  # idempotent, also before any reset


def test_check_env_passes_without_warnings():
    import warnings

    from gymnasium.utils.passive_env_checker import env_render_passive_checker

    env = make(predictor="cv", timing_in_info=False, render_mode="rgb_array")  # wall-clock latency differs between runs
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            # check_env's own render check makes a second env of each render mode in this process,
            # which libsumo's one simulation per process refuses; the same passive check runs on this one
            check_env(env.unwrapped, skip_render_check=True)
            env.unwrapped.reset(seed=0)
            env_render_passive_checker(env.unwrapped)
        assert [str(w.message) for w in caught] == []
    finally:
        env.close()


def test_spaces_are_bounded_and_the_action_is_normalised():
    env = make(predictor="cv")
    try:
        space = env.observation_space
        assert np.isfinite(space.low).all() and np.isfinite(space.high).all()
        assert env.action_space.low.tolist() == [-1.0] and env.action_space.high.tolist() == [1.0]
        assert action_to_accel([-1.0]) == -6.0 and action_to_accel([1.0]) == 3.0 and action_to_accel([0.0]) == 0.0
        assert action_to_accel(accel_to_action(-4.5)) == pytest.approx(-4.5)
        assert action_to_accel(accel_to_action(1.2)) == pytest.approx(1.2)
    finally:
        env.close()


def test_render_draws_the_junction_walkers_and_ego():
    env = make(predictor="cv", render_mode="rgb_array")
    try:
        with pytest.raises(gym.error.ResetNeeded):
            env.unwrapped.render()
        env.reset(seed=3)
        img = env.render()
        assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3
        colours = np.unique(img.reshape(-1, 3), axis=0)
        assert len(colours) > 20  # not one colour: background, lanes, crosswalks, walkers, the ego
        red = (img[..., 0] > 180) & (img[..., 1] < 80) & (img[..., 2] < 80)
        assert red.sum() > 20  # the ego is drawn
    finally:
        env.close()
    assert make(predictor="cv").unwrapped.render() is None  # no render mode, no frame


def rollout(env, seed, n=40):
    obs, _ = env.reset(seed=seed)
    out = [obs]
    rewards = []
    for i in range(n):
        obs, r, term, trunc, info = env.step(np.array([1.0 if i < 20 else -2.0], np.float32))
        out.append(obs)
        rewards.append(r)
        if term or trunc:
            break
    return np.array(out), np.array(rewards)


def test_seeded_reset_gives_identical_rollouts():
    env = make(predictor="cv")
    try:
        a = rollout(env, 7)
        b = rollout(env, 7)
        c = rollout(env, 8)
    finally:
        env.close()
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert not np.array_equal(a[0][: len(c[0])][:5], c[0][:5])


def test_observation_layout_and_info():
    env = make(predictor="cv")
    try:
        obs, info = env.reset(seed=3)
        assert obs.dtype == np.float32 and obs.shape == env.observation_space.shape
        lay = env.unwrapped.layout
        o = lay.unpack(obs)
        assert set(np.unique(o["mask"])) <= {0.0, 1.0}
        k = int(o["mask"].sum())
        assert k == info["n_pedestrians"] > 0
        assert np.isclose(o["weights"][0].sum(), 1.0)  # weights of the first (nearest) walker
        assert o["ego"][2] == pytest.approx(env.unwrapped.ego_speed, abs=0.5)
        assert np.hypot(*o["ego"][3:5]) == pytest.approx(1.0, abs=1e-5)
        assert set(o["signals"].tolist()) <= {0.0, 0.5, 1.0}
        for key in ("prediction_latency_s", "min_distance_m", "collisions", "prediction_ade_m", "scene_seed"):
            assert key in info
    finally:
        env.close()


def test_vector_env_with_two_workers():
    envs = gym.vector.AsyncVectorEnv([lambda: make(predictor="cv") for _ in range(2)])
    try:
        obs, _ = envs.reset(seed=[1, 2])
        assert obs.shape == (2, envs.single_observation_space.shape[0])
        for _ in range(5):
            obs, r, term, trunc, info = envs.step(np.ones((2, 1), np.float32))
        assert obs.shape[0] == 2 and np.all(np.isfinite(r))
    finally:
        envs.close()


def test_ignoring_planner_clears_the_junction_before_the_time_limit():
    """The ego turns right through the junction at cruise speed: it must be terminated by clearing
    (or by a collision), well before the 25 s limit truncates it."""
    env = make(predictor="cv", time_limit_s=25.0)
    try:
        res = run_episode(env, Planner(env, use_predictions=False), seed=4)
    finally:
        env.close()
    assert res["cleared"] or res["collision"], res
    assert res["steps"] < 150, res  # 60 m of arm, the turn and 15 m of the exit at about 9 m/s
    if res["cleared"]:
        assert res["time_to_clear_s"] == pytest.approx(res["steps"] * 0.1)
    assert res["time_on_crosswalk_s"] > 0.0  # the right turn crosses the exit arm's crosswalk


def test_braking_to_a_stop_is_truncated_at_the_time_limit():
    env = make(predictor="cv", time_limit_s=4.0)
    try:
        env.reset(seed=2)
        n, out = 0, None
        while out is None or not (out[2] or out[3]):
            out = env.step(np.array([-1.0], np.float32))
            n += 1
        _, _, terminated, truncated, info = out
    finally:
        env.close()
    assert (n, terminated, truncated, info["cleared"]) == (40, False, True, False)


def test_reward_values():
    env = gym_env.PedestrianCrossingEnv(near_miss_m=1.5)
    r = env._reward
    assert r(2.0, False, 10.0, 0.0) == pytest.approx(gym_env.PROGRESS_REWARD_PER_M * 2.0) == pytest.approx(0.2)
    assert r(0.5, True, 0.0, 0.0) == pytest.approx(0.05 - 100.0 - 1.0)  # collision, and a walker within 1.5 m
    assert r(0.0, False, 1.4, 0.0) == pytest.approx(-1.0)
    assert r(0.0, False, 1.6, 0.0) == 0.0
    assert r(0.0, False, 10.0, -3.0) == 0.0  # braking at 3 m/s^2 is free
    assert r(0.0, False, 10.0, -6.0) == pytest.approx(-0.05 * 3.0)


def test_termination_values():
    end = gym_env.PedestrianCrossingEnv(time_limit_s=4.0)._episode_end
    assert end(cleared=True, collided=False, elapsed_s=1.0) == (True, False)
    assert end(cleared=False, collided=True, elapsed_s=1.0) == (True, False)
    assert end(cleared=False, collided=True, elapsed_s=4.0) == (True, False)  # a collision ends, not a truncation
    assert end(cleared=False, collided=False, elapsed_s=3.9) == (False, False)
    assert end(cleared=False, collided=False, elapsed_s=sum([0.1] * 40)) == (False, True)  # 3.9999999999999996 s


def test_a_step_reward_is_progress_minus_the_hard_braking_cost():
    env = make(predictor="cv", near_miss_m=0.0)  # no near-miss term
    try:
        env.reset(seed=5)
        v0 = env.unwrapped._speed
        obs, r, term, trunc, info = env.step(np.array([-1.0], np.float32))  # -6 m/s^2
    finally:
        env.close()
    v1 = v0 - 6.0 * 0.1
    assert obs[2] == pytest.approx(v1, abs=1e-3)
    assert not info["collision_this_step"]
    assert r == pytest.approx(0.1 * v1 * 0.1 - 0.05 * 3.0, abs=2e-3)


# -- reliability (issue 15) -------------------------------------------------------------------

FAST = dict(time_limit_s=5.0, warmup_s=3.0, max_peds=4, predictor="cv")


def _env_folders():
    import glob
    import tempfile

    return set(glob.glob(f"{tempfile.gettempdir()}/tasnsc-env-*"))


@pytest.mark.parametrize("action", [np.array([np.nan], np.float32), None, np.array([np.inf]), np.zeros(2), "fast",
                                    [[1.0]]])
def test_invalid_action_is_refused_and_the_episode_unchanged(action):
    env = make(**FAST)
    try:
        env.reset(seed=3)
        speed = env.unwrapped._speed
        with pytest.raises(gym.error.InvalidAction, match="action"):
            env.step(action)
        assert env.unwrapped._speed == speed  # nothing was applied
        obs, r, *_ = env.step(np.array([-6.0], np.float32))
        assert env.unwrapped._speed < speed and np.isfinite(r) and np.all(np.isfinite(obs))
    finally:
        env.close()


def test_second_env_in_one_process_is_refused_and_step_after_close_raises():
    # e2 without gymnasium's passive checker: it fails on the first step after a refused first reset
    e1, e2 = make(**FAST), make(**FAST, disable_env_checker=True)
    try:
        e1.reset(seed=1)
        with pytest.raises(session.SumoBusyError, match="AsyncVectorEnv"):
            e2.reset(seed=2)
        e1.step(np.zeros(1, np.float32))  # e1 still drives its own run
        e1.close()
        with pytest.raises(gym.error.ResetNeeded):
            e1.step(np.zeros(1, np.float32))
        e2.reset(seed=2)  # free once e1 is closed
        e2.step(np.zeros(1, np.float32))
    finally:
        e1.close()
        e2.close()


def test_failed_reset_leaves_no_temporary_folder(tmp_path):
    before = _env_folders()
    bad = tmp_path / "model.npz"
    bad.write_bytes(b"not a model")
    env = make(**{**FAST, "predictor": str(bad)})
    with pytest.raises(ValueError, match="not an .npz archive"):
        env.reset(seed=1)
    assert _env_folders() == before
    assert session.current() is None
    env.close()


def test_folder_of_a_killed_env_is_swept(tmp_path):
    import subprocess
    import sys
    import tempfile
    from pathlib import Path

    p = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    dead = Path(tempfile.gettempdir()) / f"tasnsc-env-{p.stdout.strip()}-left"
    (dead / "net").mkdir(parents=True)
    env = make(**FAST)
    try:
        env.reset(seed=1)
        assert not dead.exists()
    finally:
        env.close()


# -- one World for the recorder and the env (issue 12) ----------------------------------------


def test_env_walkers_are_the_recorded_scenes_walkers(tmp_path):
    """Same scenario and scene seed: the env's walkers, with their intent cue (who reveals the route,
    from which decision waypoint), are the recorder's, and walk the recorder's tracks until the ego
    arrives (the last 8.5 s before it, as far as the env keeps history)."""
    from sim.simulate import run

    env = make(predictor=None, warmup_s=20.0)
    try:
        _, info = env.reset(seed=11)
        base = env.unwrapped
        spec = base.scenario.with_overrides(seed=info["scene_seed"])
        env_walkers = list(base._world.walkers)
        hist = {pid: np.asarray(h) for pid, h in base._hist.items()}
        t_now = info["sim_time_s"]
    finally:
        env.close()
    assert t_now == pytest.approx(20.1)
    rec = run(replace(spec, noise=Noise()), tmp_path, progress=False)  # the env's walkers carry no tracking noise
    assert rec.walkers == env_walkers
    assert {w.reveals for w in env_walkers} == {True, False}  # the cue is exercised both ways
    tracks = {tid: g for tid, g in rec.tracks.groupby("track_id")}
    compared = 0
    for pid, h in hist.items():
        if pid not in tracks or len(h) < 3:
            continue
        times = np.round(t_now - 0.1 * np.arange(len(h) - 1, 0, -1), 1)  # up to the ego's arrival at 20.0 s
        g = tracks[pid].set_index(np.round(tracks[pid]["t"], 1))
        both = [i for i, t in enumerate(times) if t in g.index]
        assert len(both) == len(times), pid
        np.testing.assert_allclose(h[:-1][both], g.loc[times[both], ["x", "y"]].to_numpy(), atol=1e-9)
        compared += 1
    assert compared >= 5, compared


def test_creeping_planner_does_not_stand_on_its_crosswalk():
    env = make(predictor="cv", time_limit_s=30.0)
    try:
        rows = [run_episode(env, CreepPlanner(env), seed=s) for s in range(3)]
    finally:
        env.close()
    for res in rows:
        assert res["time_stopped_on_crosswalk_s"] < 1.0, res
    assert sum(r["cleared"] for r in rows) >= 2, rows
